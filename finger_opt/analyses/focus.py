"""Grasp-force-focus constraint sets for three-contact planar grasps (Zayas 1992, ch. III–V).

Conventions (the thesis's, body frame B of the object section, x right, y up)
----------------------------------------------------------------------------
* Contact j sits at ``p_j = r_c (−sin ψ_j, cos ψ_j)``: ψ is measured from +y,
  counter-clockwise.  Its frame: tangent ``x_C = (−cos ψ, −sin ψ)``, inward
  normal ``z_C = (sin ψ, −cos ψ)``; the force the finger applies to the object
  is ``f_j = X_j x_C + Z_j z_C``, so ``Z_j > 0`` pushes.
* ``M_Bz`` is the external moment on the object about +z, positive
  counter-clockwise; the fingers' balancing tangential forces satisfy
  ``r_c Σ X_jE = −M_Bz`` (eq. 3.5).
* ``m_g`` is the sum of the three internal force magnitudes (eq. 3.8).

Forces (eqs. 3.5–3.11)
----------------------
The particular solution balances the moment with tangential forces only
(a 3 × 3 solve).  The homogeneous solution is the internal force system whose
lines of action pass through the focus ``g`` — for each contact
``(x_g sin ψ − y_g cos ψ + r_c) X + (x_g cos ψ + y_g sin ψ) Z = 0`` (the printed
eq. 3.9 drops ``+ r_c``; the program has it) — with zero resultant force and
moment: a 6 × 6 system of rank 5 whose null vector is computed, at every focus
at once, as the generalised cross product (signed 5 × 5 minors) of the five
rows the thesis's program keeps.  It is scaled so the magnitudes sum to
``m_g`` with ``Z_2 > 0`` (the program's sign; inside the contact triangle all
three normals then push).  Per contact: code 3 separating (``Z ≤ 0``), 2
slipping (``|X| ≥ μ Z``), 1 stable; the focus's code is ``100 c0 + 10 c1 + c2``
and the *stable region* is code 111.

Joint torques
-------------
Each contact is made by a finger; for a rotation sample φ_b of the object the
finger's posture follows from inverse kinematics, and its joint torques are
``τ = Jᵀ f`` — linear in ``(X, Z)``, so for a rotation sample each finger
contributes a fixed 4 × 2 map applied to every focus at once.  The
*safe-and-stable* (SAS) region is stable with every |τ| within its limit; the
*net* SAS region is the intersection over the rotation samples.

c_map = M_Bz / (m_g r_c) fixes the force pattern up to scale, so the code map
in units of r_c depends only on ψ, μ and c_map, and at fixed c_map all torques
scale with m_g.  Hence the robust maximum moment over an error disk E is exact
without a search:  ``m_g,max = min_{g∈E, φ, joint} τ_max / |τ̂(g, φ)|`` with τ̂
the torques at m_g = 1, and ``M_max = c_map r_c m_g,max``.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass, field

import numpy as np


def particular_forces(psi, moment: float, radius: float) -> np.ndarray:
    """Tangential forces X_jE (3,) [N] balancing ``moment`` [N·m] (eqs. 3.5–3.7)."""
    psi = np.asarray(psi, float)
    A = np.array([np.cos(psi), np.sin(psi), np.full(3, -radius)])
    return np.linalg.solve(A, np.array([0.0, 0.0, moment]))


def internal_forces(psi, xg, yg, grasp_force: float, radius: float):
    """Internal forces through the focus (x_g, y_g) [m], magnitudes summing to ``grasp_force``.

    Returns ``X, Z`` of shape (G, 3) [N]; NaN where the focus makes the system
    degenerate (on a line through two contacts, for instance).
    """
    psi = np.asarray(psi, float)
    xg = np.atleast_1d(np.asarray(xg, float)).ravel()
    yg = np.atleast_1d(np.asarray(yg, float)).ravel()
    G = xg.size
    c, s = np.cos(psi), np.sin(psi)
    rows = np.zeros((G, 5, 6))
    rows[:, 0, 0::2], rows[:, 0, 1::2] = -c, s          # Σ f · x_B = 0
    rows[:, 1, 0::2], rows[:, 1, 1::2] = -s, -c         # Σ f · y_B = 0
    rows[:, 2, 0::2] = 1.0                              # moment: Σ X = 0
    for r_, j in ((3, 1), (4, 2)):                      # lines of contacts 1, 2 through g
        rows[:, r_, 2 * j] = xg * s[j] - yg * c[j] + radius
        rows[:, r_, 2 * j + 1] = xg * c[j] + yg * s[j]
    # null vector of the 5 × 6 system: v_k = (−1)^k det(rows without column k)
    v = np.stack([(-1) ** k * np.linalg.det(np.delete(rows, k, axis=2)) for k in range(6)], axis=1)
    X, Z = v[:, 0::2], v[:, 1::2]
    total = np.hypot(X, Z).sum(axis=1)
    sign = np.where(Z[:, 2] < 0, -1.0, 1.0)
    with np.errstate(divide="ignore", invalid="ignore"):
        scale = np.where(total > 1e-300, grasp_force * sign / total, np.nan)
    return X * scale[:, None], Z * scale[:, None]


def contact_codes(X, Z, mu: float) -> np.ndarray:
    """Per contact 1 stable, 2 slipping, 3 separating; (G, 3) of int (0 where undefined)."""
    code = np.where(Z <= 0, 3, np.where(np.abs(X) >= mu * Z, 2, 1))
    return np.where(np.isfinite(X) & np.isfinite(Z), code, 0)


@dataclass(frozen=True)
class Grasp:
    """A three-contact planar grasp of a circle.

    Attributes
    ----------
    radius : float
        r_c [m].
    angles : ndarray, shape (3,)
        ψ_j [rad].
    friction : float
        μ.
    moment : float
        M_Bz [N·m], counter-clockwise positive.
    grasp_force : float
        m_g [N].
    """

    radius: float
    angles: np.ndarray
    friction: float
    moment: float
    grasp_force: float

    @property
    def c_map(self) -> float:
        """M_Bz / (m_g r_c)."""
        return self.moment / (self.grasp_force * self.radius)

    def contact_points(self) -> np.ndarray:
        """(3, 2) body frame [m]."""
        return self.radius * np.c_[-np.sin(self.angles), np.cos(self.angles)]

    def forces(self, xg, yg):
        """Total ``X, Z`` (G, 3) [N] for foci (x_g, y_g) [m]."""
        XE = particular_forces(self.angles, self.moment, self.radius)
        Xi, Zi = internal_forces(self.angles, xg, yg, self.grasp_force, self.radius)
        return Xi + XE[None, :], Zi


@dataclass
class FocusMap:
    """Constraint sets on a square grid of foci (body frame).

    Attributes
    ----------
    grasp : Grasp
    xs : ndarray, shape (P,)
        Grid coordinates [m] (the same for x and y).
    code : ndarray of int, shape (P, P)
        Three-digit contact code, indexed [iy, ix].
    X, Z : ndarray, shape (P, P, 3)
        Contact forces [N].
    rotations : ndarray, shape (R,)
        φ_b samples [rad] (empty without fingers).
    torque_ratio : ndarray, shape (R, F, m, P, P)
        |τ| / τ_max per rotation, finger and joint (NaN where the posture is unreachable).
    reachable : ndarray of bool, shape (R, F)
        Whether each finger reaches its contact within its joint limits.
    joint_angles : ndarray, shape (R, F, m)
        [rad]
    finger_names : list of str
    """

    grasp: Grasp
    xs: np.ndarray
    code: np.ndarray
    X: np.ndarray
    Z: np.ndarray
    rotations: np.ndarray = field(default_factory=lambda: np.zeros(0))
    torque_ratio: np.ndarray | None = None
    reachable: np.ndarray | None = None
    joint_angles: np.ndarray | None = None
    finger_names: list = field(default_factory=list)
    linear: bool = True
    names: list = field(default_factory=list)   # constraint names per finger (default J{joint}{finger})

    @property
    def cell_area(self) -> float:
        h = float(self.xs[1] - self.xs[0])
        return h * h

    @property
    def stable(self) -> np.ndarray:
        """(P, P) code 111."""
        return self.code == 111

    def feasible(self) -> np.ndarray:
        """(R, P, P): every joint of every finger within its limit (and every finger reaching)."""
        # NaN marks padding (fingers with fewer joints) and unreachable postures; the
        # latter are caught by ``reachable``, so only a ratio above 1 fails here.
        ok = ~np.any(self.torque_ratio > 1.0, axis=(1, 2))
        return ok & np.all(self.reachable, axis=1)[:, None, None]

    def sas(self) -> np.ndarray:
        """(R, P, P) safe-and-stable per rotation sample."""
        return self.stable[None] & self.feasible()

    def net_sas(self) -> np.ndarray:
        """(P, P) intersection of the SAS regions over the rotation samples."""
        return np.all(self.sas(), axis=0)

    def limiting_joints(self) -> list[str]:
        """Joints ``J{joint}{finger}`` (thesis naming) that exceed their limit somewhere in the
        stable region at some rotation sample, most points first."""
        st = self.stable
        counts = {}
        R, F, m = self.torque_ratio.shape[:3]
        for f in range(F):
            for j in range(m):
                c = int(np.sum((self.torque_ratio[:, f, j] > 1.0) & st[None]))
                if c:
                    counts[self.names[f][j] if self.names else f"J{j}{f}"] = c
        return sorted(counts, key=lambda k: -counts[k])


def focus_grid(radius: float, half_width_radii: float, points: int) -> np.ndarray:
    """Square grid coordinates [m]: ``points`` from −w to +w, w = half_width_radii · r_c."""
    w = half_width_radii * radius
    return np.linspace(-w, w, int(points))


def focus_map(grasp: Grasp, xs, hand=None, rotations=()) -> FocusMap:
    """Contact codes over the grid, and joint torques for every rotation sample.

    Parameters
    ----------
    grasp : Grasp
    xs : array_like, shape (P,)
        Grid coordinates [m].
    hand : FocusHand, optional
        The fingers that make the contacts; without it only the stable region is computed.
    rotations : array_like
        φ_b samples [rad].
    """
    xs = np.asarray(xs, float)
    Xg, Yg = np.meshgrid(xs, xs)
    X, Z = grasp.forces(Xg.ravel(), Yg.ravel())
    P = xs.size
    codes = contact_codes(X, Z, grasp.friction)
    code = (100 * codes[:, 0] + 10 * codes[:, 1] + codes[:, 2]).reshape(P, P)
    fm = FocusMap(grasp, xs, code, X.reshape(P, P, 3), Z.reshape(P, P, 3))
    if hand is None:
        return fm
    rot = np.atleast_1d(np.asarray(rotations, float))
    if rot.size == 0:
        rot = np.zeros(1)
    F = len(hand.fingers)
    m = hand.constraints_per_finger
    ratio = np.full((rot.size, F, m, P, P), np.nan)
    reach = np.zeros((rot.size, F), bool)
    angles = np.full((rot.size, F, m), np.nan)
    for r_i, phi in enumerate(rot):
        rat, ok, th = hand.evaluate(grasp, phi, X, Z)
        reach[r_i] = ok
        ratio[r_i] = rat.reshape(F, m, P, P)
        for f in range(F):
            angles[r_i, f, :th[f].size] = th[f]
    fm.rotations, fm.torque_ratio, fm.reachable = rot, ratio, reach
    fm.joint_angles, fm.finger_names = angles, [getattr(f, "name", f"finger {i}")
                                                 for i, f in enumerate(hand.fingers)]
    fm.linear = hand.linear
    if hasattr(hand, "constraint_names"):
        fm.names = [hand.constraint_names(f) for f in range(F)]
    return fm


@dataclass(frozen=True)
class FocusHand:
    """Fully actuated spatial fingers making the three contacts of a cylinder section.

    Attributes
    ----------
    fingers : tuple of SerialFinger
        One per contact, in contact order.
    centre, x_axis, y_axis : ndarray, shape (3,)
        The section's centre and in-plane axes at φ_b = 0, palm frame.
    """

    fingers: tuple
    centre: np.ndarray
    x_axis: np.ndarray
    y_axis: np.ndarray
    # torques are linear in the contact forces: at fixed c_map they scale with m_g
    linear = True

    @property
    def constraints_per_finger(self) -> int:
        return max(f.m for f in self.fingers)

    def evaluate(self, grasp: Grasp, phi: float, X, Z):
        """|τ| / τ_max per finger and joint (F, m, G) for contact forces X, Z (G, 3) at rotation φ,
        whether each finger reaches its contact, and its joint angles."""
        maps, ok, th = self.torque_maps(grasp, phi)
        out = np.full((len(self.fingers), self.constraints_per_finger, X.shape[0]), np.nan)
        for f, A in enumerate(maps):
            if not ok[f]:   # no posture: its torques mean nothing (reachable says why)
                continue
            tau = A[:, 0, None] * X[:, f][None] + A[:, 1, None] * Z[:, f][None]
            out[f, :A.shape[0]] = np.abs(tau) / self.fingers[f].torque_limits[:, None]
        return out, ok, th

    def torque_maps(self, grasp: Grasp, phi: float):
        """Per finger the 4 × 2 map ``(X, Z) → τ`` at rotation φ, whether it reaches, and its angles."""
        maps, oks, ths = [], [], []
        for f, psi in zip(self.fingers, grasp.angles):
            th = phi + psi
            # contact point and frame of the rotated section, palm frame (eq. 2.20)
            p = self.centre + grasp.radius * (-np.sin(th) * self.x_axis + np.cos(th) * self.y_axis)
            xc = -np.cos(th) * self.x_axis - np.sin(th) * self.y_axis
            zc = np.sin(th) * self.x_axis - np.cos(th) * self.y_axis
            q, ok = f.ik(p)
            J = f.jacobian(q)
            maps.append(np.c_[J.T @ xc, J.T @ zc])
            oks.append(ok)
            ths.append(q)
        return maps, np.array(oks), ths


# A joint without a brake must balance to this [N·m]: numerically zero.
NO_BRAKE = 1e-6


def _rot(a: float) -> np.ndarray:
    c, s_ = np.cos(a), np.sin(a)
    return np.array([[c, -s_], [s_, c]])


@dataclass(frozen=True)
class _PlanarPadHand:
    """Planar fingers of the project's model (one per contact) in the object's plane.

    Each finger touches its contact with the distal pad (pad normal along the
    contact normal, at ``pad_position`` of the distal link), which fixes its
    posture by inverse kinematics (elbow flexed).  ``frames`` rotates each
    finger's own palm frame about its base by an angle [rad], so fingers can
    come at the object from any side (the model's palm is only a reference
    here: finger–palm and finger–finger contact are not checked).
    """

    fingers: tuple
    centre: np.ndarray
    pad_position: float = 0.5
    frames: tuple = (0.0, 0.0, 0.0)

    def _contact(self, grasp, phi, f):
        th = phi + grasp.angles[f]
        p = self.centre + grasp.radius * np.array([-np.sin(th), np.cos(th)])
        xc = np.array([-np.cos(th), -np.sin(th)])
        zc = np.array([np.sin(th), -np.cos(th)])
        return p, xc, zc

    def posture(self, d, p, zc, frame: float = 0.0):
        """Joint angles putting the distal pad at contact p with its normal along zc (2-D, palm)."""
        Rt = _rot(-frame)
        p = d.base + Rt @ (p - d.base)          # into the finger's own frame
        zc = Rt @ zc
        n = d.n
        m = d.mirror
        th_last = np.arctan2(-m * zc[0], zc[1])
        ax = np.array([m * np.cos(th_last), np.sin(th_last)])
        ay = np.array([-m * np.sin(th_last), np.cos(th_last)])
        u = self.pad_position * d.links[-1]
        inboard = p - u * ax - d.pad_radius * ay   # the distal phalanx's inboard joint
        w = inboard - d.base
        w = np.array([m * w[0], w[1]])            # in the unmirrored finger's own frame
        if n != 3:
            raise ValueError("planar focus fingers are implemented for three phalanges")
        l1, l2 = d.links[0], d.links[1]
        c2 = (w @ w - l1 * l1 - l2 * l2) / (2 * l1 * l2)
        if abs(c2) > 1:
            return np.full(3, np.nan), False
        q2 = np.arccos(c2)
        q1 = np.arctan2(w[1], w[0]) - np.arctan2(l2 * np.sin(q2), l1 + l2 * np.cos(q2))
        q3 = np.angle(np.exp(1j * (th_last - q1 - q2)))
        q = np.array([q1, q2, q3])
        ok = bool(np.all(q >= d.lower - 1e-9) and np.all(q <= d.upper + 1e-9))
        return q, ok

    def force_map(self, grasp, phi, f):
        """Posture, reachability and the (n, 2) map (X, Z) → J_cᵀ f of finger f at rotation φ."""
        from ..model.design import design_vector
        from ..model.finger import finger_functions

        d = self.fingers[f]
        p, xc, zc = self._contact(grasp, phi, f)
        q, ok = self.posture(d, p, zc, self.frames[f])
        if not ok:
            return q, ok, None
        n = d.n
        u = np.zeros(n)
        v = np.zeros(n)
        u[-1], v[-1] = self.pad_position * d.links[-1], d.pad_radius
        J = np.asarray(finger_functions(n).contact_jacobian(q, design_vector(d), u, v))[2 * n - 2:]
        # forces are given in the object's plane; the finger's Jacobian is in its own frame
        Rt = _rot(-self.frames[f])
        return q, ok, np.c_[J.T @ (Rt @ xc), J.T @ (Rt @ zc)]


@dataclass(frozen=True)
class PlanarFocusHand(_PlanarPadHand):
    """Fully actuated planar fingers: |τ| = |J_cᵀ f| against ``torque_limits`` (F, n) [N·m]."""

    torque_limits: np.ndarray = None
    linear = True

    @property
    def constraints_per_finger(self) -> int:
        return max(d.n for d in self.fingers)

    def evaluate(self, grasp: Grasp, phi: float, X, Z):
        F = len(self.fingers)
        out = np.full((F, self.constraints_per_finger, X.shape[0]), np.nan)
        oks, qs = [], []
        for f in range(F):
            q, ok, A = self.force_map(grasp, phi, f)
            oks.append(ok)
            qs.append(q)
            if ok:
                tau = A[:, 0, None] * X[:, f] + A[:, 1, None] * Z[:, f]
                out[f, :A.shape[0]] = np.abs(tau) / np.asarray(self.torque_limits[f], float)[:, None]
        return out, np.array(oks), qs


def _minimax_tension(c, r, L, fmax):
    """min over f ∈ [0, fmax] of max_i |r_i f − c_i| / L_i, exactly (1-D convex piecewise linear).

    c (n, G); r, L (n, 1).  Returns (f*, value) of shape (G,).  The optimum is at a bound, at a
    joint's zero, or where two joints' utilisations cross.
    """
    n, G = c.shape
    cands = [np.zeros(G), np.full(G, fmax)] + [c[i] / r[i] for i in range(n)]
    for i in range(n):
        for k in range(i + 1, n):
            for sg in (1.0, -1.0):
                den = r[i] / L[i] - sg * r[k] / L[k]
                with np.errstate(divide="ignore", invalid="ignore"):
                    cands.append((c[i] / L[i] - sg * c[k] / L[k]) / den)
    best_f = np.zeros(G)
    best = np.full(G, np.inf)
    for fc in cands:
        fcl = np.clip(np.nan_to_num(fc, nan=0.0, posinf=fmax, neginf=0.0), 0.0, fmax)
        worst = np.max(np.abs(r * fcl[None] - c) / L, axis=0)
        better = worst < best
        best = np.where(better, worst, best)
        best_f = np.where(better, fcl, best_f)
    return best_f, best


@dataclass(frozen=True)
class TendonFocusHand(_PlanarPadHand):
    """Underactuated planar tendon fingers, with or without brakes.

    A finger can apply a commanded contact force ``f`` when some tendon
    tension ``f_t ∈ [0, tendon_max]`` and brake torques within ``brake_limit``
    satisfy eq. 25, ``τ_brake = J_trᵀ f_t − K (q − q_p) − J_cᵀ f``.  Each joint
    is an interval of admissible tensions; the best tension minimises the
    largest brake utilisation |τ_brake,i| / limit_i (exact, over the
    breakpoints).  Without brakes every joint must balance to ``NO_BRAKE`` N·m:
    three equations for one tension, so only isolated contact forces are
    admissible — a thin set, which is what brakes buy.

    Constraint ratios per finger: one per joint's brake (at the best tension),
    then the tendon: above 1 where the brakes would hold with more tension
    than ``tendon_max`` (the tendon binds), else ``f_t / tendon_max``.
    """

    tendon_max: float = 1.0
    brakes: bool = True
    linear = False

    @property
    def constraints_per_finger(self) -> int:
        return max(d.n for d in self.fingers) + 1

    def evaluate(self, grasp: Grasp, phi: float, X, Z):
        F = len(self.fingers)
        G = X.shape[0]
        mcons = self.constraints_per_finger
        out = np.full((F, mcons, G), np.nan)
        oks, qs = [], []
        for f, d in enumerate(self.fingers):
            q, ok, A = self.force_map(grasp, phi, f)
            oks.append(ok)
            qs.append(q)
            if not ok:
                continue
            n = d.n
            c = (d.stiffness * (q - d.preload))[:, None] + A[:, 0, None] * X[:, f] + A[:, 1, None] * Z[:, f]
            r = d.pulley_radii[:, None]
            L = (np.asarray(d.brake_limit, float) if (self.brakes and d.brake_limit is not None)
                 else np.zeros(n))
            L = np.maximum(L, NO_BRAKE)[:, None]
            f_best, util = _minimax_tension(c, r, L, self.tendon_max)
            out[f, :n] = np.abs(r * f_best[None] - c) / L
            # would more tension than the tendon can give have made it hold?
            f_free, util_free = _minimax_tension(c, r, L, 1e3 * self.tendon_max)
            tendon_binds = (util > 1.0) & (util_free <= 1.0) & (f_free > self.tendon_max)
            out[f, mcons - 1] = np.where(tendon_binds, f_free / self.tendon_max, f_best / self.tendon_max)
        return out, np.array(oks), qs

    def constraint_names(self, f: int) -> list[str]:
        """Thesis-style labels, 0-based like its J{joint}{finger}: B{joint}{finger} for a joint's
        brake (without brakes: the joint's balance), T{finger} for the tendon."""
        n = self.fingers[f].n
        return [f"B{j}{f}" for j in range(n)] + [f"T{f}"]


@dataclass
class RobustMoment:
    """The robust maximum moment and the most robust focus.

    Attributes
    ----------
    moment : float
        Largest M_Bz [N·m] for which the error disk stays in the net SAS region.
    grasp_force : float
        Its m_g [N].
    error_radius : float
        [m]
    centre : ndarray, shape (2,)
        The desired focus [m].
    limiting : str
        The joint (J{joint}{finger}) and rotation sample that bind.
    best_point : ndarray, shape (2,) or None
        The single focus with the largest admissible moment [m] (None when no focus is both
        stable and reachable), and ``best_point_moment`` there.  Moments carry the sign of the
        problem's M_Bz: the analysis scales the given moment, so a negative (clockwise) moment
        gives a negative maximum of the same direction.
    best_point_moment : float
    """

    moment: float
    grasp_force: float
    error_radius: float
    centre: np.ndarray
    limiting: str
    best_point: np.ndarray
    best_point_moment: float


def robust_maximum_moment(fm: FocusMap, error_radius: float, centre=(0.0, 0.0)) -> RobustMoment:
    """At the map's c_map, the largest M_Bz whose error disk stays safe and stable at every sample.

    ``fm`` must carry torques; they scale with m_g at fixed c_map, so the
    answer is read off the torque ratios exactly (no search).  The disk must
    lie inside the stable region (which does not change with m_g at fixed
    c_map), otherwise the moment is 0.
    """
    if not fm.linear:
        raise ValueError("the exact maximum moment needs torques linear in the contact forces; "
                         "use robust_maximum_moment_search for tendon hands")
    g = fm.grasp
    xs = fm.xs
    Xg, Yg = np.meshgrid(xs, xs)
    cx, cy = centre
    disk = (Xg - cx) ** 2 + (Yg - cy) ** 2 <= error_radius ** 2 + 1e-18
    if not disk.any():   # a disk smaller than the grid: the nearest point
        disk = np.zeros_like(disk)
        disk[np.argmin(np.abs(xs - cy)), np.argmin(np.abs(xs - cx))] = True
    # per point, the largest m_g: τ_max/|τ̂| = m_g / ratio
    with warnings.catch_warnings():   # all-NaN where no finger reaches: handled below
        warnings.simplefilter("ignore", RuntimeWarning)
        worst = np.nanmax(fm.torque_ratio, axis=(0, 1, 2))        # (P, P) at the map's m_g
    reach = np.all(fm.reachable)
    with np.errstate(divide="ignore"):
        mg_point = np.where(fm.stable & reach, g.grasp_force / worst, 0.0)
    if not reach:
        bad = [f"{fm.finger_names[f]} at phi_b = {np.degrees(fm.rotations[r]):g} deg"
               for r, f in zip(*np.nonzero(~fm.reachable))]
        mg = 0.0
        limiting = "fingers cannot reach their contacts: " + ", ".join(bad[:4])
    elif not np.all(fm.stable[disk]):
        mg = 0.0
        limiting = "error disk leaves the stable region"
    else:
        mg = float(np.min(mg_point[disk]))
        # which joint and rotation bind at the worst point of the disk
        k = np.argmin(np.where(disk, mg_point, np.inf))
        iy, ix = np.unravel_index(k, mg_point.shape)
        r_i, f, j = np.unravel_index(np.nanargmax(fm.torque_ratio[:, :, :, iy, ix]),
                                     fm.torque_ratio.shape[:3])
        limiting = f"J{j}{f} at phi_b = {np.degrees(fm.rotations[r_i]):g} deg"
    scale = g.c_map * g.radius
    if mg_point.max() > 0:
        by, bx = np.unravel_index(int(np.argmax(mg_point)), mg_point.shape)
        best, best_m = np.array([xs[bx], xs[by]]), float(scale * mg_point[by, bx])
    else:   # nothing stable and reachable: there is no best focus
        best, best_m = None, 0.0
    return RobustMoment(moment=scale * mg, grasp_force=mg, error_radius=error_radius,
                        centre=np.asarray(centre, float), limiting=limiting,
                        best_point=best, best_point_moment=best_m)


def most_robust_focus(region: np.ndarray, xs) -> tuple[np.ndarray, float]:
    """The point of ``region`` (P, P) farthest from its boundary, and that clearance [m]."""
    from scipy.ndimage import distance_transform_edt

    if not region.any():
        return np.array([np.nan, np.nan]), 0.0
    h = float(xs[1] - xs[0])
    dist = distance_transform_edt(np.pad(region, 1)) [1:-1, 1:-1] * h
    k = int(np.argmax(dist))
    iy, ix = np.unravel_index(k, region.shape)
    return np.array([xs[ix], xs[iy]]), float(dist[iy, ix] - 0.5 * h)


def robust_maximum_moment_search(grasp: Grasp, xs, hand, rotations, error_radius: float,
                                 centre=(0.0, 0.0), tol: float = 1e-3, max_grasp_force: float = 1e4):
    """The same for hands whose limits are not linear in m_g (tendon fingers): bisection on m_g at
    fixed c_map, recomputing the maps.  Returns ``(moment, grasp_force)`` [N·m, N].

    Assumes that the disk stays safe and stable for every m_g below the answer (checked on the
    bundled examples for several brake settings, not proved: the springs' torques do not scale)."""
    from dataclasses import replace

    Xg, Yg = np.meshgrid(xs, xs)
    disk = (Xg - centre[0]) ** 2 + (Yg - centre[1]) ** 2 <= error_radius ** 2 + 1e-18
    if not disk.any():
        disk[np.argmin(np.abs(xs - centre[1])), np.argmin(np.abs(xs - centre[0]))] = True
    c = grasp.c_map

    def holds(mg):
        g = replace(grasp, grasp_force=mg, moment=c * grasp.radius * mg)
        return bool(np.all(focus_map(g, xs, hand, rotations).net_sas()[disk]))

    lo, hi = 0.0, grasp.grasp_force
    while holds(hi) and hi < max_grasp_force:
        lo, hi = hi, 2 * hi
    if lo == 0.0 and not holds(1e-9 * grasp.grasp_force + 1e-12):
        return 0.0, 0.0
    while hi - lo > tol * max(hi, 1.0):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if holds(mid) else (lo, mid)
    return c * grasp.radius * lo, lo
