"""The README's figures (registered for ``docs/figures.py``): one function per marked block."""

from __future__ import annotations

import json

import pandas as pd
import yaml
from figures import ROOT, figure

FIELD = "finger-opt field problems/aukes2014_spacing_{s}.yaml --out spacing{s}{g} --no-plots{goal}"


def _field(ctx, s: int, grasp: bool, path: str | None = None) -> dict:
    g = ("_grasp" if grasp else "") + ("" if path is None else "_other")
    cmd = FIELD.format(s=s, g=g, goal=" --goal grasp" if grasp else "")
    if path is not None:
        cmd = cmd.replace(f"problems/aukes2014_spacing_{s}.yaml", path)
    ctx.run(cmd)
    return json.loads((ctx.out(f"spacing{s}{g}") / "summary.json").read_text())


def _pct(ctx, a: float, b: float) -> str:
    """a relative to b, in per cent, signed."""
    return ctx.n((a / b - 1) * 100, ".1f", plus=True)


@figure(
    "hands-study2",
    commands=[
        FIELD.format(s=33, g="", goal=""),
        FIELD.format(s=60, g="", goal=""),
        FIELD.format(s=33, g="_grasp", goal=" --goal grasp"),
        FIELD.format(s=60, g="_grasp", goal=" --goal grasp"),
        "finger-opt pullout problems/aukes2014_spacing_33.yaml --json",
    ],
)
def hands_study2(ctx) -> str:
    n = ctx.n
    f = {(s, g): _field(ctx, s, g) for s in (33, 60) for g in (False, True)}
    rest = json.loads(ctx.run("finger-opt pullout problems/aukes2014_spacing_33.yaml --json"))["start_mm"]
    p33, p60 = f[33, False], f[60, False]
    lower = (1 - p33["max_pull_in_N"] / p60["max_pull_in_N"]) * 100

    def area(s, g):
        d = f[s, g]
        if d["acquisition_area_mm2"] == 0:
            return "0 mm²"
        return (
            f"{n(d['acquisition_area_mm2'], '.0f')} mm² (hull {n(d['convex_hull_area_mm2'], '.0f')} mm², "
            f"{_pct(ctx, d['convex_hull_area_mm2'], d['acquisition_area_mm2'])} %)"
        )

    def pin(d):
        return f"{n(d['pull_in_N'], '.2f')} N" + (" (pushed out of the palm)" if d["pull_in_N"] < 0 else "")

    # the 70 mm object of Study I on the same two hands
    big = {}
    for s in (33, 60):
        data = yaml.safe_load((ROOT / f"problems/aukes2014_spacing_{s}.yaml").read_text())
        data["object"] = {"radius_mm": 70}
        p = ctx.out(f"spacing{s}_70.yaml")
        p.write_text(yaml.safe_dump(data))
        big[s] = {g: _field(ctx, s, g, str(p)) for g in (False, True)}
    mx = (
        f"{n(p33['max_pull_in_N'], '.2f')} N at ({n(p33['max_pull_in_position_mm'][0], '.0f')}, "
        f"{n(p33['max_pull_in_position_mm'][1], '.0f')}) mm"
    )
    return f"""| | paper | 33 mm | 60 mm |
| --- | --- | --- | --- |
| max pull-in over the field | 33 mm about 25 % below 60 mm | {mx} | {n(p60["max_pull_in_N"], ".2f")} N at ({n(p60["max_pull_in_position_mm"][0], ".0f")}, {n(p60["max_pull_in_position_mm"][1], ".0f")}) mm: 33 mm is {n(lower, ".0f")} % lower |
| pull-in touching the palm, centre line | — | {pin(p33)} | {pin(p60)} |
| acquisition, goal = against the palm | 60 mm: none; 33 mm: about 2 × 2 cm | {area(33, False)} | {area(60, False)} |
| acquisition, goal = any stable grasp | — | {area(33, True)}; it rests at ({n(rest[0], ".0f")}, {n(rest[1], ".1f")}) mm | {area(60, True)} |

The pull-in trend agrees: the wide palm pulls large objects in harder, and the 33 mm hand's maximum
pull-in is {n(lower, ".0f")} % lower (the paper says 25 %). **The acquisition result disagrees.** In this model
the 33 mm fingers wrap a 45 mm sphere so that their proximal phalanges press on its lower flanks. Against
the palm they push it out with {n(-p33["pull_in_N"], ".2f")} N, and it settles in a stable grasp {n(rest[1] - 45, ".1f")} mm above
the palm (the pullout command's settled position, `start_mm`). The 60 mm hand draws it onto the palm
from a region of {n(p60["acquisition_area_mm2"] / 100, ".0f")} cm². The paper's convex hull and the union of acquired cells differ in two
ways: the hull leaves out the half-cell border that the cells count, and it fills the region's
concavities. On the nearly convex 60 mm region the first wins (hull
{_pct(ctx, p60["convex_hull_area_mm2"], p60["acquisition_area_mm2"])} %); on the 33 mm grasp region the two nearly cancel
({_pct(ctx, f[33, True]["convex_hull_area_mm2"], f[33, True]["acquisition_area_mm2"])} %).
Several things could explain the disagreement, and we have not settled which:

* the paper's Fig. 14 object radius and goal region are not given;
* its fields came from a 3-D dynamics engine whose settling can differ from the exact closing-branch
  equilibria here;
* the paper's proximal phalanges may not reach the object's flanks (its finger shells are not
  capsules).

We do not tune the model to match. With the 70 mm object of Study I (the same files with
`object: {{radius_mm: 70}}`), the 60 mm hand still acquires against the palm
({n(big[60][False]["acquisition_area_mm2"], ".0f")} mm²); the 33 mm hand acquires {n(big[33][False]["acquisition_area_mm2"], ".0f")} mm² against the palm and
{n(big[33][True]["acquisition_area_mm2"], ".0f")} mm² into any stable grasp.
"""


