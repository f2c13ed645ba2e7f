"""The equilibrium solver's inner loops as single symbolic Functions.

Each iteration of the descent (projected Newton on the penalised potential)
and of the exact polish (Newton on the KKT equations) is a few hundred
floating-point operations on a 3-phalanx finger.  Written in numpy over a
batch, the Python and CasADi call overhead per iteration dwarfs that work, so
the iterations themselves are built here as SX expressions — unrolled
``iterations`` times, with the branch logic (binding joints, contact
prediction, line-search choice, convergence) as ``if_else`` — and evaluated
as one compiled Function call per block of iterations, ``map``-ped over the
batch.  The algorithms are exactly those documented in
:mod:`finger_opt.statics.equilibrium`; the only difference from a textbook
implementation is that a converged point keeps its state through the rest of
a block (``done`` masks every update).

Convexity of the Newton model (the potential's curvature alone, and failing
that with the penalty of the contacts penetrating at the current iterate) is
tested by the pivots of an LDLᵀ
factorisation (Sylvester's criterion) rather than an eigenvalue, which has no
closed form; both accept exactly the positive-definite matrices, the pivot
test with a margin ``1e-3·min k`` on each pivot.
"""

from __future__ import annotations

from functools import lru_cache, wraps

import casadi as ca
import numpy as np

from ..codegen import batched, compiled, library_of, load_library_function, stored_manifest
from ..model.contact import OBJECT_SIZE
from ..model.design import design_size
from .potential import solver_functions

# Armijo sufficient-decrease constant of the line search.
ARMIJO = 1e-4
# Joints within this distance of a limit count as on it [rad].
BOUND_EPS = 1e-12
# Largest ε of the descent's ε-binding set [rad] (see _direction_head).  At least
# trust_radius · 2^-(line_search - 1), so that a joint farther than ε from its stop
# leaves the shortest trial step unclipped.
BIND_EPS_MAX = 1e-3


def _ldl(H: ca.SX, n: int, threshold: ca.SX | None = None):
    """Unrolled LDLᵀ factorisation of symmetric ``H`` (n×n) without pivoting:
    ``L`` (lists, unit lower triangle), ``D`` (pivots) and, with ``threshold``,
    ``ok`` = 1 where every pivot exceeds it (failed pivots are replaced by 1 to
    keep later divisions finite; the answer is 0 already)."""
    L = [[None] * n for _ in range(n)]
    D = []
    ok = 1
    for j in range(n):
        dj = H[j, j] - sum((L[j][k] ** 2 * D[k] for k in range(j)), 0)
        if threshold is not None:
            ok = ok * (dj > threshold)
            dj = ca.if_else(dj > threshold, dj, 1)
        D.append(dj)
        for i in range(j + 1, n):
            L[i][j] = (H[i, j] - sum((L[i][k] * L[j][k] * D[k] for k in range(j)), 0)) / dj
    return L, D, ok


def _ldl_min_pivot_ok(H: ca.SX, n: int, threshold: ca.SX) -> ca.SX:
    """1 where every LDLᵀ pivot of symmetric ``H`` (n×n) exceeds ``threshold``, else 0."""
    return _ldl(H, n, threshold)[2]


def spd_solve(H: ca.SX, b: ca.SX, n: int) -> ca.SX:
    """``H⁻¹ b`` for symmetric positive-definite ``H`` (n×n) by an unrolled LDLᵀ
    factorisation without pivoting: under half the instructions of ``ca.solve``'s
    QR.  Every Newton matrix of the descent is positive definite by construction
    (see :func:`_direction_head`), so no pivoting is needed."""
    L, D, _ = _ldl(H, n)
    y = []
    for i in range(n):                      # L y = b
        y.append(b[i] - sum((L[i][k] * y[k] for k in range(i)), 0))
    x = [None] * n
    for i in reversed(range(n)):            # D Lᵀ x = y
        x[i] = y[i] / D[i] - sum((L[k][i] * x[k] for k in range(i + 1, n)), 0)
    return ca.vertcat(*x)


def _finite_or_zero(x: ca.SX) -> ca.SX:
    # NaN compares false, so NaN and ±inf both become 0.
    return ca.if_else(ca.fabs(x) < ca.inf, x, 0)


class Packed:
    """A Function with all inputs stacked into one column and all outputs into another.

    CasADi's Python call costs tens of microseconds per argument (conversion
    to and from ``DM``), more than a compiled kernel's work, so kernels take
    and return one matrix each: column ``k`` of the input is problem ``k``'s
    inputs stacked in order, and likewise for the outputs.

    Attributes
    ----------
    fn : casadi.Function
        ``fn(z) -> y`` with ``z`` (sum of input sizes, 1), compiled if possible.
    batch : codegen.Batched or None
        The same compiled code as a C loop over the rows of a numpy matrix
        (:func:`finger_opt.codegen.batched`); None without a compiler.
    in_sizes, out_shapes : list
        Number of rows of each input; shape of each output.
    """

    def __init__(self, fn: ca.Function, scalars: tuple[str, ...] = (),
                 matrices: tuple[str, ...] = (), compile: bool = True):
        ins = [ca.SX.sym(fn.name_in(i), fn.size_in(i)) for i in range(fn.n_in())]
        outs = fn(*ins)
        outs = outs if isinstance(outs, (list, tuple)) else [outs]
        self.in_sizes = [int(x.numel()) for x in ins]
        self.out_shapes = [tuple(o.shape) for o in outs]
        # With one phalanx a scalar, a vector and a matrix all look 1×1; the names say which.
        self.scalar = [fn.name_out(i) in scalars for i in range(fn.n_out())]
        self.matrix = [fn.name_out(i) in matrices or shape[1] > 1
                       for i, shape in enumerate(self.out_shapes)]
        z = ca.vertcat(*[ca.vec(x) for x in ins])
        y = ca.vertcat(*[ca.vec(o) for o in outs])
        packed = ca.Function(fn.name(), [z], [y], ["z"], ["y"])
        self.fn = compiled(packed) if compile else packed
        self.batch = batched(packed) if compile else None

    def split(self, y: np.ndarray) -> list[np.ndarray]:
        """Outputs from the stacked output ``y`` (rows, m): scalars (m,), vectors (m, rows),
        matrices (m, rows, cols)."""
        out, r = [], 0
        m = y.shape[1]
        for (rows, cols), scalar, matrix in zip(self.out_shapes, self.scalar, self.matrix):
            block = y[r:r + rows * cols]
            r += rows * cols
            if scalar:
                out.append(block[0])
            elif not matrix:
                out.append(block.T)
            else:  # vec() is column-major: element (i, j) sits at row j*rows + i
                out.append(block.reshape(cols, rows, m).transpose(2, 1, 0))
        return out


