"""The README's "Objects of real shapes" figures (issue 19 §4): a box turned in the Study II hand, against
the Study II sphere, and a flat distal pad against the capsule's round one.

Each figure runs its quoted commands; regenerating every number after a change to the solver (a free
box's orientation in the acquisition, say) is ``python docs/figures.py --write shapes-box-orientation
shapes-distal-pad``.
"""

from __future__ import annotations

import json

import numpy as np
import pandas as pd
import yaml
from figures import ROOT, figure
from readme_figures import FIELD, _field, _study

BOX_STUDY = "finger-opt sweep sweeps/box_orientation.yaml"
SPHERE = FIELD.format(s=33, g="", goal="")
BOX_FIELD = "finger-opt field problems/{name}.yaml --out {name} --no-plots"
PLOT = "docs/studies/box_orientation.png"


def _summary(ctx, name: str) -> dict:
    ctx.run(BOX_FIELD.format(name=name))
    return json.loads((ctx.out(name) / "summary.json").read_text())


def _plot(t: pd.DataFrame, sphere: dict, path) -> None:
    """Pull-in (at the palm and the field's largest) and acquisition area over the box's angle, the
    sphere's values as dashed lines."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    a = t["object.angle_deg"].to_numpy()
    fig, (ax1, ax2) = plt.subplots(2, 1, figsize=(6.4, 6.0), sharex=True)
    ax1.plot(a, t["max_pull_in_N"], "o-", color="C0", label="box: largest over the field")
    ax1.plot(a, t["pull_in_N"], "s-", color="C1", label="box: at the palm (missing: it cannot reach it)")
    ax1.axhline(sphere["max_pull_in_N"], color="C0", ls="--", label="45 mm radius sphere: largest")
    ax1.axhline(sphere["pull_in_N"], color="C1", ls="--", label="45 mm radius sphere: at the palm")
    ax1.axhline(0, color="0.6", lw=0.8)
    ax1.set_ylabel("pull-in force [N]")
    ax1.legend(fontsize=7, loc="lower right")
    ax2.plot(a, t["acquisition_area_mm2"], "o-", color="C2", label="box (orientation held)")
    ax2.axhline(sphere["acquisition_area_mm2"], color="C2", ls="--", label="45 mm radius sphere")
    ax2.set_ylabel("acquisition area [mm²]")
    ax2.set_xlabel("box angle (0°: 60 mm side on the palm) [deg]")
    ax2.set_xticks(a)
    ax2.legend(fontsize=7, loc="upper left")
    for ax in (ax1, ax2):
        ax.grid(alpha=0.3)
    fig.suptitle("Study II hand (33 mm, 25 N) on a 60 × 40 mm box", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


@figure("shapes-box-orientation", commands=[BOX_STUDY, SPHERE])
def shapes_box_orientation(ctx) -> str:
    n = ctx.n
    _, _, _, t = _study(ctx, BOX_STUDY, "box_orientation")
    t = t.sort_values("object.angle_deg")
    sphere = _field(ctx, 33, False)
    hand = yaml.safe_load((ROOT / "problems/box_60x40.yaml").read_text())["hand"]
    gap = 2 * (hand["base_spacing_mm"] - hand["finger"]["pad_radius_mm"])
    ang = t["object.angle_deg"].tolist()

    def cell(v, spec):
        return "—" if not np.isfinite(v) else n(v, spec)

    head = "| box angle [deg] | " + " | ".join(f"{a:g}" for a in ang) + " | sphere |"
    sep = "| --- |" + " --- |" * (len(ang) + 1)
    pin = "| pull-in at the palm [N] | " + " | ".join(cell(v, ".2f") for v in t["pull_in_N"])
    pin += f" | {n(sphere['pull_in_N'], '.2f')} |"
    mx = "| largest pull-in [N] | " + " | ".join(n(v, ".2f") for v in t["max_pull_in_N"])
    mx += f" | {n(sphere['max_pull_in_N'], '.2f')} |"
    ac = "| acquisition [mm²] | " + " | ".join(n(v, ".0f") for v in t["acquisition_area_mm2"])
    ac += f" | {n(sphere['acquisition_area_mm2'], '.0f')} |"
    by = dict(zip(ang, t.itertuples()))
    no_palm = [a for a in ang if not np.isfinite(by[a].pull_in_N)]
    pushed = [a for a in ang if np.isfinite(by[a].pull_in_N) and by[a].pull_in_N < 0]
    acquired = [a for a in ang if by[a].acquisition_area_mm2 > 0]
    best = max(ang, key=lambda a: by[a].acquisition_area_mm2)
    path = ctx.out("box_orientation.png")
    _plot(t, sphere, path)
    ctx.image(path, PLOT)
    return f"""**Which way up to take a box** (`{BOX_STUDY}`; the sphere: `{SPHERE}`). The Study II hand
