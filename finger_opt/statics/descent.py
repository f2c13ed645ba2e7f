"""The descent's iterations as compiled symbolic Functions: projected Newton on the penalised potential.

Each iteration is a few hundred floating-point operations on a 3-phalanx finger; written in numpy
over a batch, the Python and CasADi call overhead per iteration dwarfs that work, so the iterations
are built here as SX expressions, unrolled, with the branch logic (binding joints, contact
prediction, line-search choice, convergence) as ``if_else``, and evaluated as one compiled call per
block, ``map``-ped over the batch.  The algorithm is step 2 of :mod:`finger_opt.statics.equilibrium`;
a converged point keeps its state through the rest of a block (``done`` masks every update).
Convexity of the Newton model is tested by LDLᵀ pivots (:mod:`.ldl`) with a margin ``1e-3·min k``.
"""

from __future__ import annotations

from functools import lru_cache

import casadi as ca

from ..model.design import design_size, design_slices
from ..model.finger_object import contact_dims
from .ldl import finite_or_zero, ldl_pivots_ok, spd_solve
from .packed import Packed, stored
from .potential import solver_functions

# Armijo sufficient-decrease constant of the line search.
ARMIJO = 1e-4
# Joints within this distance of a limit count as on it [rad].
BOUND_EPS = 1e-12
# Largest ε of the descent's ε-binding set [rad] (see _direction_head).  At least
# trust_radius · 2^-(line_search - 1), so that a joint farther than ε from its stop
# leaves the shortest trial step unclipped.
BIND_EPS_MAX = 1e-3


def _direction_head(fs, n, x, lo, hi, fixed, done, d, obj, f_t, kappa, grad_tol, penalised=True):
    """Model of the penalised potential at ``x`` and the convergence test (symbolic):
    ``done, val, G, gV, gap, A, Hbase, ff, bind, free, pg_max, S_min`` (``S_min``:
    contacts the semi-smooth passes must keep closed, see below)."""
    k = d[design_slices(n)["stiffness"]]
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
    convex = ldl_pivots_ok(Hf, n, 1e-3 * ca.mmin(k))
    S0 = gap < 0
    As0 = A * ca.repmat(S0, 1, n)
    convex_pen = (
        ldl_pivots_ok(Hf + ff * (kappa * ca.mtimes(As0.T, As0)), n, 1e-3 * ca.mmin(k)) if penalised else ca.SX(0)
    )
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


def _direction_tail(fs, x, step, free, done, trust, lo, hi, d, obj, f_t, kappa, val, G, step1, settled=None):
    """Trust-region clipping of the model step and the Armijo test of the full step:
    ``full_q, full_ok, step``.

    ``step1`` is the first semi-smooth pass's step, taken with the contacts
    penetrating now: its model has the penalty's true gradient ``G`` at the
    iterate and a positive-definite Hessian, so it always descends.  Where the
    passes ended on a contact set that does not settle (they can cycle between
    closing and opening a contact just off the object), their step need not
    descend, no step length would pass Armijo and the descent would stop with
    a large gradient; it takes ``step1`` instead.  ``settled`` given (shaped objects: the passes'
    last contact set repeated itself), ``step1`` is also taken where the passes did not settle: with
    tens of pairs a large step's linearised gaps can cycle through many sets, and the last one's
    step, though it descends at first, can fail every step length of the line search.
    """
    step = finite_or_zero(step) * free
    use = ca.dot(G, step) < 0 if settled is None else (ca.dot(G, step) < 0) * settled
    step = ca.if_else(use, step, finite_or_zero(step1) * free)
    # the ε-binding joints move onto the stop they press on (0 for locked joints)
    step = step + (1 - free) * ca.if_else(G > 0, lo - x, hi - x)
    step = step * (1 - done)
    size = ca.mmax(ca.fabs(step))
    step = step * ca.fmin(1, trust / ca.fmax(size, 1e-300))
    full_q = ca.fmin(ca.fmax(x + step, lo), hi)
    v = fs["penalty_value"](full_q, d, obj, f_t, kappa)
    full_ok = v <= val + ARMIJO * ca.dot(G, full_q - x)
    return full_q, full_ok, step