def stored(builder):
    """Keep a kernel builder's product across processes, not only within one.

    Building a kernel's symbolic graph and generating its C source (to find its
    compiled library) costs 5–60 ms per kernel, 0.13 s for the kernels of a
    force field — in every process, although the library is compiled once per
    machine.  So the first build also writes a small manifest (library path and
    the :class:`Packed` layout) keyed by the builder, its arguments and a hash of
    every source file of the package (:func:`finger_opt.codegen.stored_manifest`);
    a later process with the same sources loads the library straight from it.
    Any change to the package's sources, CasADi, numpy, the compiler or its flags
    is another key: a stale manifest cannot be read.  Without compiling, or with
    ``compile=False``, the builder runs as before.
    """

    @wraps(builder)
    def wrapper(*args, **kwargs):
        if not kwargs.get("compile", True):
            return builder(*args, **kwargs)
        store = stored_manifest(f"{builder.__module__}.{builder.__qualname__}", args, kwargs)
        if store is None:
            return builder(*args, **kwargs)
        info = store.load()
        if info is not None:
            fn, batch = load_library_function(info["name"], info["library"])
            if fn is not None and batch is not None:
                res = Packed.__new__(Packed)
                res.in_sizes = list(info["in_sizes"])
                res.out_shapes = [tuple(s) for s in info["out_shapes"]]
                res.scalar, res.matrix = list(info["scalar"]), list(info["matrix"])
                res.fn, res.batch = fn, batch
                return res
        res = builder(*args, **kwargs)
        lib = library_of(res.fn)
        if lib is not None and res.batch is not None:
            store.save({"name": res.fn.name(), "library": str(lib), "in_sizes": res.in_sizes,
                        "out_shapes": [list(s) for s in res.out_shapes], "scalar": res.scalar,
                        "matrix": res.matrix})
        return res

    return wrapper


def _direction_head(fs, n, x, lo, hi, fixed, done, d, obj, f_t, kappa, grad_tol, penalised=True):
    """Model of the penalised potential at ``x`` and the convergence test (symbolic):
    ``done, val, G, gV, gap, A, Hbase, ff, bind, free, pg_max, S_min`` (``S_min``:
    contacts the semi-smooth passes must keep closed, see below)."""
    k = d[2 * n:3 * n]
    val, gV, gap, A, HL = fs["penalty_data"](x, d, obj, f_t, kappa)
    pen = ca.fmin(gap, 0)
    G = gV + kappa * ca.mtimes(A.T, pen)
    # Convergence: the projected gradient, with the joints exactly at a stop and
    # pressing on it left out.
    on_stop = ca.fmax(fixed, ca.fmax((x <= lo + BOUND_EPS) * (G > 0), (x >= hi - BOUND_EPS) * (G < 0)))
    pg_max = ca.mmax(ca.fabs((1 - on_stop) * G))
    done = ca.fmax(done, pg_max <= grad_tol)
    # The Newton step's binding set is Bertsekas's ε-binding set: a joint within
    # ε of a stop that it presses on is held and moved onto the stop (by the
    # tail), with ε = min(BIND_EPS_MAX, |x − P(x − G/k)|∞).  With only the joints
    # exactly at a stop held, a joint a hair's breadth below its stop stays free,
    # the Newton step pushes it through the stop, and the projection of every
    # trial step then clips that joint while the others move as if it had not
    # been clipped: no step length descends, and the descent stalls.
    w = ca.mmax(ca.fabs(x - ca.fmin(ca.fmax(x - G / k, lo), hi)) * (1 - fixed))
    eps = ca.fmax(BOUND_EPS, ca.fmin(BIND_EPS_MAX, w))
    bind = ca.fmax(fixed, ca.fmax((x <= lo + eps) * (G > 0), (x >= hi - eps) * (G < 0)))
    free = 1 - bind
    # Exact model curvature where it is safely convex on the free joints whatever
    # contacts the passes close; else, where it is convex together with the penalty
    # of the contacts penetrating now, exact curvature with those contacts kept
    # closed in every pass (so every model the passes solve is convex); else
    # Gauss-Newton (springs only).  (Without the middle case the exact Hessian was
    # rejected wherever the contact curvature made it indefinite along a contact
    # normal, where the penalty is stiffest: Newton then converged only linearly,
    # slowest in the stiffened-κ rounds.)
    ff = ca.mtimes(free, free.T)
    Hf = ff * HL + (1 - ff) * ca.diag(k)
    convex = _ldl_min_pivot_ok(Hf, n, 1e-3 * ca.mmin(k))
    S0 = gap < 0
    As0 = A * ca.repmat(S0, 1, n)
    convex_pen = (_ldl_min_pivot_ok(Hf + ff * (kappa * ca.mtimes(As0.T, As0)), n, 1e-3 * ca.mmin(k))
                  if penalised else ca.SX(0))
    keep = (1 - convex) * convex_pen
    Hbase = ca.if_else(ca.fmax(convex, convex_pen), HL, ca.diag(k))
    return done, val, G, gV, gap, A, Hbase, ff, bind, free, pg_max, S0 * keep