PULLOUT = "finger-opt pullout problems/aukes2014_spacing_33.yaml --lock-joints 2"


@figure("hands-pullout", commands=[PULLOUT])
def hands_pullout(ctx) -> str:
    n = ctx.n
    d = json.loads(ctx.run(PULLOUT + " --json"))
    free, locked = d["runs"][0], d["runs"][1]
    parts = [
        f"{n(a, '.2f')} / {n(b, '.2f')} N at {n(t, '.0f')}°"
        for a, b, t in zip(free["pullout_N"], locked["pullout_N"], free["angles_deg"])
    ]
    return (
        "On `aukes2014_spacing_33.yaml` (45 mm sphere, 25 N, middle joints locked at the settled grasp),\n"
        "the free and locked pullout forces are "
        + ", ".join(parts[:2])
        + ",\n"
        + ", ".join(parts[2:-1])
        + " and "
        + parts[-1]
        + "\n"
        f"(`{PULLOUT}`).\n"
    )


STUDY1 = "finger-opt sweep sweeps/pulley_ratio.yaml"


def _study(ctx, command: str, name: str):
    """Run a quoted study command: ``(folder, recommended by role, decision, results table)``."""
    ctx.run(command)
    folder = ctx.results(name)
    rec = pd.read_csv(folder / "recommended.csv")
    return (
        folder,
        {r["role"]: r for _, r in rec.iterrows()},
        json.loads((folder / "decision.json").read_text()),
        pd.read_parquet(folder / "results.parquet"),
    )


