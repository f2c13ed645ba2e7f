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

import os
from dataclasses import dataclass, field

import numpy as np

from ..model.design import FingerDesign, design_vector
from ..model.finger import mapped
from . import kernels
from .follow import path_step_kernel, push_out_kernel
from .path import ClosingPath, check_steps, follow_path, record_step


@dataclass(frozen=True)
class SolverOptions:
    """Tolerances and iteration limits of the equilibrium solver (SI units).

    Attributes
    ----------
    kappa : float
        Penalty stiffness of the descent stage [N/m]; penetrations there are
        about force/kappa, removed by the polish.
    max_penalty_penetration : float
        Largest penalty penetration, as a fraction of the shortest link, that
        the polish is trusted to remove.  Where the descent at the final
        tension penetrates deeper (a small finger pulled hard), κ is raised
        tenfold and the descent repeated from there, up to ``kappa_rounds``
        times: with a deep penetration the contacts and stops suggested by the
        penalty solution need not be those of the exact equilibrium.
    kappa_rounds : int
        Also the number of times a point whose polish found no consistent
        active set is retried with a tenfold stiffer penalty.
    free_path_samples : int
        Samples of the contact-free closing path.
    bisection_steps : int
        Bisection steps locating the first contact on that path.
    continuation_steps : int
        Tension increments from first contact to the final tension.
    max_newton : int
        Projected-Newton iterations per increment.
    trust_radius : float
        Largest joint change per Newton iteration [rad]; keeps the descent
        close to the physical (gradient-flow) path.
    newton_block : int
        Descent iterations per compiled kernel call (see :mod:`.kernels`);
        0 (the default) runs the whole descent of a tension level in one call
        that stops each point as soon as it converges.
    line_search_steps : int
        Step lengths 1, 1/2, ..., 2^-(steps-1) tried at once by the line search.
    polish_radius : float
        Largest joint change the exact polish may make to the descent
        solution [rad] (raised to five times the penetration over the
        shortest link where the penalty penetration is larger); a larger one means the active set guessed from the
        penalty solution was wrong, and the point is reported as failed
        rather than accepted from another basin.
    grad_tol : float
        Projected-gradient tolerance of the descent at the final tension [N·m].
    level_grad_tol : float
        The same at intermediate tensions, which only have to keep the finger
        in the right basin [N·m].
    active_gap : float
        Largest gap at which a contact enters the polish's active set [m]; the
        threshold is three times the deepest penalty penetration of the point,
        capped by this.
    max_polish : int
        Active-set corrections in the polish.
    residual_tol, residual_rel_tol : float
        Largest accepted eq. 25 residual: ``residual_tol`` [N·m], or
        ``residual_rel_tol`` times the largest torque in eq. 25 (tendon, spring,
        stop or brake torque of any joint) where that is larger — rounding alone
        leaves a residual of about 1e-16 of that torque, so a fixed tolerance
        would reject stiff springs or high tensions (the tolerance each answer
        was checked against is its ``residual_tol``).
    penetration_tol : float
        Largest accepted penetration [m].
    force_tol : float
        Largest accepted negative normal force or wrong-sign stop torque [N, N·m].
    hessian_tol : float
        Smallest accepted eigenvalue of the reduced Hessian [N·m/rad].
    polish_block : int
        KKT Newton steps per compiled kernel call; the polish allows
        ``polish_calls`` calls per active-set round.
    polish_calls : int
    path_refinements : int
        Times a continuation step whose path would pass through the object is
        halved before the point is reported not converged (see :mod:`.path`).
    record_path : bool
        Keep every problem's checked closing path (``BatchEquilibrium.path``).
    contact_curvature : bool
        Let the descent's Newton model keep the exact curvature also where it is
        convex only together with the penalty of the contacts penetrating at the
        iterate (those contacts then stay closed in the model), instead of falling
        back to the springs' curvature there (on by default).  The fallback
        converges only linearly where the contact curvature makes the exact
        Hessian indefinite along a contact normal; keeping it takes about a third
        fewer descent iterations on wrapping fingers, and on the benchmark grids
        agrees with a ten-times finer continuation at every point, where the
        fallback alone differs from it at a few.  A point whose descent stalls
        with it follows the whole closing path again with the fallback model;
        ``False`` uses the fallback throughout.
    threads : int
        Threads over which large batches are evaluated (default: the
        machine's cores, at most 8).
    """

    kappa: float = 3e4
    max_penalty_penetration: float = 2e-3
    kappa_rounds: int = 3
    free_path_samples: int = 96
    bisection_steps: int = 5
    continuation_steps: int = 4
    max_newton: int = 60
    trust_radius: float = 0.1
    line_search_steps: int = 12
    polish_radius: float = 0.02
    grad_tol: float = 1e-9
    level_grad_tol: float = 1e-6
    active_gap: float = 1e-4
    max_polish: int = 8
    residual_tol: float = 1e-9
    residual_rel_tol: float = 1e-12
    penetration_tol: float = 1e-9
    force_tol: float = 1e-9
    hessian_tol: float = 1e-9
    newton_block: int = 0
    polish_block: int = 5
    polish_calls: int = 6
    contact_curvature: bool = True
    path_refinements: int = 4
    record_path: bool = False
    threads: int = field(default_factory=lambda: max(1, min(8, os.cpu_count() or 1)))


@dataclass(frozen=True)
class Contact:
    """One active finger–object contact.

    Attributes
    ----------
    phalanx : int
        1 = proximal.  A contact exactly at the joint between phalanges ``i``
        and ``i+1`` is reported once, on phalanx ``i`` with ``region='joint'``.
    point : ndarray, shape (2,)
        Contact point in the palm frame [m].
    normal : ndarray, shape (2,)
        Unit normal from the finger into the object.
    normal_force : float
        Normal force magnitude [N] (≥ 0).
    u, v : float
        Contact point in the phalanx frame [m] (eq. 9).
    phi : float
        Angle of the normal from the phalanx's ``a_x`` [rad] (90° on the pad).
    region : {'pad', 'inboard end', 'outboard end', 'joint'}
        Where on the capsule the contact lies.
    """

    phalanx: int
    point: np.ndarray
    normal: np.ndarray
    normal_force: float
    u: float
    v: float
    phi: float
    region: str

    @property
    def force_on_object(self) -> np.ndarray:
        """Force the finger applies on the object at this contact [N], shape (2,)."""
        return self.normal_force * self.normal