def _newton_direction(fs, n, x, lo, hi, fixed, done, d, obj, f_t, kappa, grad_tol, trust, penalised=True):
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
        fs, n, x, lo, hi, fixed, done, d, obj, f_t, kappa, grad_tol, penalised
    )
    S = gap < 0
    step1, S = _semismooth_pass(n, S, A, gap, gV, Hbase, ff, bind, free, kappa, S_min)
    step, settled = step1, None
    for _inner in range(gap.numel() + 1):  # (one more pass than contacts: n, or a shape's pairs)
        step, S_next = _semismooth_pass(n, S, A, gap, gV, Hbase, ff, bind, free, kappa, S_min)
        settled = ca.mmin(S_next == S) if gap.numel() != n else None
        S = S_next
    full_q, full_ok, step = _direction_tail(
        fs, x, step, free, done, trust, lo, hi, d, obj, f_t, kappa, val, G, step1, settled
    )
    return done, full_q, full_ok, val, G, step, pg_max


def _backtrack(fs, x, step, val, G, lo, hi, d, obj, f_t, kappa, line_search):
    """Shorter steps 1/2 … 2^-(line_search-1): the lowest potential among those passing Armijo."""
    best_q, best_v, found = x, ca.inf, ca.SX(0)
    for a in [0.5**j for j in range(1, line_search)]:
        cand = ca.fmin(ca.fmax(x + a * step, lo), hi)
        v = fs["penalty_value"](cand, d, obj, f_t, kappa)
        ok = v <= val + ARMIJO * ca.dot(G, cand - x)
        better = ok * (v < best_v)
        best_q = ca.if_else(better, cand, best_q)
        best_v = ca.if_else(better, v, best_v)
        found = ca.fmax(found, ok)
    return best_q, found


def _descent_symbols(key):
    n, _m, object_size, _tag = contact_dims(key)
    return (
        ca.SX.sym("q", n),
        ca.SX.sym("lo", n),
        ca.SX.sym("hi", n),
        ca.SX.sym("fixed", n),
        ca.SX.sym("done"),
        ca.SX.sym("design", design_size(n)),
        ca.SX.sym("object", object_size),
        ca.SX.sym("f_tendon"),
        ca.SX.sym("kappa"),
        ca.SX.sym("grad_tol"),
        ca.SX.sym("trust"),
    )


_DESCENT_IN = ["q", "lo", "hi", "fixed", "done", "design", "object", "f_tendon", "kappa", "grad_tol", "trust"]
_DESCENT_OUT = ["q_out", "done_out", "stuck", "iterations"]


@lru_cache(maxsize=None)
@stored
def descent_block(n, iterations: int, line_search: int, compile: bool = True, penalised: bool = True) -> Packed:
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
    n, _m, _osz, tag_n = contact_dims(n)
    q, lo, hi, fixed, done0, d, obj, f_t, kappa, grad_tol, trust = syms
    x, done, stuck, count = q, done0, ca.SX(0), ca.SX(0)
    for _ in range(iterations):
        done_new, full_q, full_ok, val, G, step, pg_max = _newton_direction(
            fs, n, x, lo, hi, fixed, done, d, obj, f_t, kappa, grad_tol, trust, penalised
        )
        best_q, found = _backtrack(fs, x, step, val, G, lo, hi, d, obj, f_t, kappa, line_search)
        new_q = ca.if_else(full_ok, full_q, best_q)
        none = (1 - full_ok) * (1 - found) * (1 - done_new)
        stuck = ca.fmax(stuck, none * (pg_max > 1e-6))
        count = count + (1 - done_new)
        x = ca.if_else(done_new, x, new_q)
        done = ca.fmax(done_new, none)
    fn = ca.Function(
        f"descent_{tag_n}_i{iterations}_l{line_search}{'' if penalised else '_c'}",
        list(syms),
        [x, done, stuck, count],
        _DESCENT_IN,
        _DESCENT_OUT,
    )
    return Packed(fn, scalars=("done_out", "stuck", "iterations"), compile=compile)


# Iterations per skippable block of the descent loop.
_DESCENT_INNER = 6


@lru_cache(maxsize=None)
@stored
def descent_loop(n, max_iterations: int, line_search: int, penalised: bool = True) -> Packed:
    """Up to ``max_iterations`` projected-Newton steps in one compiled call, stopping early.

    Same signature and iterates as :func:`descent_block`.  The loop is a chain
    of CasADi ``conditional`` calls, unrolled on the MX level in blocks of
    ``_DESCENT_INNER`` iterations: a converged point runs a no-op for each
    remaining block, and the backtracking line search runs only when the full
    step fails Armijo, so a point pays for the iterations and step lengths it
    actually needs.  (A ``mapaccum`` over the iterations, the earlier form,
    copies the parameters once per iteration and cost 3-4 µs more per call.)
    """
    fn = _descent_loop_function(n, max_iterations, line_search, penalised)
    n, _m, object_size, _tn = contact_dims(n)
    return Packed.stacked(fn, _loop_inputs(n, object_size), [(n, 1), (1, 1), (1, 1), (1, 1)], [False, True, True, True])


