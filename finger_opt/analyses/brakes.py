"""Brake torques a locked finger must hold under changed grip loads (IJRR 2014 §4.4).

The finger closes on the object and reaches its equilibrium; then the brakes
lock every joint.  From then on the posture is fixed and eq. 25, solved for
the holding torque, gives what each joint must resist when the contact loads
change:

    τ_hold = J_trᵀ f_t − K (q − q_p) − Σ_k J_kᵀ ᴬR_kᶜ f_k.

Load model (§4.4, generalised to every active contact k): the normal force
of the equilibrium ``f_n,k`` is scaled by γ and a tangential force
``λ_k γ f_n,k`` is added along the phalanx surface, positive towards the
fingertip (the contact-frame tangent of :mod:`finger_opt.model.phalanx`);
both are forces on the object.  Then

    τ_i = b_i − γ Σ_k (a_n,ik + λ_k a_t,ik),     (eqs. 30–32)

with ``b = J_trᵀ f_t − K (q − q_p)`` (the tendon tension is kept),
``a_n,ik = (J_kᵀ R_k)_{i,n} f_n,k`` and ``a_t,ik = (J_kᵀ R_k)_{i,t} f_n,k``.  At γ = 1,
λ = 0 the load is the equilibrium's own, so τ vanishes up to the stop torques.

Stops: a joint that sits at a stop when the brakes lock can take torque
against that stop without its brake (an upper stop holds τ ≥ 0, a lower
stop τ ≤ 0); the brake takes only the rest.  τ above is the joint's total
holding torque; ``brake_torque`` applies this split.

Worst case: for a given γ the holding torque is affine in λ, so over the
friction box λ_k ∈ [−μ, μ] its extremes lie at vertices — ``λ_k = ∓μ·sign(a_t,ik)``
— and so do those of the brake torque (the stop split is monotone in τ).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:  # pandas is imported where a table is made (it costs 0.2 s at start-up)
    import pandas as pd
from ..model.brake import BrakeSizing, ElectrolaminateModel, size_brake
from ..model.design import FingerDesign, design_vector
from ..model.load import DEFAULT_CURVE, DEFAULT_GAMMA, DEFAULT_MU, DEFAULT_SAFETY, LoadCase
from ..statics.equilibrium import Equilibrium, solve_equilibrium
from ..statics.residual import joint_load_function
from .brake_errors import (
    BrakeAnalysisError,
    LoadCaseError,
    LockedJointsError,
    LockPostureError,
    NoGripLoadError,
    ObjectPlacementError,
)


@dataclass
class BrakeCoefficients:
    """The affine map from grip load to joint holding torque at the locked posture.

    Attributes
    ----------
    q : ndarray, shape (n,)
        Locked joint angles [rad].
    tendon : float
        [N]
    phalanges : ndarray of int, shape (K,)
        Phalanx (1-based) of each active contact.
    normal_force : ndarray, shape (K,)
        Equilibrium normal forces f_n,k [N].
    constant : ndarray, shape (n,)
        b [N·m].
    normal, tangential : ndarray, shape (n, K)
        a_n and a_t [N·m].
    stop : ndarray of int, shape (n,)
        +1 / −1 where the joint sits at its upper / lower stop when locked, else 0.
    palm_to_contact : ndarray, shape (K, 2, 2)
        Rows: the contact's unit normal and tangent in the palm frame (for
        explicit extra forces).
    JR : ndarray, shape (n, 2K)
        J_kᵀ R_k columns (normal, tangential) per contact [m].
    """

    q: np.ndarray
    tendon: float
    phalanges: np.ndarray
    normal_force: np.ndarray
    constant: np.ndarray
    normal: np.ndarray
    tangential: np.ndarray
    stop: np.ndarray
    palm_to_contact: np.ndarray
    JR: np.ndarray

    @property
    def n(self) -> int:
        return self.q.size

    def extra_torque(self, extra_forces: dict) -> np.ndarray:
        """Joint torques (n,) of extra forces on the object {phalanx: (fx, fy)} [N·m]."""
        out = np.zeros(self.n)
        for ph, f in extra_forces.items():
            hit = np.flatnonzero(self.phalanges == ph)
            if hit.size == 0:
                raise LoadCaseError(
                    f"extra force on phalanx {ph}: that phalanx has no contact at the locked "
                    f"posture (contacts on {', '.join(map(str, self.phalanges)) or 'none'})"
                )
            k = hit[0]
            fc = self.palm_to_contact[k] @ np.asarray(f, float)  # (normal, tangential)
            out += self.JR[:, 2 * k : 2 * k + 2] @ fc
        return out

    def holding_torque(self, gamma: float, lam, extra_forces: dict | None = None) -> np.ndarray:
        """Total holding torque τ (n,) of brakes and stops for one load [N·m]."""
        lam = np.broadcast_to(np.asarray(lam, float), self.phalanges.shape)
        tau = self.constant - gamma * (self.normal.sum(axis=1) + self.tangential @ lam)
        if extra_forces:
            tau = tau - self.extra_torque(extra_forces)
        return tau

    def brake_torque(self, tau) -> np.ndarray:
        """The part of holding torque(s) τ (…, n) the brakes carry, the stops taking theirs."""
        tau = np.asarray(tau, float)
        return np.where(self.stop > 0, np.minimum(tau, 0.0), np.where(self.stop < 0, np.maximum(tau, 0.0), tau))

    def worst_case(self, case: LoadCase):
        """Worst brake torque per joint over the friction box of one load case.

        Returns
        -------
        required : ndarray, shape (n,)
            max |brake torque| over λ ∈ [−μ, μ]^K [N·m].
        signed : ndarray, shape (n,)
            The brake torque at the worst vertex [N·m].
        lam : ndarray, shape (n, K)
            The worst vertex per joint.
        """
        c = self.holding_torque(case.gamma, 0.0, case.extra_forces)
        sgn = np.where(self.tangential >= 0, 1.0, -1.0)  # (n, K)
        spread = case.gamma * case.mu * np.abs(self.tangential).sum(axis=1)
        hi = self.brake_torque(c + spread)  # reached at λ = −μ sign(a_t)
        lo = self.brake_torque(c - spread)  # reached at λ = +μ sign(a_t)
        take_hi = np.abs(hi) >= np.abs(lo)
        lam = np.where(take_hi[:, None], -case.mu * sgn, case.mu * sgn) + 0.0  # no -0.0
        signed = np.where(take_hi, hi, lo)
        return np.abs(signed), signed, lam


def brake_coefficients(design: FingerDesign, eq: Equilibrium) -> BrakeCoefficients:
    """Eqs. 30–32 at a converged equilibrium, every joint then locked.

    Parameters
    ----------
    design : FingerDesign
    eq : Equilibrium
        Converged; its contacts and forces are the reference load (γ = 1).
    """
    if not eq.converged:
        error = LockPostureError if eq.valid else ObjectPlacementError
        raise error(f"the lock posture is not a converged equilibrium: {eq.reason}", eq.reason)
    n = design.n
    u = np.zeros(n)
    v = np.zeros(n)
    phi = np.zeros(n)
    for c in eq.contacts:
        u[c.phalanx - 1], v[c.phalanx - 1], phi[c.phalanx - 1] = c.u, c.v, c.phi
    hold_free, JR = joint_load_function(n)(eq.q, design_vector(design), u, v, phi, eq.tendon)
    hold_free = np.asarray(hold_free).ravel()
    JR = np.asarray(JR)
    ks = [c.phalanx - 1 for c in eq.contacts]
    fn = np.array([c.normal_force for c in eq.contacts])
    a_n = JR[:, [2 * k for k in ks]] * fn[None, :] if ks else np.zeros((n, 0))
    a_t = JR[:, [2 * k + 1 for k in ks]] * fn[None, :] if ks else np.zeros((n, 0))
    cols = [j for k in ks for j in (2 * k, 2 * k + 1)]
    frames = []
    for c in eq.contacts:
        nrm = np.asarray(c.normal, float)
        # the contact-frame tangent is the normal turned −90° in the finger's own
        # sense; for a mirrored (cw) finger that is +90° in the palm frame.
        t = design.mirror * np.array([nrm[1], -nrm[0]])
        frames.append(np.stack([nrm, t]))
    stop = np.array([{"upper": 1, "lower": -1}.get(a, 0) for a in eq.at_limit], int)
    return BrakeCoefficients(
        q=eq.q.copy(),
        tendon=eq.tendon,
        phalanges=np.array([c.phalanx for c in eq.contacts], int),
        normal_force=fn,
        constant=hold_free,
        normal=a_n,
        tangential=a_t,
        stop=np.where(eq.locked, 0, stop),
        palm_to_contact=np.array(frames).reshape(-1, 2, 2),
        JR=JR[:, cols],
    )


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


def gamma_curve(coef: BrakeCoefficients, gammas, mu: float) -> pd.DataFrame:
    """Brake torque versus γ per joint: frictionless, and the band over λ ∈ [−μ, μ]."""
    rows = []
    for g in np.asarray(gammas, float):
        base = coef.brake_torque(coef.holding_torque(g, 0.0))
        req, _, _ = coef.worst_case(LoadCase(gamma=g, mu=mu))
        c = coef.holding_torque(g, 0.0)
        spread = g * mu * np.abs(coef.tangential).sum(axis=1)
        lo, hi = coef.brake_torque(c - spread), coef.brake_torque(c + spread)
        for i in range(coef.n):
            rows.append(
                {
                    "gamma": float(g),
                    "joint": i + 1,
                    "torque_Nm": float(base[i]),
                    "low_Nm": float(min(lo[i], hi[i])),
                    "high_Nm": float(max(lo[i], hi[i])),
                    "required_Nm": float(req[i]),
                }
            )
    import pandas as pd

    return pd.DataFrame(rows)


def brake_requirements(
    design: FingerDesign,
    object_center,
    object_radius: float,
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
    object_center : array_like, shape (2,)
        [m]
    object_radius, tendon : float
        [m], [N]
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
        prob.object_center,
        prob.object_radius,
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
            problem.object_center,
            problem.object_radius,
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
