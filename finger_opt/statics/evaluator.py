"""The solver's compiled kernels evaluated on the points of a batch still working, and the descent
over a batch in blocks of iterations."""

from __future__ import annotations

import numpy as np

from ..model.design import design_slices
from ..model.finger import mapped
from ..model.finger_object import ContactLayout, contact_dims, profile_reach_rows
from . import kernels
from .follow import path_step_kernel, push_out_kernel
from .options import SolverOptions


def bucket(count: int) -> int:
    """Batch size a kernel is mapped to: ``count`` rounded up to one of eight sizes per
    octave (at most 12.5 % padding, and few distinct maps to build)."""
    if count <= 8:
        return max(count, 1)
    step = 1 << max((count - 1).bit_length() - 3, 0)
    return -(-count // step) * step


class Evaluator:
    """Batched evaluation of the compiled solver kernels on subsets of a batch of N problems.

    Each call takes the indices of the problems still working, pads them to a
    bucket of a few sizes per octave (so only a handful of mapped Functions are ever built)
    and evaluates the kernel on that subset only: a point that has converged
    costs nothing more.
    """

    def __init__(self, n, design_cols: np.ndarray, obj_cols: np.ndarray, tendon: np.ndarray, opt: SolverOptions):
        # n: the kernels' key, the phalanx count (a circle against capsules) or a ContactLayout
        self.key = n
        n, self.m = contact_dims(n)[:2]
        self.n, self.N = n, design_cols.shape[1]
        self.opt = opt
        self.D_np = design_cols  # (D, N)
        self.O_np = obj_cols  # (3, N), or the object columns of a layout
        # row-major copies: gathering the rows of a subset is a contiguous copy
        self.D_rows = np.ascontiguousarray(design_cols.T)
        self.O_rows = np.ascontiguousarray(obj_cols.T)
        shaped = isinstance(self.key, ContactLayout)
        # the phalanx of each gap (None: one gap per phalanx), how far profiles reach beyond
        # their links, and the object and pad radii r_A + r_B of the path's allowances [m]
        self.pair_phalanx = self.key.pair_phalanx if shaped else None
        self.reach_rows = profile_reach_rows(self.O_rows, self.key)
        pad = self.D_rows[:, design_slices(n)["pad_radius"]]
        self.radius_rows = (
            self.O_rows[:, 3] + _smallest_radius(self.O_rows, self.key, pad) if shaped else (self.O_rows[:, 2] + pad)
        )
        key = self.key
        self._descent = (
            kernels.descent_loop(key, opt.max_newton, opt.line_search_steps)
            if opt.newton_block <= 0
            else kernels.descent_block(key, opt.newton_block, opt.line_search_steps)
        )
        self._descent_safe = None  # the conservative model, built on first need
        # points that follow the conservative Newton model throughout (see solve_equilibria)
        self.safe = np.zeros(self.N, bool)
        self._polish = kernels.polish_block(key, opt.polish_block)
        self.polish_loop = (
            kernels.polish_loop(key, opt.polish_block, opt.polish_calls)
            if opt.polish_block > 0 and opt.polish_calls > 0
            else None
        )
        self._kkt = kernels.kkt_kernel(key)
        self._gaps = kernels.gaps_kernel(key)
        self._first = kernels.first_contact_kernel(key, opt.free_path_samples, opt.bisection_steps)
        self.kappa = np.full(self.N, opt.kappa)
        self._path = None
        self._push = None
        self._trace = {}
        self.set_tendon(tendon)

    def set_tendon(self, tendon: np.ndarray):
        self.F = np.broadcast_to(np.asarray(tendon, float), (self.N,)).reshape(1, -1)

    def call(self, kernel: kernels.Packed, idx: np.ndarray, cols: list[np.ndarray]) -> list[np.ndarray]:
        """Evaluate a packed kernel on inputs ``cols`` (each (rows, len(idx))), padded to a bucket.

        Returns each output as an array (len(idx), *shape).
        """
        m = idx.size
        if kernel.batch is not None:
            # one row per point, straight into the compiled C loop
            z = np.concatenate([np.asarray(c, float).reshape(-1, m).T for c in cols], axis=1)
            return kernel.split(kernel.batch(z, threads=self.opt.threads).T)
        size = bucket(m)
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
        cols = [
            q.T,
            lo.T,
            hi.T,
            fixed.T.astype(float),
            done.reshape(1, -1).astype(float),
            self.D_rows[idx].T,
            self.O_rows[idx].T,
            self.F[:, idx],
            self.kappa[idx].reshape(1, -1),
            gt,
            np.full((1, m), o.trust_radius),
        ]
        kernel = self._descent
        if safe:
            if self._descent_safe is None:
                self._descent_safe = (
                    kernels.descent_loop(self.key, o.max_newton, o.line_search_steps, penalised=False)
                    if o.newton_block <= 0
                    else kernels.descent_block(self.key, o.newton_block, o.line_search_steps, penalised=False)
                )
            kernel = self._descent_safe
        qn, dn, st, it = self.call(kernel, idx, cols)
        return qn, dn > 0.5, st > 0.5, it.astype(int)

    def descent_iterates(self, idx, q, lo, hi, fixed, grad_tol):
        """The descent's iterates from postures ``q`` on problems ``idx`` (as :meth:`descent`, each
        with its own Newton model; ``grad_tol`` (len(idx),)), one iteration at a time in one compiled
        call (:func:`kernels.descent_trace`): ``X`` (len(idx), max_newton, n) [rad], iterate k + 1 in
        ``X[:, k]``, NaN once the problem had converged."""
        o = self.opt
        X = np.full((q.shape[0], o.max_newton, self.n), np.nan)
        for safe in (False, True):
            sel = np.flatnonzero(self.safe[idx] == safe)
            if sel.size == 0:
                continue
            if safe not in self._trace:
                self._trace[safe] = kernels.descent_trace(self.key, o.max_newton, o.line_search_steps, not safe)
            rows = idx[sel]
            gt = np.broadcast_to(np.asarray(grad_tol, float), idx.shape)[sel].reshape(1, -1)
            cols = [
                q[sel].T,
                lo[sel].T,
                hi[sel].T,
                fixed[sel].T.astype(float),
                np.zeros((1, sel.size)),
                self.D_rows[rows].T,
                self.O_rows[rows].T,
                self.F[:, rows],
                self.kappa[rows].reshape(1, -1),
                gt,
                np.full((1, sel.size), o.trust_radius),
            ]
            out = self.call(self._trace[safe], rows, cols)
            qs, done = np.stack(out[0::2], axis=1), np.stack(out[1::2], axis=1) > 0.5
            before = np.concatenate([np.zeros((sel.size, 1), bool), done[:, :-1]], axis=1)
            X[sel] = np.where(before[:, :, None], np.nan, qs)
        return X

    def _kkt_columns(self, idx, q, lam, active, bound, bound_q) -> list:
        # the KKT kernels' inputs, one column per problem
        return [
            q.T,
            lam.T,
            active.T.astype(float),
            bound.T.astype(float),
            bound_q.T,
            self.D_rows[idx].T,
            self.O_rows[idx].T,
            self.F[:, idx],
        ]

    def _slotted(self, kernel, idx, q, lam, active, bound, bound_q):
        """A polish kernel on a shaped object: the active pairs (rows, m) into the kernel's ``n``
        slots and the multipliers back.  A row with more active pairs than slots is returned
        unchanged and not converged (its contacts over-determine the posture)."""
        K = self.n
        order = np.argsort(~active, axis=1, kind="stable")[:, :K]
        used = np.take_along_axis(active, order, 1)
        slot = np.where(used, order, -1).astype(float)
        lam_s = np.where(used, np.take_along_axis(lam, order, 1), 0.0)
        cols = self._kkt_columns(idx, q, lam_s, used, bound, bound_q)
        cols.insert(3, slot.T)
        out = self.call(kernel, idx, cols)
        qn, ln = out[0], np.zeros_like(lam)
        np.put_along_axis(ln, order, np.where(used, out[1], 0.0), 1)
        ln = np.where(used.any(axis=1)[:, None] | ~active.any(axis=1)[:, None], ln, lam)
        over = active.sum(axis=1) > K
        qn = np.where(over[:, None], q, qn)
        ln = np.where(over[:, None], lam, ln)
        out[2] = np.where(over, 0.0, out[2])
        return [qn, ln, *out[2:]]

    def polish(self, idx, q, lam, active, bound, bound_q):
        """One block of KKT Newton steps on problems ``idx``; arrays (len(idx), n) (lam, active
        (len(idx), m))."""
        if self.pair_phalanx is not None:
            qn, ln, conv = self._slotted(self._polish, idx, q, lam, active, bound, bound_q)
            return qn, ln, conv > 0.5
        cols = self._kkt_columns(idx, q, lam, active, bound, bound_q)
        qn, ln, conv = self.call(self._polish, idx, cols)
        return qn, ln, conv > 0.5

    def polish_all(self, idx, q, lam, active, bound, bound_q):
        """KKT Newton steps on problems ``idx`` until each converges, at most
        ``polish_calls`` blocks of ``polish_block``: ``q, lam, converged`` and the
        number of blocks each took (as calling :meth:`polish` until converged)."""
        if self.pair_phalanx is not None:
            qn, ln, conv, blocks = self._slotted(self.polish_loop, idx, q, lam, active, bound, bound_q)
            return qn, ln, conv > 0.5, blocks.astype(int)
        cols = self._kkt_columns(idx, q, lam, active, bound, bound_q)
        qn, ln, conv, blocks = self.call(self.polish_loop, idx, cols)
        return qn, ln, conv > 0.5, blocks.astype(int)

    def kkt(self, q, lam, idx=None):
        """KKT pieces ``grad_V, gap, dgap, hess_L, t`` at (q, lam) (m, n) of problems ``idx``
        (default: the whole batch)."""
        idx = np.arange(self.N) if idx is None else idx
        return tuple(self.call(self._kkt, idx, [q.T, lam.T, self.D_rows[idx].T, self.O_rows[idx].T, self.F[:, idx]]))

    def first_contact(self, f_start, f_end, lo, hi, locked_q, free):
        """``hit`` (N,) and the tension just before first contact (N,) on the free path."""
        idx = np.arange(self.N)
        cols = [
            f_start.reshape(1, -1),
            f_end.reshape(1, -1),
            self.D_np,
            self.O_np,
            lo.T,
            hi.T,
            np.nan_to_num(locked_q).T,
            free.T.astype(float),
        ]
        hit, f = self.call(self._first, idx, cols)
        return hit > 0.5, f

    def path_kernel(self) -> kernels.Packed:
        """The compiled step check of :mod:`.path` (built on first use)."""
        if self._path is None:
            self._path = path_step_kernel(self.key)
        return self._path

    def push_kernel(self) -> kernels.Packed:
        """The compiled push-out of :mod:`.path`'s followed paths (built on first use)."""
        if self._push is None:
            self._push = push_out_kernel(self.key)
        return self._push

    def phalanx_of(self, gap_index):
        """The 0-based phalanx of gap(s) ``gap_index`` (the index itself with one gap per phalanx)."""
        return gap_index if self.pair_phalanx is None else self.pair_phalanx[gap_index]

    def gaps(self, q):
        """Gaps (N, m) at postures q (N, n) of this batch (m = n for a circle against capsules)."""
        return self.gaps_many(q, self.D_np, self.O_np)

    def gaps_many(self, qs, design_cols, object_cols):
        """Gaps (M, n) at postures qs (M, n) with design and object columns (·, M)."""
        idx = np.arange(qs.shape[0])
        return self.call(self._gaps, idx, [qs.T, design_cols, object_cols])[0]


def _smallest_radius(rows, layout: ContactLayout, pad) -> np.ndarray:
    """The smallest phalanx radius (a capsule's pad, or a profile's) of each problem [m] (N,)."""
    radii = [pad] if not all(layout.profiles) else []
    r = 4 + 2 * layout.object_count
    for kj in layout.profiles:
        if kj:
            radii.append(rows[:, r])
            r += 1 + 2 * kj
    return np.min(np.stack(radii), axis=0)


def projected_newton(ev: Evaluator, q, lo, hi, fixed, work, opt: SolverOptions, grad_tol: float):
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
            qn, dn, stuck, it = ev.descent(idx, q[idx], lo[idx], hi[idx], fixed[idx], done[idx], grad_tol, safe)
            q[idx], done[idx], iters[idx] = qn, dn, iters[idx] + it
            bad[idx] |= stuck
        if done.all():
            break
    bad |= ~done
    return q, iters, bad