@dataclass
class Equilibrium:
    """A solved (or failed) equilibrium of one finger against one object.

    Attributes
    ----------
    converged : bool
        True only if every check of the module docstring passed.
    reason : str
        Empty when converged; otherwise why not (or why the point is invalid).
    valid : bool
        False when the object overlaps the palm or the open finger (not solved).
    q : ndarray, shape (n,)
        Joint angles [rad] (NaN when not converged).
    tendon : float
        Tendon tension [N].
    contacts : list of Contact
    force_on_object : ndarray, shape (2,)
        Resultant force of the finger on the object [N].
    joint_limit_torque : ndarray, shape (n,)
        Holding torque of each joint stop in eq. 25's sense [N·m]
        (positive at an upper stop); 0 for joints off their stops.
    at_limit : list of {'lower', 'upper', None}
    brake_torque : ndarray, shape (n,)
        Holding torque of each locked joint's brake, eq. 25 [N·m]; 0 elsewhere.
    locked : ndarray of bool, shape (n,)
    brake_holds : ndarray of bool or None
        For locked joints with a brake limit: |brake torque| ≤ limit.
    residual : float
        max |eq. 25 residual| [N·m].
    min_gap : float
        Smallest phalanx–object gap [m] (negative = penetration).
    min_reduced_eig : float
        Smallest eigenvalue of the reduced Hessian [N·m/rad] (≥ 0: local minimum).
    iterations : int
        Newton iterations spent on this point (descent and polish).
    residual_tol : float
        The residual tolerance this answer was checked against [N·m]
        (``SolverOptions.residual_tol``, relative to the torques involved).
    path : ClosingPath or None
        The checked closing path (with ``SolverOptions.record_path``).
    """

    converged: bool
    reason: str
    valid: bool
    q: np.ndarray
    tendon: float
    contacts: list[Contact] = field(default_factory=list)
    force_on_object: np.ndarray = field(default_factory=lambda: np.zeros(2))
    joint_limit_torque: np.ndarray = field(default_factory=lambda: np.zeros(0))
    at_limit: list = field(default_factory=list)
    brake_torque: np.ndarray = field(default_factory=lambda: np.zeros(0))
    locked: np.ndarray = field(default_factory=lambda: np.zeros(0, bool))
    brake_holds: np.ndarray | None = None
    residual: float = float("nan")
    min_gap: float = float("nan")
    min_reduced_eig: float = float("nan")
    iterations: int = 0
    residual_tol: float = float("nan")
    path: ClosingPath | None = None


@dataclass
class BatchEquilibrium:
    """Equilibria of a batch of N problems, as arrays (shapes in brackets).

    ``q`` (N, n) [rad]; ``lam`` (N, n) normal force per phalanx [N];
    ``active`` (N, n) contact flags; ``hold`` (N, n) eq.-25 holding torques of
    stops and brakes [N·m]; ``bound`` (N, n) −1 lower stop, +1 upper stop, 0 off,
    2 locked; ``converged``, ``valid`` (N,); ``reason`` list of N strings;
    ``residual``, ``min_gap``, ``min_reduced_eig`` (N,); ``force_on_object``
    (N, 2) [N]; ``normal`` (N, 2, n); ``point`` (N, 2, n) [m]; ``u``, ``v``,
    ``t``, ``phi`` (N, n); ``iterations`` (N,); ``merged`` (N, n) contact on phalanx j also
    touching phalanx j+1 at their shared joint; ``residual_tol`` (N,) the residual
    tolerance each point was checked against [N·m]; ``path`` list of N
    :class:`~.path.ClosingPath` (with ``SolverOptions.record_path``, else None).
    """

    q: np.ndarray
    lam: np.ndarray
    active: np.ndarray
    hold: np.ndarray
    bound: np.ndarray
    converged: np.ndarray
    valid: np.ndarray
    reason: list
    residual: np.ndarray
    min_gap: np.ndarray
    min_reduced_eig: np.ndarray
    force_on_object: np.ndarray
    normal: np.ndarray
    point: np.ndarray
    u: np.ndarray
    v: np.ndarray
    t: np.ndarray
    phi: np.ndarray
    tendon: np.ndarray
    iterations: np.ndarray
    merged: np.ndarray
    brake_limit: np.ndarray | None = None
    residual_tol: np.ndarray | None = None
    path: list | None = None

    def __len__(self) -> int:
        return len(self.converged)

    def point_result(self, k: int) -> Equilibrium:
        """The k-th problem as an :class:`Equilibrium`."""
        n = self.q.shape[1]
        locked = self.bound[k] == 2
        if not self.converged[k]:
            return Equilibrium(converged=False, reason=self.reason[k], valid=bool(self.valid[k]),
                               q=np.full(n, np.nan), tendon=float(self.tendon[k]),
                               joint_limit_torque=np.full(n, np.nan),
                               at_limit=[None] * n, brake_torque=np.full(n, np.nan),
                               locked=locked, residual=float(self.residual[k]),
                               min_gap=float(self.min_gap[k]), iterations=int(self.iterations[k]),
                               residual_tol=self._res_tol(k),
                               path=None if self.path is None else self.path[k])
        contacts = []
        for j in np.flatnonzero(self.active[k]):
            t = self.t[k, j]
            if t <= 0.0:
                region = "inboard end"
            elif t >= 1.0:
                region = "joint" if (j + 1 < n and self.active_merged(k, j)) else "outboard end"
            else:
                region = "pad"
            contacts.append(Contact(phalanx=int(j + 1), point=self.point[k, :, j].copy(),
                                    normal=self.normal[k, :, j].copy(),
                                    normal_force=float(self.lam[k, j]), u=float(self.u[k, j]),
                                    v=float(self.v[k, j]), phi=float(self.phi[k, j]),
                                    region=region))
        at_limit = [{-1: "lower", 1: "upper"}.get(int(b)) for b in self.bound[k]]
        limit_t = np.where(np.abs(self.bound[k]) == 1, self.hold[k], 0.0)
        brake_t = np.where(locked, self.hold[k], 0.0)
        holds = None
        if self.brake_limit is not None and locked.any():
            holds = np.where(locked, np.abs(brake_t) <= self.brake_limit[k] + 1e-12, True)
        return Equilibrium(converged=True, reason="", valid=True, q=self.q[k].copy(),
                           tendon=float(self.tendon[k]), contacts=contacts,
                           force_on_object=self.force_on_object[k].copy(),
                           joint_limit_torque=limit_t, at_limit=at_limit, brake_torque=brake_t,
                           locked=locked, brake_holds=holds, residual=float(self.residual[k]),
                           min_gap=float(self.min_gap[k]),
                           min_reduced_eig=float(self.min_reduced_eig[k]),
                           iterations=int(self.iterations[k]), residual_tol=self._res_tol(k),
                           path=None if self.path is None else self.path[k])

    def _res_tol(self, k: int) -> float:
        return float("nan") if self.residual_tol is None else float(self.residual_tol[k])

    def active_merged(self, k: int, j: int) -> bool:
        """Whether the contact on phalanx j+1 (0-based j) also touches phalanx j+2 at their joint."""
        return bool(self.merged[k, j])