@lru_cache(maxsize=None)
@stored
def descent_trace(n, steps: int, line_search: int, penalised: bool = True) -> Packed:
    """``steps`` single iterations of :func:`descent_loop` (``max_iterations`` 1) in one compiled
    call, with every iterate: the descent's own path, which :func:`.follow.descent_path` needs.

    Same inputs as :func:`descent_loop`; outputs ``q_1, done_1, …, q_steps, done_steps`` (n,)
    [rad] and 0/1, the state after each iteration (a converged point keeps its state).  Each
    iteration is the one-iteration loop's Function itself, fed its own output as a Python loop of
    :func:`descent_loop` calls would feed it, so the iterates are that loop's to the bit, without
    a Python round trip per iteration.
    """
    one = _descent_loop_function(n, 1, line_search, penalised)
    n, _m, object_size, tn = contact_dims(n)
    z = ca.MX.sym("z", one.size1_in(0))
    zk, outs = z, []
    for _ in range(steps):
        y = one(zk)
        outs += [y[0:n], y[n]]
        # the next call's input: this iterate and its done flag, the parameters unchanged
        zk = ca.vertcat(y[0:n], zk[n : 4 * n], y[n], zk[4 * n + 1 :])
    fn = ca.Function(
        f"descent_trace_{tn}{'' if penalised else '_c'}_s{steps}_l{line_search}", [z], [ca.vertcat(*outs)], ["z"], ["y"]
    )
    return Packed.stacked(fn, _loop_inputs(n, object_size), [(n, 1), (1, 1)] * steps, [False, True] * steps)


def _loop_inputs(n: int, object_size: int) -> list[int]:
    """Rows of the stacked input of :func:`descent_loop` and :func:`descent_trace`: ``q, lo, hi, fixed,
    done, design, object, f_tendon, kappa, grad_tol, trust``."""
    return [n, n, n, n, 1, design_size(n), object_size, 1, 1, 1, 1]


