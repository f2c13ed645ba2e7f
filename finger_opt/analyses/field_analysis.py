"""The analyses of a hand problem's field (``finger-opt field``), each from the problem file.

The force field over the file's grid (:mod:`.field`), the acquisition region with the file's goal
(:mod:`.acquisition`), and the pull-in at ``object.center_mm``.  These are the entries the CLI, the
API and the metrics call; :func:`field_analysis_for_problem` is all three, as the command computes
them.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .acquisition import AcquisitionRegion, PullIn, acquisition_region, pull_in
from .field import ForceField, HandForces, force_field, hand_forces


def field_coupling(problem) -> bool:
    """The ``coupled`` argument of :func:`~.field.hand_forces` for a problem's ``hand.coupled``.

    ``true``: the hand as one system wherever its fingers can touch; ``false`` and ``auto``:
    superposition.  ``auto``'s re-solve of the points where the superposed fingers pass through
    each other (``hand_forces(..., coupled=None)``) costs about 50 ms a point (a third of the
    bundled Study II field's points: 17 s against 0.1 s superposed, ``benchmarks/bench_coupled.py``),
    so the problem files' default keeps superposition and ``finger-opt field`` counts those points
    (``superposed_crossing_points``)."""
    return getattr(problem, "coupled", None) is True


def hand_forces_for_problem(problem) -> HandForces:
    """The hand's equilibria with the object at ``object.center_mm`` (the pull-in position), one point."""
    return hand_forces(
        problem.hand,
        np.asarray(problem.object_center, float)[None],
        problem.object,
        problem.tendon,
        coupled=field_coupling(problem),
    )


def force_field_for_problem(problem, progress: bool | None = None) -> ForceField:
    """The hand's force on the object over the file's ``field:`` grid.

    ``progress``: a progress bar (default: on a terminal, for grids of over 2000 solves).
    """
    return force_field(
        problem.hand,
        problem.xs,
        problem.ys,
        problem.object,
        problem.tendon,
        progress=progress,
        coupled=field_coupling(problem),
    )


def acquisition_for_problem(
    problem, field: ForceField, goal: str | None = None, refine: int | None = None, exact: bool | None = None
) -> AcquisitionRegion:
    """The acquisition region over ``field`` with the file's ``acquisition:`` block.

    ``goal``, ``refine`` and ``exact`` override the block's (``exact`` only turns exact trajectories
    on, as ``--exact`` does).
    """
    return acquisition_region(
        problem.hand,
        field,
        problem.goal_half_width,
        problem.goal_gap,
        problem.external_force,
        refine=problem.refine if refine is None else refine,
        exact=problem.exact or bool(exact),
        step=problem.step,
        max_steps=problem.max_steps,
        goal=goal or problem.goal,
    )


def pull_in_for_problem(problem, field: ForceField) -> PullIn:
    """The pull-in at ``object.center_mm`` and its largest value over ``field``."""
    return pull_in(problem.hand, field, problem.object_center)


@dataclass
class FieldAnalysis:
    """What ``finger-opt field`` computes of a hand problem.

    Attributes
    ----------
    field : ForceField
    acquisition : AcquisitionRegion
    pull_in : PullIn
    """

    field: ForceField
    acquisition: AcquisitionRegion
    pull_in: PullIn


def field_analysis_for_problem(
    problem, goal: str | None = None, refine: int | None = None, exact: bool | None = None
) -> FieldAnalysis:
    """The force field, the acquisition region (overrides as :func:`acquisition_for_problem`) and
    the pull-in of a hand problem."""
    ff = force_field_for_problem(problem)
    acq = acquisition_for_problem(problem, ff, goal=goal, refine=refine, exact=exact)
    return FieldAnalysis(ff, acq, pull_in_for_problem(problem, ff))


__all__ = [
    "FieldAnalysis",
    "acquisition_for_problem",
    "field_analysis_for_problem",
    "field_coupling",
    "force_field_for_problem",
    "hand_forces_for_problem",
    "pull_in_for_problem",
]
