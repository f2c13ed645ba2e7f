"""Brake torques a locked finger must hold under changed grip loads (IJRR 2014 §4.4).

The finger closes on the object and reaches its equilibrium; then the brakes lock every joint, and
eq. 25 solved for the holding torque gives what each joint must resist when the contact loads
change.  The load model (eqs. 30–32, contacts per merged active pair on shapes, extra forces at a
phalanx's force-weighted contact centroid, the stops' share, the worst case over the friction box)
is :mod:`.brake_load`; this module runs it over the load cases and sizes the brakes.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:  # pandas is imported where a table is made (it costs 0.2 s at start-up)
    import pandas as pd
from ..model.brake import BrakeSizing, ElectrolaminateModel, size_brake
from ..model.design import FingerDesign
from ..model.load import DEFAULT_CURVE, DEFAULT_GAMMA, DEFAULT_MU, DEFAULT_SAFETY, LoadCase
from ..statics.equilibrium import Equilibrium, solve_equilibrium
from .brake_errors import (
    BrakeAnalysisError,
    LoadCaseError,
    LockedJointsError,
    LockPostureError,
    NoGripLoadError,
    ObjectPlacementError,
)
from .brake_load import BrakeCoefficients, brake_coefficients, gamma_curve


@dataclass
class CaseResult:
    """Worst brake torques of one load case: ``required`` (n,), ``signed`` (n,), ``lam`` (n, K)."""

    case: LoadCase
    required: np.ndarray
    signed: np.ndarray
    lam: np.ndarray


@dataclass
class BrakeRequirements:
    """Everything the brake analysis found, in SI units.

    Attributes
    ----------
    equilibrium : Equilibrium
        The posture the brakes lock at, with its reference contact forces.
    coefficients : BrakeCoefficients
    design_case : CaseResult
        The (γ, μ) case of the command line or ``brakes:`` block.
    cases : list of CaseResult
        The design case first, then every explicit load case.
    required : ndarray, shape (n,)
        Worst brake torque over all cases [N·m].
    governing : list of str
        The case that sets ``required`` per joint.
    worst_lambda : ndarray, shape (n, K)
        The friction vertex of the governing case per joint.
    worst_torque : ndarray, shape (n,)
        The signed brake torque there [N·m].
    limit : ndarray or None, shape (n,)
        ``brake_limit_Nm`` of the design.
    holds : ndarray of bool or None
    margin : ndarray or None
        ``limit − required`` [N·m].
    curve : pandas.DataFrame or None
        Per γ and joint: ``torque_Nm`` (λ = 0) and the band ``low_Nm``..``high_Nm``
        over λ ∈ [−μ, μ] (brake torques, signed), and ``required_Nm``.
    sizing : list of BrakeSizing or None
    safety_factor : float
    """

    equilibrium: Equilibrium
    coefficients: BrakeCoefficients
    design_case: CaseResult
    cases: list
    required: np.ndarray
    governing: list
    worst_lambda: np.ndarray
    worst_torque: np.ndarray
    limit: np.ndarray | None
    holds: np.ndarray | None
    margin: np.ndarray | None
    curve: pd.DataFrame | None
    safety_factor: float
    sizing: list | None = None
    model: ElectrolaminateModel | None = None


def brake_requirements(
    design: FingerDesign,
    object_center,
    object_radius: float | None,
    tendon: float,
    gamma: float = DEFAULT_GAMMA,
    mu: float = DEFAULT_MU,
    load_cases=(),
    locked=None,
    curve=DEFAULT_CURVE,
    safety_factor: float = DEFAULT_SAFETY,
    model: ElectrolaminateModel | None = None,
    max_outer_diameter=None,
    max_layers=None,
    equilibrium: Equilibrium | None = None,
) -> BrakeRequirements:
    """Required brake torques (and, given a brake model, brake sizes) for grip loads.

    Parameters
    ----------
    design : FingerDesign
    object_center : array_like, shape (2,), or Shape
        [m]; or the placed object itself (any :class:`~finger_opt.model.shape.Shape`, its
        orientation held), with ``object_radius`` None.
    object_radius : float or None
        [m]
    tendon : float
        [N]
    gamma, mu : float
        The design load case: normal forces × γ, friction λ_k ∈ [−μ, μ].
    load_cases : sequence of LoadCase
        Further cases; the requirement is the worst over all.
    locked : array_like, shape (n,), optional
        Angles [rad] at which some joints are locked while the finger closes
        (NaN = free); every joint is then locked at the resulting equilibrium.
        At least one joint must be free, or the contact force is statically
        indeterminate.
    curve : (start, stop, count) or None
        γ grid of the required-torque curve (None: no curve, as the metrics need none).
    safety_factor : float
        Multiplies the required torque for sizing.
    model : ElectrolaminateModel, optional
        Size a brake per joint when given.
    max_outer_diameter : array_like, shape (n,)
        [m]; required with ``model``.
    max_layers : array_like of int, shape (n,)
    equilibrium : Equilibrium, optional
        The equilibrium to lock at when it is solved already (with these arguments, e.g. in a
        batch); by default it is solved here.

    Returns
    -------
    BrakeRequirements

    Raises
    ------
    BrakeAnalysisError
        Every joint locked, the equilibrium not converged, or an extra force
        on a phalanx without contact.
    """
    n = design.n
    if locked is not None:
        lk = np.asarray(locked, float)
        if lk.shape != (n,):
            raise LockedJointsError(f"locked angles must have {n} values, got {lk.size}")
        if not np.isnan(lk).any():
            raise LockedJointsError(
                "every joint locked while closing: the contact force is statically indeterminate; "
                "leave at least one joint free"
            )
    eq = (
        equilibrium
        if equilibrium is not None
        else solve_equilibrium(design, object_center, object_radius, tendon, locked=locked)
    )
    coef = brake_coefficients(design, eq)
    design_case = LoadCase(gamma=gamma, mu=mu, label=f"gamma={gamma:g} mu={mu:g}")
    results = []
    for k, case in enumerate([design_case, *load_cases]):
        try:
            req, signed, lam = coef.worst_case(case)
        except LoadCaseError as exc:
            exc.case = k - 1
            raise
        results.append(CaseResult(case, req, signed, lam))
    table = np.stack([r.required for r in results])  # (cases, n)
    pick = np.argmax(table, axis=0)
    required = table[pick, np.arange(n)]
    governing = [results[c].case.name() for c in pick]
    worst_lam = np.stack([results[c].lam[i] for i, c in enumerate(pick)]) if n else np.zeros((0, 0))
    worst_signed = np.array([results[c].signed[i] for i, c in enumerate(pick)])
    limit = None if design.brake_limit is None else np.asarray(design.brake_limit, float)
    holds = margin = None
    if limit is not None:
        margin = limit - required
        holds = margin >= 0
    df = None if curve is None else gamma_curve(coef, np.linspace(curve[0], curve[1], int(curve[2])), mu)
    out = BrakeRequirements(
        equilibrium=eq,
        coefficients=coef,
        design_case=results[0],
        cases=results,
        required=required,
        governing=governing,
        worst_lambda=worst_lam,
        worst_torque=worst_signed,
        limit=limit,
        holds=holds,
        margin=margin,
        curve=df,
        safety_factor=safety_factor,
        model=model,
    )
    if model is not None:
        od = np.broadcast_to(np.asarray(max_outer_diameter, float), (n,))
        ml = np.broadcast_to(np.asarray(max_layers, int), (n,))
        out.sizing = [size_brake(model, float(required[i] * safety_factor), float(od[i]), int(ml[i])) for i in range(n)]
    return out


def brakes_for_problem(
    prob, gamma=None, mu=None, safety=None, locked=None, equilibrium: Equilibrium | None = None, curve: bool = True
) -> BrakeRequirements:
    """Run the brake analysis a problem file describes, with overrides.

    ``gamma``, ``mu``, ``safety`` override the ``brakes:`` block (defaults 2,
    0.5 and 1.5 without one: the paper's §4.4 case); ``locked`` (n,) [rad, NaN
    free] overrides the file's ``locked_deg``.  Brakes are sized only when the
    file has a ``brakes:`` block.  ``equilibrium``: the lock posture's equilibrium if solved already;
    ``curve=False``: without the γ curve (what the metrics need).
    """
    b = prob.brakes
    g = gamma if gamma is not None else (b.gamma if b else DEFAULT_GAMMA)
    m = mu if mu is not None else (b.mu if b else DEFAULT_MU)
    sf = safety if safety is not None else (b.safety_factor if b else DEFAULT_SAFETY)
    lk = prob.locked if locked is None else locked
    return brake_requirements(
        prob.design,
        prob.object,
        None,
        prob.tendon,
        gamma=g,
        mu=m,
        load_cases=b.load_cases if b else (),
        locked=None if np.isnan(lk).all() else lk,
        curve=(b.curve if b else DEFAULT_CURVE) if curve else None,
        safety_factor=sf,
        model=b.model if b else None,
        max_outer_diameter=b.max_outer_diameter if b else None,
        max_layers=b.max_layers if b else None,
        equilibrium=equilibrium,
    )


def hand_brakes_for_problem(problem, equilibria=None, curve: bool = True) -> list[BrakeRequirements]:
    """The brake analysis of every finger of a hand problem, at its pull-in position.

    Each finger closes on the object at ``object.center_mm`` (its joints free) and locks there;
    the grip loads and the brake model are the problem's ``brakes:`` block.  ``equilibria``: per
    finger, its lock posture's equilibrium if solved already (None: solved here); ``curve=False``:
    without the γ curve (what the metrics need).

    Raises
    ------
    BrakeAnalysisError
        No ``brakes:`` block; :class:`NoGripLoadError` where a finger does not touch the object;
        the errors of :func:`brake_requirements`.
    """
    b = problem.brakes
    if b is None:
        raise BrakeAnalysisError("the hand problem has no brakes: block (grip load and brake model)")
    out = []
    for i, d in enumerate(problem.hand.fingers):
        req = brake_requirements(
            d,
            problem.object,
            None,
            problem.tendon,
            gamma=b.gamma,
            mu=b.mu,
            load_cases=b.load_cases,
            curve=b.curve if curve else None,
            safety_factor=b.safety_factor,
            model=b.model,
            max_outer_diameter=b.max_outer_diameter,
            max_layers=b.max_layers,
            equilibrium=None if equilibria is None else equilibria[i],
        )
        if not req.equilibrium.contacts:
            raise NoGripLoadError(
                f"finger {i + 1} does not touch the object at the pull-in position: no grip load for its brakes"
            )
        out.append(req)
    return out


__all__ = [
    "BrakeAnalysisError",
    "BrakeCoefficients",
    "BrakeRequirements",
    "BrakeSizing",
    "CaseResult",
    "LoadCase",
    "LoadCaseError",
    "LockPostureError",
    "LockedJointsError",
    "NoGripLoadError",
    "ObjectPlacementError",
    "brake_coefficients",
    "brake_requirements",
    "brakes_for_problem",
    "gamma_curve",
    "hand_brakes_for_problem",
]