def _semismooth_pass(n, S, A, gap, gV, Hbase, ff, bind, free, kappa, S_min):
    """One pass of semi-smooth Newton on the piecewise-quadratic model with the contacts
    ``S`` closed: the model's Newton step and the contacts it closes (at least ``S_min``)."""
    As = A * ca.repmat(S, 1, n)
    Hm = kappa * ca.mtimes(As.T, As) + Hbase
    rhs = -(gV + kappa * ca.mtimes(As.T, gap))
    Hr = ff * Hm + ca.diag(bind)
    step = spd_solve(Hr, free * rhs, n)
    return step, ca.fmax(S_min, (gap + ca.mtimes(A, step)) < 0)


def _direction_tail(fs, x, step, free, done, trust, lo, hi, d, obj, f_t, kappa, val, G, step1):
    """Trust-region clipping of the model step and the Armijo test of the full step:
    ``full_q, full_ok, step``.

    ``step1`` is the first semi-smooth pass's step, taken with the contacts
    penetrating now: its model has the penalty's true gradient ``G`` at the
    iterate and a positive-definite Hessian, so it always descends.  Where the
    passes ended on a contact set that does not settle (they can cycle between
    closing and opening a contact just off the object), their step need not
    descend, no step length would pass Armijo and the descent would stop with
    a large gradient; it takes ``step1`` instead.
    """
    step = _finite_or_zero(step) * free
    step = ca.if_else(ca.dot(G, step) < 0, step, _finite_or_zero(step1) * free)
    # the ε-binding joints move onto the stop they press on (0 for locked joints)
    step = step + (1 - free) * ca.if_else(G > 0, lo - x, hi - x)
    step = step * (1 - done)
    size = ca.mmax(ca.fabs(step))
    step = step * ca.fmin(1, trust / ca.fmax(size, 1e-300))
    full_q = ca.fmin(ca.fmax(x + step, lo), hi)
    v = fs["penalty_value"](full_q, d, obj, f_t, kappa)
    full_ok = v <= val + ARMIJO * ca.dot(G, full_q - x)
    return full_q, full_ok, step


def _newton_direction(fs, n, x, lo, hi, fixed, done, d, obj, f_t, kappa, grad_tol, trust,
                      penalised=True):
    """One projected-Newton direction (symbolic): returns
    ``done, full_q, full_ok, val, G, step, pg_max`` — ``done`` updated with the
    convergence test, ``full_q`` the clipped full step and ``full_ok`` its Armijo test.

    The Newton step on the piecewise-quadratic model
      m(s) = gVᵀs + ½ sᵀ H s + ½κ Σ min(0, g + A s)²
    is found by semi-smooth Newton on the model (its active set settles in a
    few passes, ``n + 2`` at most are made): predicting which contacts a step
    closes lets one step land on the object.
    """
    done, val, G, gV, gap, A, Hbase, ff, bind, free, pg_max, S_min = _direction_head(
        fs, n, x, lo, hi, fixed, done, d, obj, f_t, kappa, grad_tol, penalised)
    S = gap < 0
    step1, S = _semismooth_pass(n, S, A, gap, gV, Hbase, ff, bind, free, kappa, S_min)
    step = step1
    for _inner in range(n + 1):
        step, S = _semismooth_pass(n, S, A, gap, gV, Hbase, ff, bind, free, kappa, S_min)
    full_q, full_ok, step = _direction_tail(fs, x, step, free, done, trust, lo, hi, d, obj, f_t,
                                            kappa, val, G, step1)
    return done, full_q, full_ok, val, G, step, pg_max


def _backtrack(fs, x, step, val, G, lo, hi, d, obj, f_t, kappa, line_search):
    """Shorter steps 1/2 … 2^-(line_search-1): the lowest potential among those passing Armijo."""
    best_q, best_v, found = x, ca.inf, ca.SX(0)
    for a in [0.5 ** j for j in range(1, line_search)]:
        cand = ca.fmin(ca.fmax(x + a * step, lo), hi)
        v = fs["penalty_value"](cand, d, obj, f_t, kappa)
        ok = v <= val + ARMIJO * ca.dot(G, cand - x)
        better = ok * (v < best_v)
        best_q = ca.if_else(better, cand, best_q)
        best_v = ca.if_else(better, v, best_v)
        found = ca.fmax(found, ok)
    return best_q, found


def _descent_symbols(n):
    return (ca.SX.sym("q", n), ca.SX.sym("lo", n), ca.SX.sym("hi", n), ca.SX.sym("fixed", n),
            ca.SX.sym("done"), ca.SX.sym("design", design_size(n)), ca.SX.sym("object", OBJECT_SIZE),
            ca.SX.sym("f_tendon"), ca.SX.sym("kappa"), ca.SX.sym("grad_tol"), ca.SX.sym("trust"))


_DESCENT_IN = ["q", "lo", "hi", "fixed", "done", "design", "object", "f_tendon", "kappa", "grad_tol",
               "trust"]
_DESCENT_OUT = ["q_out", "done_out", "stuck", "iterations"]


