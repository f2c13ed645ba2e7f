"""One increment of the frictional pullout: the equilibrium at a load, from the previous one.

Newton's method on the exact Coulomb step of an active set (stick, slip with its direction,
separated; stops and locked joints), the active set corrected until consistent, IPOPT's
maximum-dissipation solution as the guess where the previous set fails, and an independent check of
every answer (eq. 25 per finger from Kane's Jacobian, the object's balance, the cones, penetration).
The method and its tolerances are in the README ("Frictional pullout"); the model is
:mod:`.friction_system`, the pull along a direction :mod:`.friction_path`.
"""

from __future__ import annotations

import numpy as np

from ..model.design import design_vector
from ..model.friction import FrictionModel
from ..model.hand import Hand
from ..model.shape import Shape, circle
from ..statics.residual import statics_function
from .friction_shaped import object_params, profile_layout, shaped_check, shaped_friction_system
from .friction_state import STATES, FrictionOptions, StepState
from .friction_system import friction_system
from .friction_wedge import wedged_forces


# ---------------------------------------------------------------------------------------------
class StepSolver:
    """One load increment of the frictional pullout, for one hand, object and friction model.

    :meth:`step` finds the equilibrium at a load from the previous one: the previous active set by
    Newton's method, else IPOPT's maximum-dissipation guess made exact (:meth:`exact_from_guess`).  Every
    state it returns passed :meth:`verify`.
    """

    def __init__(
        self, hand: Hand, obj, tendon: float, friction: FrictionModel, options: FrictionOptions, pairs: bool = False
    ):
        self.hand, self.ft, self.fr, self.opt = hand, float(tendon), friction, options
        self.ns = tuple(d.n for d in hand.fingers)
        if len(friction.mu) != len(self.ns) or any(m.size != n for m, n in zip(friction.mu, self.ns)):
            raise ValueError("friction.mu needs one coefficient per phalanx of every finger")
        # a circle (a radius, or a one-vertex Shape) keeps the circle's model unless ``pairs`` (the
        # candidate-pair model, checked against it); other shapes get pairs
        self.R = float(obj.radius if isinstance(obj, Shape) else obj)
        obj = obj if isinstance(obj, Shape) else circle(self.R)
        pairs = pairs or not obj.is_circle or any(d.profiled for d in hand.fingers)
        self.shape = obj if pairs else None
        if self.shape is None:
            self.sys, self.obj_params = friction_system(self.ns), np.r_[self.R]
        else:
            layouts = tuple(profile_layout(d) for d in hand.fingers)
            self.sys = shaped_friction_system(self.ns, obj.count, layouts)
            self.obj_params = object_params(obj, hand.fingers)
        self.D = np.concatenate([design_vector(d) for d in hand.fingers])
        cp = self.sys.contact_phalanx
        self.finger_contact = cp >= 0
        self.mu = np.where(self.finger_contact, np.concatenate(friction.mu)[np.maximum(cp, 0)], friction.palm_mu)
        S = self.sys
        self.lo = np.r_[np.concatenate([d.lower for d in hand.fingers]), -np.inf, -np.inf, -np.inf]
        self.hi = np.r_[np.concatenate([d.upper for d in hand.fingers]), np.inf, np.inf, np.inf]
        self.limit = np.r_[
            np.concatenate(
                [
                    np.full(d.n, np.inf) if d.brake_limit is None else np.asarray(d.brake_limit, float)
                    for d in hand.fingers
                ]
            ),
            np.inf,
            np.inf,
            np.inf,
        ]
        # without friction a circle's rotation is immaterial; a shape's is set by its contacts' moments
        self.fix_phi = friction.rotation == "fixed" or (friction.frictionless and obj.is_circle)
        self.finger_of = np.concatenate([np.full(n, f) for f, n in enumerate(self.ns)])
        self.n_solves = {"predictor": 0, "ipopt": 0, "failed": 0, "snap": 0}
        self.Nz, self.C = S.Nz, S.C

    # -- parameter vector and geometry ---------------------------------------------------------
    def params(self, load_vec, ref):
        """Parameter vector P: designs, tendon [N], the object (R, or a shape's core and radius)
        [m], load (2,) [N], reference ``ref``."""
        sf_prev, al_prev, phi_prev = ref
        return np.r_[self.D, self.ft, self.obj_params, load_vec, sf_prev, al_prev, phi_prev]

    def geometry(self, z, ref=None):
        """Per contact (C,): gap [m], slip δ since ``ref`` [m], arc coordinates s_f [m] and α [rad]
        (a circle) or s_o [m] (a shape); normal and point (2, C); u, v [m], phi [rad] per phalanx
        (Σn,) of a circle, per contact of a shape, at ``z`` (Nz,)."""
        if ref is None:
            ref = (np.zeros(self.C), np.zeros(self.C), 0.0)
        out = self.sys.call(self.sys.geometry, z, self.params(np.zeros(2), ref))
        return {
            name: (val[0] if name in ("normal", "point") else val.ravel())
            for name, val in zip(self.sys.geometry_names, out)
        }

    def reference(self, z):
        """``(s_f (C,), α or s_o (C,), φ)`` at ``z``: where the slip of the next step is measured from."""
        g = self.geometry(z)
        return (g["s_f"], g[self.sys.geometry_names[3]], float(z[-1]))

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
            dy = self.newton_step(y, E, J, masks)
            # damp huge object/joint steps (Newton from a poor guess)
            zstep = np.max(np.abs(dy[: self.Nz]))
            if zstep > 0.2:
                dy *= 0.2 / zstep
            y = y + dy
        # a wedged grasp (more stuck contacts than freedoms) is solved in the least-squares sense:
        # accept what the independent check will accept
        E, _ = self.sys.call(self.sys.kkt, y, P, self.mu, active, stick, sgn, bmask, bval)
        return y, bool(np.max(np.abs(E)) <= 0.1 * self.opt.residual_tol)

    def newton_step(self, y, E, J, masks):
        """The least-squares Newton step ``J dy = −E``.  On a shape, whose candidate pairs are many
        and mostly open, the multipliers the active set holds at zero (open contacts' λ, τ where not
        stuck, ν of free coordinates: rows that read ``y_i = 0``) step to zero exactly and the rest
        is solved on the remaining rows, the same step where ``J`` is regular."""
        if self.shape is None:
            return np.linalg.lstsq(J, -E, rcond=1e-13)[0]
        active, stick, bmask = masks[0], masks[1], masks[3]
        keep = np.r_[np.ones(self.Nz, bool), active > 0.5, stick > 0.5, bmask > 0.5]
        dy = -y.copy()
        rhs = -E[keep] - J[np.ix_(keep, ~keep)] @ dy[~keep]
        dy[keep] = np.linalg.lstsq(J[np.ix_(keep, keep)], rhs, rcond=1e-13)[0]
        return dy

    def unpack_y(self, y):
        """``z (Nz), λ (C), τ (C), ν (Nz)`` of a step vector."""
        Nz, C = self.Nz, self.C
        return y[:Nz], y[Nz : Nz + C], y[Nz + C : Nz + 2 * C], y[Nz + 2 * C :]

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
        wrong = stops & (
            ((np.abs(bval - self.lo) <= 1e-12) & (nu < -o.force_tol))
            | ((np.abs(bval - self.hi) <= 1e-12) & (nu > o.force_tol))
        )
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
        ftan = -zeta  # friction force on the object along t
        lam_c = np.where(active, lam, 0.0)
        res = 0.0
        if self.shape is not None:
            res = shaped_check(self, z, g, lam_c, ftan, nu, load_vec)
        for f, (d, n) in enumerate(zip(self.hand.fingers, self.ns) if self.shape is None else ()):
            a, b = self.sys.offsets[f], self.sys.offsets[f + 1]
            q = z[a:b]
            fc = np.zeros(2 * n)
            fc[0::2] = lam_c[a:b]
            fc[1::2] = d.mirror * ftan[a:b]  # the contact frame's tangent is mirror·t
            hold = -nu[a:b]
            r = np.asarray(
                statics_function(n)(
                    q, design_vector(d), g["u"][a:b], g["v"][a:b], g["phi"][a:b], fc, self.ft, hold, np.zeros(n)
                )
            ).ravel()
            res = max(res, float(np.max(np.abs(r))))
        if self.shape is None:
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
        z = y[: self.Nz]
        ok = (
            res <= o.residual_tol
            and cone <= o.force_tol
            and g["gap"].min() >= -o.gap_tol
            and lam_c.min() >= -o.force_tol
        )
        if not ok:
            return None, "check"
        if np.max(np.abs(z[-3:-1] - z_prev[-3:-1])) > o.trust:
            return None, "jump"
        if not (lam_c[self.finger_contact] > o.force_tol).any():
            return None, "lost"
        nu = y[self.Nz + 2 * self.C :]
        bmask, bval = masks[3], masks[4]
        bound = np.where(
            bmask > 0.5,
            np.where(np.abs(bval - self.hi) <= 1e-12, 1, np.where(np.abs(bval - self.lo) <= 1e-12, -1, 2)),
            0,
        )
        st = StepState(
            load=float(s),
            z=z.copy(),
            normal=lam_c,
            tangential=ftan,
            slip=g["delta"],
            state=state,
            hold=np.where(bmask > 0.5, -nu, 0.0),
            bound=bound,
            residual=res,
            cone=cone,
            gap=g["gap"],
            y=y.copy(),
            masks=tuple(m.copy() for m in masks),
        )
        return st, ""

    def solve_active(self, y0, P, masks, ref, locked, load_vec, s, z_prev):
        """Newton on ``masks`` from ``y0``, then corrections of the active set (at most
        ``active_set_rounds``, stopping when they cycle).  Returns a checked StepState or None."""
        seen = set()
        for _ in range(self.opt.active_set_rounds):
            key = b"".join(np.asarray(m, float).tobytes() for m in masks[:4])
            if key in seen:
                return None  # the corrections cycle: no consistent active set here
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
            y0 = np.r_[
                z,
                np.where(active > 0.5, np.maximum(lam, 0), 0.0),
                np.where(stick > 0.5, tau, 0.0),
                np.where(new[3] > 0.5, nu, 0.0),
            ]
            masks = new
        return None

    def exact_from_guess(self, z, lam, zeta, nu, P, ref, locked, lockval, load_vec, s, z_prev):
        """The exact Coulomb equilibrium suggested by a maximum-dissipation solution
        ``(z, lam, zeta, nu)``: contact states from it, then Newton on that active set, or
        the HiGHS force problem where stuck contacts wedge a locked finger (:mod:`.friction_wedge`).
        StepState or None."""
        delta = self.geometry(z, ref)["delta"]
        m = self.masks_from(z, lam, zeta, delta, nu, locked, lockval)
        y0 = np.r_[z, np.where(m[0] > 0.5, lam, 0.0), np.where(m[1] > 0.5, zeta, 0.0), np.where(m[3] > 0.5, nu, 0.0)]
        st = self.solve_active(y0, P, m, ref, locked, load_vec, s, z_prev)
        if st is None:
            st = wedged_forces(self, z, P, m, ref, locked, load_vec, s, z_prev)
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
        sol = S.ipopt(
            x0=x0,
            p=np.r_[P, w],
            lbx=lbx,
            ubx=ubx,
            lbg=np.r_[np.zeros(C), np.zeros(C)],
            ubg=np.r_[np.full(C, np.inf), np.zeros(C)],
        )
        self.n_solves["ipopt"] += 1
        x = np.asarray(sol["x"]).ravel()
        lg = np.asarray(sol["lam_g"]).ravel()
        lx = np.asarray(sol["lam_x"]).ravel()
        return x[: self.Nz], -lg[:C], lg[C:], -lx[: self.Nz]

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
        released[-1] &= not self.fix_phi  # a held rotation is no brake: it never releases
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
                break  # the minimum lies beyond the trust box: no equilibrium near
            st = self.exact_from_guess(z, lam, zeta, nu, P, ref, locked, lockval, load_vec, s, prev.z)
            if st is not None:
                return st
            if np.max(np.abs(lam - lam_bar)) <= 1e-9 * max(1.0, lam.max()):
                break
            lam_bar = np.maximum(lam, 0.0)
        self.n_solves["failed"] += 1
        return None


__all__ = ["STATES", "FrictionOptions", "StepSolver", "StepState"]