# ---------------------------------------------------------------------------------------------
def _bucket(count: int) -> int:
    """Batch size a kernel is mapped to: ``count`` rounded up to one of eight sizes per
    octave (at most 12.5 % padding, and few distinct maps to build)."""
    if count <= 8:
        return max(count, 1)
    step = 1 << max((count - 1).bit_length() - 3, 0)
    return -(-count // step) * step


class _Evaluator:
    """Batched evaluation of the compiled solver kernels on subsets of a batch of N problems.

    Each call takes the indices of the problems still working, pads them to a
    bucket of a few sizes per octave (so only a handful of mapped Functions are ever built)
    and evaluates the kernel on that subset only: a point that has converged
    costs nothing more.
    """

    def __init__(self, n: int, design_cols: np.ndarray, obj_cols: np.ndarray,
                 tendon: np.ndarray, opt: "SolverOptions"):
        self.n, self.N = n, design_cols.shape[1]
        self.opt = opt
        self.D_np = design_cols  # (D, N)
        self.O_np = obj_cols     # (3, N)
        # row-major copies: gathering the rows of a subset is a contiguous copy
        self.D_rows = np.ascontiguousarray(design_cols.T)
        self.O_rows = np.ascontiguousarray(obj_cols.T)
        self._descent = (kernels.descent_loop(n, opt.max_newton, opt.line_search_steps)
                         if opt.newton_block <= 0 else
                         kernels.descent_block(n, opt.newton_block, opt.line_search_steps))
        self._descent_safe = None       # the conservative model, built on first need
        # points that follow the conservative Newton model throughout (see solve_equilibria)
        self.safe = np.zeros(self.N, bool)
        self._polish = kernels.polish_block(n, opt.polish_block)
        self._polish_loop = (kernels.polish_loop(n, opt.polish_block, opt.polish_calls)
                             if opt.polish_block > 0 and opt.polish_calls > 0 else None)
        self._kkt = kernels.kkt_kernel(n)
        self._gaps = kernels.gaps_kernel(n)
        self._first = kernels.first_contact_kernel(n, opt.free_path_samples, opt.bisection_steps)
        self.kappa = np.full(self.N, opt.kappa)
        self._path = None
        self._push = None
        self._step1 = {}
        self.set_tendon(tendon)

    def set_tendon(self, tendon: np.ndarray):
        self.F = np.broadcast_to(np.asarray(tendon, float), (self.N,)).reshape(1, -1)

    def _call(self, kernel: "kernels.Packed", idx: np.ndarray, cols: list[np.ndarray]) -> list[np.ndarray]:
        """Evaluate a packed kernel on inputs ``cols`` (each (rows, len(idx))), padded to a bucket.

        Returns each output as an array (len(idx), *shape).
        """
        m = idx.size
        if kernel.batch is not None:
            # one row per point, straight into the compiled C loop
            z = np.concatenate([np.asarray(c, float).reshape(-1, m).T for c in cols], axis=1)
            return kernel.split(kernel.batch(z, threads=self.opt.threads).T)
        size = _bucket(m)
        z = np.concatenate([np.asarray(c, float).reshape(-1, m) for c in cols], axis=0)
        if size > m:
            z = np.concatenate([z, np.repeat(z[:, :1], size - m, axis=1)], axis=1)
        y = mapped(kernel.fn, size, threads=self.opt.threads)(z)
        return kernel.split(np.asarray(y)[:, :m])

    def descent(self, idx, q, lo, hi, fixed, done, grad_tol: float, safe: bool = False):
        """One block of projected-Newton iterations on problems ``idx``; arrays (len(idx), n).
        ``safe``: with the conservative Newton model (see :func:`kernels.descent_block`)."""
        m = idx.size
        o = self.opt
        gt = np.broadcast_to(np.asarray(grad_tol, float), (self.N,))[idx].reshape(1, -1)
        cols = [q.T, lo.T, hi.T, fixed.T.astype(float), done.reshape(1, -1).astype(float),
                self.D_rows[idx].T, self.O_rows[idx].T, self.F[:, idx],
                self.kappa[idx].reshape(1, -1), gt, np.full((1, m), o.trust_radius)]
        kernel = self._descent
        if safe:
            if self._descent_safe is None:
                self._descent_safe = (
                    kernels.descent_loop(self.n, o.max_newton, o.line_search_steps, penalised=False)
                    if o.newton_block <= 0 else
                    kernels.descent_block(self.n, o.newton_block, o.line_search_steps, penalised=False))
            kernel = self._descent_safe
        qn, dn, st, it = self._call(kernel, idx, cols)
        return qn, dn > 0.5, st > 0.5, it.astype(int)

    def descent_step(self, idx, q, lo, hi, fixed, done, grad_tol):
        """One projected-Newton iteration on problems ``idx`` (as :meth:`descent`, each with its
        own Newton model; ``grad_tol`` (len(idx),)): the descent's iterates one at a time,
        ``q_out, done``."""
        o = self.opt
        q_out, done_out = q.copy(), done.copy()
        for safe in (False, True):
            sel = np.flatnonzero(self.safe[idx] == safe)
            if sel.size == 0:
                continue
            if safe not in self._step1:
                self._step1[safe] = kernels.descent_loop(self.n, 1, o.line_search_steps, penalised=not safe)
            rows = idx[sel]
            gt = np.broadcast_to(np.asarray(grad_tol, float), idx.shape)[sel].reshape(1, -1)
            cols = [q[sel].T, lo[sel].T, hi[sel].T, fixed[sel].T.astype(float),
                    done[sel].reshape(1, -1).astype(float), self.D_rows[rows].T, self.O_rows[rows].T,
                    self.F[:, rows], self.kappa[rows].reshape(1, -1), gt, np.full((1, sel.size), o.trust_radius)]
            qn, dn, _, _ = self._call(self._step1[safe], rows, cols)
            q_out[sel], done_out[sel] = qn, dn > 0.5
        return q_out, done_out

    def polish(self, idx, q, lam, active, bound, bound_q):
        """One block of KKT Newton steps on problems ``idx``; arrays (len(idx), n)."""
        cols = [q.T, lam.T, active.T.astype(float), bound.T.astype(float), bound_q.T,
                self.D_rows[idx].T, self.O_rows[idx].T, self.F[:, idx]]
        qn, ln, conv = self._call(self._polish, idx, cols)
        return qn, ln, conv > 0.5

    def polish_all(self, idx, q, lam, active, bound, bound_q):
        """KKT Newton steps on problems ``idx`` until each converges, at most
        ``polish_calls`` blocks of ``polish_block``: ``q, lam, converged`` and the
        number of blocks each took (as calling :meth:`polish` until converged)."""
        cols = [q.T, lam.T, active.T.astype(float), bound.T.astype(float), bound_q.T,
                self.D_rows[idx].T, self.O_rows[idx].T, self.F[:, idx]]
        qn, ln, conv, blocks = self._call(self._polish_loop, idx, cols)
        return qn, ln, conv > 0.5, blocks.astype(int)

    def kkt(self, q, lam, idx=None):
        """KKT pieces ``grad_V, gap, dgap, hess_L, t`` at (q, lam) (m, n) of problems ``idx``
        (default: the whole batch)."""
        idx = np.arange(self.N) if idx is None else idx
        return tuple(self._call(self._kkt, idx, [q.T, lam.T, self.D_rows[idx].T, self.O_rows[idx].T,
                                                 self.F[:, idx]]))

    def first_contact(self, f_start, f_end, lo, hi, locked_q, free):
        """``hit`` (N,) and the tension just before first contact (N,) on the free path."""
        idx = np.arange(self.N)
        cols = [f_start.reshape(1, -1), f_end.reshape(1, -1), self.D_np, self.O_np, lo.T, hi.T,
                np.nan_to_num(locked_q).T, free.T.astype(float)]
        hit, f = self._call(self._first, idx, cols)
        return hit > 0.5, f

    def path_kernel(self) -> "kernels.Packed":
        """The compiled step check of :mod:`.path` (built on first use)."""
        if self._path is None:
            self._path = path_step_kernel(self.n)
        return self._path

    def push_kernel(self) -> "kernels.Packed":
        """The compiled push-out of :mod:`.path`'s followed paths (built on first use)."""
        if self._push is None:
            self._push = push_out_kernel(self.n)
        return self._push

    def gaps(self, q):
        """Gaps (N, n) at postures q (N, n) of this batch."""
        return self.gaps_many(q, self.D_np, self.O_np)

    def gaps_many(self, qs, D, O):
        """Gaps (M, n) at postures qs (M, n) with design and object columns D, O (·, M)."""
        idx = np.arange(qs.shape[0])
        return self._call(self._gaps, idx, [qs.T, D, O])[0]


def _free_path(k, p, r, lo, hi, free, fixed_q, f):
    """Contact-free equilibrium at tension(s) f: clip(p + f r/k) on free joints."""
    q = np.clip(p + f[..., None] * r / k, lo, hi)
    return np.where(free, q, fixed_q)


def solve_equilibria(designs, objects, tendon, locked=None, options: SolverOptions | None = None,
                     progress=None) -> BatchEquilibrium:
    """Solve a batch of finger–object equilibria.

    Parameters
    ----------
    designs : FingerDesign or sequence of FingerDesign
        One design for all problems, or one per problem (same phalanx count).
    objects : array_like, shape (N, 3) or (3,)
        Object ``[centre_x, centre_y, radius]`` per problem [m].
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
    objects = np.atleast_2d(np.asarray(objects, float))
    N = objects.shape[0]
    if isinstance(designs, FingerDesign):
        designs = [designs]
    designs = list(designs)
    n = designs[0].n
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
        blim = (None if any(d.brake_limit is None for d in designs)
                else np.stack([d.brake_limit for d in designs]))
    f_final = np.broadcast_to(np.asarray(tendon, float), (N,)).copy()
    lk = np.full((N, n), np.nan) if locked is None else np.broadcast_to(
        np.asarray(locked, float), (N, n)).copy()
    # A joint whose range has zero width is held where a brake would hold it: it
    # is solved, checked and reported exactly as a joint locked at that angle.
    lk = np.where(np.isnan(lk) & (lo >= hi), lo, lk)
    is_locked = ~np.isnan(lk)
    lo_eff = np.where(is_locked, lk, lo)
    hi_eff = np.where(is_locked, lk, hi)
    fixed = is_locked
    kk = dv[:, 2 * n:3 * n]
    pp = dv[:, 3 * n:4 * n]
    rr = dv[:, n:2 * n]
    free = ~fixed

    D, O = dv.T.copy(), objects.T.copy()
    ev = _Evaluator(n, D, O, f_final, opt)

    reason = [""] * N
    valid = np.ones(N, bool)
    # --- validity: palm and open posture -------------------------------------------------
    palm = objects[:, 1] - objects[:, 2]
    q_open = np.where(is_locked, lk, np.clip(pp, lo, hi))
    g_open = ev.gaps(q_open)
    in_palm = palm < 0
    in_finger = ~in_palm & (g_open.min(axis=1) < 0)
    valid &= ~(in_palm | in_finger)
    for k in np.flatnonzero(in_palm):
        reason[k] = "object overlaps the palm"
    for k in np.flatnonzero(in_finger):
        reason[k] = "object overlaps the open finger"

    # --- 1. free closing path --------------------------------------------------------------
    with np.errstate(divide="ignore", invalid="ignore"):
        f_lo = np.where(free, (lo_eff - pp) * kk / rr, np.inf)   # leaves lower stop
        f_hi = np.where(free, (hi_eff - pp) * kk / rr, -np.inf)  # reaches upper stop
    f_start = np.clip(np.min(np.where(free, np.maximum(f_lo, 0), np.inf), axis=1), 0, None)
    f_start = np.where(np.isfinite(f_start), f_start, 0.0)
    f_end = np.minimum(f_final, np.maximum(np.max(f_hi, axis=1), f_start))
    f_start = np.minimum(f_start, f_end)
    hit, f_touch = ev.first_contact(f_start, f_end, lo_eff, hi_eff, lk, free)
    hit &= valid
    f_a = np.where(hit, f_touch, f_final)
    q = _free_path(kk, pp, rr, lo_eff, hi_eff, free, lk, np.where(hit, f_a, f_final))
    q = np.where(valid[:, None], q, q_open)

    # --- 2. continuation in tension, every step checked (see .path) --------------------
    iters = np.zeros(N, int)
    work = hit.copy()
    q_touch = q.copy()
    record = [[] for _ in range(N)] if opt.record_path else None
    path_broken = [""] * N

    def continuation(todo):
        nonlocal q, iters
        rec = None if record is None else [[] for _ in range(N)]
        q_new, it, stalled, why_path = follow_path(ev, _projected_newton, q, f_a, f_final, lo_eff, hi_eff,
                                                   fixed, todo, opt, progress, rec)
        q = np.where(todo[:, None], q_new, q)
        iters += it
        for k in np.flatnonzero(todo):
            path_broken[k] = why_path[k]
            if record is not None:
                record[k] = [(float(f_a[k]), q_touch[k].copy(), 0)] + rec[k]
        return stalled & todo

    # With ``contact_curvature``, a point whose descent stalls at some level (no
    # step length decreased the potential, or the iterations ran out) follows the
    # whole closing path again with the default model, from its first contact.
    if not opt.contact_curvature:
        ev.safe[:] = True
        continuation(work)
    else:
        stalled = continuation(work)
        if stalled.any():
            ev.safe = stalled.copy()
            ev.kappa = np.where(stalled, opt.kappa, ev.kappa)
            q = np.where(stalled[:, None], q_touch, q)
            continuation(stalled)
    ev.set_tendon(f_final)
    broke = np.array([bool(r) for r in path_broken])

    # --- 3. polish -------------------------------------------------------------------------
    res = _polish(ev, q, lo_eff, hi_eff, fixed, is_locked, valid & ~broke, opt)
    q_pen = q
    q, lam, active, hold, bound, ok, why, merged, pit = res
    iters += pit
    # Where no consistent active set was found, the penalty solution was not
    # accurate enough to tell a touching contact from a nearly touching one (or
    # two contacts meeting at a joint): stiffen the penalty, descend again from
    # the penalty solution and polish once more.
    for _ in range(opt.kappa_rounds):
        retry = valid & ~ok & ~broke
        if not retry.any():
            break
        ev.kappa = np.where(retry, 10.0 * ev.kappa, ev.kappa)
        q2, it, _ = _projected_newton(ev, q_pen, lo_eff, hi_eff, fixed, retry, opt, opt.grad_tol)
        iters += it
        rows = np.flatnonzero(retry & work)
        step = check_steps(ev, rows, q_pen[rows], q2[rows], opt.penetration_tol,
                           box=None if record is None else (lo_eff[rows], hi_eff[rows], fixed[rows]))
        for j, k in enumerate(rows):
            if step.clean[j] and record is not None:
                record_step(record[k], f_final[k], step.followed[j], q2[k], step.snap[j])
            elif not step.clean[j]:
                broke[k] = True
                path_broken[k] = (f"closing path broke at {f_final[k]:.6g} N (stiffer penalty): phalanx "
                                  f"{step.phalanx[j]} would pass {step.depth[j] * 1e3:.3g} mm into the object")
        retry &= ~broke
        q_pen = np.where(retry[:, None], q2, q_pen)
        res2 = _polish(ev, q_pen, lo_eff, hi_eff, fixed, is_locked, retry, opt)
        iters += np.where(retry, res2[8], 0)
        for arr, new in zip((q, lam, active, hold, bound), res2[:5]):
            arr[retry] = new[retry]
        merged[retry] = res2[7][retry]
        ok = np.where(retry, res2[5], ok)
        for k in np.flatnonzero(retry):
            why[k] = res2[6][k]
    # the last step of the path: from the penalty solution to the exact equilibrium
    rows = np.flatnonzero(work & ok & ~broke)
    step = check_steps(ev, rows, q_pen[rows], q[rows], opt.penetration_tol,
                       box=None if record is None else (lo_eff[rows], hi_eff[rows], fixed[rows]))
    for j, k in enumerate(rows):
        if not step.clean[j]:
            broke[k] = True
            path_broken[k] = (f"closing path broke in the exact solve at {f_final[k]:.6g} N: phalanx "
                              f"{step.phalanx[j]} would pass {step.depth[j] * 1e3:.3g} mm into the object")
        elif record is not None:
            record_step(record[k], f_final[k], step.followed[j], q[k], step.snap[j])
    ok &= ~broke
    converged = valid & ok
    for k in np.flatnonzero(valid & ~ok):
        reason[k] = path_broken[k] or why[k] or "polish did not converge"

    # --- 4. proof --------------------------------------------------------------------------
    all_idx = np.arange(N)
    gap, t, normal, point, uu, vv, phi = ev._call(kernels.geometry_kernel(n), all_idx, [q.T, D, O])
    f_c = np.zeros((N, 2 * n))
    f_c[:, 0::2] = np.where(active, lam, 0.0)
    tau_lim = np.where(np.abs(bound) == 1, hold, 0.0)
    tau_brk = np.where(bound == 2, hold, 0.0)
    # eq. 25 from Kane's contact Jacobian: independent of the gap gradients the solver used
    resid = ev._call(kernels.statics_kernel(n), all_idx,
                     [q.T, D, uu.T, vv.T, phi.T, f_c.T, f_final.reshape(1, -1), tau_brk.T, tau_lim.T])[0]
    resid_max = np.max(np.abs(resid), axis=1)
    res_tol = residual_tolerance(opt, torque_scale(q, kk, pp, rr, f_final, hold))
    min_gap = gap.min(axis=1)
    eig = _reduced_min_eig(ev, q, lam, active, bound, opt, np.flatnonzero(converged))
    with np.errstate(invalid="ignore"):
        bad_res = converged & ~(np.isfinite(resid_max) & (resid_max <= res_tol))
        bad_pen = converged & ~bad_res & (min_gap < -opt.penetration_tol)
        bad_eig = converged & ~bad_res & ~bad_pen & (eig < -opt.hessian_tol)
        bad_lim = converged & ~bad_res & ~bad_pen & ~bad_eig & (
            (q < lo_eff - 1e-12) | (q > hi_eff + 1e-12)).any(axis=1)
    for k in np.flatnonzero(bad_res):
        reason[k] = f"eq. 25 residual {resid_max[k]:.2e} N·m above its tolerance {res_tol[k]:.2e} N·m"
    for k in np.flatnonzero(bad_pen):
        reason[k] = f"penetration {-min_gap[k]:.2e} m above tolerance"
    for k in np.flatnonzero(bad_eig):
        reason[k] = "saddle point: not a stable equilibrium"
    for k in np.flatnonzero(bad_lim):
        reason[k] = "joint outside its limits"
    converged &= ~(bad_res | bad_pen | bad_eig | bad_lim)
    force = np.einsum("kij,kj->ki", normal, np.where(active, lam, 0.0))
    out = BatchEquilibrium(q=q, lam=np.where(active, lam, 0.0), active=active, hold=hold,
                           bound=bound, converged=converged, valid=valid, reason=reason,
                           residual=resid_max, min_gap=min_gap, min_reduced_eig=eig,
                           force_on_object=force, normal=normal, point=point, u=uu, v=vv, t=t, phi=phi,
                           tendon=f_final, iterations=iters, merged=merged, brake_limit=blim,
                           residual_tol=res_tol)
    if record is not None:
        out.path = [ClosingPath(np.array([f for f, _, _ in r]), np.array([x for _, x, _ in r]).reshape(-1, n),
                                np.array([b == 1 for _, _, b in r], bool), np.array([b == 2 for _, _, b in r], bool))
                    for r in record]
    return out


def torque_scale(q, k, p, r, f, hold=None) -> np.ndarray:
    """The largest torque in eq. 25 of each problem [N·m], shape (N,).

    The largest of the tendon torques ``r f``, the spring torques ``k (q − p)``
    and the stop or brake torques ``hold`` (the contact torques balance them);
    NaN postures count as 0.
    """
    f = np.asarray(f, float).reshape(-1, 1)
    terms = [np.abs(r * f), np.abs(k * (q - p))] + ([] if hold is None else [np.abs(hold)])
    return np.nan_to_num(np.max(np.concatenate(terms, axis=1), axis=1))


def residual_tolerance(opt: SolverOptions, scale) -> np.ndarray:
    """Accepted eq. 25 residual [N·m]: ``residual_tol``, or ``residual_rel_tol`` of the
    largest torque involved (``scale``, see :func:`torque_scale`) where that is larger."""
    return np.maximum(opt.residual_tol, opt.residual_rel_tol * np.asarray(scale, float))


def _projected_newton(ev: _Evaluator, q, lo, hi, fixed, work, opt: SolverOptions,
                      grad_tol: float):
    """Minimise the penalised potential over the box, for the points flagged in ``work``.

    Projected Newton (Bertsekas 1982) with an ε-binding set, a Newton model
    that predicts which contacts a step closes, a trust region on the joint
    step and an Armijo line search (:func:`.kernels.descent_block`), in blocks
    of ``newton_block`` iterations on the points not yet converged; the points
    flagged in ``ev.safe`` use the conservative Newton model.

    Returns
    -------
    q : ndarray, shape (N, n)
    iterations : ndarray of int, shape (N,)
    failed : ndarray of bool, shape (N,)
        The descent stalled with a large gradient or ran out of iterations.
    """
    N, n = q.shape
    q = q.copy()
    done = ~work
    iters = np.zeros(N, int)
    bad = np.zeros(N, bool)
    blocks = 1 if opt.newton_block <= 0 else -(-opt.max_newton // opt.newton_block)
    for _ in range(blocks):
        for safe in (False, True):
            idx = np.flatnonzero(~done & (ev.safe == safe))
            if idx.size == 0:
                continue
            qn, dn, stuck, it = ev.descent(idx, q[idx], lo[idx], hi[idx], fixed[idx], done[idx],
                                           grad_tol, safe)
            q[idx], done[idx], iters[idx] = qn, dn, iters[idx] + it
            bad[idx] |= stuck
        if done.all():
            break
    bad |= ~done
    return q, iters, bad


def _polish(ev: _Evaluator, q, lo, hi, fixed, is_locked, valid, opt: SolverOptions):
    """Exact KKT solve on the active set suggested by the penalty solution."""
    N, n = q.shape
    # our own copy: the caller keeps the penalty solution (the κ retry restarts from it)
    q = np.array(q, dtype=float, copy=True)
    # KKT data of the points to polish only (a retry polishes a few of the batch)
    gV, gap, dgap, hL = np.zeros((N, n)), np.full((N, n), np.inf), np.zeros((N, n, n)), np.zeros((N, n, n))
    t = np.zeros((N, n))
    rows0 = np.flatnonzero(valid)
    if rows0.size:
        for arr, new in zip((gV, gap, dgap, hL, t), ev.kkt(q[rows0], np.zeros((rows0.size, n)), rows0)):
            arr[rows0] = new
    # A contact belongs to the initial active set if it penetrates, or if its gap
    # is within a few penalty penetrations of zero (the polish moves the finger by
    # about that much); a contact clearly open in the penalty solution is open.
    depth = np.maximum(-gap.min(axis=1), 0.0)
    near_gap = np.minimum(opt.active_gap, np.maximum(3.0 * depth, opt.penetration_tol))
    active = (gap < near_gap[:, None]) & valid[:, None]
    lam = np.where(active, ev.kappa[:, None] * np.maximum(-gap, 0.0), 0.0)
    gap0, lam0 = gap.copy(), lam.copy()
    active_init = active.copy()
    tol_b = 1e-12
    at_lo = (np.abs(q - lo) <= tol_b) & ~fixed
    at_hi = (np.abs(q - hi) <= tol_b) & ~fixed
    bound_set = fixed | at_lo | at_hi
    bound_val = np.where(at_hi, hi, np.where(at_lo | fixed, np.where(fixed, lo, lo), q))
    q_descent = q.copy()
    at_lo_init, at_hi_init = at_lo.copy(), at_hi.copy()
    # The penalty solution sits about force/κ inside the object; on a short
    # phalanx that is a sizeable angle, so the radius the exact solve may move
    # scales with the penetration over the shortest link.
    links_min = ev.D_np[0:n].min(axis=0)
    radius = np.maximum(opt.polish_radius, 5.0 * np.maximum(-gap.min(axis=1), 0.0) / links_min)
    ok = np.zeros(N, bool)
    why = [""] * N
    merged = np.zeros((N, n), bool)
    iters = np.zeros(N, int)
    hold = np.zeros((N, n))

    def refresh(rows):
        # KKT data of the points still being corrected; the others keep theirs.
        if rows.size:
            out = ev.kkt(q[rows], lam[rows], rows)
            for arr, new in zip((gV, gap, dgap, hL, t), out):
                arr[rows] = new

    # Each round works on the rows still being corrected only (index arrays w, c):
    # a row that is ok, or invalid, keeps its state (apart from the clip at the end
    # of a round, which cannot change it).
    cols = np.arange(n)[None]
    for _round in range(opt.max_polish):
        w = np.flatnonzero(valid & ~ok)
        # A contact exactly at the joint between phalanges j and j+1 is one contact
        # touching both capsules' end caps: their gap functions coincide there, so
        # keep it on phalanx j only, or the KKT matrix is singular.
        if _round:
            # (in the first round the data at the descent solution are current: only
            # t is read before the next refresh, and it does not depend on lam)
            refresh(w)
        merged[w] &= active[w]    # a merged contact stays merged while it is held
        act_w, lam_w, mrg_w, t_w = active[w], lam[w], merged[w], t[w]
        for j in range(n - 1):
            dup = act_w[:, j] & act_w[:, j + 1] & (t_w[:, j] >= 1.0) & (t_w[:, j + 1] <= 0.0)
            mrg_w[:, j] |= dup
            act_w[:, j + 1] &= ~dup
            lam_w[:, j] += np.where(dup, lam_w[:, j + 1], 0.0)
            lam_w[:, j + 1] = np.where(dup, 0.0, lam_w[:, j + 1])
        active[w], lam[w], merged[w] = act_w, lam_w, mrg_w
        newton_w = np.zeros(w.size, bool)
        if ev._polish_loop is not None and w.size:
            # all blocks in one call, each point stopping when it converges
            qn, ln, newton_w, blocks = ev.polish_all(w, q[w], lam[w], active[w], bound_set[w],
                                                     bound_val[w])
            q[w], lam[w] = qn, ln
            iters[w] += opt.polish_block * blocks
        for _call in range(opt.polish_calls if ev._polish_loop is None else 0):
            sub = np.flatnonzero(~newton_w)
            if sub.size == 0:
                break
            idx = w[sub]
            qn, ln, conv = ev.polish(idx, q[idx], lam[idx], active[idx], bound_set[idx],
                                     bound_val[idx])
            q[idx], lam[idx], newton_w[sub] = qn, ln, conv
            iters[idx] += opt.polish_block
        refresh(w)
        q_w, lam_w, act_w, gap_w = q[w], lam[w], active[w], gap[w]
        bset_w, lo_w, hi_w = bound_set[w], lo[w], hi[w]
        stat = gV[w] - np.einsum("kji,kj->ki", dgap[w], lam_w)
        hold_w = np.where(bset_w, -stat, 0.0)
        hold[w] = hold_w
        # --- consistency of the active set --------------------------------------------
        neg = act_w & (lam_w < -opt.force_tol)
        pen = ~act_w & (gap_w < -opt.penetration_tol)
        atlo_w, athi_w = at_lo[w], at_hi[w]
        wrong_lo = atlo_w & (hold_w > opt.force_tol)     # lower stop must push in flexion: hold ≤ 0
        wrong_hi = athi_w & (hold_w < -opt.force_tol)    # upper stop resists flexion: hold ≥ 0
        out_lo = ~bset_w & (q_w < lo_w - 1e-12)
        out_hi = ~bset_w & (q_w > hi_w + 1e-12)
        consistent = ~(neg | pen | wrong_lo | wrong_hi | out_lo | out_hi).any(axis=1)
        near_w = np.max(np.abs(q_w - q_descent[w]), axis=1) <= radius[w]
        ok_w = consistent & newton_w & near_w
        ok[w] = ok_w
        if ok_w.all():
            break
        # the rows to change: every working row that is not ok yet
        ch = ~ok_w
        c = w[ch]
        neg, pen, wrong_lo, wrong_hi, out_lo, out_hi = (x[ch] for x in (neg, pen, wrong_lo, wrong_hi,
                                                                         out_lo, out_hi))
        newton_c, hold_c, act_c, lam_c = newton_w[ch], hold_w[ch], act_w[ch], lam_w[ch]
        atlo_c, athi_c, fixed_c = atlo_w[ch], athi_w[ch], fixed[c]
        # release the most negative contact / stop first: one change at a time avoids cycling
        act_c = np.where(neg, False, act_c)
        lam_c = np.where(neg, 0.0, lam_c)
        act_c = np.where(pen, True, act_c)
        # Newton cannot converge when stops and contacts together over-determine
        # the posture (the penalty solution pressed a stop-held finger into the
        # object): the exact equilibrium then has the finger just off its stops,
        # so release the stop that holds least (one per round) and let the bound
        # checks put it back if it was needed after all.
        held = (atlo_c | athi_c) & ~fixed_c
        weakest = np.argmin(np.where(held, np.abs(hold_c), np.inf), axis=1)
        stall = (~newton_c & held.any(axis=1))[:, None] & (cols == weakest[:, None])
        atlo_c = np.where(wrong_lo | stall, False, atlo_c) | out_lo
        athi_c = np.where(wrong_hi | stall, False, athi_c) | out_hi
        # Without a stop to release, a Newton failure means the contacts
        # over-determine the posture (a contact that was open, though near, in the
        # penalty solution was guessed active): release the contact that was most
        # open there, and restart from the descent solution.
        cstall = ~newton_c & ~held.any(axis=1) & (act_c.sum(axis=1) > 1)
        most_open = np.argmax(np.where(act_c, gap0[c], -np.inf), axis=1)
        drop = cstall[:, None] & (cols == most_open[:, None])
        act_c = act_c & ~drop
        q[c] = np.where(cstall[:, None], q_descent[c], q[c])
        lam_c = np.where(cstall[:, None], np.where(act_c, lam0[c], 0.0), np.where(drop, 0.0, lam_c))
        active[c], lam[c], at_lo[c], at_hi[c] = act_c, lam_c, atlo_c, athi_c
        bound_set[c] = fixed_c | atlo_c | athi_c
        bound_val[c] = np.where(athi_c, hi[c], lo[c])
        q = np.clip(q, lo, hi)
    # Over-determined contacts (as many touching phalanges as free joints or more, e.g. a
    # finger with locked joints wrapped round the object) make the KKT matrix
    # singular: the posture is fixed by the contacts but the forces are not
    # unique.  Solve those points as such: posture from the contact equations,
    # forces by non-negative least squares.
    for k in np.flatnonzero(valid & ~ok):
        sol = _overdetermined(ev, k, q_descent[k], lo[k], hi[k], fixed[k], active_init[k],
                              at_lo_init[k], at_hi_init[k], opt, radius[k])
        if sol is not None:
            q[k], lam[k], active[k], hold[k], at_lo[k], at_hi[k] = sol
            ok[k] = True
            merged[k] = False
    near = np.max(np.abs(q - q_descent), axis=1) <= radius
    for k in np.flatnonzero(valid & ~ok):
        why[k] = ("exact solve left the basin of the descent solution" if not near[k]
                  else "no consistent active set (contacts and joint stops) found")
    bound = np.where(fixed, 2, np.where(at_hi, 1, np.where(at_lo, -1, 0)))
    return q, lam, active, hold, bound, ok, why, merged, iters


def _overdetermined(ev: _Evaluator, k: int, q0, lo, hi, fixed, active, at_lo, at_hi,
                    opt: SolverOptions, radius: float):
    """Exact equilibrium of point ``k`` when its contacts and stops over-determine the posture.

    Gauss–Newton puts the active contacts exactly on the object with the held
    joints fixed; the multipliers come from ``scipy.optimize.nnls`` on the
    free joints' stationarity (the forces are then one of many that balance —
    the rigid model does not decide between them).  Returns ``(q, lam,
    active, hold, at_lo, at_hi)`` or None if this is not a consistent
    equilibrium either.
    """
    n = q0.size
    held = fixed | at_lo | at_hi
    free = ~held
    if not active.any() or active.sum() < free.sum():
        return None            # not over-determined: the regular polish applies
    # (imported here, past that test: scipy.optimize costs 0.3 s to import)
    from scipy.optimize import nnls
    idx = np.array([k])
    q = q0.copy()
    A = np.flatnonzero(active)
    for _ in range(30):
        gV, gap, dgap, _, _ = (a[0] for a in ev.kkt(q[None], np.zeros((1, n)), idx))
        g = gap[A]
        if np.max(np.abs(g)) <= 1e-15:
            break
        Jf = dgap[np.ix_(A, np.flatnonzero(free))]
        dq = np.zeros(n)
        dq[free] = -np.linalg.lstsq(Jf, g, rcond=None)[0]
        q = np.clip(q + dq, lo, hi)
    gV, gap, dgap, _, _ = (a[0] for a in ev.kkt(q[None], np.zeros((1, n)), idx))
    if np.max(np.abs(gap[A])) > opt.penetration_tol or np.max(np.abs(q - q0)) > radius:
        return None
    lam_a, res = nnls(dgap[np.ix_(A, np.flatnonzero(free))].T, gV[free])
    lam = np.zeros(n)
    lam[A] = lam_a
    stat = gV - dgap.T @ lam
    d = ev.D_np[:, k]
    scale = torque_scale(q[None], d[2 * n:3 * n], d[3 * n:4 * n], d[n:2 * n], ev.F[0, k])
    if np.max(np.abs(stat[free])) > residual_tolerance(opt, scale)[0]:
        return None
    hold = np.where(held, -stat, 0.0)
    if (at_lo & (hold > opt.force_tol)).any() or (at_hi & (hold < -opt.force_tol)).any():
        return None
    if (~active & (gap < -opt.penetration_tol)).any():
        return None
    return q, lam, active, hold, at_lo, at_hi


def _reduced_min_eig(ev: _Evaluator, q, lam, active, bound, opt: SolverOptions,
                     rows: np.ndarray | None = None) -> np.ndarray:
    """Smallest eigenvalue of the Lagrangian Hessian on the tangent space of the active set.

    The tangent space is the null space of ``C``: the strongly active contact
    gradients and the unit rows of the joints held at a stop or locked.  It is
    taken from one batched ``eigh`` of the Gram matrix ``CᵀC = V Λ Vᵀ`` (n×n:
    a third of the cost of an SVD of the 2n×n matrix ``C``): the columns of
    ``V`` whose eigenvalue is zero to the eigensolver's accuracy
    (≤ 1e-14·max(1, Λ_max), a singular value of ``C`` below 1e-7 of the
    largest) span it.  A constraint that close to the span of the others
    counts as dependent, so the tangent space is, if anything, taken larger:
    the test can only err towards reporting a saddle.  The Hessian in the
    ``V`` basis is made block-diagonal by replacing the range-space block
    with a large multiple of the identity, so one batched ``eigvalsh`` gives
    the smallest tangent-space eigenvalue of every point.  ``inf`` where the
    tangent space is trivial; NaN outside ``rows`` (default: all points).
    """
    N, n = q.shape
    out = np.full(N, np.nan)
    rows = np.arange(N) if rows is None else np.asarray(rows)
    if rows.size == 0:
        return out
    q, lam, active, bound = q[rows], lam[rows], active[rows], bound[rows]
    _, _, dgap, hL, _ = ev.kkt(q, np.where(active, lam, 0.0), rows)
    strong = active & (lam > opt.force_tol)
    held = bound != 0
    As = np.nan_to_num(np.where(strong[:, :, None], dgap, 0.0))
    gram = As.transpose(0, 2, 1) @ As + held[:, :, None] * np.eye(n)[None]
    w, V = np.linalg.eigh(gram)                           # w (m, n) ascending, V (m, n, n)
    null = w <= 1e-14 * np.maximum(1.0, w[:, -1:])
    B = V.transpose(0, 2, 1) @ hL @ V
    big = 1e6 * (1.0 + np.abs(hL).max(axis=(1, 2)))
    both = null[:, :, None] & null[:, None, :]
    B = np.where(both, B, 0.0) + np.where(~null, big[:, None], 0.0)[:, :, None] * np.eye(n)[None]
    finite = np.isfinite(B).all(axis=(1, 2))   # failed points carry NaN postures
    eig = np.linalg.eigvalsh(np.where(finite[:, None, None], B, 0.0))[:, 0]
    out[rows] = np.where(finite, np.where(null.any(axis=1), eig, np.inf), np.nan)
    return out


def solve_equilibrium(design: FingerDesign, object_center, object_radius: float, tendon: float,
                      locked=None, options: SolverOptions | None = None) -> Equilibrium:
    """Solve one finger–object equilibrium.

    Parameters
    ----------
    design : FingerDesign
    object_center : array_like, shape (2,)
        Object centre in the palm frame [m].
    object_radius : float
        [m]
    tendon : float
        Tendon tension [N].
    locked : array_like, shape (n,), optional
        Locked joint angles [rad], NaN for free joints.

    Returns
    -------
    Equilibrium
    """
    obj = np.array([[object_center[0], object_center[1], object_radius]], float)
    batch = solve_equilibria(design, obj, tendon, locked=locked, options=options)
    return batch.point_result(0)