@lru_cache(maxsize=None)
@stored
def descent_block(n: int, iterations: int, line_search: int, compile: bool = True,
                  penalised: bool = True) -> Packed:
    """``iterations`` projected-Newton steps on the penalised potential, compiled.

    ``descent(q, lo, hi, fixed, done, design, object, f_tendon, kappa, grad_tol, trust)
    -> q_out, done_out, stuck, iterations``

    ``q``, ``lo``, ``hi`` (n,) [rad]; ``fixed`` (n,) 1 for locked joints;
    ``done`` 1 for a point that has already converged (left untouched);
    ``kappa`` [N/m]; ``grad_tol`` projected-gradient tolerance [N·m]; ``trust``
    largest joint step [rad].  ``stuck`` is 1 where no step length of the line
    search decreased the potential while the projected gradient was still
    above 1e-6 N·m (descent failed); ``iterations`` counts the steps taken.
    The line search takes the full step if it passes Armijo, else the lowest
    potential among the shorter steps that do.  ``penalised=False`` accepts the
    exact curvature only where it is convex without the contacts' penalty (the
    conservative model, see :func:`_direction_head`).
    """
    fs = solver_functions(n)
    syms = _descent_symbols(n)
    q, lo, hi, fixed, done0, d, obj, f_t, kappa, grad_tol, trust = syms
    x, done, stuck, count = q, done0, ca.SX(0), ca.SX(0)
    for _ in range(iterations):
        done_new, full_q, full_ok, val, G, step, pg_max = _newton_direction(
            fs, n, x, lo, hi, fixed, done, d, obj, f_t, kappa, grad_tol, trust, penalised)
        best_q, found = _backtrack(fs, x, step, val, G, lo, hi, d, obj, f_t, kappa, line_search)
        new_q = ca.if_else(full_ok, full_q, best_q)
        none = (1 - full_ok) * (1 - found) * (1 - done_new)
        stuck = ca.fmax(stuck, none * (pg_max > 1e-6))
        count = count + (1 - done_new)
        x = ca.if_else(done_new, x, new_q)
        done = ca.fmax(done_new, none)
    fn = ca.Function(f"descent_n{n}_i{iterations}_l{line_search}{'' if penalised else '_c'}", list(syms),
                     [x, done, stuck, count],
                     _DESCENT_IN, _DESCENT_OUT)
    return Packed(fn, scalars=("done_out", "stuck", "iterations"), compile=compile)


# Iterations per skippable block of the descent loop.
_DESCENT_INNER = 6


