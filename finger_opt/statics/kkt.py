"""Newton's method on the KKT equations of an active set, compiled: the exact polish (step 3 of
:mod:`finger_opt.statics.equilibrium`) and the KKT data it is decided from."""

from __future__ import annotations

from functools import lru_cache

import casadi as ca

from ..model.design import design_size
from ..model.finger_object import ContactLayout, contact_dims
from .ldl import finite_or_zero
from .packed import Packed, stored
from .potential import solver_functions


# Contacts the exact polish holds at once on a shaped object: slots filled with the active pairs'
# indices (more active contacts than joints over-determine the posture: see polish._overdetermined).
def kkt_slots(key) -> int:
    """Multipliers of the polish kernels: ``m`` (one per phalanx against a circle), or ``n`` slots
    holding the active pairs of a :class:`~finger_opt.model.finger_object.ContactLayout` (its ``m``
    pairs would make the KKT matrix ``(n + m)²``: minutes to compile, tens of µs per step)."""
    n, m = contact_dims(key)[:2]
    return n if isinstance(key, ContactLayout) else m


def _polish_symbols(key):
    n, _m, object_size, _tag = contact_dims(key)
    K = kkt_slots(key)
    slot = (ca.SX.sym("slot", K),) if isinstance(key, ContactLayout) else ()
    return (
        ca.SX.sym("q", n),
        ca.SX.sym("lam", K),
        ca.SX.sym("active", K),
        *slot,
        ca.SX.sym("bound", n),
        ca.SX.sym("bound_q", n),
        ca.SX.sym("design", design_size(n)),
        ca.SX.sym("object", object_size),
        ca.SX.sym("f_tendon"),
    )


_POLISH_IN = ["q", "lam", "active", "bound", "bound_q", "design", "object", "f_tendon"]


def _kkt_residual(fs, n, x, lm, active, bound, bound_q, d, obj, f_t, slot=None):
    """KKT residual of the active set and its convergence test (symbolic):
    ``Fq, Fl, conv, dgap, hL``.  ``slot``: the pair index of each multiplier (shapes; −1 unused)."""
    if slot is None:
        gV, gap, dgap, hL, _t = fs["kkt_data"](x, lm, d, obj, f_t)
    else:
        m = fs["kkt_data"].size1_in(1)
        sel = ca.vertcat(*[ca.horzcat(*[slot[k] == c for c in range(m)]) for k in range(slot.numel())])
        gV, gap, dgap, hL, _t = fs["kkt_data"](x, ca.mtimes(sel.T, lm), d, obj, f_t)
        gap, dgap = ca.mtimes(sel, gap), ca.mtimes(sel, dgap)
    Fq = ca.if_else(bound, x - bound_q, gV - ca.mtimes(dgap.T, lm))
    Fl = ca.if_else(active, gap, lm)
    scale = ca.fmax(1, ca.mmax(ca.fabs(gV)))
    conv = (ca.mmax(ca.fabs(Fq)) <= 1e-14 * scale) * (ca.mmax(ca.fabs(Fl)) <= 1e-15 * ca.fmax(1, ca.mmax(ca.fabs(lm))))
    return Fq, Fl, conv, dgap, hL


def _kkt_step(fs, n, x, lm, active, bound, bound_q, d, obj, f_t, slot=None):
    """One Newton step on the KKT equations (none where already converged):
    ``x, lm, conv`` with ``conv`` the test at the point the step starts from."""
    Fq, Fl, conv, dgap, hL = _kkt_residual(fs, n, x, lm, active, bound, bound_q, d, obj, f_t, slot)
    m = dgap.shape[0]
    eye = ca.SX.eye(n)
    B = ca.repmat(bound, 1, n)
    Ac = ca.repmat(active, 1, n)
    Jqq = B * eye + (1 - B) * hL
    Jql = -(ca.repmat(1 - bound, 1, m) if m != n else (1 - B)) * dgap.T
    Jlq = Ac * dgap
    Jll = (1 - ca.repmat(active, 1, m)) * ca.SX.eye(m) if m != n else (1 - Ac) * eye
    J = ca.vertcat(ca.horzcat(Jqq, Jql), ca.horzcat(Jlq, Jll))
    dz = finite_or_zero(ca.solve(J, -ca.vertcat(Fq, Fl))) * (1 - conv)
    return x + dz[:n], lm + dz[n:], conv


