"""Frictionless pullout forces (IJRR 2014 §4.6, Fig. 17).

The object first settles in the hand: from the start position it follows
eq. 33 (exact equilibria at every step) to rest.  Optionally some joints of
every finger are then locked at their settled angles (brakes engaged).  An
external force ``s·u(θ)`` is applied, ``u = (sin θ, cos θ)``: θ = 0 pulls
straight out of the palm (+y), positive angles lean towards +x.  The object's
equilibrium ``f_hand(x) + s u = 0`` (with the palm pushing back where the
object rests on it) is followed as ``s`` grows, by damped Newton steps from
the previous equilibrium with a finite-difference Jacobian of the exact
``f_hand`` — or, where the force jumps (a locked finger with more contacts
than free joints wedges the object, and its contact forces are then not
unique), by following eq. 33 under the load until the object rests; the pullout force is the
largest ``s`` for which a stable equilibrium still exists — the end of the branch, located by bisection to
``tolerance``.  Every force evaluation is an exact equilibrium solve of every
finger (batched over the pull directions and the difference stencil), not the
interpolated field.

Fingers follow the field's branch rule at each object position (closing
from the open posture as the tension rises), so the hand has no memory of the
pulling path; with friction it would (the frictional analysis handles that).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..model.finger_object import ObjectPoses
from ..model.hand import Hand
from ..model.shape import Shape
from ..statics.equilibrium import SolverOptions
from .acquisition import integrate
from .field import hand_forces
from .pullout_free import PoseForces, free_equilibria
from .settle import settle, settle_pose

FD_STEP = 2e-5  # m: central differences of f_hand (its curvature scale is millimetres)
NEWTON_TOL = 1e-7  # N: equilibrium residual accepted
TRUST = 2e-3  # m: largest Newton step
MAX_NEWTON = 25

# How each pull ended (``PulloutResult.outcome``): the force is a pullout force where the branch
# ended or the search limit was reached (a lower bound, then); a wedged grasp reports its holding
# capacity, an unsettled or unstable start no force.
ENDED = "ended"  # no equilibrium beyond this load: the end of the branch
HELD = "held"  # still held at the search limit
WEDGED = "wedged"  # a wedged grasp: the rigid model's holding capacity (no branch followed)
UNSETTLED = "unsettled"  # the object did not settle in a stable grasp
UNSTABLE = "unstable"  # no stable equilibrium at zero load along this direction
MEASURED = (ENDED, HELD)


@dataclass
class PulloutResult:
    """Pullout force per direction.

    Attributes
    ----------
    angles : ndarray, shape (A,)
        [rad]
    force : ndarray, shape (A,)
        Pullout force [N] (the largest load with an equilibrium; ``max_force``
        if the branch never ended, flagged in ``reason``).
    start : ndarray, shape (2,) or (3,)
        The settled object position the pulls start from [m] (a free shaped object's pose
        ``[x, y, θ]`` [m, m, rad]).
    locked : list of ndarray, shape (n_i,)
        Locked angles per finger [rad] (NaN free).
    paths : list of ndarray, shape (K_a, 3) or (K_a, 4)
        Equilibria along each pull: ``[s, x, y]`` [N, m, m] (a shaped object's ``[s, x, y, θ]``).
    reason : list of str
        Why each branch ended.
    evaluations : int
        Hand-force evaluations (each one equilibrium solve per finger).
    outcome : list of str
        How each pull ended: :data:`ENDED`, :data:`HELD`, :data:`WEDGED`, :data:`UNSETTLED` or
        :data:`UNSTABLE`.
    """

    angles: np.ndarray
    force: np.ndarray
    start: np.ndarray
    locked: list
    paths: list
    reason: list
    evaluations: int = 0
    hand: Hand = field(default=None, repr=False)
    outcome: list = field(default_factory=list)

    @property
    def measured(self) -> np.ndarray:
        """(A,) bool: the force is a pullout force (the branch ended, or the search limit held)."""
        return np.array([o in MEASURED for o in self.outcome], bool)


class _Forces:
    """Exact hand forces with a counter (for the reports)."""

    def __init__(self, hand, radius, tendon, options):
        self.hand, self.radius, self.tendon, self.options = hand, radius, tendon, options
        self.count = 0

    def __call__(self, pts):
        hf = hand_forces(self.hand, pts, self.radius, self.tendon, self.options)
        self.count += pts.shape[0]
        touching = hf.contacts.sum(axis=0) > 0
        return np.where(hf.ok[:, None], hf.force, np.nan), hf.ok & touching


def _newton(forces: _Forces, x0, s, u, R):
    """Equilibria of ``f_hand(x) + s u`` (palm reaction allowed) from x0, batched over rows.

    Returns (x, ok): ok only for converged, stable equilibria with the object touched.
    """
    x = x0.copy()
    A = x.shape[0]
    done = np.zeros(A, bool)
    ok = np.zeros(A, bool)
    alive = np.ones(A, bool)
    h = FD_STEP
    sten = np.array([[0, 0], [h, 0], [-h, 0], [0, h], [0, -h]])
    for _ in range(MAX_NEWTON):
        idx = np.flatnonzero(alive & ~done)
        if idx.size == 0:
            break
        P = (x[idx, None, :] + sten[None]).reshape(-1, 2)
        P[:, 1] = np.maximum(P[:, 1], R)  # the stencil stays out of the palm
        Fv, touch = forces(P)
        Fv = Fv.reshape(idx.size, 5, 2)
        touch = touch.reshape(idx.size, 5)
        G = Fv[:, 0] + s[idx, None] * u[idx]
        dy_up = P.reshape(idx.size, 5, 2)[:, 3, 1] - P.reshape(idx.size, 5, 2)[:, 4, 1]
        J = np.stack(
            [(Fv[:, 1] - Fv[:, 2]) / (2 * h), (Fv[:, 3] - Fv[:, 4]) / np.maximum(dy_up, 1e-12)[:, None]], axis=2
        )
        on_palm = x[idx, 1] <= R + 1e-12
        pressed = on_palm & (G[:, 1] < 0)  # the palm pushes back: only x is free
        res = np.where(pressed, np.abs(G[:, 0]), np.linalg.norm(G, axis=1))
        lost = ~np.isfinite(res) | ~touch[:, 0]
        alive[idx[lost]] = False
        good = ~lost
        conv = good & (res <= NEWTON_TOL * (1.0 + s[idx]))
        # stability: the hand's stiffness (−J) must be positive definite on the free directions
        Js = 0.5 * (J + J.transpose(0, 2, 1))
        stable = np.where(pressed, J[:, 0, 0] < 0, np.all(np.linalg.eigvalsh(np.nan_to_num(Js)) < 0, axis=1))
        done[idx[conv]] = True
        ok[idx[conv & stable]] = True
        alive[idx[conv & ~stable]] = False
        step_idx = good & ~conv
        with np.errstate(all="ignore"):
            d2 = -np.linalg.solve(np.nan_to_num(J) + 1e-12 * np.eye(2)[None], G[:, :, None])[:, :, 0]
            d1 = np.c_[-G[:, 0] / J[:, 0, 0], np.zeros(idx.size)]
        d = np.where(pressed[:, None], d1, d2)
        d = np.where(np.isfinite(d), d, 0.0)
        size = np.linalg.norm(d, axis=1)
        d *= np.minimum(1.0, TRUST / np.maximum(size, 1e-300))[:, None]
        xi = x[idx] + d
        xi[:, 1] = np.maximum(xi[:, 1], R)
        x[idx[step_idx]] = xi[step_idx]
    return x, ok & alive


def _relax(forces: _Forces, x0, s, u, R, step=2.5e-4, max_steps=400):
    """Fallback where Newton fails (a force jump: contacts over-determine a locked finger, so the
    object is wedged): follow eq. 33 under each row's load to rest; ok = at rest and touched."""
    tr = integrate(lambda pts: forces(pts)[0], x0, R, (-10.0, 10.0, R, 10.0), step, s[:, None] * u, max_steps=max_steps)
    ok = tr.outcome == "rest"
    if ok.any():
        _, touch = forces(tr.end[ok])
        ok[np.flatnonzero(ok)] = touch
    return tr.end, ok


def _equilibria(forces: _Forces, x0, s, u, R):
    """Newton where the hand's force is smooth, relaxation where it is not."""
    x, ok = _newton(forces, x0.copy(), s, u, R)
    bad = np.flatnonzero(~ok)
    if bad.size:
        xr, okr = _relax(forces, x0[bad], s[bad], u[bad], R)
        x[bad], ok[bad] = xr, okr
    return x, ok


WEDGE_GAP = 1e-7  # m: a phalanx this close to the object counts as touching it


def holding_capacity(hand: Hand, radius: float, tendon: float, x, angles, max_force: float):
    """Largest load along each angle that the hand holds *without the object moving*.

    A linear programme over the contact forces of the rigid model at the
    fixed postures the fingers take with the object at ``x``: normal forces
    λ ≥ 0 at every touching phalanx, eq. 25 on every joint (free joints hold
    nothing, stops hold torque in their own sense only, locked joints hold
    anything up to their ``brake_limit``), the object in equilibrium under the
    contacts, the palm (pushing only, where touched) and the load ``s u``.
    Maximise s.  This is how a wedged grasp — a finger with locked joints and
    at least as many contacts as free joints, whose contact forces eq. 25 does not
    determine — resists a pull before the object moves.

    Returns
    -------
    ndarray, shape (A,)
        Capacity [N] (``max_force`` if unbounded, 0 if the settled state is not
        itself an equilibrium of the model).
    """
    from scipy.optimize import linprog

    from ..model.design import design_vector
    from ..model.finger import finger_functions
    from ..statics.residual import joint_load_function

    hf = hand_forces(hand, np.asarray(x, float)[None], radius, tendon)
    obj = np.r_[x, radius]
    blocks = []  # per finger: (JR normal columns (n, K), b (n,), normals (2, K), kind (n,), limit (n,))
    for d, lk, bt in zip(hand.fingers, hand.locked, hf.batches):
        if not bt.converged[0]:
            return np.zeros(len(angles))
        q = bt.q[0]
        fns = finger_functions(d.n)
        gap, _, normal, _, uu, vv, phi = (np.asarray(a) for a in fns.phalanx_gaps(q, design_vector(d), obj))
        touch = np.flatnonzero(gap.ravel() <= WEDGE_GAP)
        hold_free, JR = joint_load_function(d.n)(q, design_vector(d), uu.ravel(), vv.ravel(), phi.ravel(), tendon)
        JR = np.asarray(JR)
        kind = np.where(np.isfinite(lk), 2, bt.bound[0])  # 2 locked, ±1 stop, 0 free
        lim = np.full(d.n, np.inf) if d.brake_limit is None else np.asarray(d.brake_limit, float)
        blocks.append((JR[:, 2 * touch], np.asarray(hold_free).ravel(), normal[:, touch], kind, lim))
    K = sum(b[0].shape[1] for b in blocks)
    H = sum(b[0].shape[0] for b in blocks)
    on_palm = x[1] <= radius + 1e-9
    # variables: [lambda (K), tau_hold (H), N_palm, s]
    nv = K + H + 2
    out = np.zeros(len(angles))
    for a, th in enumerate(angles):
        u = np.array([np.sin(th), np.cos(th)])
        A_eq, b_eq = [], []
        k0 = h0 = 0
        for JRn, bfree, _, _, _ in blocks:
            nK, nH = JRn.shape[1], JRn.shape[0]
            for i in range(nH):
                row = np.zeros(nv)
                row[k0 : k0 + nK] = JRn[i]
                row[K + h0 + i] = 1.0
                A_eq.append(row)
                b_eq.append(bfree[i])
            k0 += nK
            h0 += nH
        for c in range(2):
            row = np.zeros(nv)
            col = 0
            for _, _, nrm, _, _ in blocks:
                row[col : col + nrm.shape[1]] = nrm[c]
                col += nrm.shape[1]
            row[K + H] = 1.0 if c == 1 else 0.0
            row[K + H + 1] = u[c]
            A_eq.append(row)
            b_eq.append(0.0)
        bounds = [(0, None)] * K
        for _, _, _, kind, lim in blocks:
            for i, kd in enumerate(kind):
                if kd == 2:
                    bounds.append((-lim[i] if np.isfinite(lim[i]) else None, lim[i] if np.isfinite(lim[i]) else None))
                elif kd == 1:
                    bounds.append((0, None))
                elif kd == -1:
                    bounds.append((None, 0))
                else:
                    bounds.append((0, 0))
        bounds.append((0, None) if on_palm else (0, 0))
        bounds.append((0, max_force))
        c = np.zeros(nv)
        c[-1] = -1.0
        res = linprog(c, A_eq=np.array(A_eq), b_eq=np.array(b_eq), bounds=bounds, method="highs")
        out[a] = float(res.x[-1]) if res.status == 0 else 0.0
    return out


def pullout(
    hand: Hand,
    radius,
    tendon: float,
    start,
    angles,
    lock_joints=(),
    max_force: float = 200.0,
    tolerance: float = 0.01,
    options: SolverOptions | None = None,
    method: str = "bisection",
    increment: float | None = None,
) -> PulloutResult:
    """Pullout force along each direction in ``angles``.

    Parameters
    ----------
    hand : Hand
    radius : float or Shape
        A circle's radius [m]; or a shaped object, free to turn (from its ``angle``; the wrench
        balance of :mod:`.pullout_free`; no holding capacity of a wedged grasp, which is the
        circle's LP).
    tendon : float
        [N]
    start : array_like, shape (2,)
        Where the object is put in the hand; it settles from there first [m].
    angles : array_like
        Pull directions [rad] (0 = +y, out of the palm; positive towards +x).
    lock_joints : sequence of int
        Joints (1-based) locked at their settled angles in every finger before pulling.
    max_force : float
        Search limit [N].
    tolerance : float
        Pullout force accuracy [N] (bisection).
    method : {'bisection', 'incremental'}
        ``bisection``: growing load steps, the branch end bracketed and bisected;
        ``incremental``: the brute-force reference — fixed load steps of
        ``increment`` until no equilibrium remains (accuracy = the increment).
    """
    angles = np.atleast_1d(np.asarray(angles, float))
    radius = radius.radius if isinstance(radius, Shape) and radius.is_circle else radius
    shaped = isinstance(radius, Shape)
    x0, outcome = (settle_pose if shaped else settle)(hand, radius, tendon, start, options)
    at = ObjectPoses(radius, x0[None]) if shaped else radius  # the object where it settled
    locked = [np.asarray(lk, float).copy() for lk in hand.locked]
    h = hand
    if lock_joints:
        hf = hand_forces(hand, x0[None, :2], at, tendon, options)
        new = []
        for b, lk in zip(hf.batches, hand.locked):
            q = b.q[0]
            lk2 = np.asarray(lk, float).copy()
            for j in lock_joints:
                if j - 1 < lk2.size and np.isfinite(q[j - 1]):
                    lk2[j - 1] = q[j - 1]
            new.append(lk2)
        h = hand.with_locked(new)
        locked = new
    forces = (PoseForces if shaped else _Forces)(h, radius, tendon, options)
    equilibria = free_equilibria if shaped else _equilibria
    A = angles.size
    wedged = False
    if lock_joints and not shaped:
        hfl = hand_forces(h, x0[None], radius, tendon, options)
        for b, lk in zip(hfl.batches, h.locked):
            free = int(np.sum(~np.isfinite(lk) & (b.bound[0] == 0)))
            wedged |= bool(b.converged[0]) and int(b.active[0].sum()) >= free and free < b.q.shape[1]
        # contacts fix a locked finger's posture (and over-determine its forces):
        # the hand's force jumps at the settled position, so the equilibrium branch
        # is not a curve to follow; what the grasp resists before the object moves
        # is the holding capacity of the rigid model at the settled posture.
        if wedged:
            cap = holding_capacity(h, radius, tendon, x0, angles, max_force)
            forces.count += len(h)
            why = ["wedged grasp: holding capacity of the rigid model at the settled posture (LP)"] * A
            return PulloutResult(
                angles, cap, x0, locked, [np.array([[c, *x0]]) for c in cap], why, forces.count, h, [WEDGED] * A
            )
    u = np.c_[np.sin(angles), np.cos(angles)]
    x = np.tile(x0, (A, 1))
    s_ok = np.zeros(A)
    x_ok = x.copy()
    paths = [[np.r_[0.0, x0]] for _ in range(A)]
    reason = [""] * A
    outcome = [""] * A
    x, ok0 = equilibria(forces, x.copy(), np.zeros(A), u, radius)
    x_ok = x.copy()
    if not ok0.any():
        why = f"the object did not settle in a stable grasp (settling: {outcome})"
        return PulloutResult(
            angles, np.zeros(A), x0, locked, [np.array(p) for p in paths], [why] * A, forces.count, h, [UNSETTLED] * A
        )
    active = ok0.copy()
    for a in np.flatnonzero(~ok0):
        reason[a], outcome[a] = "no stable equilibrium at zero load", UNSTABLE
    if method == "incremental":
        ds = np.full(A, increment or max(tolerance, 0.005 * max_force))
        while active.any():
            s_try = s_ok + ds
            over = active & (s_try > max_force)
            for a in np.flatnonzero(over):
                reason[a], outcome[a] = f"still held at the search limit {max_force:g} N", HELD
            active &= ~over
            idx = np.flatnonzero(active)
            if idx.size == 0:
                break
            xn, okn = equilibria(forces, x_ok[idx].copy(), s_try[idx], u[idx], radius)
            for k, a in enumerate(idx):
                if okn[k]:
                    s_ok[a], x_ok[a] = s_try[a], xn[k]
                    paths[a].append(np.r_[s_ok[a], xn[k]])
                else:
                    active[a] = False
                    if not reason[a]:
                        reason[a], outcome[a] = "no equilibrium beyond this load (branch ended)", ENDED
    else:
        ds = np.full(A, max(0.02 * max_force, 4 * tolerance))
        s_fail = np.full(A, np.inf)
        while active.any():
            bracketed = np.isfinite(s_fail)
            s_try = np.where(bracketed, 0.5 * (s_ok + s_fail), np.minimum(s_ok + ds, max_force))
            idx = np.flatnonzero(active)
            xn, okn = equilibria(forces, x_ok[idx].copy(), s_try[idx], u[idx], radius)
            for k, a in enumerate(idx):
                if okn[k]:
                    s_ok[a], x_ok[a] = s_try[a], xn[k]
                    paths[a].append(np.r_[s_ok[a], xn[k]])
                    ds[a] *= 1.5
                    if s_ok[a] >= max_force:
                        active[a] = False
                        reason[a], outcome[a] = f"still held at the search limit {max_force:g} N", HELD
                else:
                    s_fail[a] = s_try[a]
                if np.isfinite(s_fail[a]) and s_fail[a] - s_ok[a] <= tolerance:
                    active[a] = False
                    reason[a], outcome[a] = "no equilibrium beyond this load (branch ended)", ENDED
    return PulloutResult(angles, s_ok, x0, locked, [np.array(p) for p in paths], reason, forces.count, h, outcome)


def pullout_for_problem(problem, angles=None, lock_joints=None, method: str = "bisection") -> PulloutResult:
    """:func:`pullout` of a hand problem: its hand, object (settling from ``object.center_mm``),
    tendon and ``pullout:`` block (angles, lock_joints, max_force_N, tolerance_N).

    ``angles`` [rad] and ``lock_joints`` (1-based) override the block's.
    """
    return pullout(
        problem.hand,
        problem.object_radius if problem.object.is_circle else problem.object,
        problem.tendon,
        problem.object_center,
        problem.angles if angles is None else angles,
        lock_joints=problem.lock_joints if lock_joints is None else lock_joints,
        max_force=problem.max_force,
        tolerance=problem.force_tol,
        method=method,
    )


@dataclass
class PulloutAnalysis:
    """What ``finger-opt pullout`` computes of a hand problem: the pulls from one settled grasp.

    Attributes
    ----------
    frictional : bool
        Incremental loading with Coulomb friction, or the frictionless bisection.
    runs : list
        Frictionless: :class:`PulloutResult` of the free hand, then with ``lock_joints`` locked.
        Frictional: :class:`~.friction.FrictionalPulloutResult` without friction (free, locked),
        then with it (free, locked) unless the friction model is frictionless.
    lock_joints : list of int
    start : ndarray, shape (2,)
        Where the object settled [m].
    friction : FrictionModel or None
        The friction model of the frictional runs.
    field : ForceField or None
        With ``field=True`` (frictional): the hand's frictionless force field over the file's grid,
        which the paths are drawn over.
    """

    frictional: bool
    runs: list
    lock_joints: list
    start: np.ndarray
    friction: object = None
    field: object = None


def pullout_analysis_for_problem(
    problem,
    angles=None,
    lock_joints=None,
    friction: float | None = None,
    frictionless: bool = False,
    increment: float | None = None,
    field: bool = False,
) -> PulloutAnalysis:
    """The pulls of ``finger-opt pullout``: frictional with ``friction`` (μ at every contact and the
    palm) or the problem's ``friction:`` block (unless ``frictionless``), else frictionless.

    ``angles`` [rad], ``lock_joints`` and ``increment`` [N] override the ``pullout:`` block's.
    """
    from .friction import friction_for_problem, frictional_runs_for_problem

    lock = list(problem.lock_joints if lock_joints is None else lock_joints)
    if friction is not None or (problem.friction is not None and not frictionless):
        fm = friction_for_problem(problem, friction)
        grasp, runs = frictional_runs_for_problem(problem, angles, lock, fm, increment)
        ff = None
        if field:
            from .field_analysis import force_field_for_problem

            ff = force_field_for_problem(problem)
        return PulloutAnalysis(True, runs, lock, grasp.position, fm, ff)
    runs = [pullout_for_problem(problem, angles, lock_joints=())]
    if lock:
        runs.append(pullout_for_problem(problem, angles, lock_joints=lock))
    return PulloutAnalysis(False, runs, lock, runs[0].start)