@lru_cache(maxsize=None)
@stored
def descent_loop(n: int, max_iterations: int, line_search: int, penalised: bool = True) -> Packed:
    """Up to ``max_iterations`` projected-Newton steps in one compiled call, stopping early.

    Same signature and iterates as :func:`descent_block`.  The loop is a chain
    of CasADi ``conditional`` calls, unrolled on the MX level in blocks of
    ``_DESCENT_INNER`` iterations: a converged point runs a no-op for each
    remaining block, and the backtracking line search runs only when the full
    step fails Armijo, so a point pays for the iterations and step lengths it
    actually needs.  (A ``mapaccum`` over the iterations, the earlier form,
    copies the parameters once per iteration and cost 3-4 µs more per call.)
    """
    fs = solver_functions(n)
    syms = _descent_symbols(n)
    q, lo, hi, fixed, done0, d, obj, f_t, kappa, grad_tol, trust = syms
    # The direction in three compiled pieces: the model and the first semi-smooth
    # pass; the remaining passes, run only where the first one changed the
    # predicted contacts (otherwise they would repeat it exactly, so skipping
    # them changes no bit of the step); the trust region and the Armijo test.
    head_out = _direction_head(fs, n, q, lo, hi, fixed, done0, d, obj, f_t, kappa, grad_tol, penalised)
    tag = "" if penalised else "_c"
    done_h, val_h, G_h, gV_h, gap_h, A_h, Hb_h, ff_h, bind_h, free_h, pg_h, Smin_h = head_out
    S0 = gap_h < 0
    step1, S1 = _semismooth_pass(n, S0, A_h, gap_h, gV_h, Hb_h, ff_h, bind_h, free_h, kappa, Smin_h)
    same = ca.mmin(S1 == S0)
    head = ca.Function(f"descent_head_n{n}{tag}", list(syms)[:10],
                       [done_h, val_h, G_h, gV_h, gap_h, A_h, Hb_h, ff_h, bind_h, free_h, pg_h,
                        step1, S1, same, Smin_h])
    m_in = [ca.SX.sym(name, *shape) for name, shape in
            [("step", (n, 1)), ("S", (n, 1)), ("A", (n, n)), ("gap", (n, 1)), ("gV", (n, 1)),
             ("Hbase", (n, n)), ("ff", (n, n)), ("bind", (n, 1)), ("free", (n, 1)), ("kappa", (1, 1)),
             ("S_min", (n, 1))]]
    # Each further pass runs only where the previous one changed the predicted
    # contacts (a pass from an unchanged set repeats the previous one exactly).
    st_r, S_r = _semismooth_pass(n, m_in[1], *m_in[2:])
    one = ca.Function(f"descent_pass_n{n}{tag}", m_in, [st_r, S_r, ca.mmin(S_r == m_in[1])])
    keep = ca.Function(f"descent_no_pass_n{n}{tag}", m_in, [m_in[0], m_in[1], ca.SX(1)])
    pass_or_keep = ca.Function.conditional(f"descent_semismooth_n{n}{tag}", [one], keep)

    def passes(same_m, step_m, S_m, *rest):
        for _inner in range(n + 1):
            step_m, S_m, same_m = pass_or_keep(same_m, step_m, S_m, *rest)
        return step_m
    tail_in = [q, ca.SX.sym("step", n), ca.SX.sym("free", n), ca.SX.sym("done"), trust, lo, hi, d,
               obj, f_t, kappa, ca.SX.sym("val"), ca.SX.sym("G", n), ca.SX.sym("step1", n)]
    tail = ca.Function(f"descent_tail_n{n}{tag}", tail_in, list(_direction_tail(fs, *tail_in)))

    def direction(x, lo_m, hi_m, fx_m, dn, d_m, o_m, f_m, k_m, g_m, t_m):
        (dn2, v0, G0, gV0, gap0, A0, Hb0, ff0, bd0, fr0, pgm, s1, S1m, same_m, smin) = head(
            x, lo_m, hi_m, fx_m, dn, d_m, o_m, f_m, k_m, g_m)
        st = passes(same_m, s1, S1m, A0, gap0, gV0, Hb0, ff0, bd0, fr0, k_m, smin)
        fq, fok, st = tail(x, st, fr0, dn2, t_m, lo_m, hi_m, d_m, o_m, f_m, k_m, v0, G0, s1)
        return dn2, fq, fok, v0, G0, st, pgm

    bq, bfound = _backtrack(fs, q, step_s := ca.SX.sym("step", n), val_s := ca.SX.sym("val"),
                            G_s := ca.SX.sym("G", n), lo, hi, d, obj, f_t, kappa, line_search)
    bt_in = [q, step_s, val_s, G_s, lo, hi, d, obj, f_t, kappa]
    backtrack = ca.Function(f"descent_backtrack_n{n}{tag}_l{line_search}", bt_in, [bq, bfound])
    no_bt = ca.Function(f"descent_no_backtrack_n{n}{tag}", bt_in, [q, ca.SX(0)])
    bt_switch = ca.Function.conditional(f"descent_line_search_n{n}{tag}_l{line_search}", [backtrack], no_bt)

    # one iteration on the MX level: state = [q, done, stuck, count]
    P = ca.MX.sym("params", 3 * n + design_size(n) + OBJECT_SIZE + 4)
    S = ca.MX.sym("state", n + 3)
    xq, dn = S[0:n], S[n]
    lo_m, hi_m, fx_m = P[0:n], P[n:2 * n], P[2 * n:3 * n]
    rest = P[3 * n:]
    nd = design_size(n)
    d_m, o_m = rest[0:nd], rest[nd:nd + OBJECT_SIZE]
    f_m, k_m, g_m, t_m = (rest[nd + OBJECT_SIZE + i] for i in range(4))
    dn2, fq, fok, v0, G0, st, pgm = direction(xq, lo_m, hi_m, fx_m, dn, d_m, o_m, f_m, k_m, g_m, t_m)
    need = (1 - dn2) * (1 - fok)
    bq_m, found = bt_switch(1 - need, xq, st, v0, G0, lo_m, hi_m, d_m, o_m, f_m, k_m)
    new_q = ca.if_else(fok, fq, ca.if_else(found, bq_m, xq))
    none = need * (1 - found)
    nxt = ca.vertcat(ca.if_else(dn2, xq, new_q), ca.fmax(dn2, none),
                     ca.fmax(S[n + 1], none * (pgm > 1e-6)), S[n + 2] + (1 - dn2))
    step_fn = ca.Function(f"descent_iteration_n{n}{tag}", [S, P], [nxt])
    skip = ca.Function(f"descent_skip_n{n}{tag}", [S, P], [S])
    body = ca.Function.conditional(f"descent_step_or_skip_n{n}{tag}_l{line_search}", [step_fn], skip)
    # The iterations are unrolled on the MX level (every call reads the parameters
    # in place, no per-iteration copies) in blocks; a converged point runs the
    # no-op branch once per remaining block, not once per remaining iteration.
    Sx = ca.MX.sym("state", n + 3)
    Px = ca.MX.sym("params", P.numel())

    def iterate(state, params, count):
        for _ in range(count):
            state = body(state[n], state, params)     # done = 1 → skip
        return state

    blocks = []
    left = max_iterations
    while left > 0:
        size = min(_DESCENT_INNER, left)
        blocks.append(size)
        left -= size
    switch = {}
    for size in set(blocks):
        blk = ca.Function(f"descent_block_n{n}{tag}_l{line_search}_k{size}", [Sx, Px], [iterate(Sx, Px, size)])
        switch[size] = ca.Function.conditional(f"descent_blocks_n{n}{tag}_l{line_search}_k{size}", [blk], skip)
    zin = ca.MX.sym("z", n * 4 + 1 + P.numel() - 3 * n)
    state = ca.vertcat(zin[0:n], zin[4 * n], 0, 0)
    P0 = ca.vertcat(zin[n:4 * n], zin[4 * n + 1:])
    for size in blocks:
        state = switch[size](state[n], state, P0)
    out = state
    fn = ca.Function(f"descent_loop_n{n}{tag}_i{max_iterations}_l{line_search}", [zin], [out], ["z"], ["y"])
    res = Packed.__new__(Packed)
    res.in_sizes = [n, n, n, n, 1, nd, OBJECT_SIZE, 1, 1, 1, 1]
    res.out_shapes = [(n, 1), (1, 1), (1, 1), (1, 1)]
    res.scalar, res.matrix = [False, True, True, True], [False, False, False, False]
    res.fn = compiled(fn)
    res.batch = batched(fn)
    return res


