"""The fingers of a grasp-focus hand: the joint torques they need for given contact forces.

Joint torques
-------------
Each contact is made by a finger; for a rotation sample φ_b of the object the
finger's posture follows from inverse kinematics, and its joint torques are
``τ = Jᵀ f`` — linear in ``(X, Z)``, so for a rotation sample each finger
contributes a fixed 4 × 2 map applied to every focus at once.  The
*safe-and-stable* (SAS) region is stable with every |τ| within its limit; the

Three kinds: fully actuated spatial fingers from DH parameters (:class:`FocusHand`, the thesis's
Utah/MIT hand), fully actuated planar fingers of the project's model (:class:`PlanarFocusHand`), and
underactuated planar tendon fingers with or without brakes (:class:`TendonFocusHand`).  Each
``evaluate(grasp, phi, X, Z)`` returns its constraint ratios (≤ 1 holds) per finger, constraint and
focus; :func:`finger_opt.analyses.focus.focus_map` calls it for every rotation sample.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .grasp import Grasp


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
            if not ok[f]:  # no posture: its torques mean nothing (reachable says why)
                continue
            tau = A[:, 0, None] * X[:, f][None] + A[:, 1, None] * Z[:, f][None]
            out[f, : A.shape[0]] = np.abs(tau) / self.fingers[f].torque_limits[:, None]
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
        p = d.base + Rt @ (p - d.base)  # into the finger's own frame
        zc = Rt @ zc
        n = d.n
        m = d.mirror
        th_last = np.arctan2(-m * zc[0], zc[1])
        ax = np.array([m * np.cos(th_last), np.sin(th_last)])
        ay = np.array([-m * np.sin(th_last), np.cos(th_last)])
        u = self.pad_position * d.links[-1]
        inboard = p - u * ax - d.pad_radius * ay  # the distal phalanx's inboard joint
        w = inboard - d.base
        w = np.array([m * w[0], w[1]])  # in the unmirrored finger's own frame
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
        J = np.asarray(finger_functions(n).contact_jacobian(q, design_vector(d), u, v))[2 * n - 2 :]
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
                out[f, : A.shape[0]] = np.abs(tau) / np.asarray(self.torque_limits[f], float)[:, None]
        return out, np.array(oks), qs


def minimax_tension(c, r, L, fmax):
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
            L = np.asarray(d.brake_limit, float) if (self.brakes and d.brake_limit is not None) else np.zeros(n)
            L = np.maximum(L, NO_BRAKE)[:, None]
            f_best, util = minimax_tension(c, r, L, self.tendon_max)
            out[f, :n] = np.abs(r * f_best[None] - c) / L
            # would more tension than the tendon can give have made it hold?
            f_free, util_free = minimax_tension(c, r, L, 1e3 * self.tendon_max)
            tendon_binds = (util > 1.0) & (util_free <= 1.0) & (f_free > self.tendon_max)
            out[f, mcons - 1] = np.where(tendon_binds, f_free / self.tendon_max, f_best / self.tendon_max)
        return out, np.array(oks), qs

    def constraint_names(self, f: int) -> list[str]:
        """Thesis-style labels, 0-based like its J{joint}{finger}: B{joint}{finger} for a joint's
        brake (without brakes: the joint's balance), T{finger} for the tendon."""
        n = self.fingers[f].n
        return [f"B{j}{f}" for j in range(n)] + [f"T{f}"]