@figure("study1", commands=[STUDY1])
def study1(ctx) -> str:
    n = ctx.n
    folder, rec, dec, t = _study(ctx, STUDY1, "pulley_ratio")
    ok = t[t["status"] == "ok"]
    most_tip = ok.loc[ok["tip_force_N"].idxmax()]
    travel = dec["constant"]["tendon_travel_mm"]

    def row(what, r, front):
        return (
            f"| {what} | {r['beta1']:g}, {r['beta2']:g} | {n(r['pull_in_N'], '.2f')} | "
            f"{n(r['tip_force_N'], '.2f')} | {'yes' if r['feasible'] else 'no: it pushes the object out'} | "
            f"{front} |"
        )

    paper = rec["reference:paper"]
    pst = next(r for r in dec["recommendations"] if r["role"] == "reference:paper")
    on = pst["standing"]["on_front"]
    knee = rec["knee"]
    tr = pst["trade"]
    n_violate = int((~t["feasible"] & (t["status"] == "ok")).sum())
    lines = [
        "**Study I: pulley ratios** (`finger-opt sweep sweeps/pulley_ratio.yaml`, IJRR 2014 §5.1, Fig. 13).",
        "Two opposed Table 3 fingers, a 70 mm radius object centred at (0, 80) mm (10 mm from the palm: at",
        "70 mm it would overlap the open fingers, at 75 mm the proximal phalanges push it out), 50 N tendon.",
        f"β1 and β2 are swept over a 10 × 10 grid at the base design's tendon travel s_t = {n(travel, '.1f')} mm",
        f"(the `tendon_travel_mm` column is {n(travel, '.2f')} mm for every design, which checks eq. 36; the",
        "report states it in one line instead of drawing it). The study requires `pull_in_N ≥ 0`: a hand that",
        f"pushes the object out fails its task, so {n_violate} of the 100 designs violate it and are never on the front.",
        "",
        "| design | β1, β2 | pull-in [N] | tip force [N] | feasible | on the front |",
        "| --- | --- | --- | --- | --- | --- |",
        row("the paper's selection", paper, "yes" if on else "no"),
        row("the knee", knee, "yes"),
        row("most pull-in", rec["best:pull_in_N"], "yes"),
        row("most tip force, feasible", rec["best:tip_force_N"], "yes"),
        row("most tip force, any", most_tip, "no"),
        "",
        "![Study I: pull-in force against tip force](docs/studies/pulley_ratio_pareto.png)",
        "",
        f"{len(dec['front'])} of the {dec['n_feasible']} feasible designs are on the front "
        f"(β1 = {', '.join(sorted({f'{b:g}' for b in t.loc[t['pareto'], 'beta1']}))}). "
        + (
            "The paper's design is on the front: no feasible design dominates it. "
            if on
            else "The paper's design is not on the front. "
        )
        + "It is not the knee: by the report's rule (the front design farthest beyond the line through the two",
        f"extremes, each objective scaled over the front) the knee is (β1, β2) = ({knee['beta1']:g}, {knee['beta2']:g}).",
        f"Against the knee the paper's design has {n(tr['pull_in_N'], '.2f', plus=True)} N of pull-in force and "
        f"{n(tr['tip_force_N'], '.2f', plus=True)} N of tip force:",
        "it sits between the knee and the most-pull-in end of the front. Designs with more fingertip force",
        "(large β1) push the large object out of the hand: their distal phalanges close around it but the",
        'proximal ones press it outwards. The paper\'s "upper example" is the other end: too little tip force.',
        "The report shows the front, one card per recommended design (with its local sensitivity to the",
        "neighbouring grid points) and heatmaps of every metric over (β1, β2):",
        "",
        "![Study I: metrics over the pulley ratios](docs/studies/pulley_ratio_metrics.png)",
        "",
        f"The paper's design (design {int(paper['index'])} of the grid), as its report card draws it: the force field",
        "around the hand and the fingers at the pull-in position.",
        "",
        "![Study I: the paper's design](docs/studies/pulley_ratio_paper.png)",
    ]
    ctx.image(folder / "plots" / f"design_{int(paper['index'])}.png", "docs/studies/pulley_ratio_paper.png")
    ctx.image(folder / "plots" / "pareto.png", "docs/studies/pulley_ratio_pareto.png")
    ctx.image(folder / "plots" / "metrics.png", "docs/studies/pulley_ratio_metrics.png")
    return "\n".join(lines) + "\n"


STUDY2 = "finger-opt sweep sweeps/base_spacing.yaml"