def _polish_symbols(n):
    return (ca.SX.sym("q", n), ca.SX.sym("lam", n), ca.SX.sym("active", n), ca.SX.sym("bound", n),
            ca.SX.sym("bound_q", n), ca.SX.sym("design", design_size(n)),
            ca.SX.sym("object", OBJECT_SIZE), ca.SX.sym("f_tendon"))


_POLISH_IN = ["q", "lam", "active", "bound", "bound_q", "design", "object", "f_tendon"]


def _kkt_residual(fs, n, x, lm, active, bound, bound_q, d, obj, f_t):
    """KKT residual of the active set and its convergence test (symbolic):
    ``Fq, Fl, conv, dgap, hL``."""
    gV, gap, dgap, hL, _t = fs["kkt_data"](x, lm, d, obj, f_t)
    Fq = ca.if_else(bound, x - bound_q, gV - ca.mtimes(dgap.T, lm))
    Fl = ca.if_else(active, gap, lm)
    scale = ca.fmax(1, ca.mmax(ca.fabs(gV)))
    conv = (ca.mmax(ca.fabs(Fq)) <= 1e-14 * scale) * (
        ca.mmax(ca.fabs(Fl)) <= 1e-15 * ca.fmax(1, ca.mmax(ca.fabs(lm))))
    return Fq, Fl, conv, dgap, hL


def _kkt_step(fs, n, x, lm, active, bound, bound_q, d, obj, f_t):
    """One Newton step on the KKT equations (none where already converged):
    ``x, lm, conv`` with ``conv`` the test at the point the step starts from."""
    Fq, Fl, conv, dgap, hL = _kkt_residual(fs, n, x, lm, active, bound, bound_q, d, obj, f_t)
    eye = ca.SX.eye(n)
    B = ca.repmat(bound, 1, n)
    Ac = ca.repmat(active, 1, n)
    Jqq = B * eye + (1 - B) * hL
    Jql = -(1 - B) * dgap.T
    Jlq = Ac * dgap
    Jll = (1 - Ac) * eye
    J = ca.vertcat(ca.horzcat(Jqq, Jql), ca.horzcat(Jlq, Jll))
    dz = _finite_or_zero(ca.solve(J, -ca.vertcat(Fq, Fl))) * (1 - conv)
    return x + dz[:n], lm + dz[n:], conv


@lru_cache(maxsize=None)
@stored
def polish_block(n: int, iterations: int) -> Packed:
    """``iterations`` Newton steps on the KKT equations of a given active set, compiled.

    ``polish(q, lam, active, bound, bound_q, design, object, f_tendon) -> q_out, lam_out, converged``

    ``active`` (n,) 1 for contacts held as equalities ``gap = 0`` (others have
    ``lam = 0``); ``bound`` (n,) 1 for joints held at ``bound_q`` (stops and
    locked joints).  Converged means the stationarity residual is below
    1e-14 × max(1, |∇V|) and the constraint residual below 1e-15 × max(1, |λ|).
    """
    fs = solver_functions(n)
    syms = _polish_symbols(n)
    q, lam, active, bound, bound_q, d, obj, f_t = syms
    x, lm = q, lam
    for _ in range(iterations):
        x, lm, _conv = _kkt_step(fs, n, x, lm, active, bound, bound_q, d, obj, f_t)
    # Report convergence of the final iterate, not of the one before the last step.
    conv = _kkt_residual(fs, n, x, lm, active, bound, bound_q, d, obj, f_t)[2]
    fn = ca.Function(f"polish_n{n}_i{iterations}", list(syms), [x, lm, conv], _POLISH_IN,
                     ["q_out", "lam_out", "converged"])
    return Packed(fn, scalars=("converged",))


@lru_cache(maxsize=None)
@stored
def polish_loop(n: int, block: int, calls: int) -> Packed:
    """Up to ``calls`` blocks of ``block`` KKT Newton steps in one compiled call, stopping early.

    ``polish_loop(q, lam, active, bound, bound_q, design, object, f_tendon)
    -> q_out, lam_out, converged, blocks``

    The same iterates as calling :func:`polish_block` ``(n, block)`` again on
    each point until it converges, at most ``calls`` times; ``blocks`` is the
    number of such calls a point would have taken.  A converged point runs a
    no-op for the remaining steps (in skippable groups of ``block``).
    """
    fs = solver_functions(n)
    syms = _polish_symbols(n)
    q, lam, active, bound, bound_q, d, obj, f_t = syms
    # one step on the MX level: state = [x, lm, done, updates]
    S = ca.SX.sym("state", 2 * n + 2)
    P = ca.vertcat(*syms[2:])
    x2, lm2, conv = _kkt_step(fs, n, S[0:n], S[n:2 * n], active, bound, bound_q, d, obj, f_t)
    nxt = ca.vertcat(x2, lm2, conv, S[2 * n + 1] + (1 - conv))
    step = ca.Function(f"polish_step_n{n}", [S, P], [nxt])
    Ss, Ps = ca.SX.sym("state", 2 * n + 2), ca.SX.sym("params", P.numel())
    skip = ca.Function(f"polish_skip_n{n}", [Ss, Ps], [Ss])
    body = ca.Function.conditional(f"polish_step_or_skip_n{n}", [step], skip)
    Sx, Px = ca.MX.sym("state", 2 * n + 2), ca.MX.sym("params", P.numel())
    st = Sx
    for _ in range(block):
        st = body(st[2 * n], st, Px)
    blk = ca.Function(f"polish_steps_n{n}_k{block}", [Sx, Px], [st])
    blk_sw = ca.Function.conditional(f"polish_blocks_n{n}_k{block}", [blk], skip)
    fin_res = _kkt_residual(fs, n, S[0:n], S[n:2 * n], active, bound, bound_q, d, obj, f_t)[2]
    final = ca.Function(f"polish_final_n{n}", [S, P], [fin_res])
    zin = ca.MX.sym("z", sum(int(x.numel()) for x in syms))
    state = ca.vertcat(zin[0:2 * n], 0, 0)
    params = zin[2 * n:]
    for _ in range(calls):
        state = blk_sw(state[2 * n], state, params)
    # converged: seen during the steps, or at the final iterate
    conv_out = ca.fmax(state[2 * n], final(state, params))
    updates = state[2 * n + 1]
    blocks = ca.if_else(state[2 * n], ca.fmax(1, ca.ceil(updates / block)), calls)
    fn = ca.Function(f"polish_loop_n{n}_k{block}_c{calls}", [zin],
                     [ca.vertcat(state[0:2 * n], conv_out, blocks)], ["z"], ["y"])
    res = Packed.__new__(Packed)
    res.in_sizes = [int(x.numel()) for x in syms]
    res.out_shapes = [(n, 1), (n, 1), (1, 1), (1, 1)]
    res.scalar, res.matrix = [False, False, True, True], [False, False, False, False]
    res.fn = compiled(fn)
    res.batch = batched(fn)
    return res


