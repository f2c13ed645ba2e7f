"""Exact sensitivities of a converged equilibrium: implicit differentiation of its active set.

A converged equilibrium (:func:`~.equilibrium.solve_equilibrium`) is a KKT point of the potential
``V(q)`` with its active contacts (gap 0, normal force λ_j) and its joints held at a stop or
locked (holding torque τ_i, eq. 25's sense).  With ``a`` the active contacts and ``b`` the held
joints (0/1 masks), ``z = (q, λ, τ)`` (3n) solves

    ∇_q V(q; d, f_t) − G(q; d, o)ᵀ (a ∘ λ) + b ∘ τ = 0       stationarity (eq. 25)
    a ∘ g(q; d, o) + (1 − a) ∘ λ = 0                          active contacts touch, others carry nothing
    b ∘ (q − q̄) + (1 − b) ∘ τ = 0                             held joints at their stop or lock angle

for the parameters ``θ = (d, o, f_t, q̄)``: the design vector, the object ``[cx, cy, R]``, the
tendon tension and the held angles (the lower or upper limit, or the lock angle).  Where the
Jacobian ``K = ∂F/∂z`` is regular, ``dz/dθ = −K⁻¹ ∂F/∂θ``, and every output ``y(z, θ)`` (the force
on the object, the brake pieces of eqs. 30–32) follows by the chain rule.  The Functions are built
once per phalanx count (:func:`sensitivity_functions`), with the masks as inputs.

Where it is not smooth
----------------------
The derivative exists only where a small change keeps the active set.  The points where it
does not are detected, never differentiated through:

* a *weak* constraint — an active contact with (near-)zero force, a touching contact without
  force, a stop or lock-free joint at its limit with (near-)zero torque: strict complementarity
  fails.  Then the one-sided derivatives exist (under the second-order condition the solver
  proves): along each direction, one choice of the weak constraints (kept or released) is
  consistent — a kept contact's force grows, a released one's gap opens, a kept stop's torque
  keeps its sign, a released joint moves off its stop — and it gives that side's derivative;
* a contact on the border between a pad and a rounded end (the gap's curvature jumps) or at a
  joint shared by two phalanges whose end caps do not both hold it strictly;
* a degenerate KKT matrix (a fold of the equilibrium branch, contacts that over-determine the
  posture): no derivative, one-sided or not.

:meth:`EquilibriumSensitivity.directional` returns :class:`~.onesided.OneSided` values: the
derivative where it exists, the one-sided derivatives where it does not, NaN with the reason
where neither does.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass, field
from functools import cache

import casadi as ca
import numpy as np

from ..errors import NeedsCapsules
from ..model.contact import OBJECT_SIZE, phalanx_gaps
from ..model.design import FingerDesign, design_size, design_vector
from ..model.finger import finger_functions
from .equilibrium import Equilibrium
from .onesided import OneSided
from .potential import potential
from .residual import joint_load_function

# A contact force below this fraction of the largest force (or of 1 N) is zero: strict
# complementarity fails there.  The solver's own accuracy is about 1e-12 of the torques.
WEAK_FORCE_RTOL = 1e-8
# A contact closer than this without force touches [m] (the solver's penetration tolerance).
WEAK_GAP = 1e-9
# A stop torque below this fraction of the largest torque in eq. 25 is zero.
WEAK_TORQUE_RTOL = 1e-8
# A free joint this close to a limit sits on it [rad].
AT_LIMIT = 1e-12
# Closest-point parameter this close to a link end: on the pad/end-cap border [m / link length].
CAP_BORDER = 1e-9
# The equilibrated KKT matrix is degenerate beyond this condition number.
MAX_CONDITION = 1e10
# Most weak constraints enumerated for one-sided derivatives (2^k active sets).
MAX_WEAK = 6


def theta_slices(n: int) -> dict[str, slice]:
    """Blocks of the parameter vector θ: ``design`` (5n + 4), ``object`` (3), ``tendon`` (1), ``held_q`` (n)."""
    D = design_size(n)
    return {
        "design": slice(0, D),
        "object": slice(D, D + OBJECT_SIZE),
        "tendon": slice(D + OBJECT_SIZE, D + OBJECT_SIZE + 1),
        "held_q": slice(D + OBJECT_SIZE + 1, D + OBJECT_SIZE + 1 + n),
    }


def theta_size(n: int) -> int:
    return design_size(n) + OBJECT_SIZE + 1 + n


def output_slices(n: int) -> dict[str, slice]:
    """Blocks of the output vector y of :func:`sensitivity_functions`' ``equilibrium_outputs``.

    ``q`` (n) [rad], ``lam`` (n) normal force per phalanx [N] (0 where inactive), ``tau`` (n)
    holding torque of stops and locked joints [N·m], ``force`` (2) on the object [N], ``gap`` (n)
    [m], ``hold_free`` (n) ``J_trᵀ f_t − K (q − q_p)`` [N·m], ``JR`` (n × 2n, column-major) the
    map from contact-frame forces (normal, tangential per phalanx) to joint torques at the contact
    points [m], ``normal`` (2 × n, column-major) the unit normals.
    """
    sizes = [
        ("q", n),
        ("lam", n),
        ("tau", n),
        ("force", 2),
        ("gap", n),
        ("hold_free", n),
        ("JR", 2 * n * n),
        ("normal", 2 * n),
    ]
    out, k = {}, 0
    for name, size in sizes:
        out[name] = slice(k, k + size)
        k += size
    return out


@cache
def sensitivity_functions(n: int) -> dict[str, ca.Function]:
    """The KKT system of an active set and the equilibrium's outputs, with their Jacobians.

    ``equilibrium_kkt(q, lam, tau, active, held, held_q, design, object, f_tendon)
    -> residual (3n), dF_dz (3n, 3n), dF_dtheta (3n, 6n + 8)``
        The three blocks of equations of the module docstring; ``z = (q, lam, tau)``,
        ``θ = (design, object, f_tendon, held_q)`` (:func:`theta_slices`).
    ``equilibrium_outputs(q, lam, tau, active, design, object, f_tendon)
    -> y, dy_dz, dy_dtheta``
        The outputs of :func:`output_slices` and their Jacobians.
    """
    q, lam, tau = ca.SX.sym("q", n), ca.SX.sym("lam", n), ca.SX.sym("tau", n)
    active, held, qh = ca.SX.sym("active", n), ca.SX.sym("held", n), ca.SX.sym("held_q", n)
    d = ca.SX.sym("design", design_size(n))
    obj = ca.SX.sym("object", OBJECT_SIZE)
    f_t = ca.SX.sym("f_tendon")
    geo = phalanx_gaps(q, d, obj, n)
    gap = geo["gap"]
    G = ca.jacobian(gap, q)
    force = active * lam
    stat = ca.gradient(potential(q, d, f_t, n), q) - G.T @ force + held * tau
    cont = active * gap + (1 - active) * lam
    bnd = held * (q - qh) + (1 - held) * tau
    F = ca.vertcat(stat, cont, bnd)
    z = ca.vertcat(q, lam, tau)
    theta = ca.vertcat(d, obj, f_t, qh)
    kkt = ca.Function(
        "equilibrium_kkt",
        [q, lam, tau, active, held, qh, d, obj, f_t],
        [F, ca.jacobian(F, z), ca.jacobian(F, theta)],
        ["q", "lam", "tau", "active", "held", "held_q", "design", "object", "f_tendon"],
        ["residual", "dF_dz", "dF_dtheta"],
        {"cse": True},
    )
    # eq. 25's pieces at the contact points, which slide along the phalanges as q moves
    hold_free, JR = joint_load_function(n)(q, d, geo["u"], geo["v"], geo["phi"], f_t)
    y = ca.vertcat(q, force, tau, geo["normal"] @ force, gap, hold_free, ca.vec(JR), ca.vec(geo["normal"]))
    outputs = ca.Function(
        "equilibrium_outputs",
        [q, lam, tau, active, d, obj, f_t],
        [y, ca.jacobian(y, z), ca.jacobian(y, theta)],
        ["q", "lam", "tau", "active", "design", "object", "f_tendon"],
        ["y", "dy_dz", "dy_dtheta"],
        {"cse": True},
    )
    return {"equilibrium_kkt": kkt, "equilibrium_outputs": outputs}


@dataclass(frozen=True)
class Weak:
    """A constraint where strict complementarity fails.

    ``kind``: 'contact' (index = phalanx − 1) or 'stop' (index = joint − 1); ``side`` for a stop:
    +1 upper, −1 lower; ``active``: held in the equilibrium's active set.
    """

    kind: str
    index: int
    side: int = 0
    active: bool = True

    def describe(self) -> str:
        if self.kind == "contact":
            return f"contact on phalanx {self.index + 1} " + (
                "with zero normal force" if self.active else "touching without force"
            )
        where = "upper" if self.side > 0 else "lower"
        return f"joint {self.index + 1} at its {where} stop " + (
            "with zero stop torque" if self.active else "without being held there"
        )


@dataclass
class EquilibriumSensitivity:
    """Derivatives of one converged equilibrium with respect to θ (:func:`theta_slices`).

    Attributes
    ----------
    n : int
    y : ndarray
        The outputs (:func:`output_slices`).
    dy : dict
        Active-set variant (the tuple of the weak constraints it keeps active) → ``dy/dθ``
        (len(y), 6n + 8).  Without weak constraints only the equilibrium's own: the derivative.
    weak : list of Weak
    issues : list of str
        Why no derivative exists at all (degenerate KKT matrix, a contact on a pad border).
    condition : float
        Condition number of the equilibrated KKT matrix.
    own : tuple
        The variant the solver found (its weak constraints that are active).
    """

    n: int
    y: np.ndarray
    dy: dict
    weak: list = field(default_factory=list)
    issues: list = field(default_factory=list)
    condition: float = float("nan")
    own: tuple = ()

    @property
    def smooth(self) -> bool:
        """The equilibrium is differentiable in every direction."""
        return not self.weak and not self.issues

    def reasons(self) -> tuple:
        return tuple(self.issues) + tuple(w.describe() for w in self.weak)

    def directional(self, V) -> OneSided:
        """The outputs with their one-sided derivatives along the columns of ``V`` (6n + 8, m)."""
        V = np.asarray(V, float).reshape(theta_size(self.n), -1)
        m = V.shape[1]
        if self.issues:
            return OneSided.undefined(self.y, m, "; ".join(self.issues))
        if not self.weak:
            return OneSided.linear(self.y, self.dy[self.own] @ V)
        plus = np.full((self.y.size, m), np.nan)
        minus = np.full((self.y.size, m), np.nan)
        for j in range(m):
            for sign, out in ((1.0, plus), (-1.0, minus)):
                d = self._side(sign * V[:, j])
                if d is not None:
                    out[:, j] = sign * d
        return OneSided(self.y, plus, minus, tuple(w.describe() for w in self.weak))

    def _side(self, w) -> np.ndarray | None:
        """dy along direction w from the active-set variant consistent with it (None: none is)."""
        s = output_slices(self.n)
        scale = max(float(np.abs(dy @ w).max()) for dy in self.dy.values()) + 1e-300
        tol = 1e-9 * scale
        for kept, dy in self.dy.items():
            d = dy @ w
            ok = True
            for k, wk in enumerate(self.weak):
                i, keep = wk.index, k in kept
                if wk.kind == "contact":
                    ok &= (d[s["lam"]][i] >= -tol) if keep else (d[s["gap"]][i] >= -tol)
                else:
                    ok &= (wk.side * d[s["tau"]][i] >= -tol) if keep else (wk.side * d[s["q"]][i] <= tol)
            if ok:
                return d
        return None


def held_angles(design: FingerDesign, eq: Equilibrium) -> tuple[np.ndarray, np.ndarray]:
    """``(held (n,) bool, held_q (n,))``: joints at a stop or locked, and the angle they are held at."""
    n = design.n
    held = np.array([a is not None for a in eq.at_limit]) | np.asarray(eq.locked, bool)
    qh = np.where(
        np.asarray(eq.locked, bool),
        eq.q,
        np.where(np.array([a == "upper" for a in eq.at_limit]), design.upper, design.lower),
    )
    return held, np.where(held, qh, 0.0)[:n]


def theta_vector(
    design: FingerDesign, object_center, object_radius: float, tendon: float, at_limit, locked
) -> np.ndarray:
    """θ (:func:`theta_slices`) of a design whose joints are held as ``at_limit`` (per joint 'lower',
    'upper' or None) and ``locked`` (angles [rad], NaN free) say.

    The difference of two such vectors with the same ``at_limit`` is the direction θ moves when
    the design does; its held angles follow the limits or lock angles the joints sit at.
    """
    lk = np.asarray(locked, float)
    qh = np.where(
        np.isfinite(lk),
        np.nan_to_num(lk),
        np.where(
            np.array([a == "upper" for a in at_limit]),
            design.upper,
            np.where(np.array([a == "lower" for a in at_limit]), design.lower, 0.0),
        ),
    )
    return np.concatenate([design_vector(design), [object_center[0], object_center[1], object_radius], [tendon], qh])


def equilibrium_sensitivity(
    design: FingerDesign, eq: Equilibrium, object_center, object_radius: float
) -> EquilibriumSensitivity:
    """Derivatives of a converged equilibrium of ``design`` against the object.

    Parameters
    ----------
    design : FingerDesign
    eq : Equilibrium
        Converged (its contacts, stops and locked joints are the active set).
    object_center : array_like, shape (2,)
        [m]
    object_radius : float
        [m]

    Raises
    ------
    ValueError
        If ``eq`` did not converge.
    NeedsCapsules
        If a phalanx has a profile (the derivatives are the capsule's against a circle).
    """
    if design.profiles is not None and any(p is not None for p in design.profiles):
        # the active-set derivatives below are the capsule–circle gap's (model.contact)
        raise NeedsCapsules(
            "the exact derivative of an equilibrium", [j + 1 for j, p in enumerate(design.profiles) if p is not None]
        )
    if not eq.converged:
        raise ValueError(f"no sensitivity of an equilibrium that did not converge: {eq.reason}")
    n = design.n
    fns = sensitivity_functions(n)
    dv = design_vector(design)
    obj = np.array([object_center[0], object_center[1], object_radius], float)
    active = np.zeros(n)
    lam = np.zeros(n)
    issues = []
    for c in eq.contacts:
        active[c.phalanx - 1] = 1.0
        lam[c.phalanx - 1] = c.normal_force
    held, qh = held_angles(design, eq)
    tau = np.where(held, eq.joint_limit_torque + eq.brake_torque, 0.0)
    geo = finger_functions(n).phalanx_gaps(eq.q, dv, obj)
    gap = np.asarray(geo[0]).ravel()
    issues += _border_issues(design, eq, dv, obj, active)
    weak = []
    f_scale = max(1.0, float(lam.max(initial=0.0)))
    t_scale = max(1.0, float(np.max(np.abs(design.pulley_radii * eq.tendon))), float(np.max(np.abs(tau), initial=0.0)))
    for j in range(n):
        if active[j] and lam[j] <= WEAK_FORCE_RTOL * f_scale:
            weak.append(Weak("contact", j, active=True))
        elif not active[j] and gap[j] <= WEAK_GAP and not _merged_into(eq, j):
            weak.append(Weak("contact", j, active=False))
    locked = np.asarray(eq.locked, bool)
    for i, side in enumerate(eq.at_limit):
        if locked[i]:
            continue
        if side is not None and abs(tau[i]) <= WEAK_TORQUE_RTOL * t_scale:
            weak.append(Weak("stop", i, +1 if side == "upper" else -1, active=True))
        elif side is None:
            for s, lim in ((+1, design.upper[i]), (-1, design.lower[i])):
                if abs(eq.q[i] - lim) <= AT_LIMIT:
                    weak.append(Weak("stop", i, s, active=False))
    if len(weak) > MAX_WEAK:
        issues.append(f"{len(weak)} constraints without force or torque (more than {MAX_WEAK})")
    args = {"q": eq.q, "tau": tau, "design": dv, "object": obj, "f_tendon": eq.tendon}
    own = tuple(k for k, w in enumerate(weak) if w.active)
    y = np.asarray(fns["equilibrium_outputs"](lam=lam, active=active, **args)["y"]).ravel()
    dy, cond = {}, float("nan")
    variants = (
        [own]
        if issues
        else [own]
        + [kept for r in range(len(weak) + 1) for kept in itertools.combinations(range(len(weak)), r) if kept != own]
    )
    for kept in variants:
        a, h, qv, lm = active.copy(), held.astype(float), qh.copy(), lam.copy()
        for k, w in enumerate(weak):
            on = k in kept
            if w.kind == "contact":
                a[w.index] = float(on)
                lm[w.index] = lm[w.index] if on else 0.0
            else:
                h[w.index] = float(on)
                qv[w.index] = design.upper[w.index] if w.side > 0 else design.lower[w.index]
        kk = fns["equilibrium_kkt"](lam=lm, active=a, held=h, held_q=qv, **args)
        K, P = np.asarray(kk["dF_dz"]), np.asarray(kk["dF_dtheta"])
        c = _condition(K)
        if kept == own:
            cond = c
        if not np.isfinite(c) or c > MAX_CONDITION:
            if kept == own and not weak:
                issues.append(
                    f"degenerate KKT matrix (condition number {c:.1e}): the active set "
                    "does not determine the equilibrium uniquely (a fold, or contacts and "
                    "stops that over-determine the posture)"
                )
            continue  # a variant of the weak constraints that cannot hold
        Z = -np.linalg.solve(K, P)
        out = fns["equilibrium_outputs"](lam=lm, active=a, **args)
        dy[kept] = np.asarray(out["dy_dz"]) @ Z + np.asarray(out["dy_dtheta"])
    if weak and not dy and not issues:
        issues.append("no active set of the weak constraints gives a regular KKT matrix")
    return EquilibriumSensitivity(n=n, y=y, dy=dy, weak=weak, issues=issues, condition=cond, own=own)


def _merged_into(eq: Equilibrium, j: int) -> bool:
    """Whether phalanx j+1 (0-based j) is the second capsule of a contact reported at a joint."""
    return any(c.region == "joint" and c.phalanx == j for c in eq.contacts)


def _condition(K: np.ndarray) -> float:
    """Condition number of ``K`` after scaling rows and columns to unit largest entry."""
    r = np.abs(K).max(axis=1)
    K1 = K / np.where(r > 0, r, 1.0)[:, None]
    c = np.abs(K1).max(axis=0)
    K2 = K1 / np.where(c > 0, c, 1.0)[None, :]
    s = np.linalg.svd(K2, compute_uv=False)
    return float(s[0] / s[-1]) if s[-1] > 0 else float("inf")


def _border_issues(design: FingerDesign, eq: Equilibrium, dv, obj, active) -> list[str]:
    """Active contacts on the pad/end-cap border, and joint contacts not held strictly by both caps."""
    n = design.n
    J = np.asarray(finger_functions(n).joint_positions(eq.q, dv)).reshape(2, n + 1)
    c = np.asarray(obj[:2], float)
    out = []

    def t_raw(j):
        a, b = J[:, j], J[:, j + 1]
        seg = b - a
        return float(np.dot(c - a, seg) / np.dot(seg, seg))

    for ct in eq.contacts:
        j = ct.phalanx - 1
        t = t_raw(j)
        if ct.region == "joint":
            t2 = t_raw(j + 1)
            if not (t > 1 + CAP_BORDER and t2 < -CAP_BORDER):
                out.append(f"contact at joint {ct.phalanx + 1} is on the border of an end cap")
        elif min(abs(t), abs(t - 1.0)) <= CAP_BORDER:
            out.append(
                f"contact on phalanx {ct.phalanx} is on the border between its pad and "
                "rounded end (the gap's curvature jumps there)"
            )
    return out


__all__ = [
    "EquilibriumSensitivity",
    "Weak",
    "equilibrium_sensitivity",
    "held_angles",
    "output_slices",
    "sensitivity_functions",
    "theta_size",
    "theta_slices",
    "theta_vector",
]
