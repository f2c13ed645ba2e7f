"""The README's finger–finger contact study (registered for ``docs/figures.py``): Study II's spacing
sweep superposed (``sweeps/base_spacing.yaml``) and coupled (``sweeps/base_spacing_coupled.yaml``),
side by side."""

from __future__ import annotations

from figures import ROOT, figure
from readme_figures import STUDY2, _image, _study

STUDY2_COUPLED = "finger-opt sweep sweeps/base_spacing_coupled.yaml"
# A change of the largest pull-in above this fraction, or of the acquisition area above
# ACQUISITION_CHANGE [mm²], counts as finger–finger contact changing the design's answer.
PULL_IN_CHANGE = 0.01
ACQUISITION_CHANGE = 1.0


def _spacings(values) -> str:
    return ", ".join(f"{s:g}" for s in values) + " mm" if values else "no spacing"


def _where_fingers_meet(ctx) -> str:
    """Where the 33 mm hand's superposed fingers pass through each other, and its pull-in there
    (said where neither metric changed)."""
    import numpy as np

    from finger_opt.analyses.coupling import superposed_finger_gaps
    from finger_opt.analyses.field import force_field
    from finger_opt.config.hand import load_hand_problem

    n = ctx.n
    p = load_hand_problem(ROOT / "problems" / "aukes2014_spacing_33.yaml")
    h = force_field(p.hand, p.xs, p.ys, p.object_radius, p.tendon, progress=False, coupled=False).forces
    q = [np.where(b.converged[:, None], b.q, np.nan) for b in h.batches]
    with np.errstate(invalid="ignore"):
        cross = h.ok & (superposed_finger_gaps(p.hand, q) < 0)
    if not cross.any():
        return "In the 33 mm hand's field the superposed fingers never pass through each other."
    pin = -h.force[:, 1]
    low = float(h.points[cross, 1].min()) * 1e3
    most = float(pin[cross].max()) + 0.0  # no contact there: −0.0 printed as 0
    sign = "the hand pushes the object out or holds it" if most <= 0 else "the hand still pulls the object in"
    at = float(h.points[h.ok][np.argmax(pin[h.ok]), 1]) * 1e3
    return (
        f"Why: in the field of `problems/aukes2014_spacing_33.yaml` the superposed fingers pass through each other at "
        f"{int(cross.sum())} of {int(h.ok.sum())} valid points, all with the object's centre at least "
        f"{n(low, '.1f')} mm above the palm, where the fingers close over the object and {sign} "
        f"(largest pull-in there {n(most, '.2f')} N); the largest pull-in ({n(pin[h.ok].max(), '.2f')} N, with the "
        f"centre {n(at, '.1f')} mm above the palm) lies nearer the palm, where the fingers do not meet. "
        "Finger–finger contact changes the forces up there (the field's `method` column), not the pull-in or the "
        "acquisition a designer compares."
    )


@figure("study2-coupled", commands=[STUDY2, STUDY2_COUPLED])
def study2_coupled(ctx) -> str:
    n = ctx.n
    _, _, _, sup = _study(ctx, STUDY2, "base_spacing")
    folder, _, _, cpl = _study(ctx, STUDY2_COUPLED, "base_spacing_coupled")
    sup = sup.sort_values("hand.base_spacing_mm").set_index("hand.base_spacing_mm")
    cpl = cpl.sort_values("hand.base_spacing_mm").set_index("hand.base_spacing_mm")
    sp = [float(s) for s in sup.index]
    ps, pc = sup["max_pull_in_N"], cpl["max_pull_in_N"]
    as_, ac = sup["acquisition_area_mm2"], cpl["acquisition_area_mm2"]
    pull_changed = [s for s in sp if abs(pc[s] - ps[s]) > PULL_IN_CHANGE * abs(ps[s])]
    acq_changed = [s for s in sp if abs(ac[s] - as_[s]) > ACQUISITION_CHANGE]
    changed = sorted(set(pull_changed) | set(acq_changed))
    rows = [
        "| spacing [mm] | " + " | ".join(f"{s:g}" for s in sp) + " |",
        "| --- |" + " --- |" * len(sp),
        "| max pull-in, superposed [N] | " + " | ".join(n(ps[s], ".2f") for s in sp) + " |",
        "| max pull-in, coupled [N] | " + " | ".join(n(pc[s], ".2f") for s in sp) + " |",
        "| acquisition, superposed [mm²] | " + " | ".join(n(as_[s], ".0f") for s in sp) + " |",
        "| acquisition, coupled [mm²] | " + " | ".join(n(ac[s], ".0f") for s in sp) + " |",
    ]
    text = [
        "**Study II with finger–finger contact** (`finger-opt sweep sweeps/base_spacing_coupled.yaml`): the same",
        "sweep with `hand: {coupled: true}`, each field solved as one hand wherever the fingers can reach each",
        "other, so that a distal phalanx rests on the other finger's instead of passing through it:",
        "",
        *rows,
        "",
        f"Finger–finger contact changes the largest pull-in by more than {PULL_IN_CHANGE:.0%} at "
        f"{_spacings(pull_changed)} and the acquisition area by more than {ACQUISITION_CHANGE:g} mm² at "
        f"{_spacings(acq_changed)}.",
    ]
    if pull_changed:
        worst = max(pull_changed, key=lambda s: abs(pc[s] - ps[s]) / abs(ps[s]))
        text.append(
            f"The largest change of the pull-in is at {worst:g} mm: {n(ps[worst], '.2f')} N superposed, "
            f"{n(pc[worst], '.2f')} N coupled."
        )
    if changed:
        above = [s for s in sp if s > max(changed)]
        text.append(
            f"For a designer: at {_spacings(changed)} the superposed Study II numbers are not the hand's; "
            "compare designs there with `hand: {coupled: true}`"
            + (f", while from {above[0]:g} mm up superposition gives the same answers." if above else ".")
        )
    else:
        text.append(
            "For a designer: over this sweep superposition gives the hand's pull-in and acquisition; the coupled "
            "solve confirms them."
        )
        text.append(_where_fingers_meet(ctx))
    return (
        "\n".join(text)
        + "\n\n![Study II with finger–finger contact: metrics over the base spacing](docs/studies/base_spacing_coupled_metrics.png)\n"
        + _image(ctx, folder, "metrics.png", "docs/studies/base_spacing_coupled_metrics.png")
    )