def _first_contact_symbols(n):
    return (ca.SX.sym("f_start"), ca.SX.sym("f_end"), ca.SX.sym("design", design_size(n)),
            ca.SX.sym("object", OBJECT_SIZE), ca.SX.sym("lo", n), ca.SX.sym("hi", n),
            ca.SX.sym("locked_q", n), ca.SX.sym("free", n))


_FIRST_IN = ["f_start", "f_end", "design", "object", "lo", "hi", "locked_q", "free"]


def _free_path_min_gap(fs, n, f, d, obj, lo, hi, lq, free):
    """Smallest gap [m] of the contact-free closing path at tension ``f`` (symbolic)."""
    r, k, p = d[n:2 * n], d[2 * n:3 * n], d[3 * n:4 * n]
    q = ca.if_else(free, ca.fmin(ca.fmax(p + f * r / k, lo), hi), lq)
    return ca.mmin(fs["free_gaps"](q, d, obj))


def _bisect(fs, n, fa, fb, bisection, d, obj, lo, hi, lq, free):
    for _ in range(bisection):
        fm = (fa + fb) / 2
        ins = _free_path_min_gap(fs, n, fm, d, obj, lo, hi, lq, free) < 0
        fb = ca.if_else(ins, fm, fb)
        fa = ca.if_else(ins, fa, fm)
    return fa


@lru_cache(maxsize=None)
@stored
def first_contact_dense(n: int, samples: int, bisection: int) -> Packed:
    """:func:`first_contact_kernel` evaluating every sample (the reference it must equal)."""
    fs = solver_functions(n)
    syms = _first_contact_symbols(n)
    f0, f1, d, obj, lo, hi, lq, free = syms
    hit, fa, fb = ca.SX(0), f1, f1
    prev = f0
    for j in range(samples):
        f = f0 + (f1 - f0) * (j / max(samples - 1, 1))
        first = (1 - hit) * (_free_path_min_gap(fs, n, f, d, obj, lo, hi, lq, free) < 0)
        fa = ca.if_else(first, prev, fa)
        fb = ca.if_else(first, f, fb)
        hit = ca.fmax(hit, first)
        prev = f
    fa = _bisect(fs, n, fa, fb, bisection, d, obj, lo, hi, lq, free)
    fn = ca.Function(f"first_contact_dense_n{n}_s{samples}_b{bisection}", list(syms), [hit, fa],
                     _FIRST_IN, ["hit", "f_touch"])
    return Packed(fn, scalars=("hit", "f_touch"))


# Fraction of the provable gap a sample skip may use (margin for rounding).
_SKIP_SAFETY = 0.75