@lru_cache(maxsize=None)
@stored
def polish_block(n, iterations: int) -> Packed:
    """``iterations`` Newton steps on the KKT equations of a given active set, compiled.

    ``polish(q, lam, active, bound, bound_q, design, object, f_tendon) -> q_out, lam_out, converged``

    ``active`` (n,) 1 for contacts held as equalities ``gap = 0`` (others have
    ``lam = 0``); ``bound`` (n,) 1 for joints held at ``bound_q`` (stops and
    locked joints).  Converged means the stationarity residual is below
    1e-14 × max(1, |∇V|) and the constraint residual below 1e-15 × max(1, |λ|).
    """
    fs = solver_functions(n)
    syms = _polish_symbols(n)
    shaped = isinstance(n, ContactLayout)
    n, _m, _osz, tn = contact_dims(n)
    q, lam, active, *slot, bound, bound_q, d, obj, f_t = syms
    slot = slot[0] if shaped else None
    x, lm = q, lam
    for _ in range(iterations):
        x, lm, _conv = _kkt_step(fs, n, x, lm, active, bound, bound_q, d, obj, f_t, slot)
    # Report convergence of the final iterate, not of the one before the last step.
    conv = _kkt_residual(fs, n, x, lm, active, bound, bound_q, d, obj, f_t, slot)[2]
    names = _POLISH_IN if not shaped else _POLISH_IN[:3] + ["slot"] + _POLISH_IN[3:]
    fn = ca.Function(f"polish_{tn}_i{iterations}", list(syms), [x, lm, conv], names, ["q_out", "lam_out", "converged"])
    return Packed(fn, scalars=("converged",))


@lru_cache(maxsize=None)
@stored
def polish_loop(n, block: int, calls: int) -> Packed:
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
    shaped = isinstance(n, ContactLayout)
    m = kkt_slots(n)
    n, _m, _osz, tn = contact_dims(n)
    nm = n + m  # the state's KKT unknowns: posture and multipliers
    q, lam, active, *slot, bound, bound_q, d, obj, f_t = syms
    slot = slot[0] if shaped else None
    # one step on the MX level: state = [x, lm, done, updates]
    S = ca.SX.sym("state", nm + 2)
    P = ca.vertcat(*syms[2:])
    x2, lm2, conv = _kkt_step(fs, n, S[0:n], S[n:nm], active, bound, bound_q, d, obj, f_t, slot)
    nxt = ca.vertcat(x2, lm2, conv, S[nm + 1] + (1 - conv))
    step = ca.Function(f"polish_step_{tn}", [S, P], [nxt])
    Ss, Ps = ca.SX.sym("state", nm + 2), ca.SX.sym("params", P.numel())
    skip = ca.Function(f"polish_skip_{tn}", [Ss, Ps], [Ss])
    body = ca.Function.conditional(f"polish_step_or_skip_{tn}", [step], skip)
    Sx, Px = ca.MX.sym("state", nm + 2), ca.MX.sym("params", P.numel())
    st = Sx
    for _ in range(block):
        st = body(st[nm], st, Px)
    blk = ca.Function(f"polish_steps_{tn}_k{block}", [Sx, Px], [st])
    blk_sw = ca.Function.conditional(f"polish_blocks_{tn}_k{block}", [blk], skip)
    fin_res = _kkt_residual(fs, n, S[0:n], S[n:nm], active, bound, bound_q, d, obj, f_t, slot)[2]
    final = ca.Function(f"polish_final_{tn}", [S, P], [fin_res])
    zin = ca.MX.sym("z", sum(int(x.numel()) for x in syms))
    state = ca.vertcat(zin[0:nm], 0, 0)
    params = zin[nm:]
    for _ in range(calls):
        state = blk_sw(state[nm], state, params)
    # converged: seen during the steps, or at the final iterate
    conv_out = ca.fmax(state[nm], final(state, params))
    updates = state[nm + 1]
    blocks = ca.if_else(state[nm], ca.fmax(1, ca.ceil(updates / block)), calls)
    fn = ca.Function(
        f"polish_loop_{tn}_k{block}_c{calls}", [zin], [ca.vertcat(state[0:nm], conv_out, blocks)], ["z"], ["y"]
    )
    return Packed.stacked(
        fn, [int(x.numel()) for x in syms], [(n, 1), (m, 1), (1, 1), (1, 1)], [False, False, True, True]
    )


@lru_cache(maxsize=None)
@stored
def kkt_kernel(n) -> Packed:
    """Packed, compiled ``kkt_data`` (see :func:`~finger_opt.statics.potential.solver_functions`)."""
    return Packed(solver_functions(n)["kkt_data"], matrices=("dgap", "hess_L"))