@figure("study2", commands=[STUDY2])
def study2(ctx) -> str:
    n = ctx.n
    folder, rec, dec, t = _study(ctx, STUDY2, "base_spacing")
    t = t.sort_values("hand.base_spacing_mm")
    sp = t["hand.base_spacing_mm"].tolist()
    head = "| spacing [mm] | " + " | ".join(f"{s:g}" for s in sp) + " |"
    sep = "| --- |" + " --- |" * len(sp)
    mp = "| max pull-in [N] | " + " | ".join(n(v, ".2f") for v in t["max_pull_in_N"]) + " |"
    ac = "| acquisition [mm²] | " + " | ".join(n(v, ".0f") for v in t["acquisition_area_mm2"]) + " |"
    at = dict(zip(sp, t["max_pull_in_N"]))
    peak = sp[int(t["max_pull_in_N"].to_numpy().argmax())]
    first = min(s for s, a in zip(sp, t["acquisition_area_mm2"]) if a >= 400)
    front = sorted(t.loc[t["pareto"], "hand.base_spacing_mm"])
    knee = rec["knee"]["hand.base_spacing_mm"]
    wide = next(r for r in dec["recommendations"] if r["role"] == "reference:wide")
    return f"""**Study II: base spacing** (`finger-opt sweep sweeps/base_spacing.yaml`, §5.2, Fig. 14). The hand of
`problems/aukes2014_spacing_33.yaml` (45 mm radius object, 25 N) with base spacings from 20 to 70 mm;
the study requires an acquisition region of at least 400 mm² (the paper's "almost 2 × 2 cm"):

{head}
{sep}
{mp}
{ac}

The maximum pull-in force agrees with the paper: it grows with the spacing up to about {peak:g} mm, and at
33 mm it is {n((1 - at[33.0] / at[60.0]) * 100, ".0f")} % below 60 mm (paper: 25 %). The acquisition result disagrees, as explained in
[Study II](#study-ii-base-spacing-fig-14) above: in this model narrow hands push the large object out
along the centre line, and wide ones draw it in. So the acquisition requirement rules out every spacing
below {first:g} mm, the paper's 33 mm hand among them (the report says so for its reference design
`paper`). The front holds the spacings {", ".join(f"{s:g}" for s in front)} mm; its knee is {knee:g} mm, and the
paper's wide palm (60 mm, reference `wide`) is {"on the front" if wide["standing"]["on_front"] else "not on the front"}.

![Study II: pull-in and acquisition over the base spacing](docs/studies/base_spacing_metrics.png)
""" + _image(ctx, folder, "metrics.png", "docs/studies/base_spacing_metrics.png")


def _image(ctx, folder, name, dst) -> str:
    ctx.image(folder / "plots" / name, dst)
    return ""


BRAKES = "finger-opt sweep sweeps/brake_sizing.yaml"


@figure("brake-sizing", commands=[BRAKES])
def brake_sizing(ctx) -> str:
    n = ctx.n
    folder, rec, dec, t = _study(ctx, BRAKES, "brake_sizing")

    def at(b, g, col):
        return float(t[(t["beta1"] == b) & (t["brakes.gamma"] == g)][col].iloc[0])

    paper = next(r for r in dec["recommendations"] if r["role"] == "reference:paper")
    st = paper["standing"]
    dom = next((d for d in st["dominated_by"] if d["index"] == st["best_dominator"]), None)
    knee = rec["knee"]
    viol = t[(t["status"] == "ok") & ~t["feasible"]]
    gmin = viol["brakes.gamma"].min() if len(viol) else None
    text = f"""**Brake sizing** (`finger-opt sweep sweeps/brake_sizing.yaml`). The §4.4 pinch with the grip load
γ = 1…3.5 (μ = 0.5) and the proximal pulley ratio β1 = 0.5…0.9 at constant travel; the brakes are the
SRI electrolaminate model, sized with the file's safety factor 1.25 and up to 24 layers. At β1 = 0.7 the
total brake volume grows from {n(at(0.7, 1.0, "brake_volume_mm3") / 1000, ".1f")} cm³ (γ = 1) through {n(at(0.7, 2.0, "brake_volume_mm3") / 1000, ".1f")} cm³ (γ = 2) to {n(at(0.7, 3.5, "brake_volume_mm3") / 1000, ".1f")} cm³ (γ = 3.5). The
proximal joint needs {n(at(0.7, 2.0, "brake_torque_Nm[1]"), ".2f")} N·m at γ = 2, and the distal joints need much less. A smaller β1 shifts torque
onto the proximal brake ({n(at(0.5, 2.0, "brake_torque_Nm[1]"), ".3f")} N·m at β1 = 0.5 against {n(at(0.9, 2.0, "brake_torque_Nm[1]"), ".3f")} N·m at β1 = 0.9), yet the total is smaller there
({n(at(0.5, 2.0, "brake_volume_mm3") / 1000, ".2f")} against {n(at(0.9, 2.0, "brake_volume_mm3") / 1000, ".2f")} cm³). The grip load is a condition, not a choice: the study decides at the design
load γ = 2 (`report: {{conditions: {{brakes.gamma: 2}}}}`) and requires the brakes to fit the SRI hand's
(at most 3 × 12 layers); {len(viol)} designs need more, all at γ ≥ {gmin:g}. At γ = 2 the front is a single
design, β1 = {knee["beta1"]:g}: it needs the smallest brakes and gives the most tip force. The paper's β1 = 0.7 is
dominated by it"""
    if dom is not None:
        text += (
            f" ({n(dom['improvement']['brake_volume_mm3'], '.0f', plus=True)} mm³ of brakes, "
            f"{n(dom['improvement']['tip_force_N'], '.2f', plus=True)} N of tip force)"
        )
    text += """.

![Brake sizing: torques and brake size over the grip load and beta1](docs/studies/brake_sizing_metrics.png)
"""
    ctx.image(folder / "plots" / "metrics.png", "docs/studies/brake_sizing_metrics.png")
    return text


