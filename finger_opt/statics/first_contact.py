"""The first contact along the exact contact-free closing path, compiled (step 1 of
:mod:`finger_opt.statics.equilibrium`)."""

from __future__ import annotations

from functools import lru_cache

import casadi as ca
import numpy as np

from ..model.design import design_size, design_slices
from ..model.finger_object import contact_dims, profile_reach
from .packed import Packed, stored
from .potential import solver_functions


def free_posture(n, f, d, lo, hi, locked_q, free):
    """The contact-free equilibrium at tension ``f`` (symbolic): ``clip(p + f r / k, lo, hi)`` on the
    free joints, ``locked_q`` on the others; ``d`` the design vector."""
    sl = design_slices(n)
    r, k, p = d[sl["pulley_radii"]], d[sl["stiffness"]], d[sl["preload"]]
    return ca.if_else(free, ca.fmin(ca.fmax(p + f * r / k, lo), hi), locked_q)


def _first_contact_symbols(key):
    n, _m, object_size, _tag = contact_dims(key)
    return (
        ca.SX.sym("f_start"),
        ca.SX.sym("f_end"),
        ca.SX.sym("design", design_size(n)),
        ca.SX.sym("object", object_size),
        ca.SX.sym("lo", n),
        ca.SX.sym("hi", n),
        ca.SX.sym("locked_q", n),
        ca.SX.sym("free", n),
    )


_FIRST_IN = ["f_start", "f_end", "design", "object", "lo", "hi", "locked_q", "free"]


def _free_path_min_gap(fs, n, f, d, obj, lo, hi, lq, free):
    """Smallest gap [m] of the contact-free closing path at tension ``f`` (symbolic)."""
    q = free_posture(n, f, d, lo, hi, lq, free)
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
def first_contact_dense(n, samples: int, bisection: int) -> Packed:
    """:func:`first_contact_kernel` evaluating every sample (the reference it must equal)."""
    fs = solver_functions(n)
    syms = _first_contact_symbols(n)
    n, _m, _osz, tn = contact_dims(n)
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
    fn = ca.Function(
        f"first_contact_dense_{tn}_s{samples}_b{bisection}", list(syms), [hit, fa], _FIRST_IN, ["hit", "f_touch"]
    )
    return Packed(fn, scalars=("hit", "f_touch"))


# Fraction of the provable gap a sample skip may use (margin for rounding).
_SKIP_SAFETY = 0.75


@lru_cache(maxsize=None)
@stored
def first_contact_kernel(n, samples: int, bisection: int) -> Packed:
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
    key = n
    n, _m, _osz, tn = contact_dims(key)
    f0, f1, d, obj, lo, hi, lq, free = syms
    sl = design_slices(n)
    links, r, k, p = d[sl["links"]], d[sl["pulley_radii"]], d[sl["stiffness"]], d[sl["preload"]]
    # (a profile's vertex may lie off its link: its distance from the link's joint adds to the reach)
    extra = profile_reach(obj, key)
    reach = ca.vertcat(*[sum((ca.fabs(links[m]) for m in range(i, n)), extra) for i in range(n)])
    last = max(samples - 1, 1)

    def tension(j):
        return f0 + (f1 - f0) * (j / last)

    def posture(f):
        return free_posture(n, f, d, lo, hi, lq, free)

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
    nxt = ca.vertcat(ca.if_else(ins, j, ca.fmax(a, j) + 1), ins, ca.if_else(ins, f_prev, f1), ca.if_else(ins, f, f1))
    P = ca.vertcat(*syms)
    sample = ca.Function(f"first_contact_sample_{tn}_s{samples}", [S, P], [nxt])
    Ss, Ps = ca.SX.sym("state", 4), ca.SX.sym("params", P.numel())
    idle = ca.Function(f"first_contact_idle_{tn}", [Ss, Ps], [Ss])
    body = ca.Function.conditional(f"first_contact_step_{tn}_s{samples}", [sample], idle)

    # Unrolled on the MX level (each call reads the parameters in place), in blocks
    # of 8 samples: a point whose scan has ended runs the idle branch, per block.
    def scan(state, params, steps):
        for _ in range(steps):
            working = (state[1] < 0.5) * (state[0] < samples)
            state = body(1 - working, state, params)
        return state

    inner = 8
    Sx, Px = ca.MX.sym("state", 4), ca.MX.sym("params", P.numel())
    block = ca.Function(f"first_contact_block_{tn}_s{samples}", [Sx, Px], [scan(Sx, Px, inner)])
    block_idle = ca.Function(f"first_contact_block_idle_{tn}", [Sx, Px], [Sx])
    block_sw = ca.Function.conditional(f"first_contact_blocks_{tn}_s{samples}", [block], block_idle)
    zin = ca.MX.sym("z", P.numel())
    ins_mx = ca.vertsplit(zin, np.cumsum([0] + [int(x.numel()) for x in syms]).tolist())
    f1_mx = ins_mx[1]
    state = ca.vertcat(0, 0, f1_mx, f1_mx)
    for _ in range(-(-samples // inner)):
        working = (state[1] < 0.5) * (state[0] < samples)
        state = block_sw(1 - working, state, zin)
    # bisection of the bracket, as in the dense scan
    Fa, Fb = ca.SX.sym("fa"), ca.SX.sym("fb")
    bis = ca.Function(
        f"first_contact_bisect_{tn}_b{bisection}",
        [Fa, Fb, *syms],
        [_bisect(fs, n, Fa, Fb, bisection, d, obj, lo, hi, lq, free)],
    )
    fa = bis(state[2], state[3], *ins_mx)
    fn = ca.Function(f"first_contact_{tn}_s{samples}_b{bisection}", [zin], [ca.vertcat(state[1], fa)], ["z"], ["y"])
    return Packed.stacked(fn, [int(x.numel()) for x in syms], [(1, 1), (1, 1)], [True, True])
