"""Frictional quasi-static pullout (IJRR 2014 §4.6 and §6, Figs. 16–17), by incremental loading.

The entry points and their result.  From the frictionless settled grasp (:mod:`.settle`) the load
grows along each direction in increments, each step the exact quasi-static equilibrium with Coulomb
friction at every contact and the palm (:mod:`.friction_step`), the path followed through brake
releases and snaps (:mod:`.friction_path`).  What is modelled, the method, its checks, its results
against the paper and what is left out are in the README ("Frictional pullout").
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from ..errors import FingerOptError
from ..model.friction import FrictionModel
from ..model.hand import Hand
from ..model.shape import Shape, circle
from .friction_path import FrictionalPath, FrictionalPull
from .friction_step import FrictionOptions, StepState
from .settle import SettledGrasp, settled_grasp

START_FAILED = "no exact equilibrium at zero load from the settled grasp"
# How a pull ended beside its path's outcome (FrictionalPulloutResult.outcome)
UNSETTLED = "unsettled"  # the object did not settle in a grasp: nothing holds it (force 0)
NO_START = "no_start"  # no exact equilibrium at zero load from the settled grasp: no force


@dataclass
class FrictionalPulloutResult:
    """Frictional pullout along several directions from one settled grasp.

    Attributes
    ----------
    angles : ndarray, shape (A,)
        [rad]
    force : ndarray, shape (A,)
        Pullout force per direction [N].
    start : ndarray, shape (2,)
        Settled object centre [m].
    paths : list of FrictionalPath
    friction : FrictionModel
    lock_joints : tuple of int
    locked : list of ndarray, shape (n_i,)
        Locked angles per finger [rad], NaN free.
    reason : list of str
        Why each pull ended, in words.
    seconds : float
    hand : Hand
    radius, tendon : float
        Object radius (a shape's corner radius) [m] and tendon tension [N].
    object : Shape
        The object as it settled (at ``start``, turned to its settled angle).
    contact_phalanx : ndarray of int, shape (C,)
        The phalanx (index over every finger's phalanges in order; −1 the palm) of each contact
        of the steps: one per phalanx for a circle, one per candidate pair for a shape.
    outcome : list of str
        How each pull ended: the path's (:data:`~.friction_path.ENDED`, :data:`~.friction_path.HELD`,
        :data:`~.friction_path.STOPPED`), or :data:`UNSETTLED` (no grasp to pull: force 0) or
        :data:`NO_START` (no exact equilibrium at zero load: no force, a solver failure).
    """

    angles: np.ndarray
    force: np.ndarray
    start: np.ndarray
    paths: list
    friction: FrictionModel
    lock_joints: tuple
    locked: list
    reason: list
    seconds: float = 0.0
    hand: Hand = field(default=None, repr=False)
    radius: float = 0.0
    tendon: float = 0.0
    outcome: list = field(default_factory=list)
    object: Shape = None
    contact_phalanx: np.ndarray = None

    def by_phalanx(self, step) -> dict:
        """A step's contacts gathered per phalanx, then the palm (Σn + 1,): ``normal`` and
        ``tangential`` summed [N], ``contacts`` (how many are closed), and the ``state`` and
        ``slip`` [m] of the one with the largest normal force (a circle's contacts as they are)."""
        nq = sum(d.n for d in self.hand.fingers)
        cp = self.contact_phalanx if self.contact_phalanx is not None else np.r_[np.arange(nq), -1]
        out = {key: [] for key in ("normal", "tangential", "contacts", "state", "slip")}
        for j in [*range(nq), -1]:
            g = np.flatnonzero(cp == j)
            k = g[int(np.argmax(step.normal[g]))]
            out["normal"].append(step.normal[g].sum())
            out["tangential"].append(step.tangential[g].sum())
            out["contacts"].append(int(np.count_nonzero(step.state[g])))
            out["state"].append(int(step.state[k]))
            out["slip"].append(step.slip[k])
        return {key: np.array(v) for key, v in out.items()}

    @property
    def start_failed(self) -> np.ndarray:
        """(A,) bool: no exact equilibrium at zero load from the settled grasp (no force measured)."""
        return np.array([o == NO_START for o in self.outcome], bool)


def frictional_pullout(
    hand: Hand,
    obj: float | Shape,
    tendon: float,
    start,
    angles,
    friction: FrictionModel | float = 0.5,
    lock_joints=(),
    max_force: float = 100.0,
    increment: float = 0.1,
    tolerance: float = 0.01,
    options: FrictionOptions | None = None,
    progress: bool | None = None,
    settled: SettledGrasp | None = None,
) -> FrictionalPulloutResult:
    """Pullout force and path along each direction, with Coulomb friction, by incremental loading.

    Parameters
    ----------
    hand : Hand
    obj : float or Shape
        Object radius [m], or its shape (turned to its ``angle``; its ``center`` is ignored).
        A circle is solved as one contact per phalanx, any other shape by its candidate pairs
        (:mod:`.friction_shaped`), its angle a degree of freedom unless the friction model's
        ``rotation`` is ``fixed``.
    tendon : float
        Tendon tension of every finger [N].
    start : array_like, shape (2,)
        Where the object is put in the hand; it settles from there (frictionless,
        as when shaken) [m].
    angles : array_like, shape (A,)
        Pull directions [rad] (0 = +y out of the palm, positive towards +x).
    friction : FrictionModel or float
        A float is μ on every contact, the palm included, object free to rotate.
    lock_joints : sequence of int
        Joints (1-based) locked in every finger at the settled angles (brake
        limits from each finger's ``brake_limit``).
    max_force : float
        Search limit [N].
    increment : float
        Load increment [N] (halved near the end of the path).
    tolerance : float
        The pullout force's accuracy [N]: the smallest increment tried.
    options : FrictionOptions, optional
    progress : bool, optional
        A progress bar over the directions (default: only on a terminal).
    settled : SettledGrasp, optional
        Skip settling: start from this frictionless grasp (:func:`~.settle.settled_grasp` from
        ``start``).

    Returns
    -------
    FrictionalPulloutResult
    """
    t0 = time.perf_counter()
    opt = options or FrictionOptions()
    fr = friction if isinstance(friction, FrictionModel) else FrictionModel.uniform(hand, float(friction))
    angles = np.atleast_1d(np.asarray(angles, float))
    A = angles.size
    grasp = settled if settled is not None else settled_grasp_of(hand, obj, tendon, start)
    x0, qs, held = grasp.position, [np.asarray(q, float) for q in grasp.postures], grasp.held
    radius = float(obj.radius if isinstance(obj, Shape) else obj)
    shape = obj.placed(x0, grasp.angle) if isinstance(obj, Shape) else circle(radius, x0)
    locked_angles = [np.asarray(lk, float).copy() for lk in hand.locked]
    if held:
        for f, q in enumerate(qs):
            for j in lock_joints:
                if j - 1 < q.size:
                    locked_angles[f][j - 1] = q[j - 1]
    h = hand.with_locked(locked_angles)

    def no_pull(why: str, outcome) -> FrictionalPulloutResult:
        # no pull at any angle: the same reason and outcome for each
        return FrictionalPulloutResult(
            angles,
            np.zeros(A),
            x0,
            [],
            fr,
            tuple(lock_joints),
            locked_angles,
            [why] * A,
            time.perf_counter() - t0,
            h,
            float(radius),
            float(tendon),
            [outcome] * A,
            shape,
        )

    if not held or any(not np.all(np.isfinite(q)) for q in qs):
        return no_pull(f"the object did not settle in a grasp (settling: {grasp.outcome})", UNSETTLED)
    solver = FrictionalPull(h, obj, tendon, fr, opt)
    lockval = np.r_[np.concatenate([np.nan_to_num(lk) for lk in locked_angles]), 0, 0, 0]
    locked = np.r_[np.concatenate([np.isfinite(lk) for lk in locked_angles]), False, False, False]
    st0 = solver.start(x0, qs, locked, lockval, grasp.angle)
    cp = solver.sys.contact_phalanx
    if st0 is None:
        return no_pull(START_FAILED, NO_START)
    bar = None
    if progress or progress is None:
        from tqdm import tqdm

        bar = tqdm(
            total=A,
            unit="angle",
            desc="frictional pullout",
            leave=False,
            disable=None if progress is None else not progress,
        )
    paths = []
    try:
        for a in range(A):
            paths.append(solver.pull(st0, angles[a], locked, lockval, max_force, increment, tolerance))
            if bar is not None:
                bar.update(1)
    finally:
        if bar is not None:
            bar.close()
    return FrictionalPulloutResult(
        angles,
        np.array([p.pullout for p in paths]),
        x0,
        paths,
        fr,
        tuple(lock_joints),
        locked_angles,
        [p.reason for p in paths],
        time.perf_counter() - t0,
        h,
        float(radius),
        float(tendon),
        [p.outcome for p in paths],
        shape,
        cp,
    )


class FrictionalPulloutError(FingerOptError):
    """The frictional pullout could not be computed (no exact equilibrium at the start)."""


def settled_grasp_of(hand: Hand, obj, tendon: float, start) -> SettledGrasp:
    """Where the object (a radius [m] or a :class:`Shape` at its ``angle``) settles from ``start``
    [m] without friction, by eq. 33 with exact equilibria (:func:`~.settle.settled_grasp`): a shape
    that is not a circle free, turning under the hand's moment from its ``angle``."""
    if isinstance(obj, Shape) and not obj.is_circle:
        return settled_grasp(hand, obj.placed(start, obj.angle), tendon, start)
    return settled_grasp(hand, float(obj.radius if isinstance(obj, Shape) else obj), tendon, start)


def problem_object(problem) -> tuple:
    """``(object, start)`` of a problem: its :class:`Shape` (a circle: its radius [m]) and where it
    is put [m]."""
    obj = problem.object
    return (obj.radius if obj.is_circle else obj), obj.center


def settled_grasp_for_problem(problem) -> SettledGrasp:
    """Where the problem's object settles in its hand from ``object.center_mm`` (frictionless)."""
    obj, start = problem_object(problem)
    return settled_grasp_of(problem.hand, obj, problem.tendon, start)


def friction_for_problem(problem, mu: float | None = None) -> FrictionModel | None:
    """The problem's ``friction:`` block, or with ``mu`` one coefficient for every contact and the
    palm (the object's rotation as the block says, else free)."""
    if mu is None:
        return problem.friction
    rot = problem.friction.rotation if problem.friction is not None else "free"
    return FrictionModel.uniform(problem.hand, float(mu), rotation=rot)


def frictional_pullout_for_problem(
    problem,
    angles=None,
    friction=None,
    lock_joints=None,
    increment: float | None = None,
    settled: SettledGrasp | None = None,
    progress: bool | None = False,
) -> FrictionalPulloutResult:
    """:func:`frictional_pullout` with everything taken from a hand problem.

    Parameters
    ----------
    problem : HandProblem
        Its hand, object (radius, start ``object.center_mm``), tendon, ``pullout:`` block
        (angles, lock_joints, max_force_N, increment_N, tolerance_N) and ``friction:`` block.
    angles : array_like, optional
        Pull directions [rad] instead of the problem's.
    friction : FrictionModel or float, optional
        Instead of the problem's ``friction:`` block (which is required otherwise).
    lock_joints : sequence of int, optional
        Instead of the problem's ``pullout.lock_joints``.
    increment : float, optional
        Load increment [N] instead of ``pullout.increment_N``.
    settled : SettledGrasp, optional
        The problem's settled grasp, if already found (:func:`settled_grasp_for_problem`).
    """
    fr = friction if friction is not None else problem.friction
    if fr is None:
        raise ValueError("the problem has no friction: block; pass friction=")
    obj, start = problem_object(problem)
    return frictional_pullout(
        problem.hand,
        obj,
        problem.tendon,
        start,
        problem.angles if angles is None else angles,
        friction=fr,
        lock_joints=problem.lock_joints if lock_joints is None else lock_joints,
        max_force=problem.max_force,
        increment=problem.increment if increment is None else increment,
        tolerance=problem.force_tol,
        progress=progress,
        settled=settled,
    )


frictional_pullout_problem = frictional_pullout_for_problem
"""The former name of :func:`frictional_pullout_for_problem`."""


def frictional_runs_for_problem(
    problem, angles=None, lock_joints=None, friction: FrictionModel | None = None, increment: float | None = None
) -> tuple[SettledGrasp, list]:
    """The pulls ``finger-opt pullout --friction`` makes, from one settled grasp: the free hand and
    with ``lock_joints`` locked, first without friction, then with ``friction`` (default: the
    problem's block) unless it is frictionless.

    Returns
    -------
    (SettledGrasp, list of FrictionalPulloutResult)
    """
    fm = friction if friction is not None else problem.friction
    lock = tuple(problem.lock_joints if lock_joints is None else lock_joints)
    grasp = settled_grasp_for_problem(problem)
    zero = fm.without_friction()
    runs = [(zero, ())] + ([(zero, lock)] if lock else [])
    if not fm.frictionless:
        runs += [(fm, ())] + ([(fm, lock)] if lock else [])
    results = [
        frictional_pullout_for_problem(problem, angles, model, lj, increment, settled=grasp, progress=None)
        for model, lj in runs
    ]
    return grasp, results


__all__ = [
    "FrictionModel",
    "FrictionOptions",
    "FrictionalPath",
    "FrictionalPulloutError",
    "FrictionalPulloutResult",
    "NO_START",
    "START_FAILED",
    "StepState",
    "UNSETTLED",
    "friction_for_problem",
    "frictional_pullout",
    "frictional_pullout_for_problem",
    "frictional_pullout_problem",
    "frictional_runs_for_problem",
    "settled_grasp_for_problem",
    "settled_grasp_of",
]
