"""Frictional quasi-static pullout (IJRR 2014 §4.6 and §6, Figs. 16–17), by incremental loading.

What is modelled
----------------
* Every finger of the hand, each with constant tendon tension, torsion
  springs, joint stops, and joints either free or locked by a brake.
* A circular object (the planar section of the test cylinder) free in the
  palm plane: translation ``(x, y)`` **and rotation** ``φ``.  The paper's
  test tube hangs on its pull cable from a low-friction roller inside it, so
  the load passes through the centre and exerts no moment, and the tube can
  turn.  We model it free to rotate with no rolling resistance: the object's
  moment balance then reads ``R Σ f_t = 0`` — the friction forces of all
  contacts must cancel in moment.  ``rotation='fixed'`` instead holds the
  object's orientation (a rig that clamps it; the moment is then taken by the
  rig and friction is limited by the cones alone).
* Coulomb friction at every finger–object contact (coefficient per finger
  and phalanx) and at the palm (its own coefficient): the force on the
  object at a contact is ``λ n + f_t t`` with ``n`` the unit normal from the
  finger into the object, ``t`` = ``n`` turned −90° (world frame),
  ``λ ≥ 0``, ``|f_t| ≤ μ λ``.
* The external force ``s u(θ)``, ``u = (sin θ, cos θ)`` (θ = 0 straight out
  of the palm, positive towards +x) through the object's centre, raised in
  increments ``s_0 = 0 < s_1 < …``.

One increment
-------------
From the previous equilibrium ``z_{k-1}`` (all joint angles, object pose) the
step solves the quasi-static problem with Coulomb's law in incremental form:
the *slip* of contact ``c`` over the step,

    δ_c(z) = [s_f,c(z) − s_f,c(z_{k−1})] − [s_o,c(z) − s_o,c(z_{k−1})],

is the arc length the contact point travelled on the finger's surface minus
the arc length it travelled on the object's (both measured along ``t``).
It is zero exactly when the bodies roll on each other without slipping
(stick), and its gradient at a closed contact is the relative tangential
velocity Jacobian of the two material points (Montana's contact kinematics
in the plane), so the friction force enters the equilibrium through the true
contact Jacobian.  The conditions of the step are

    ∇V(z) − s ∂p/∂z ᵀu − Σ λ_c ∇g_c + Σ ζ_c ∇δ_c − ν = 0     (equilibrium, eq. 25 + object)
    g_c ≥ 0, λ_c ≥ 0, λ_c g_c = 0                         (contact)
    stick: δ_c = 0, |ζ_c| ≤ μ_c λ_c;   slip: ζ_c = μ_c λ_c sign δ_c   (Coulomb)

(``f_t = −ζ`` on the object; ``ν`` the stop and brake torques).  With the
normal forces frozen these are the optimality conditions of the
maximum-dissipation problem (Drumwright 2011; incremental Tresca friction)

    min_z  V(z) − s uᵀp + Σ μ_c λ̄_c |δ_c(z)|   s.t. g(z) ≥ 0, joint limits, locked joints,

solved by IPOPT (through CasADi, exact derivatives; ``|δ|`` split into two
non-negative parts).  Its answer only *guesses* the contact states (separated,
stick, slip with direction) and stops; the exact Coulomb step is then solved
on that active set by Newton's method on the equations above (least-squares
steps, so a wedged grasp whose contact forces are not unique still
converges), and the active set is corrected until every condition holds
(one kind of correction per round; mirror-image contacts together, so a
symmetric grasp stays symmetric).  Where the corrections cycle — stuck
contacts over-determine a locked finger's posture — the forces at the posture
IPOPT reached come from a linear programme (equilibrium linear in the forces,
cones, stop signs, brake limits; scipy's HiGHS).  Normal forces are updated
and the step re-solved (a fixed point on λ̄) where the first guess was
inconsistent.  The previous step's active set is tried first, which is the
common case.

Every accepted step is **checked independently**: eq. 25 for every finger
from Kane's contact Jacobian (:func:`~finger_opt.statics.residual.statics_function`),
the object's force (and, with free rotation, moment) balance, the friction
cones, non-penetration, and stick/slip against the step's slip.  A step that
fails a check is not an answer.  A locked joint whose brake torque exceeds
its ``brake_limit`` releases: the brake slips, the joint is free for the rest
of the path, and the release is recorded; the step is solved again.

When no step from the last equilibrium converges — the increment halved
down to ``tolerance`` — no equilibrium remains within ``trust`` of it, and
the object moves off under the load.  It is followed by minimising movements
(the same dissipative problem with the object confined to ``trust`` of its
last position, the frictional analogue of eq. 33's overdamped motion): if it
comes to rest in the hand again — a *snap* to another equilibrium, recorded —
the pull goes on from there; if it leaves the fingers, that last load is the
pullout force, reported with the reason.  A non-converged step is never
reported as an equilibrium.

Start state
-----------
The paper shakes the object in the grasp before each test so that it starts
from the same equilibrium; we start from the frictionless settled grasp of
:func:`~finger_opt.analyses.pullout.settle` (the fingers' postures by the
field's branch rule) with zero friction forces — the state shaking leaves.
Joints to lock are locked there.

μ = 0
-----
Without friction the step is the frictionless equilibrium of the hand and
object, followed continuously from the previous one; the pullout force equals
:func:`~finger_opt.analyses.pullout.pullout`'s to the tolerance of both
(tested), as long as the grasp is not wedged (there the frictionless method
reports the rigid model's holding capacity, a lower bound).

Limitations (see the README): the dorsal side and the pad end caps are
handled, but the arc-length coordinate wraps once round each capsule at its
dorsal–inboard corner (a contact crossing that corner within a step would be
mis-measured; none does here); friction is rate-independent (no viscosity);
the object's rolling resistance and joint friction are zero; where the
object's rotation is undetermined (no friction in play) it is held at its
last value.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from functools import lru_cache

import casadi as ca
import numpy as np
import pandas as pd

from ..errors import FingerOptError
from ..model.contact import phalanx_gaps
from ..model.design import design_size, design_vector
from ..model.friction import FrictionModel
from ..model.hand import Hand
from ..model.phalanx import unpack
from ..statics.kernels import Packed
from ..statics.potential import potential
from ..statics.residual import statics_function

STATES = ("separated", "stick", "slip")
START_FAILED = "no exact equilibrium at zero load from the settled grasp"
IPOPT_TOL = 1e-10    # the active-set guess; every answer is then solved exactly and checked


# ---------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class FrictionOptions:
    """Tolerances (SI) of the incremental solver.

    Attributes
    ----------
    residual_tol : float
        Largest accepted equilibrium residual: eq. 25 per joint [N·m], object
        force [N] and moment [N·m].
    gap_tol : float
        Largest accepted penetration [m]; a contact with a smaller gap and
        positive force is closed.
    force_tol : float
        Largest accepted cone violation ``|f_t| − μλ``, negative normal force or
        wrong-sign stop torque [N, N·m].
    slip_tol : float
        A contact slipped in a step when ``|δ| > slip_tol`` [m]; a stuck contact has
        ``|δ| ≤ slip_tol``.
    trust : float
        Largest object displacement in one step [m]; an equilibrium further away
        counts as none (the object is pulled out or snaps).
    newton_iterations, active_set_rounds, fixed_point_iterations : int
        Newton steps per active set, active-set corrections, and re-solves with
        updated normal forces.

    IPOPT, which only guesses the active set, runs at ``IPOPT_TOL``.
    """

    residual_tol: float = 1e-9
    gap_tol: float = 1e-10
    force_tol: float = 1e-9
    slip_tol: float = 1e-9
    trust: float = 0.01
    newton_iterations: int = 30
    active_set_rounds: int = 12
    fixed_point_iterations: int = 4


# ---------------------------------------------------------------------------------------------
def _wrap(a):
    return ca.atan2(ca.sin(a), ca.cos(a))


class _System:
    """CasADi model of a hand + free object for one finger structure ``ns`` (phalanges per finger).

    Unknowns ``z = [q_1 (n_1), …, q_F (n_F), x, y, φ]`` (Nz = Σn + 3); contacts ``c = 0..C−1``:
    finger phalanges in order, then the palm (C = Σn + 1).
    Parameters ``P = [design_1, …, design_F, tendon, R, load (2), s_f,prev (C), α_prev (C), φ_prev]``.
    """

    def __init__(self, ns: tuple):
        self.ns = ns
        self.F = len(ns)
        Nq = self.Nq = int(sum(ns))
        Nz = self.Nz = Nq + 3
        C = self.C = Nq + 1
        self.offsets = np.r_[0, np.cumsum(ns)].astype(int)
        z = ca.SX.sym("z", Nz)
        D = [ca.SX.sym(f"design{f}", design_size(n)) for f, n in enumerate(ns)]
        ft, R = ca.SX.sym("tendon"), ca.SX.sym("R")
        load = ca.SX.sym("load", 2)
        sf_prev, al_prev, phi_prev = ca.SX.sym("sf_prev", C), ca.SX.sym("al_prev", C), ca.SX.sym("phi_prev")
        P = ca.vertcat(*D, ft, R, load, sf_prev, al_prev, phi_prev)
        self.P_size = int(P.numel())
        pos, phi = z[Nq:Nq + 2], z[Nq + 2]
        obj = ca.vertcat(pos, R)
        V = 0
        gaps, sfs, als, normals, points, us, vs, phis = [], [], [], [], [], [], [], []
        for f, n in enumerate(ns):
            q = z[self.offsets[f]:self.offsets[f + 1]]
            V = V + potential(q, D[f], ft, n)
            geo = phalanx_gaps(q, D[f], obj, n)
            pd_ = unpack(D[f], n)
            for i in range(n):
                nrm = geo["normal"][:, i]
                t, v, psi = geo["t"][i], geo["v"][i], geo["phi"][i]
                psi_w = ca.if_else(psi < -np.pi / 2, psi + 2 * np.pi, psi)
                dorsal_pad = ca.logic_and(v < 0, ca.logic_and(t > 0, t < 1))
                h = ca.if_else(dorsal_pad, 2 - t, t)
                # arc length along the capsule boundary, in the direction of t = rot(-90°) n
                sfs.append(pd_["mirror"] * (pd_["links"][i] * h + pd_["pad_radius"] * (np.pi / 2 - psi_w)))
                als.append(ca.atan2(-nrm[1], -nrm[0]))
                gaps.append(geo["gap"][i])
                normals.append(nrm)
                points.append(geo["point"][:, i])
            us.append(geo["u"])
            vs.append(geo["v"])
            phis.append(geo["phi"])
        # palm: the half-plane y <= 0, normal +y, tangent +x
        gaps.append(pos[1] - R)
        sfs.append(pos[0])
        als.append(ca.SX(-np.pi / 2))
        normals.append(ca.vertcat(0, 1))
        points.append(ca.vertcat(pos[0], 0))
        gap = ca.vertcat(*gaps)
        s_f = ca.vertcat(*sfs)
        alpha = ca.vertcat(*als)
        delta = (s_f - sf_prev) - R * (_wrap(alpha - al_prev) - (phi - phi_prev))
        Pi = V - ca.dot(load, pos)
        self.geometry = Packed(ca.Function(
            "fr_geometry_" + "_".join(map(str, ns)), [z, P],
            [gap, delta, s_f, alpha, ca.horzcat(*normals), ca.horzcat(*points),
             ca.vertcat(*us), ca.vertcat(*vs), ca.vertcat(*phis)],
            ["z", "P"], ["gap", "delta", "s_f", "alpha", "normal", "point", "u", "v", "phi"]),
            matrices=("normal", "point"))
        # ---- exact step on an active set -------------------------------------------------
        lam, tau, nu = ca.SX.sym("lam", C), ca.SX.sym("tau", C), ca.SX.sym("nu", Nz)
        mu, active, stick, sgn = (ca.SX.sym(k, C) for k in ("mu", "active", "stick", "sgn"))
        bmask, bval = ca.SX.sym("bmask", Nz), ca.SX.sym("bval", Nz)
        zeta = stick * tau + (1 - stick) * active * mu * sgn * lam
        stat = (ca.gradient(Pi, z) - ca.jacobian(gap, z).T @ lam + ca.jacobian(delta, z).T @ zeta - nu)
        e2 = active * gap + (1 - active) * lam
        e3 = stick * delta + (1 - stick) * tau
        e4 = bmask * (z - bval) + (1 - bmask) * nu
        E = ca.vertcat(stat, e2, e3, e4)
        y = ca.vertcat(z, lam, tau, nu)
        self.Ny = int(y.numel())
        self.kkt = Packed(ca.Function(
            "fr_kkt_" + "_".join(map(str, ns)), [y, P, mu, active, stick, sgn, bmask, bval],
            [E, ca.jacobian(E, y)], ["y", "P", "mu", "active", "stick", "sgn", "bmask", "bval"],
            ["E", "J"]), matrices=("J",))
        # ---- maximum-dissipation (Tresca) problem for IPOPT ------------------------------
        pp, mm = ca.SX.sym("pp", C), ca.SX.sym("mm", C)
        w = ca.SX.sym("w", C)
        x = ca.vertcat(z, pp, mm)
        nlp = {"x": x, "p": ca.vertcat(P, w), "f": Pi + ca.dot(w, pp + mm),
               "g": ca.vertcat(gap, delta - pp + mm)}
        self.ipopt = ca.nlpsol("fr_step", "ipopt", nlp, {
            "print_time": False, "ipopt.print_level": 0, "ipopt.sb": "yes",
            "ipopt.tol": IPOPT_TOL, "ipopt.max_iter": 300,
            "ipopt.mu_strategy": "adaptive", "ipopt.bound_relax_factor": 0.0})

    def call(self, packed: Packed, *cols) -> list:
        y = np.asarray(packed.fn(np.concatenate([np.ravel(c) for c in cols])))
        return packed.split(y.reshape(-1, 1))


@lru_cache(maxsize=8)
def _system(ns: tuple) -> _System:
    return _System(ns)


# ---------------------------------------------------------------------------------------------
@dataclass
class StepState:
    """One equilibrium of the path (all SI).

    Attributes
    ----------
    load : float
        External force magnitude s [N].
    z : ndarray, shape (Nz,)
        Joint angles of every finger [rad], then object x, y [m] and rotation φ [rad].
    normal : ndarray, shape (C,)
        Normal force per contact (finger phalanges in order, then the palm) [N].
    tangential : ndarray, shape (C,)
        Friction force on the object along t = n turned −90° [N].
    slip : ndarray, shape (C,)
        Slip δ of the step that reached this state [m] (object relative to finger, along t).
    state : ndarray of int, shape (C,)
        0 separated, 1 stick, 2 slip.
    hold : ndarray, shape (Nz,)
        Holding torque of stops and brakes in eq. 25's sense (positive resisting
        flexion) [N·m]; 0 on free joints and object coordinates.
    bound : ndarray of int, shape (Nz,)
        2 locked, ±1 at the upper/lower stop, 0 free.
    residual : float
        Largest equilibrium residual of the independent check [N or N·m].
    cone : float
        Largest ``|f_t| − μλ`` [N] (≤ force_tol).
    gap : ndarray, shape (C,)
        [m]
    """

    load: float
    z: np.ndarray
    normal: np.ndarray
    tangential: np.ndarray
    slip: np.ndarray
    state: np.ndarray
    hold: np.ndarray
    bound: np.ndarray
    residual: float
    cone: float
    gap: np.ndarray
    # solver internals carried to the next step
    y: np.ndarray = field(repr=False, default=None)
    masks: tuple = field(repr=False, default=None)


@dataclass
class FrictionalPath:
    """The equilibria of one pull, in order of increasing load.

    Attributes
    ----------
    angle : float
        Pull direction [rad].
    steps : list of StepState
    pullout : float
        Largest load with an equilibrium [N].
    reason : str
        Why the path ended.
    releases : list of dict
        Brakes that slipped: ``{'load_N', 'finger', 'joint', 'torque_Nm', 'limit_Nm'}``
        (finger and joint 1-based); the joint is free from that load on.
    solves : dict
        Counts of how steps were solved: ``predictor``, ``ipopt``, ``failed``, ``snap``.
    snaps : list of float
        Loads [N] at which no equilibrium remained near the last one but the object, moving
        on under the load, came to rest again in the hand (the next step is that rest).
    """

    angle: float
    steps: list
    pullout: float
    reason: str
    releases: list
    solves: dict
    snaps: list = field(default_factory=list)

    @property
    def positions(self) -> np.ndarray:
        """Object centre per step [m], shape (K, 2)."""
        return np.array([s.z[-3:-1] for s in self.steps])

    @property
    def loads(self) -> np.ndarray:
        return np.array([s.load for s in self.steps])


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
    seconds : float
    hand : Hand
    radius, tendon : float
        Object radius [m] and tendon tension [N].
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

    def frame(self) -> pd.DataFrame:
        """One row per direction: ``angle_deg, pullout_N, mu, locked, brake_releases, steps, reason``."""
        mu = float(np.max(self.friction.contact_mu())) if len(self.friction.mu) else 0.0
        return pd.DataFrame({
            "angle_deg": np.degrees(self.angles), "pullout_N": self.force, "mu": mu,
            "locked": ",".join(map(str, self.lock_joints)),
            "brake_releases": [len(p.releases) for p in self.paths],
            "steps": [len(p.steps) for p in self.paths], "reason": self.reason})

    def trajectories(self) -> pd.DataFrame:
        """One row per step of every path: load, object pose and every contact's state.

        Columns ``angle_deg, mu, locked, step, load_N, x_mm, y_mm, rotation_deg``; per
        contact ``f{i}p{j}`` (finger i, phalanx j) and ``palm``: ``_state`` (separated,
        stick, slip), ``_normal_N``, ``_tangential_N``, ``_slip_mm``; per joint
        ``q{i}_{j}_deg`` and the stop/brake torque ``hold{i}_{j}_Nm``; ``residual``.
        """
        names = _contact_names(self.hand)
        mu = float(np.max(self.friction.contact_mu()))
        rows = []
        for p in self.paths:
            for k, s in enumerate(p.steps):
                row = {"angle_deg": float(np.degrees(p.angle)), "mu": mu,
                       "locked": ",".join(map(str, self.lock_joints)), "step": k,
                       "load_N": s.load, "x_mm": s.z[-3] * 1e3, "y_mm": s.z[-2] * 1e3,
                       "rotation_deg": float(np.degrees(s.z[-1]))}
                for c, nm in enumerate(names):
                    row[f"{nm}_state"] = STATES[int(s.state[c])]
                    row[f"{nm}_normal_N"] = s.normal[c]
                    row[f"{nm}_tangential_N"] = s.tangential[c]
                    row[f"{nm}_slip_mm"] = s.slip[c] * 1e3
                off = 0
                for f, d in enumerate(self.hand.fingers):
                    for j in range(d.n):
                        row[f"q{f + 1}_{j + 1}_deg"] = float(np.degrees(s.z[off + j]))
                        row[f"hold{f + 1}_{j + 1}_Nm"] = float(s.hold[off + j])
                    off += d.n
                row["residual"] = s.residual
                rows.append(row)
        return pd.DataFrame(rows)


def _contact_names(hand: Hand) -> list[str]:
    return [f"f{f + 1}p{j + 1}" for f, d in enumerate(hand.fingers) for j in range(d.n)] + ["palm"]


# ---------------------------------------------------------------------------------------------
class _Pull:
    """The incremental solver for one hand, object and friction model."""

    def __init__(self, hand: Hand, radius: float, tendon: float, friction: FrictionModel,
                 options: FrictionOptions):
        self.hand, self.R, self.ft, self.fr, self.opt = hand, float(radius), float(tendon), friction, options
        self.ns = tuple(d.n for d in hand.fingers)
        if len(friction.mu) != len(self.ns) or any(m.size != n for m, n in zip(friction.mu, self.ns)):
            raise ValueError("friction.mu needs one coefficient per phalanx of every finger")
        self.sys = _system(self.ns)
        self.D = np.concatenate([design_vector(d) for d in hand.fingers])
        self.mu = friction.contact_mu()
        S = self.sys
        self.lo = np.r_[np.concatenate([d.lower for d in hand.fingers]), -np.inf, -np.inf, -np.inf]
        self.hi = np.r_[np.concatenate([d.upper for d in hand.fingers]), np.inf, np.inf, np.inf]
        self.limit = np.r_[np.concatenate([np.full(d.n, np.inf) if d.brake_limit is None
                                           else np.asarray(d.brake_limit, float)
                                           for d in hand.fingers]), np.inf, np.inf, np.inf]
        self.fix_phi = friction.rotation == "fixed" or friction.frictionless
        self.finger_of = np.concatenate([np.full(n, f) for f, n in enumerate(self.ns)])
        self.n_solves = {"predictor": 0, "ipopt": 0, "failed": 0, "snap": 0}
        self.Nz, self.C = S.Nz, S.C

    # -- parameter vector and geometry ---------------------------------------------------------
    def params(self, load_vec, ref):
        """Parameter vector P: designs, tendon [N], R [m], load (2,) [N], reference ``ref``."""
        sf_prev, al_prev, phi_prev = ref
        return np.r_[self.D, self.ft, self.R, load_vec, sf_prev, al_prev, phi_prev]

    def geometry(self, z, ref=None):
        """Per contact (C,): gap [m], slip δ since ``ref`` [m], arc coordinates s_f [m] and α [rad];
        normal and point (2, C); per phalanx u, v [m], phi [rad] (Σn,) at ``z`` (Nz,)."""
        if ref is None:
            ref = (np.zeros(self.C), np.zeros(self.C), 0.0)
        out = self.sys.call(self.sys.geometry, z, self.params(np.zeros(2), ref))
        gap, delta, s_f, alpha, normal, point, u, v, phi = out
        return {"gap": gap.ravel(), "delta": delta.ravel(), "s_f": s_f.ravel(), "alpha": alpha.ravel(),
                "normal": normal[0], "point": point[0], "u": u.ravel(), "v": v.ravel(), "phi": phi.ravel()}

    def reference(self, z):
        """``(s_f (C,), α (C,), φ)`` at ``z``: where the slip of the next step is measured from."""
        g = self.geometry(z)
        return (g["s_f"], g["alpha"], float(z[-1]))

    # -- the exact step on an active set ---------------------------------------------------------
    def newton(self, y0, P, masks):
        """Newton (least-squares steps) on the step's equations for the active set ``masks``.

        ``y = [z (Nz), λ (C), τ (C), ν (Nz)]``; ``masks = (active, stick, sign, bound, bound value)``.
        Returns ``(y, converged)``: converged when max |E| ≤ 1e-13, or at the floor of a
        wedged grasp's least-squares solution if that is ≤ 0.1 ``residual_tol``.
        """
        active, stick, sgn, bmask, bval = masks
        y = y0.copy()
        accept = 0.1 * self.opt.residual_tol
        last = np.inf
        for _ in range(self.opt.newton_iterations):
            E, J = self.sys.call(self.sys.kkt, y, P, self.mu, active, stick, sgn, bmask, bval)
            E, J = E.ravel(), J[0]
            if not np.all(np.isfinite(E)) or not np.all(np.isfinite(J)):
                return y, False
            res = float(np.max(np.abs(E)))
            if res <= 1e-13:
                return y, True
            if res > 0.5 * last:
                # no longer converging quadratically: the least-squares floor of a wedged
                # grasp (accepted if the check will accept it), or no solution on this set
                if res <= accept:
                    return y, True
                if res > 1e3 * last:
                    return y, False
            last = res
            dy = np.linalg.lstsq(J, -E, rcond=1e-13)[0]
            # damp huge object/joint steps (Newton from a poor guess)
            zstep = np.max(np.abs(dy[:self.Nz]))
            if zstep > 0.2:
                dy *= 0.2 / zstep
            y = y + dy
        # a wedged grasp (more stuck contacts than freedoms) is solved in the least-squares sense:
        # accept what the independent check will accept
        E, _ = self.sys.call(self.sys.kkt, y, P, self.mu, active, stick, sgn, bmask, bval)
        return y, bool(np.max(np.abs(E)) <= 0.1 * self.opt.residual_tol)

    def unpack_y(self, y):
        """``z (Nz), λ (C), τ (C), ν (Nz)`` of a step vector."""
        Nz, C = self.Nz, self.C
        return y[:Nz], y[Nz:Nz + C], y[Nz + C:Nz + 2 * C], y[Nz + 2 * C:]

    def zeta(self, y, masks):
        """ζ (C,) [N]: τ where stuck, μλ·sign where slipping, 0 where open (f_t = −ζ)."""
        active, stick, sgn = masks[:3]
        _, lam, tau, _ = self.unpack_y(y)
        return np.where(stick > 0.5, tau, np.where(active > 0.5, self.mu * sgn * lam, 0.0))

    def consistent(self, y, P, masks, ref, locked):
        """Check the solved step; return (ok, new_masks_or_None)."""
        o = self.opt
        active, stick, sgn, bmask, bval = (m.copy() for m in masks)
        z, lam, tau, nu = self.unpack_y(y)
        g = self.geometry(z, ref)
        gap, delta = g["gap"], g["delta"]
        change = False
        act = active > 0.5
        stk = stick > 0.5
        # one kind of change per round, in this order (several at once can cycle)
        neg = act & (lam < -o.force_tol)
        pen = ~act & (gap < -o.gap_tol)
        over = act & stk & (np.abs(tau) > self.mu * np.maximum(lam, 0) + o.force_tol)
        back = act & ~stk & (self.mu > 0) & (sgn * delta < -o.slip_tol)
        if neg.any():
            # the most negative first; ties (mirror-image contacts of a symmetric grasp) together,
            # or the release would break the symmetry
            low = lam[neg].min()
            k = neg & (lam <= low + 1e-6 * abs(low) + 1e-12)
            active[k] = stick[k] = 0.0
            change = True
        elif pen.any():
            # with the contacts that penetrate about as deeply (mirror images)
            pen = ~act & (gap <= 0.5 * gap[pen].min())
            active[pen] = 1.0
            stick[pen] = (self.mu[pen] > 0).astype(float)
            change = True
        elif over.any():
            stick[over] = 0.0
            sgn[over] = np.sign(tau[over])
            change = True
        elif back.any():
            stick[back] = 1.0
            change = True
        # joint stops (locked joints and the object's fixed rotation stay)
        stops = (bmask > 0.5) & ~locked
        wrong = stops & (((np.abs(bval - self.lo) <= 1e-12) & (nu < -o.force_tol)) |
                         ((np.abs(bval - self.hi) <= 1e-12) & (nu > o.force_tol)))
        free = bmask < 0.5
        below, above = free & (z < self.lo - 1e-12), free & (z > self.hi + 1e-12)
        if change:
            pass
        elif wrong.any():
            bmask[wrong] = 0.0
            change = True
        elif below.any() or above.any():
            bmask[below | above] = 1.0
            bval = np.where(below, self.lo, np.where(above, self.hi, bval))
            change = True
        if change:
            return False, (active, stick, sgn, bmask, bval)
        return True, None

    def verify(self, y, P, masks, ref, load_vec):
        """Independent check: eq. 25 per finger, object balance, cones. Returns (residual, cone, state)."""
        active, stick = masks[0] > 0.5, masks[1] > 0.5
        z, lam, _, nu = self.unpack_y(y)
        g = self.geometry(z, ref)
        zeta = self.zeta(y, masks)
        ftan = -zeta                      # friction force on the object along t
        lam_c = np.where(active, lam, 0.0)
        res = 0.0
        for f, (d, n) in enumerate(zip(self.hand.fingers, self.ns)):
            a, b = self.sys.offsets[f], self.sys.offsets[f + 1]
            q = z[a:b]
            fc = np.zeros(2 * n)
            fc[0::2] = lam_c[a:b]
            fc[1::2] = d.mirror * ftan[a:b]      # the contact frame's tangent is mirror·t
            hold = -nu[a:b]
            r = np.asarray(statics_function(n)(q, design_vector(d), g["u"][a:b], g["v"][a:b],
                                               g["phi"][a:b], fc, self.ft, hold, np.zeros(n))).ravel()
            res = max(res, float(np.max(np.abs(r))))
        n_ = g["normal"]
        t_ = np.stack([n_[1], -n_[0]])
        force = n_ @ lam_c + t_ @ ftan + load_vec
        res = max(res, float(np.max(np.abs(force))))
        if not self.fix_phi:
            res = max(res, abs(float(self.R * np.sum(ftan))))
        cone = float(np.max(np.abs(ftan) - self.mu * lam_c))
        state = np.where(~active, 0, np.where(stick, 1, 2))
        # a slipping contact that did not move is at the limit of sticking: call it stuck
        state = np.where((state == 2) & (np.abs(g["delta"]) <= self.opt.slip_tol), 1, state)
        return res, cone, state, g, lam_c, ftan

    def accept(self, y, P, masks, ref, load_vec, s, z_prev):
        """The checked StepState of a consistent solution, or ``(None, why)``: the check failed,
        the object moved more than ``trust`` from ``z_prev``, or no finger touches it."""
        o = self.opt
        res, cone, state, g, lam_c, ftan = self.verify(y, P, masks, ref, load_vec)
        z = y[:self.Nz]
        ok = (res <= o.residual_tol and cone <= o.force_tol and g["gap"].min() >= -o.gap_tol
              and lam_c.min() >= -o.force_tol)
        if not ok:
            return None, "check"
        if np.max(np.abs(z[-3:-1] - z_prev[-3:-1])) > o.trust:
            return None, "jump"
        if not (lam_c[:-1] > o.force_tol).any():
            return None, "lost"
        nu = y[self.Nz + 2 * self.C:]
        bmask, bval = masks[3], masks[4]
        bound = np.where(bmask > 0.5, np.where(np.abs(bval - self.hi) <= 1e-12, 1,
                                               np.where(np.abs(bval - self.lo) <= 1e-12, -1, 2)), 0)
        st = StepState(load=float(s), z=z.copy(), normal=lam_c, tangential=ftan, slip=g["delta"],
                       state=state, hold=np.where(bmask > 0.5, -nu, 0.0), bound=bound,
                       residual=res, cone=cone, gap=g["gap"], y=y.copy(),
                       masks=tuple(m.copy() for m in masks))
        return st, ""

    def solve_active(self, y0, P, masks, ref, locked, load_vec, s, z_prev):
        """Newton on ``masks`` from ``y0``, then corrections of the active set (at most
        ``active_set_rounds``, stopping when they cycle).  Returns a checked StepState or None."""
        """Newton + active-set corrections from ``masks``; returns a StepState or None."""
        seen = set()
        for _ in range(self.opt.active_set_rounds):
            key = b"".join(np.asarray(m, float).tobytes() for m in masks[:4])
            if key in seen:
                return None          # the corrections cycle: no consistent active set here
            seen.add(key)
            y, conv = self.newton(y0, P, masks)
            if not conv:
                return None
            ok, new = self.consistent(y, P, masks, ref, locked)
            if ok:
                st, _why = self.accept(y, P, masks, ref, load_vec, s, z_prev)
                return st
            # restart the new active set from this solution, new multipliers from zero
            active, stick = new[0], new[1]
            z, lam, tau, nu = self.unpack_y(y)
            y0 = np.r_[z, np.where(active > 0.5, np.maximum(lam, 0), 0.0),
                       np.where(stick > 0.5, tau, 0.0), np.where(new[3] > 0.5, nu, 0.0)]
            masks = new
        return None

    def lp_forces(self, z, P, masks, ref, locked, load_vec, s, z_prev):
        """Contact forces at the fixed posture ``z`` by a linear programme (wedged grasps).

        Where stuck contacts over-determine the posture (a locked finger pressed
        into the object by a stuck contact) the forces are not unique and Newton's
        active-set corrections can cycle.  At the posture the solver reached, the
        equilibrium is linear in the forces: find normal forces λ ≥ 0 on the
        closed contacts, friction ζ in the cones (|ζ| ≤ μλ where stuck, ζ = μλ sign δ
        where slipping), stop torques of the right sign and brake torques within
        their limits (scipy's HiGHS, least total normal force), then remove the LP's
        round-off by a least-squares correction.  Returns a checked StepState or None.
        """
        from scipy.optimize import linprog

        active, stick, sgn, bmask, bval = masks
        Nz, C = self.Nz, self.C
        ones = np.ones(C)
        E, J = self.sys.call(self.sys.kkt, np.r_[z, np.zeros(2 * C + Nz)], P, self.mu, ones, ones,
                             np.zeros(C), np.zeros(Nz), np.zeros(Nz))
        gradPi = E.ravel()[:Nz]
        J = J[0]
        Jg_T = -J[:Nz, Nz:Nz + C]          # columns: ∇g_c
        Jd_T = J[:Nz, Nz + C:Nz + 2 * C]   # columns: ∇δ_c
        A_c = np.flatnonzero(active > 0.5)
        B = np.flatnonzero(bmask > 0.5)
        nA, nB = A_c.size, B.size
        if nA == 0:
            return None
        # unknowns [λ_A, ζ_A, ν_B]; gradΠ − Σ λ ∇g + Σ ζ ∇δ − ν = 0
        A_eq = np.hstack([-Jg_T[:, A_c], Jd_T[:, A_c], -np.eye(Nz)[:, B]])
        b_eq = -gradPi
        A_ub, b_ub = [], []
        for k, c in enumerate(A_c):
            if stick[c] > 0.5:
                for sign in (1.0, -1.0):
                    row = np.zeros(2 * nA + nB)
                    row[nA + k], row[k] = sign, -self.mu[c]
                    A_ub.append(row)
                    b_ub.append(0.0)
            else:
                row = np.zeros(2 * nA + nB)
                row[nA + k], row[k] = 1.0, -self.mu[c] * sgn[c]
                A_eq = np.vstack([A_eq, row])
                b_eq = np.r_[b_eq, 0.0]
        def solve(brake_bounds: bool):
            bounds = [(0, None)] * nA + [(None, None)] * nA
            for j in B:
                if locked[j]:
                    lim = self.limit[j]
                    bounds.append((-lim, lim) if brake_bounds and np.isfinite(lim) else (None, None))
                elif abs(bval[j] - self.lo[j]) <= 1e-12:
                    bounds.append((0, None))
                elif abs(bval[j] - self.hi[j]) <= 1e-12:
                    bounds.append((None, 0))
                else:
                    bounds.append((None, None))
            cost = np.r_[np.ones(nA), np.zeros(nA + nB)]
            return linprog(cost, A_ub=np.array(A_ub) if A_ub else None, b_ub=np.array(b_ub) if b_ub else None,
                           A_eq=A_eq, b_eq=b_eq, bounds=bounds, method="highs",
                           options={"primal_feasibility_tolerance": 1e-10, "dual_feasibility_tolerance": 1e-10})

        # forces the brakes can hold if there are any; else any forces, and the brake that
        # cannot hold is released by the caller (it slips)
        res = solve(True)
        if res.status != 0 and np.isfinite(self.limit[B]).any():
            res = solve(False)
        if res.status != 0:
            return None
        m = res.x + np.linalg.lstsq(A_eq, b_eq - A_eq @ res.x, rcond=None)[0]
        lam, tau, nu = np.zeros(C), np.zeros(C), np.zeros(Nz)
        lam[A_c], nu[B] = m[:nA], m[2 * nA:]
        tau[A_c] = np.where(stick[A_c] > 0.5, m[nA:2 * nA], 0.0)
        y = np.r_[z, lam, tau, nu]
        st, _why = self.accept(y, P, masks, ref, load_vec, s, z_prev)
        return st

    def settle(self, z, lam, zeta, nu, P, ref, locked, lockval, load_vec, s, z_prev):
        """The exact Coulomb equilibrium suggested by a maximum-dissipation solution
        ``(z, lam, zeta, nu)``: contact states from it, then Newton on that active set, or
        the HiGHS force problem where stuck contacts wedge a locked finger.  StepState or None."""
        delta = self.geometry(z, ref)["delta"]
        m = self.masks_from(z, lam, zeta, delta, nu, locked, lockval)
        y0 = np.r_[z, np.where(m[0] > 0.5, lam, 0.0), np.where(m[1] > 0.5, zeta, 0.0),
                   np.where(m[3] > 0.5, nu, 0.0)]
        st = self.solve_active(y0, P, m, ref, locked, load_vec, s, z_prev)
        if st is None:
            st = self.lp_forces(z, P, m, ref, locked, load_vec, s, z_prev)
        return st

    def masks_from(self, z, lam, zeta, delta, nu, locked, lockval):
        """Active set guessed from IPOPT's answer: closed contacts (no gap, a force), slipping
        ones (moved, friction at its bound) with their direction, joints at stops, locked joints."""
        o = self.opt
        # interior-point multipliers of open contacts are small but not zero: closed = no gap and a force
        gap = self.geometry(z)["gap"]
        active = ((gap < 1e-8) & (lam > 1e-8)).astype(float)
        slipping = (np.abs(delta) > 1e-8) & (np.abs(zeta) >= self.mu * lam * (1 - 1e-6) - 1e-12)
        stick = (active > 0.5) & (self.mu > 0) & ~slipping
        sgn = np.where(np.abs(delta) > 1e-8, np.sign(delta), np.sign(zeta))
        at_lo = (z - self.lo <= 1e-9) & (nu > o.force_tol)
        at_hi = (self.hi - z <= 1e-9) & (nu < -o.force_tol)
        bmask = locked | at_lo | at_hi
        bval = np.where(locked, lockval, np.where(at_lo, self.lo, np.where(at_hi, self.hi, 0.0)))
        if self.fix_phi:
            bmask[-1] = True
            bval[-1] = z[-1]
        return (active, stick.astype(float), sgn, bmask.astype(float), bval)

    def ipopt(self, prev: StepState, P, w, locked, lockval):
        """The maximum-dissipation step from ``prev`` with friction bounds ``w = μλ̄`` (C,) [N],
        the object within ``trust`` of its last position.  Returns ``z, λ, ζ, ν``."""
        S = self.sys
        z0 = prev.z
        lbx = self.lo.copy()
        ubx = self.hi.copy()
        lbx[locked] = ubx[locked] = lockval[locked]
        lbx[-3:-1] = z0[-3:-1] - self.opt.trust
        ubx[-3:-1] = z0[-3:-1] + self.opt.trust
        if self.fix_phi:
            lbx[-1] = ubx[-1] = z0[-1]
        else:
            lbx[-1], ubx[-1] = z0[-1] - 2 * np.pi, z0[-1] + 2 * np.pi
        C = self.C
        x0 = np.r_[np.clip(z0, lbx, ubx), np.full(2 * C, 1e-7)]
        lbx = np.r_[lbx, np.zeros(2 * C)]
        ubx = np.r_[ubx, np.full(2 * C, 0.05)]
        sol = S.ipopt(x0=x0, p=np.r_[P, w], lbx=lbx, ubx=ubx,
                      lbg=np.r_[np.zeros(C), np.zeros(C)], ubg=np.r_[np.full(C, np.inf), np.zeros(C)])
        self.n_solves["ipopt"] += 1
        x = np.asarray(sol["x"]).ravel()
        lg = np.asarray(sol["lam_g"]).ravel()
        lx = np.asarray(sol["lam_x"]).ravel()
        return x[:self.Nz], -lg[:C], lg[C:], -lx[:self.Nz]

    def step(self, prev: StepState, s, u, locked, lockval):
        """The equilibrium at load ``s`` [N] along ``u`` (2,) from ``prev``; StepState or None.

        ``locked`` (Nz,) bool and ``lockval`` (Nz,) [rad]: joints held by brakes."""
        ref = self.reference(prev.z)
        load_vec = s * u
        P = self.params(load_vec, ref)
        # 1. predictor: the previous active set
        masks = [m.copy() for m in prev.masks]
        masks[3] = np.where(locked, 1.0, masks[3])
        masks[4] = np.where(locked, lockval, masks[4])
        released = (prev.bound == 2) & ~locked
        masks[3] = np.where(released, 0.0, masks[3])
        masks = tuple(masks)
        st = self.solve_active(prev.y, P, masks, ref, locked, load_vec, s, prev.z)
        if st is not None:
            self.n_solves["predictor"] += 1
            return st
        # 2. maximum-dissipation guess with the previous normal forces, then a fixed point on them
        lam_bar = np.maximum(prev.normal, 0.0)
        for _ in range(self.opt.fixed_point_iterations):
            z, lam, zeta, nu = self.ipopt(prev, P, self.mu * lam_bar, locked, lockval)
            if np.max(np.abs(z[-3:-1] - prev.z[-3:-1])) >= self.opt.trust * (1 - 1e-6):
                break             # the minimum lies beyond the trust box: no equilibrium near
            st = self.settle(z, lam, zeta, nu, P, ref, locked, lockval, load_vec, s, prev.z)
            if st is not None:
                return st
            if np.max(np.abs(lam - lam_bar)) <= 1e-9 * max(1.0, lam.max()):
                break
            lam_bar = np.maximum(lam, 0.0)
        self.n_solves["failed"] += 1
        return None

    def snap(self, prev: StepState, s, u, locked, lockval, max_moves: int = 40):
        """Follow the object where no equilibrium is near: minimising movements under load ``s``.

        Each move minimises the incremental energy with dissipation (the IPOPT problem of
        :meth:`step`, normal forces of the last move) with the object confined to ``trust`` of
        the last position — a discrete overdamped motion, as eq. 33 is for the frictionless
        hand.  After each move the exact Coulomb equilibrium is sought from it; the first that
        is found and passes the checks ends the snap.  A move after which no finger touches
        the object, or ``max_moves`` moves, ends the path.

        Returns (StepState or None, why).
        """
        load_vec = s * u
        cur = prev
        lam_bar = np.maximum(prev.normal, 0.0)
        for _ in range(max_moves):
            ref = self.reference(cur.z)
            P = self.params(load_vec, ref)
            z, lam, zeta, nu = self.ipopt(cur, P, self.mu * lam_bar, locked, lockval)
            if not (lam[:-1] > self.opt.force_tol).any():
                return None, "the object leaves the fingers"
            # the equilibrium is sought relative to the state before this move
            st = self.settle(z, lam, zeta, nu, P, ref, locked, lockval, load_vec, s, cur.z)
            if st is not None:
                self.n_solves["snap"] += 1
                return st, ""
            lam_bar = np.maximum(lam, 0.0)
            cur = StepState(s, z, lam_bar, np.zeros(self.C), np.zeros(self.C), np.zeros(self.C, int),
                            np.zeros(self.Nz), np.zeros(self.Nz, int), np.nan, np.nan,
                            np.zeros(self.C), None, None)
        return None, f"the object still moves after {max_moves} moves of up to {self.opt.trust * 1e3:g} mm"

    # -- the start and the pull --------------------------------------------------------------------
    def start(self, x0, q_fingers, locked, lockval):
        """The exact equilibrium at zero load from the settled frictionless grasp.

        ``x0`` (2,) [m] and each finger's posture (n_i,) [rad]; StepState or None."""
        z0 = np.r_[np.concatenate(q_fingers), x0, 0.0]
        ref = self.reference(z0)
        g = self.geometry(z0, ref)
        active = (g["gap"] <= 1e-7).astype(float)
        stick = active * (self.mu > 0)
        bmask = locked | (np.abs(z0 - self.lo) <= 1e-9) | (np.abs(z0 - self.hi) <= 1e-9)
        bval = np.where(locked, lockval, z0)
        if self.fix_phi:
            bmask[-1] = True
        masks = (active, stick.astype(float), np.zeros(self.C), bmask.astype(float), bval)
        y0 = np.r_[z0, np.zeros(self.C), np.zeros(self.C), np.zeros(self.Nz)]
        P = self.params(np.zeros(2), ref)
        st = self.solve_active(y0, P, masks, ref, locked, np.zeros(2), 0.0, z0)
        if st is None:
            # the settled state's active set was off (a contact at the tolerance): let IPOPT guess it
            dummy = StepState(0.0, z0, np.zeros(self.C), np.zeros(self.C), np.zeros(self.C),
                              np.zeros(self.C, int), np.zeros(self.Nz), np.zeros(self.Nz, int),
                              0.0, 0.0, g["gap"], y0, masks)
            st = self.step(dummy, 0.0, np.zeros(2), locked, lockval)
        return st

    def pull(self, st0: StepState, angle, locked, lockval, max_force, increment, tolerance,
             stop_at=None) -> FrictionalPath:
        """Raise the load along ``angle`` [rad] from ``st0`` in steps of ``increment`` [N] (halved
        on failure down to ``tolerance``), releasing brakes that slip and following snaps."""
        u = np.array([np.sin(angle), np.cos(angle)])
        steps = [st0]
        locked = locked.copy()
        releases = []
        snaps = []
        s, ds = 0.0, increment
        reason = ""
        while True:
            if s >= max_force - 1e-12:
                reason = f"still held at the search limit {max_force:g} N"
                break
            s_try = min(s + ds, max_force)
            st = self.step(steps[-1], s_try, u, locked, lockval)
            if st is not None:
                slipped = np.flatnonzero(locked & (np.abs(st.hold) > self.limit + self.opt.force_tol))
                if slipped.size:
                    for j in slipped:
                        f = int(self.finger_of[j])
                        releases.append({"load_N": float(s_try), "finger": f + 1,
                                         "joint": int(j - self.sys.offsets[f] + 1),
                                         "torque_Nm": float(st.hold[j]), "limit_Nm": float(self.limit[j])})
                    locked[slipped] = False
                    continue          # the same load again with the brake slipping (joint free)
                steps.append(st)
                s = s_try
                ds = min(increment, 2 * ds)
                if stop_at is not None and s >= stop_at:
                    reason = "stopped"
                    break
            else:
                ds *= 0.5
                if ds < tolerance:
                    # no equilibrium near the last one: the object moves off; follow it to rest if it
                    # comes to rest in the hand (a snap), else it is pulled out
                    st, why = self.snap(steps[-1], s_try, u, locked, lockval)
                    if st is None:
                        reason = f"no equilibrium beyond this load ({why})"
                        break
                    snaps.append(float(s_try))
                    steps.append(st)
                    s, ds = s_try, increment
        solves = dict(self.n_solves)
        return FrictionalPath(float(angle), steps, float(s), reason, releases, solves, snaps)


def frictional_pullout(hand: Hand, radius: float, tendon: float, start, angles,
                       friction: FrictionModel | float = 0.5, lock_joints=(), max_force: float = 100.0,
                       increment: float = 0.1, tolerance: float = 0.01,
                       options: FrictionOptions | None = None, progress: bool | None = None,
                       settled=None, start_outcome: str = "given") -> FrictionalPulloutResult:
    """Pullout force and path along each direction, with Coulomb friction, by incremental loading.

    Parameters
    ----------
    hand : Hand
    radius : float
        Object radius [m].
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
    settled : tuple (x0 (2,), q per finger), optional
        Skip settling: start from this frictionless grasp (x0 [m], q [rad]).
    start_outcome : str
        How ``settled`` was reached (for the report).

    Returns
    -------
    FrictionalPulloutResult
    """
    from .field import hand_forces
    from .pullout import settle

    t0 = time.perf_counter()
    opt = options or FrictionOptions()
    fr = friction if isinstance(friction, FrictionModel) else FrictionModel.uniform(hand, float(friction))
    angles = np.atleast_1d(np.asarray(angles, float))
    A = angles.size
    if settled is None:
        x0, outcome = settle(hand, radius, tendon, start)
        hf = hand_forces(hand, x0[None], radius, tendon)
        qs = [b.q[0] for b in hf.batches]
        held = bool(hf.ok[0]) and bool(hf.contacts[:, 0].sum() > 0)
    else:
        x0, qs = np.asarray(settled[0], float), [np.asarray(q, float) for q in settled[1]]
        outcome, held = start_outcome, True
    locked_angles = [np.asarray(lk, float).copy() for lk in hand.locked]
    if held:
        for f, q in enumerate(qs):
            for j in lock_joints:
                if j - 1 < q.size:
                    locked_angles[f][j - 1] = q[j - 1]
    h = hand.with_locked(locked_angles)
    if not held or any(not np.all(np.isfinite(q)) for q in qs):
        why = f"the object did not settle in a grasp (settling: {outcome})"
        return FrictionalPulloutResult(angles, np.zeros(A), x0, [], fr, tuple(lock_joints), locked_angles,
                                       [why] * A, time.perf_counter() - t0, h, float(radius), float(tendon))
    solver = _Pull(h, radius, tendon, fr, opt)
    lockval = np.r_[np.concatenate([np.nan_to_num(lk) for lk in locked_angles]), 0, 0, 0]
    locked = np.r_[np.concatenate([np.isfinite(lk) for lk in locked_angles]), False, False, False]
    st0 = solver.start(x0, qs, locked, lockval)
    if st0 is None:
        why = START_FAILED
        return FrictionalPulloutResult(angles, np.zeros(A), x0, [], fr, tuple(lock_joints), locked_angles,
                                       [why] * A, time.perf_counter() - t0, h, float(radius), float(tendon))
    bar = None
    if progress or progress is None:
        from tqdm import tqdm
        bar = tqdm(total=A, unit="angle", desc="frictional pullout", leave=False,
                   disable=None if progress is None else not progress)
    paths = []
    try:
        for a in range(A):
            paths.append(solver.pull(st0, angles[a], locked, lockval, max_force, increment, tolerance))
            if bar is not None:
                bar.update(1)
    finally:
        if bar is not None:
            bar.close()
    return FrictionalPulloutResult(angles, np.array([p.pullout for p in paths]), x0, paths, fr,
                                   tuple(lock_joints), locked_angles, [p.reason for p in paths],
                                   time.perf_counter() - t0, h, float(radius), float(tendon))


class FrictionalPulloutError(FingerOptError):
    """The frictional pullout could not be computed (no exact equilibrium at the start)."""


def frictional_pullout_problem(problem, angles=None, friction=None, lock_joints=None,
                               progress: bool | None = False) -> FrictionalPulloutResult:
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
    """
    fr = friction if friction is not None else problem.friction
    if fr is None:
        raise ValueError("the problem has no friction: block; pass friction=")
    return frictional_pullout(problem.hand, problem.object_radius, problem.tendon, problem.object_center,
                              problem.angles if angles is None else angles, friction=fr,
                              lock_joints=problem.lock_joints if lock_joints is None else lock_joints,
                              max_force=problem.max_force, increment=problem.increment,
                              tolerance=problem.force_tol, progress=progress)


def frictional_pullout_metric(problem, angles_deg=None, mu: float | None = None, lock_joints=None,
                              reduce: str = "min") -> float:
    """A scalar frictional pullout force for sweeps and searches [N].

    Parameters
    ----------
    problem : HandProblem
        As :func:`frictional_pullout_problem` (its ``friction:`` block unless ``mu`` is given).
    angles_deg : sequence of float, optional
        Pull directions [deg] (default: the problem's ``pullout.angles_deg``).
    mu : float, optional
        One friction coefficient for every contact and the palm (object rotation as the
        problem's ``friction:`` block, else free).
    lock_joints : sequence of int, optional
        Default: the problem's ``pullout.lock_joints``.
    reduce : {'min', 'mean'}
        The worst direction (default) or the mean over the directions.

    Returns
    -------
    float
        Pullout force [N], capped at ``pullout.max_force_N``; 0.0 where the object does
        not settle in a grasp (nothing holds it).

    Raises
    ------
    FrictionalPulloutError
        Where the settled grasp has no exact equilibrium to start from (a solver failure,
        never reported as a force).
    """
    if reduce not in ("min", "mean"):
        raise ValueError(f"reduce must be 'min' or 'mean', not {reduce!r}")
    fr = None
    if mu is not None:
        rot = problem.friction.rotation if problem.friction is not None else "free"
        fr = FrictionModel.uniform(problem.hand, float(mu), rotation=rot)
    angles = None if angles_deg is None else np.radians(np.asarray(angles_deg, float))
    r = frictional_pullout_problem(problem, angles, fr, lock_joints)
    if any(why.startswith(START_FAILED) for why in r.reason):
        raise FrictionalPulloutError(r.reason[0])
    return float(np.min(r.force) if reduce == "min" else np.mean(r.force))