SEARCH = "finger-opt search sweeps/search_hand.yaml"


@figure("search", commands=[SEARCH])
def search(ctx) -> str:
    n = ctx.n
    folder, rec, dec, _ = _study(ctx, SEARCH, "search_hand")
    imp = json.loads((folder / "importances.json").read_text())
    vol, pin, acq = rec["best:brake_volume_mm3"], rec["best:max_pull_in_N"], rec["best:acquisition_area_mm2"]
    paper = next(r for r in dec["recommendations"] if r["role"] == "reference:paper")
    st = paper["standing"]
    dom = next((d for d in st["dominated_by"] if d["index"] == st["best_dominator"]), None)
    top = {}
    for o, v in imp.items():
        if "error" not in v:
            top.setdefault(max(v, key=v.get), []).append(o)
    words = {
        "max_pull_in_N": "the pull-in force",
        "acquisition_area_mm2": "the acquisition area",
        "brake_volume_mm3": "the brake volume",
    }
    text = f"""**A multi-objective search** (`finger-opt search sweeps/search_hand.yaml`). NSGA-II over β1, β2, base
spacing and finger length of the two-finger hand. It maximises the largest pull-in force and the
acquisition area, minimises the total brake volume for the doubled grip at (0, 60) mm, and requires a
distal contact force ≥ 0.5 N. A design the sampler proposes again is not recomputed (its stored result
is told at once) and counts once on the front: of the 60 trials, {dec["n_unique"]} are different designs,
{dec["n_feasible"]} of them feasible, {len(dec["front"])} on the front. The front runs from the smallest brakes
({n(vol["brake_volume_mm3"] / 1000, ".1f")} cm³ at β1 = {n(vol["beta1"], ".2f")}, {n(vol["acquisition_area_mm2"], ".0f")} mm² of acquisition region) through the largest
pull-in force ({n(pin["max_pull_in_N"], ".2f")} N at β1 = {n(pin["beta1"], ".2f")}, {pin["hand.base_spacing_mm"]:g} mm spacing) to the largest acquisition region
({n(acq["acquisition_area_mm2"], ".0f")} mm² at β1 = {n(acq["beta1"], ".2f")}, with {n(acq["brake_volume_mm3"] / 1000, ".1f")} cm³ of brakes). Table 3's design (reference `paper`,
evaluated off the search's samples) is {"on the front" if st["on_front"] else "dominated"}"""
    if dom is not None:
        text += (
            f", most clearly by trial {dom['index']} ({n(dom['improvement']['max_pull_in_N'], '.2f', plus=True)} N of pull-in, "
            f"{n(dom['improvement']['acquisition_area_mm2'], '.0f', plus=True)} mm² of acquisition, "
            f"{n(dom['improvement']['brake_volume_mm3'] / 1000, '.1f', plus=True)} cm³ of brakes)"
        )
    text += (
        ". The report's pair plot and parallel coordinates show the front, with importances per objective ("
        + "; ".join(f"{p} matters most for {' and '.join(words.get(o, o) for o in os)}" for p, os in top.items())
        + "):\n\n"
        "![The search's objectives, pair plot](docs/studies/search_hand_pareto.png)\n\n"
        "![The search's front in parallel coordinates](docs/studies/search_hand_parallel.png)\n"
    )
    ctx.image(folder / "plots" / "pareto.png", "docs/studies/search_hand_pareto.png")
    ctx.image(folder / "plots" / "parallel.png", "docs/studies/search_hand_parallel.png")
    return text


VERIFY_PINCH = "finger-opt verify problems/aukes2014_pinch.yaml --markdown"
VERIFY_PULLOUT = "finger-opt verify problems/aukes2014_pullout_44mm.yaml --pullout --angles-deg 0,30,60 --markdown"