def _descent_loop_function(n, max_iterations: int, line_search: int, penalised: bool = True) -> ca.Function:
    """The MX Function of :func:`descent_loop`, ``z -> y`` (inputs and outputs stacked)."""
    fs = solver_functions(n)
    syms = _descent_symbols(n)
    # n: the joints; m gaps (n for a circle against capsules); tn names the kernels
    n, m, object_size, tn = contact_dims(n)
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
    head = ca.Function(
        f"descent_head_{tn}{tag}",
        list(syms)[:10],
        [done_h, val_h, G_h, gV_h, gap_h, A_h, Hb_h, ff_h, bind_h, free_h, pg_h, step1, S1, same, Smin_h],
    )
    m_in = [
        ca.SX.sym(name, *shape)
        for name, shape in [
            ("step", (n, 1)),
            ("S", (m, 1)),
            ("A", (m, n)),
            ("gap", (m, 1)),
            ("gV", (n, 1)),
            ("Hbase", (n, n)),
            ("ff", (n, n)),
            ("bind", (n, 1)),
            ("free", (n, 1)),
            ("kappa", (1, 1)),
            ("S_min", (m, 1)),
        ]
    ]
    # Each further pass runs only where the previous one changed the predicted
    # contacts (a pass from an unchanged set repeats the previous one exactly).
    st_r, S_r = _semismooth_pass(n, m_in[1], *m_in[2:])
    one = ca.Function(f"descent_pass_{tn}{tag}", m_in, [st_r, S_r, ca.mmin(S_r == m_in[1])])
    keep = ca.Function(f"descent_no_pass_{tn}{tag}", m_in, [m_in[0], m_in[1], ca.SX(1)])
    pass_or_keep = ca.Function.conditional(f"descent_semismooth_{tn}{tag}", [one], keep)

    def passes(same_m, step_m, S_m, *rest):
        for _inner in range(m + 1):  # one more than the contacts (m = n against a circle)
            step_m, S_m, same_m = pass_or_keep(same_m, step_m, S_m, *rest)
        return step_m, same_m

    shaped = m != n  # (a shape's tail also hears whether the passes settled)

    tail_in = [
        q,
        ca.SX.sym("step", n),
        ca.SX.sym("free", n),
        ca.SX.sym("done"),
        trust,
        lo,
        hi,
        d,
        obj,
        f_t,
        kappa,
        ca.SX.sym("val"),
        ca.SX.sym("G", n),
        ca.SX.sym("step1", n),
    ]
    if shaped:
        tail_in.append(ca.SX.sym("settled"))
    tail = ca.Function(f"descent_tail_{tn}{tag}", tail_in, list(_direction_tail(fs, *tail_in)))

    def direction(x, lo_m, hi_m, fx_m, dn, d_m, o_m, f_m, k_m, g_m, t_m):
        (dn2, v0, G0, gV0, gap0, A0, Hb0, ff0, bd0, fr0, pgm, s1, S1m, same_m, smin) = head(
            x, lo_m, hi_m, fx_m, dn, d_m, o_m, f_m, k_m, g_m
        )
        st, settled = passes(same_m, s1, S1m, A0, gap0, gV0, Hb0, ff0, bd0, fr0, k_m, smin)
        extra = [settled] if shaped else []
        fq, fok, st = tail(x, st, fr0, dn2, t_m, lo_m, hi_m, d_m, o_m, f_m, k_m, v0, G0, s1, *extra)
        return dn2, fq, fok, v0, G0, st, pgm

    bq, bfound = _backtrack(
        fs,
        q,
        step_s := ca.SX.sym("step", n),
        val_s := ca.SX.sym("val"),
        G_s := ca.SX.sym("G", n),
        lo,
        hi,
        d,
        obj,
        f_t,
        kappa,
        line_search,
    )
    bt_in = [q, step_s, val_s, G_s, lo, hi, d, obj, f_t, kappa]
    backtrack = ca.Function(f"descent_backtrack_{tn}{tag}_l{line_search}", bt_in, [bq, bfound])
    no_bt = ca.Function(f"descent_no_backtrack_{tn}{tag}", bt_in, [q, ca.SX(0)])
    bt_switch = ca.Function.conditional(f"descent_line_search_{tn}{tag}_l{line_search}", [backtrack], no_bt)

    # one iteration on the MX level: state = [q, done, stuck, count]
    P = ca.MX.sym("params", 3 * n + design_size(n) + object_size + 4)
    S = ca.MX.sym("state", n + 3)
    xq, dn = S[0:n], S[n]
    lo_m, hi_m, fx_m = P[0:n], P[n : 2 * n], P[2 * n : 3 * n]
    rest = P[3 * n :]
    nd = design_size(n)
    d_m, o_m = rest[0:nd], rest[nd : nd + object_size]
    f_m, k_m, g_m, t_m = (rest[nd + object_size + i] for i in range(4))
    dn2, fq, fok, v0, G0, st, pgm = direction(xq, lo_m, hi_m, fx_m, dn, d_m, o_m, f_m, k_m, g_m, t_m)
    need = (1 - dn2) * (1 - fok)
    bq_m, found = bt_switch(1 - need, xq, st, v0, G0, lo_m, hi_m, d_m, o_m, f_m, k_m)
    new_q = ca.if_else(fok, fq, ca.if_else(found, bq_m, xq))
    none = need * (1 - found)
    nxt = ca.vertcat(
        ca.if_else(dn2, xq, new_q), ca.fmax(dn2, none), ca.fmax(S[n + 1], none * (pgm > 1e-6)), S[n + 2] + (1 - dn2)
    )
    step_fn = ca.Function(f"descent_iteration_{tn}{tag}", [S, P], [nxt])
    skip = ca.Function(f"descent_skip_{tn}{tag}", [S, P], [S])
    body = ca.Function.conditional(f"descent_step_or_skip_{tn}{tag}_l{line_search}", [step_fn], skip)
    # The iterations are unrolled on the MX level (every call reads the parameters
    # in place, no per-iteration copies) in blocks; a converged point runs the
    # no-op branch once per remaining block, not once per remaining iteration.
    Sx = ca.MX.sym("state", n + 3)
    Px = ca.MX.sym("params", P.numel())

    def iterate(state, params, count):
        for _ in range(count):
            state = body(state[n], state, params)  # done = 1 → skip
        return state

    blocks = []
    left = max_iterations
    while left > 0:
        size = min(_DESCENT_INNER, left)
        blocks.append(size)
        left -= size
    switch = {}
    for size in set(blocks):
        blk = ca.Function(f"descent_block_{tn}{tag}_l{line_search}_k{size}", [Sx, Px], [iterate(Sx, Px, size)])
        switch[size] = ca.Function.conditional(f"descent_blocks_{tn}{tag}_l{line_search}_k{size}", [blk], skip)
    zin = ca.MX.sym("z", n * 4 + 1 + P.numel() - 3 * n)
    state = ca.vertcat(zin[0:n], zin[4 * n], 0, 0)
    P0 = ca.vertcat(zin[n : 4 * n], zin[4 * n + 1 :])
    for size in blocks:
        state = switch[size](state[n], state, P0)
    out = state
    return ca.Function(f"descent_loop_{tn}{tag}_i{max_iterations}_l{line_search}", [zin], [out], ["z"], ["y"])