@lru_cache(maxsize=None)
@stored
def first_contact_kernel(n: int, samples: int, bisection: int) -> Packed:
    """First contact along the exact contact-free closing path, compiled.

    ``first_contact(f_start, f_end, design, object, lo, hi, locked_q, free) -> hit, f_touch``

    The free path is ``q(f) = clip(p + f r / k, lo, hi)`` on free joints
    (``locked_q`` on the others).  It is sampled at ``samples`` tensions from
    ``f_start`` to ``f_end`` [N]; ``hit`` is 1 if some sample penetrates the
    object, and then ``f_touch`` is the last tension before contact, refined by
    ``bisection`` halvings of the bracketing sample interval (the finger at
    ``f_touch`` is within one bracket of touching, and not penetrating).

    Samples that provably do not penetrate are skipped, not evaluated.  From
    posture ``q`` to ``q'`` every joint position moves by at most
    ``B = Σ_i ℓ_i |q'_i − q_i|``, ``ℓ_i`` the length of the finger from joint
    ``i`` to the tip, and a point's distance to a link segment changes by at
    most the displacement of the segment's end points; so a sample whose
    posture is within ``B < g`` of an evaluated sample with smallest gap
    ``g > 0`` cannot penetrate.  ``B`` grows monotonically along the path
    (each joint moves monotonically in ``f``), so the farthest such sample is
    found by bisection on the sample index, with a margin (``B < 0.75 g``).
    The first penetrating sample, the bracket and ``f_touch`` are therefore
    exactly those of evaluating every sample (:func:`first_contact_dense`),
    for a handful of gap evaluations on most paths.
    """
    fs = solver_functions(n)
    syms = _first_contact_symbols(n)
    f0, f1, d, obj, lo, hi, lq, free = syms
    links, r, k, p = d[0:n], d[n:2 * n], d[2 * n:3 * n], d[3 * n:4 * n]
    reach = ca.vertcat(*[sum((ca.fabs(links[l]) for l in range(i, n)), 0) for i in range(n)])
    last = max(samples - 1, 1)

    def tension(j):
        return f0 + (f1 - f0) * (j / last)

    def posture(f):
        return ca.if_else(free, ca.fmin(ca.fmax(p + f * r / k, lo), hi), lq)

    # for the skip bound only (a rounding-level difference is covered by its margin):
    # one division per joint per point instead of one per joint per bisection step
    rate = r / k

    def posture_bound(f):
        return ca.if_else(free, ca.fmin(ca.fmax(p + f * rate, lo), hi), lq)

    # one evaluated sample: state = [j, hit, fa, fb]; the idle branch leaves it unchanged
    S = ca.SX.sym("state", 4)
    j = S[0]
    f = tension(j)
    q = posture(f)
    g = ca.mmin(fs["free_gaps"](q, d, obj))
    ins = g < 0
    f_prev = ca.if_else(j > 0, tension(j - 1), f0)
    # largest sample index a >= j with B(a) < 0.75 g: samples j+1 .. a cannot penetrate
    a, b = j, ca.SX(samples)
    for _ in range(max(1, int(np.ceil(np.log2(samples + 1))))):
        mid = ca.floor((a + b) / 2)
        moved = ca.dot(reach, ca.fabs(posture_bound(tension(mid)) - q))
        ok = (mid > a) * (moved < _SKIP_SAFETY * g)
        a = ca.if_else(ok, mid, a)
        b = ca.if_else(ok, b, mid)
    nxt = ca.vertcat(ca.if_else(ins, j, ca.fmax(a, j) + 1), ins,
                     ca.if_else(ins, f_prev, f1), ca.if_else(ins, f, f1))
    P = ca.vertcat(*syms)
    sample = ca.Function(f"first_contact_sample_n{n}_s{samples}", [S, P], [nxt])
    Ss, Ps = ca.SX.sym("state", 4), ca.SX.sym("params", P.numel())
    idle = ca.Function(f"first_contact_idle_n{n}", [Ss, Ps], [Ss])
    body = ca.Function.conditional(f"first_contact_step_n{n}_s{samples}", [sample], idle)
    # Unrolled on the MX level (each call reads the parameters in place), in blocks
    # of 8 samples: a point whose scan has ended runs the idle branch, per block.
    def scan(state, params, steps):
        for _ in range(steps):
            working = (state[1] < 0.5) * (state[0] < samples)
            state = body(1 - working, state, params)
        return state

    inner = 8
    Sx, Px = ca.MX.sym("state", 4), ca.MX.sym("params", P.numel())
    block = ca.Function(f"first_contact_block_n{n}_s{samples}", [Sx, Px], [scan(Sx, Px, inner)])
    block_idle = ca.Function(f"first_contact_block_idle_n{n}", [Sx, Px], [Sx])
    block_sw = ca.Function.conditional(f"first_contact_blocks_n{n}_s{samples}", [block], block_idle)
    zin = ca.MX.sym("z", P.numel())
    ins_mx = ca.vertsplit(zin, np.cumsum([0] + [int(x.numel()) for x in syms]).tolist())
    f1_mx = ins_mx[1]
    state = ca.vertcat(0, 0, f1_mx, f1_mx)
    for _ in range(-(-samples // inner)):
        working = (state[1] < 0.5) * (state[0] < samples)
        state = block_sw(1 - working, state, zin)
    # bisection of the bracket, as in the dense scan
    Fa, Fb = ca.SX.sym("fa"), ca.SX.sym("fb")
    bis = ca.Function(f"first_contact_bisect_n{n}_b{bisection}", [Fa, Fb, *syms],
                      [_bisect(fs, n, Fa, Fb, bisection, d, obj, lo, hi, lq, free)])
    fa = bis(state[2], state[3], *ins_mx)
    fn = ca.Function(f"first_contact_n{n}_s{samples}_b{bisection}", [zin],
                     [ca.vertcat(state[1], fa)], ["z"], ["y"])
    res = Packed.__new__(Packed)
    res.in_sizes = [int(x.numel()) for x in syms]
    res.out_shapes = [(1, 1), (1, 1)]
    res.scalar, res.matrix = [True, True], [False, False]
    res.fn = compiled(fn)
    res.batch = batched(fn)
    return res


@lru_cache(maxsize=None)
@stored
def gaps_kernel(n: int) -> Packed:
    """Packed, compiled ``free_gaps(q, design, object) -> gap`` (n,) [m]."""
    return Packed(solver_functions(n)["free_gaps"])


@lru_cache(maxsize=None)
@stored
def kkt_kernel(n: int) -> Packed:
    """Packed, compiled ``kkt_data`` (see :func:`~finger_opt.statics.potential.solver_functions`)."""
    return Packed(solver_functions(n)["kkt_data"], matrices=("dgap", "hess_L"))


@lru_cache(maxsize=None)
@stored
def geometry_kernel(n: int) -> Packed:
    """Packed, compiled ``phalanx_gaps`` (see :func:`finger_opt.model.contact.build_contact`)."""
    from ..model.finger import finger_functions
    return Packed(finger_functions(n).phalanx_gaps, matrices=("normal", "point"))


@lru_cache(maxsize=None)
@stored
def statics_kernel(n: int) -> Packed:
    """Packed, compiled eq. 25 residual (:func:`finger_opt.statics.residual.statics_function`)."""
    from .residual import statics_function
    return Packed(statics_function(n))