@figure("verify-pinch", commands=[VERIFY_PINCH])
def verify_pinch(ctx) -> str:
    return ctx.verbatim(ctx.run(VERIFY_PINCH))


@figure("verify-pullout-44mm", commands=[VERIFY_PULLOUT])
def verify_pullout(ctx) -> str:
    return ctx.verbatim(ctx.run(VERIFY_PULLOUT))


# ---- sensitivities, tolerances, refinement (issue 18) -------------------------------------------
SENS_PINCH = (
    "finger-opt sensitivity problems/aukes2014_pinch.yaml --metrics tip_force_N,brake_torque_Nm[1] "
    "--params finger.links_mm[0],finger.pulley_radii_mm[0],finger.stiffness_Nm_per_rad,tendon_N,beta1"
)
SWEEP1 = "finger-opt sweep sweeps/pulley_ratio.yaml"
TOL_KNEE = "finger-opt tolerance sweeps/pulley_ratio.yaml --from knee"
REFINE_KNEE = "finger-opt refine sweeps/pulley_ratio.yaml --from knee --objective tip_force_N"


@figure("sensitivity-pinch", commands=[SENS_PINCH])
def sensitivity_pinch(ctx) -> str:
    out = ctx.run(SENS_PINCH).rstrip("\n")
    return f"```\n$ {SENS_PINCH}\n{ctx.verbatim(out)}\n```\n"


@figure("tolerance-knee", commands=[SWEEP1, TOL_KNEE, TOL_KNEE + " --json"])
def tolerance_knee(ctx) -> str:
    n = ctx.n
    ctx.run(SWEEP1)
    text = ctx.run(TOL_KNEE)
    # the table and the constraint's probability; the tolerance list is the study file's block, and
    # the last line's seconds are a timing (bench_tolerance.py measures those)
    lines = text.rstrip("\n").splitlines()
    start = next(k for k, line in enumerate(lines) if line.startswith("metric "))
    table = "\n".join(line for line in lines[start:] if not line.startswith("first order ")).rstrip("\n")
    js = json.loads(ctx.run(TOL_KNEE + " --json"))
    m = {x["label"]: x for x in js["metrics"]}
    pin, tip = m["pull_in_N"], m["tip_force_N"]
    mc = pin["mc"]
    k = len(js["tolerances"])
    return f"""```
$ {TOL_KNEE}
...
{ctx.verbatim(table)}
```

Pull-in is smooth over the whole box (no contact or stop changes at any corner of it), and there the two
answers agree as they must. The first-order worst case, {n(pin["low"], ".3f")} … {n(pin["high"], ".3f")} N, is attained at two
corners of the box; solved exactly (in the same batch as the samples) they give {n(pin["corner_low"], ".3f")} …
{n(pin["corner_high"], ".3f")} N, the same to second order. The Monte Carlo's {n(js["samples"], ".0f")} samples span only {n(mc["min"], ".3f")} …
{n(mc["max"], ".3f")} N: in a box of {n(k, ".0f")} independent tolerances no sample comes near a corner (the worst case needs every
tolerance at its limit at once). The first-order model evaluated at the same samples spans {n(mc["linear_min"], ".3f")} …
{n(mc["linear_max"], ".3f")} N, and it is never further than {n(pin["linear_residual"], ".4f")} N from the solved samples: the samples' extremes
are the first-order extremes. The worst case is a guarantee for any design built within tolerance; the
Monte Carlo says how likely each value is (here the spread is {n(mc["std"], ".3f")} N, the first-order standard deviation
{n(pin["std"], ".3f")} N). The fingertip force of this symmetric hand is the smaller of its two fingers' forces, which tie at
the nominal design: it has no single gradient there, only one-sided slopes. Its directional derivative is
concave (a minimum), so the one-sided slopes still bound it over the box (superadditivity): {n(tip["low"], ".3f")} … {n(tip["high"], ".3f")} N,
a bound rather than a worst case attained (it adds both fingers' worst errors where only the weaker
finger's counts; the corners it points to give {n(tip["corner_low"], ".3f")} … {n(tip["corner_high"], ".3f")} N). The Monte Carlo gives {n(tip["mc"]["min"], ".2f")} …
{n(tip["mc"]["max"], ".2f")} N, mean {n(tip["mc"]["mean"], ".3f")} N, below the nominal {n(tip["nominal"], ".3f")} N because either finger's error lowers the
minimum.
"""


