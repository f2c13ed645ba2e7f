"""Quasi-static finger–object equilibrium with frictionless contact.

The object is fixed in space and the tendon tension is given.  An equilibrium
is a constrained minimum of the potential of :mod:`.potential` subject to the
joint limits (and locked joints) and non-penetration of every phalanx; its
multipliers are the contact normal forces and the joint-stop torques.

Which equilibrium
-----------------
Where several equilibria exist the answer is the one the finger reaches by
closing from its open posture (spring rest angles clipped to the limits)
while the tendon tension rises quasi-statically from zero (IJRR 2014 §4.5).
The solver follows that path:

1. **Free closing, exact.**  Until the first contact the equilibrium is the
   separable box-constrained minimum ``q(f) = clip(p + f r / k, lo, hi)``.
   This path is sampled densely between the tension at which the first joint
   leaves its lower stop and the one at which the last reaches its upper stop
   (so a sample step moves the finger by a small fraction of the object and
   pad size and cannot jump over an object), and the first contact is located
   by bisection.  Samples that a bound on the finger's motion proves clear of
   the object are skipped, not evaluated (same first contact).
2. **Wrapping, by continuation.**  From the first contact the tension is raised
   to its final value in ``continuation_steps`` increments (closer together at
   the start, where the posture changes fastest).  At each increment the
   penalised potential is minimised by a projected Newton method with an Armijo
   line search and a trust region on the joint step, starting from the previous
   equilibrium.  Being a descent method with bounded steps it cannot climb out
   of the basin it starts in, so it settles where the dissipative quasi-static
   finger would — including a snap to another branch when the current one
   ends (a contact slipping off the fingertip).  Its Newton model uses the
   exact curvature where that is convex, alone or together with the penalty
   of the contacts penetrating at the iterate, and the springs' curvature
   where it is neither (see ``SolverOptions.contact_curvature``).
3. **Polish, exact.**  The contacts with (near-)zero gap and the joints at a
   stop define an active set; Newton's method on the KKT equations with these
   as equalities gives the exact equilibrium.  Contacts with negative force
   are released, penetrating ones added, stops with the wrong torque sign
   freed, until the active set is consistent.
4. **Proof.**  Every answer is checked: normal forces ≥ 0, no penetration
   beyond ``penetration_tol``, joints inside their limits, stop torques of the
   right sign, the reduced Hessian positive semi-definite (a local minimum,
   not a saddle), and the eq. 25 residual — evaluated by the independent
   :func:`~finger_opt.statics.residual.statics_function` — below
   ``residual_tol``.  Anything else is reported as not converged, with the
   reason; it is never returned as an answer.

Everything is vectorised over a batch of problems (object positions, designs
of the same phalanx count, tensions).  The inner loops — blocks of descent
iterations, blocks of KKT Newton steps, the free-path scan — are compiled
symbolic Functions (:mod:`.kernels`) evaluated only on the points still
working, so a field or a sweep pays the Python overhead once per block, not
once per point or iteration.  Where the penalty penetration at the final
tension is deeper than ``max_penalty_penetration`` of the shortest link, κ is
raised tenfold and the descent repeated before the polish.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..model.design import FingerDesign, design_slices, design_vector
from ..model.finger_object import ObjectPoses, encode_objects, palm_clearance
from ..model.shape import Shape
from ..units import M_TO_MM
from .evaluator import Evaluator, projected_newton
from .options import SolverOptions, residual_tolerance, torque_scale
from .path import ClosingPath, check_steps, follow_path, record_step
from .polish import polish
from .proof import prove
from .solution import BatchEquilibrium, Contact, Equilibrium

__all__ = [
    "BatchEquilibrium",
    "Contact",
    "Equilibrium",
    "SolverOptions",
    "residual_tolerance",
    "solve_equilibria",
    "solve_equilibrium",
    "torque_scale",
]


@dataclass
class _Batch:
    """The problems of a batch as arrays: N problems, n phalanges (shapes in brackets).

    ``dv`` (N, D) design vectors; ``lo``, ``hi`` (N, n) joint limits [rad]; ``brake_limit`` (N, n)
    or None; ``tendon`` (N,) [N]; ``locked`` (N, n) locked angles, NaN where free; ``lo_eff``,
    ``hi_eff`` (N, n) the limits with the locked joints held; ``fixed`` (N, n) locked; ``k``, ``p``,
    ``r`` (N, n) stiffness, preload, pulley radii."""

    n: int
    objects: np.ndarray
    key: object
    dv: np.ndarray
    lo: np.ndarray
    hi: np.ndarray
    brake_limit: np.ndarray | None
    tendon: np.ndarray
    locked: np.ndarray
    lo_eff: np.ndarray
    hi_eff: np.ndarray
    fixed: np.ndarray
    k: np.ndarray
    p: np.ndarray
    r: np.ndarray

    @property
    def N(self) -> int:
        return self.objects.shape[0]


def _batch(designs, objects, tendon, locked) -> _Batch:
    """The arrays of a batch (see :func:`solve_equilibria`)."""
    if isinstance(designs, FingerDesign):
        designs = [designs]
    designs = list(designs)
    n = designs[0].n
    key, objects = encode_objects(objects, n, [getattr(d, "profiles", None) for d in designs])
    N = objects.shape[0]
    if any(d.n != n for d in designs):
        raise ValueError("all designs of a batch must have the same number of phalanges")
    if len(designs) == 1 and N > 1:
        dv = np.tile(design_vector(designs[0]), (N, 1))
        lo = np.tile(designs[0].lower, (N, 1))
        hi = np.tile(designs[0].upper, (N, 1))
        blim = None if designs[0].brake_limit is None else np.tile(designs[0].brake_limit, (N, 1))
    else:
        if len(designs) != N:
            raise ValueError(f"got {len(designs)} designs for {N} objects")
        dv = np.stack([design_vector(d) for d in designs])
        lo = np.stack([d.lower for d in designs])
        hi = np.stack([d.upper for d in designs])
        blim = None if any(d.brake_limit is None for d in designs) else np.stack([d.brake_limit for d in designs])
    f_final = np.broadcast_to(np.asarray(tendon, float), (N,)).copy()
    lk = np.full((N, n), np.nan) if locked is None else np.broadcast_to(np.asarray(locked, float), (N, n)).copy()
    # A joint whose range has zero width is held where a brake would hold it: it
    # is solved, checked and reported exactly as a joint locked at that angle.
    lk = np.where(np.isnan(lk) & (lo >= hi), lo, lk)
    is_locked = ~np.isnan(lk)
    sl = design_slices(n)
    return _Batch(
        n,
        objects,
        key,
        dv,
        lo,
        hi,
        blim,
        f_final,
        lk,
        np.where(is_locked, lk, lo),
        np.where(is_locked, lk, hi),
        is_locked,
        dv[:, sl["stiffness"]],
        dv[:, sl["preload"]],
        dv[:, sl["pulley_radii"]],
    )


def _free_path(k, p, r, lo, hi, free, fixed_q, f):
    """Contact-free equilibrium at tension(s) f: clip(p + f r/k) on free joints (the numeric
    twin of :func:`~.first_contact.free_posture`)."""
    q = np.clip(p + f[..., None] * r / k, lo, hi)
    return np.where(free, q, fixed_q)


def _open_posture(b: _Batch, ev: Evaluator):
    """Validity of each problem (the object clear of the palm and of the open finger):
    ``valid`` (N,), ``reason`` (N strings), the open posture ``q_open`` (N, n)."""
    reason = [""] * b.N
    palm = palm_clearance(b.objects, b.key)
    q_open = np.where(b.fixed, b.locked, np.clip(b.p, b.lo, b.hi))
    g_open = ev.gaps(q_open)
    in_palm = palm < 0
    in_finger = ~in_palm & (g_open.min(axis=1) < 0)
    valid = ~(in_palm | in_finger)
    for k in np.flatnonzero(in_palm):
        reason[k] = "object overlaps the palm"
    for k in np.flatnonzero(in_finger):
        reason[k] = "object overlaps the open finger"
    return valid, reason, q_open


def _free_closing(b: _Batch, ev: Evaluator, valid, q_open):
    """Stage 1: the exact free closing path to the first contact: ``hit`` (N,), the tension at
    first contact (the final one where none) ``f_touch`` (N,) and the posture there (N, n)."""
    free = ~b.fixed
    with np.errstate(divide="ignore", invalid="ignore"):
        f_lo = np.where(free, (b.lo_eff - b.p) * b.k / b.r, np.inf)  # leaves lower stop
        f_hi = np.where(free, (b.hi_eff - b.p) * b.k / b.r, -np.inf)  # reaches upper stop
    f_start = np.clip(np.min(np.where(free, np.maximum(f_lo, 0), np.inf), axis=1), 0, None)
    f_start = np.where(np.isfinite(f_start), f_start, 0.0)
    f_end = np.minimum(b.tendon, np.maximum(np.max(f_hi, axis=1), f_start))
    f_start = np.minimum(f_start, f_end)
    hit, f_touch = ev.first_contact(f_start, f_end, b.lo_eff, b.hi_eff, b.locked, free)
    hit &= valid
    f_a = np.where(hit, f_touch, b.tendon)
    q = _free_path(b.k, b.p, b.r, b.lo_eff, b.hi_eff, free, b.locked, np.where(hit, f_a, b.tendon))
    return hit, f_a, np.where(valid[:, None], q, q_open)


class _Closing:
    """Stages 2 and 3 on a batch: the continuation in tension, every step checked (see
    :mod:`.path`), then the polish, with the penalty stiffened where it found no consistent
    active set.  ``q`` (N, n), ``iterations`` (N,), ``broken`` (N strings: why the closing path
    broke, or ""), ``record`` the recorded paths (with ``SolverOptions.record_path``)."""

    def __init__(self, b: _Batch, ev: Evaluator, opt: SolverOptions, hit, f_touch, q, progress):
        self.b, self.ev, self.opt, self.progress = b, ev, opt, progress
        self.work, self.f_a, self.q, self.q_touch = hit.copy(), f_touch, q, q.copy()
        self.iterations = np.zeros(b.N, int)
        self.record = [[] for _ in range(b.N)] if opt.record_path else None
        self.broken = [""] * b.N

    def _box(self, rows):
        b = self.b
        return None if self.record is None else (b.lo_eff[rows], b.hi_eff[rows], b.fixed[rows])

    def _continuation(self, todo):
        b, opt = self.b, self.opt
        rec = None if self.record is None else [[] for _ in range(b.N)]
        q_new, it, stalled, why_path = follow_path(
            self.ev,
            projected_newton,
            self.q,
            self.f_a,
            b.tendon,
            b.lo_eff,
            b.hi_eff,
            b.fixed,
            todo,
            opt,
            self.progress,
            rec,
        )
        self.q = np.where(todo[:, None], q_new, self.q)
        self.iterations += it
        for k in np.flatnonzero(todo):
            self.broken[k] = why_path[k]
            if self.record is not None:
                self.record[k] = [(float(self.f_a[k]), self.q_touch[k].copy(), 0)] + rec[k]
        return stalled & todo

    def continuation(self):
        """Stage 2.  With ``contact_curvature``, a point whose descent stalls at some level (no
        step length decreased the potential, or the iterations ran out) follows the whole closing
        path again with the default model, from its first contact."""
        ev, opt = self.ev, self.opt
        if not opt.contact_curvature:
            ev.safe[:] = True
            self._continuation(self.work)
        elif ev.pair_phalanx is not None:
            # On a shaped object the rerun rescued 1 of 27 stalled points of the 41² box field and
            # cost 30 % of it: a stalled point goes on to the polish and the proof as it is.
            self._continuation(self.work)
        else:
            stalled = self._continuation(self.work)
            if stalled.any():
                ev.safe = stalled.copy()
                ev.kappa = np.where(stalled, opt.kappa, ev.kappa)
                self.q = np.where(stalled[:, None], self.q_touch, self.q)
                self._continuation(stalled)
        ev.set_tendon(self.b.tendon)

    def polish(self, valid):
        """Stage 3: the exact equilibrium from the penalty solution, and the path's last step to it
        checked.  Returns ``Polished`` with ``ok`` false where the path broke."""
        b, ev, opt = self.b, self.ev, self.opt
        broke = np.array([bool(r) for r in self.broken])
        res = polish(ev, self.q, b.lo_eff, b.hi_eff, b.fixed, b.fixed, valid & ~broke, opt)
        q_pen = self.q
        self.iterations += res.iterations
        # Where no consistent active set was found, the penalty solution was not
        # accurate enough to tell a touching contact from a nearly touching one (or
        # two contacts meeting at a joint): stiffen the penalty, descend again from
        # the penalty solution and polish once more.
        for _ in range(opt.kappa_rounds):
            retry = valid & ~res.ok & ~broke
            if not retry.any():
                break
            ev.kappa = np.where(retry, 10.0 * ev.kappa, ev.kappa)
            q2, it, _ = projected_newton(ev, q_pen, b.lo_eff, b.hi_eff, b.fixed, retry, opt, opt.grad_tol)
            self.iterations += it
            rows = np.flatnonzero(retry & self.work)
            step = check_steps(ev, rows, q_pen[rows], q2[rows], opt.penetration_tol, box=self._box(rows))
            for j, k in enumerate(rows):
                if step.clean[j] and self.record is not None:
                    record_step(self.record[k], b.tendon[k], step.followed[j], q2[k], step.snap[j])
                elif not step.clean[j]:
                    broke[k] = True
                    self.broken[k] = (
                        f"closing path broke at {b.tendon[k]:.6g} N (stiffer penalty): phalanx "
                        f"{step.phalanx[j]} would pass {step.depth[j] * M_TO_MM:.3g} mm into the "
                        f"object"
                    )
            retry &= ~broke
            q_pen = np.where(retry[:, None], q2, q_pen)
            res2 = polish(ev, q_pen, b.lo_eff, b.hi_eff, b.fixed, b.fixed, retry, opt)
            self.iterations += np.where(retry, res2.iterations, 0)
            for arr, new in zip(
                (res.q, res.lam, res.active, res.hold, res.bound),
                (res2.q, res2.lam, res2.active, res2.hold, res2.bound),
            ):
                arr[retry] = new[retry]
            res.merged[retry] = res2.merged[retry]
            res.ok = np.where(retry, res2.ok, res.ok)
            for k in np.flatnonzero(retry):
                res.why[k] = res2.why[k]
        # the last step of the path: from the penalty solution to the exact equilibrium
        rows = np.flatnonzero(self.work & res.ok & ~broke)
        step = check_steps(ev, rows, q_pen[rows], res.q[rows], opt.penetration_tol, box=self._box(rows))
        for j, k in enumerate(rows):
            if not step.clean[j]:
                broke[k] = True
                self.broken[k] = (
                    f"closing path broke in the exact solve at {b.tendon[k]:.6g} N: phalanx "
                    f"{step.phalanx[j]} would pass {step.depth[j] * M_TO_MM:.3g} mm into the object"
                )
            elif self.record is not None:
                record_step(self.record[k], b.tendon[k], step.followed[j], res.q[k], step.snap[j])
        res.ok &= ~broke
        return res

    def paths(self) -> list[ClosingPath] | None:
        """The recorded closing paths (None unless recorded)."""
        if self.record is None:
            return None
        n = self.b.n
        return [
            ClosingPath(
                np.array([f for f, _, _ in r]),
                np.array([x for _, x, _ in r]).reshape(-1, n),
                np.array([s == 1 for _, _, s in r], bool),
                np.array([s == 2 for _, _, s in r], bool),
            )
            for r in self.record
        ]


def solve_equilibria(
    designs, objects, tendon, locked=None, options: SolverOptions | None = None, progress=None
) -> BatchEquilibrium:
    """Solve a batch of finger–object equilibria.

    Parameters
    ----------
    designs : FingerDesign or sequence of FingerDesign
        One design for all problems, or one per problem (same phalanx count).
    objects : array_like, shape (N, 3) or (3,); Shape; sequence of Shape; or ObjectPoses
        Circles as rows ``[centre_x, centre_y, radius]`` per problem [m]; or the object as a
        :class:`~finger_opt.model.shape.Shape` placed in the palm frame (a box, a rounded box, a
        rounded polygon, a circle), one for every problem or one per problem (same vertex count);
        or one shape at N poses (:class:`~finger_opt.model.finger_object.ObjectPoses`, the fast
        form for a field).  A circle with capsule phalanges runs today's kernels, to the bit; any
        other shape, or a design with ``profiles``, the pair kernels of
        :mod:`finger_opt.model.finger_object` (design §2–3).
    tendon : float or array_like, shape (N,)
        Tendon tension [N].
    locked : array_like, shape (n,) or (N, n), optional
        Locked joint angles [rad], NaN for free joints.
    options : SolverOptions, optional
    progress : callable, optional
        Called with a fraction in [0, 1] as the continuation advances.

    Returns
    -------
    BatchEquilibrium
    """
    opt = options or SolverOptions()
    b = _batch(designs, objects, tendon, locked)
    ev = Evaluator(b.key, b.dv.T.copy(), b.objects.T.copy(), b.tendon, opt)
    valid, reason, q_open = _open_posture(b, ev)
    closing = _Closing(b, ev, opt, *_free_closing(b, ev, valid, q_open), progress)
    closing.continuation()
    res = closing.polish(valid)
    converged = valid & res.ok
    for k in np.flatnonzero(valid & ~res.ok):
        reason[k] = closing.broken[k] or res.why[k] or "polish did not converge"
    out = prove(
        ev,
        opt,
        res,
        converged,
        valid,
        reason,
        b.lo_eff,
        b.hi_eff,
        b.k,
        b.p,
        b.r,
        b.tendon,
        closing.iterations,
        b.brake_limit,
    )
    out.path = closing.paths()
    return out


def solve_equilibrium(
    design: FingerDesign,
    object_center,
    object_radius: float | None,
    tendon: float,
    locked=None,
    options: SolverOptions | None = None,
) -> Equilibrium:
    """Solve one finger–object equilibrium.

    Parameters
    ----------
    design : FingerDesign
    object_center : array_like, shape (2,), or Shape
        Object centre in the palm frame [m]; or the placed object itself (any
        :class:`~finger_opt.model.shape.Shape`), with ``object_radius`` None.
    object_radius : float or None
        [m]
    tendon : float
        Tendon tension [N].
    locked : array_like, shape (n,), optional
        Locked joint angles [rad], NaN for free joints.

    Returns
    -------
    Equilibrium
    """
    if isinstance(object_center, (Shape, ObjectPoses)):
        obj = object_center
    else:
        obj = np.array([[object_center[0], object_center[1], object_radius]], float)
    batch = solve_equilibria(design, obj, tendon, locked=locked, options=options)
    return batch.point_result(0)