(`problems/box_60x40.yaml`: two opposed Table 3 fingers 33 mm either side of the centre line, 25 N)
on the issue's 60 × 40 mm box with 2 mm corners, turned about its centre, beside the same hand on the
Study II object. The issue asks for a "45 mm sphere"; the bundled Study II object
(`problems/aukes2014_spacing_33.yaml`) is 45 mm in *radius*, and that is the one compared here, so
that the box row and the sphere row are the README's Study II hand on two objects. The acquisition
holds the box at its angle (a free box would turn under the fingers' moment):

{head}
{sep}
{pin}
{mx}
{ac}

The box is best taken standing on its short side. At {", ".join(f"{a:g}" for a in no_palm)}° it
cannot reach the palm: the proximal pads leave {n(gap, ".0f")} mm between them there (twice the base
offset less the pad radius), the box is wider than that near its bottom, and so on the palm it would
overlap the pads; the pull-in at the palm has no equilibrium. Turned part way
({", ".join(f"{a:g}" for a in pushed)}°) it reaches the palm on a corner and the fingers push it out
({n(by[pushed[0]].pull_in_N, ".2f")} to {n(min(by[a].pull_in_N for a in pushed), ".2f")} N). Upright (90°) its
40 mm side fits between the pads and the fingers draw it in with {n(by[90.0].pull_in_N, ".2f")} N, the only
angle that pulls it into the palm on the centre line; the sphere is pushed out there with
{n(-sphere["pull_in_N"], ".2f")} N. The box is acquired only near upright
({", ".join(f"{a:g}" for a in acquired)}°; the largest region at {best:g}°, where the held orientation
matters most: the fingers' moment would turn a free box), the sphere from nowhere. The largest pull-in
over the field, {n(t["max_pull_in_N"].min(), ".2f")} to {n(t["max_pull_in_N"].max(), ".2f")} N over the angles,
is above the sphere's {n(sphere["max_pull_in_N"], ".2f")} N at every angle. For a designer: a box reaches
the palm of these fingers only on a side narrower than the gap between the proximal pads, so present
it that way up.

![Pull-in and acquisition area over the box's angle, beside the sphere]({PLOT})
"""


PAD_CAPSULE = BOX_FIELD.format(name="box_60x40")
PAD_FLAT = BOX_FIELD.format(name="box_60x40_flat_pad")


@figure("shapes-distal-pad", commands=[PAD_CAPSULE, PAD_FLAT])
def shapes_distal_pad(ctx) -> str:
    n = ctx.n
    cap, flat = _summary(ctx, "box_60x40"), _summary(ctx, "box_60x40_flat_pad")
    fc = pd.read_csv(ctx.out("box_60x40") / "field.csv")
    ff = pd.read_csv(ctx.out("box_60x40_flat_pad") / "field.csv")
    both = (fc["status"] == "ok") & (ff["status"] == "ok")
    df = np.hypot(fc["fx_N"] - ff["fx_N"], fc["fy_N"] - ff["fy_N"])[both]
    changed = (df > 0.01).to_numpy()
    low = float(ff["y_mm"][both][changed].min())
    pad = yaml.safe_load((ROOT / "problems/box_60x40_flat_pad.yaml").read_text())["hand"]["finger"]
    t = pad["profiles"][-1]["vertices_mm"][2][1]
    rho = pad["pad_radius_mm"]
    return f"""**A flat distal pad** (`{PAD_CAPSULE}`, `{PAD_FLAT}`). The upright box of the study above,
with the distal phalanx's round pad (the capsule, radius {n(rho, ".0f")} mm) and with a pad flat over
{n(2 * t, ".0f")} mm of its round (`problems/box_60x40_flat_pad.yaml`: the rectangle core ±{n(t, ".0f")} mm about
the link grown by {n(rho - t, ".0f")} mm, as thick as the capsule and {n(2 * t, ".0f")} mm shorter at its ends):

| distal pad | pull-in at the palm [N] | largest pull-in [N] | acquisition [mm²] | points failed |
| --- | --- | --- | --- | --- |
| round (capsule) | {n(cap["pull_in_N"], ".2f")} | {n(cap["max_pull_in_N"], ".2f")} | {n(cap["acquisition_area_mm2"], ".0f")} | {n(cap["n_failed"], ".0f")} |
| flat | {n(flat["pull_in_N"], ".2f")} | {n(flat["max_pull_in_N"], ".2f")} | {n(flat["acquisition_area_mm2"], ".0f")} | {n(flat["n_failed"], ".0f")} |

With the box on the palm each finger touches it with one phalanx, not the distal one: the pull-in
there, and the largest pull-in (at the same place), are the same. The pad changes the hand's force at {n(int(changed.sum()), ".0f")} of
the {n(int(both.sum()), ".0f")} points solved with both pads, by up to {n(df.max(), ".2f")} N, all with the box's
centre {n(low, ".0f")} mm or more above the palm (on the palm it is at {n(cap["pull_in_position_mm"][1], ".0f")} mm), where the distal
phalanges touch it. The smaller
acquisition region is not a finding yet: on the flat pad the solver fails at {n(flat["n_failed"], ".0f")} points
(the exact solve leaves the descent's basin, or the closing path breaks) against {n(cap["n_failed"], ".0f")}
with the capsule, and a trajectory that enters a failed cell counts as leaving the workspace, so the
difference may be the failures rather than the pad. For a designer: on these fingers a flat distal pad changes
nothing where the box is held (on the palm and the proximal pads); it matters only higher up, where
the fingertips take the box first.
"""