@figure("refine-knee", commands=[SWEEP1, REFINE_KNEE + " --json --no-report"])
def refine_knee(ctx) -> str:
    n = ctx.n
    ctx.run(SWEEP1)
    r = json.loads(ctx.run(REFINE_KNEE + " --json --no-report"))["refinements"][0]
    a, b = r["start_design"], r["refined"]
    eps = next(c for c in r["constraints"] if c[3] == "epsilon")
    if "contact on phalanx 2" not in r["stop"]:  # the prose below names this kink
        raise RuntimeError(f"the refinement stops elsewhere now: {r['stop']}")
    return f"""From the knee (β1 = {n(a["beta1"], ".2f")}, β2 = {n(a["beta2"], ".2f")}: pull-in {n(a["pull_in_N"], ".3f")} N, fingertip force
{n(a["tip_force_N"], ".3f")} N) the refinement reaches a fingertip force of {n(b["tip_force_N"], ".3f")} N at β1 = {n(b["beta1"], ".4f")},
β2 = {n(b["beta2"], ".4f")}, with the pull-in held at least at the knee's ({n(b["pull_in_N"], ".5f")} N ≥ {n(eps[2], ".5f")} N), in
{n(r["iterations"], ".0f")} iterations and {n(r["evaluations"], ".0f")} evaluations of the design ({n(r["solves"], ".0f")} equilibrium solves). It stops where
a metric has a kink, and says so instead of stepping across it:

> {ctx.verbatim(r["stop"])}

The second phalanx has come to touch the 70 mm object (a contact at zero force); beyond it the fingertip
force follows another piece.
"""


PINCH = "finger-opt equilibrium problems/aukes2014_pinch.yaml"


def _pinch_variant(ctx, name: str, **over) -> dict:
    """The worked example with ``over`` changed (``tendon_N``, or a finger key), solved (its JSON)."""
    data = yaml.safe_load((ROOT / "problems/aukes2014_pinch.yaml").read_text())
    for key, value in over.items():
        (data if key == "tendon_N" else data["finger"])[key] = value
    path = ctx.out(f"pinch_{name}.yaml")
    path.write_text(yaml.safe_dump(data))
    return json.loads(ctx.run(f"finger-opt equilibrium {path} --json"))


@figure("worked-example", commands=[PINCH + " --json"])
def worked_example(ctx) -> str:
    n = ctx.n
    d = json.loads(ctx.run(PINCH + " --json"))
    (c,) = d["contacts"]
    q = "°, ".join(n(v, ".2f") for v in d["q_deg"]) + "°"
    F = d["force_on_object_N"]
    mag = (F[0] ** 2 + F[1] ** 2) ** 0.5
    # a residual at the level of rounding errors: its bound, not its digits, is the claim
    res = "below 1e−15 N·m" if d["residual_Nm"] < 1e-15 else f"{n(d['residual_Nm'], '.1e')} N·m"
    where = "distal phalanx" if c["phalanx"] == 3 else f"phalanx {c['phalanx']}"
    t = _pinch_variant(ctx, "26N", tendon_N=26.4)
    k = _pinch_variant(ctx, "k055", stiffness_Nm_per_rad=0.055)
    Ft = t["force_on_object_N"]
    return f"""| quantity | paper | finger-opt |
| --- | --- | --- |
| q1, q2, q3 | 76°, 32°, 17° | {q} |
| contact | distal phalanx, u3 = 19 mm, v3 = 10 mm | {where} ({c["region"]}), u3 = {n(c["u_mm"], ".2f")} mm, v3 = {n(c["v_mm"], ".2f")} mm |
| force on the object | (−1.66, −1.18) N, \\|F\\| = 2.04 N | ({n(F[0], ".3f")}, {n(F[1], ".3f")}) N, \\|F\\| = {n(mag, ".3f")} N |
| eq. 25 residual | — | {res} |

(`{PINCH}`.) At 26.4 N (see below) finger-opt gives
{"/".join(n(v, ".2f") for v in t["q_deg"])}° with \\|F\\| = {n((Ft[0] ** 2 + Ft[1] ** 2) ** 0.5, ".2f")} N; with
k = 0.055 N·m/rad, {"/".join(n(v, ".2f") for v in k["q_deg"])}° and u3 = {n(k["contacts"][0]["u_mm"], ".1f")} mm.
"""
