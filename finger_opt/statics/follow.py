"""Followed paths: the joint-space segments of a continuation step and the paths the finger follows.

:mod:`.path` accepts a continuation step ``q_a → q_b`` only with a *followed
path*: the straight segment, or the segment's samples pushed out of the object
(contacts held), or the descent's own iterates pushed out (a snap).  This
module holds the pieces: the compiled segment check (samples and the motion
bound between them), the compiled push-out, and the two constructions.  What
they guarantee is in :mod:`.path`'s docstring.
"""

from __future__ import annotations

from functools import cache

import casadi as ca
import numpy as np

from ..model.design import design_size, design_slices
from ..model.finger_object import contact_dims, key_gap_derivatives, pair_phalanx, profile_reach
from .kernels import Packed, spd_solve, stored
from .potential import solver_functions

# Samples of a step's segment, ends included: PATH_SAMPLES + 1.
PATH_SAMPLES = 8
# Finer sampling of a segment the bound could not decide: this many sub-segments.
PATH_SPLIT = 8
# How deep a joint-space chord of a phalanx in contact with the object may cut into it, as a
# fraction of R + ρ (object and pad radius): the chord of a contact sliding a distance D
# over the object cuts about D² / (8 (R + ρ)), so a followed path needs about
# sqrt(cut / allowance) sub-steps.
FOLLOW_CUT = 0.05
# Most sub-steps of a followed path (2, 4, ... up to this).
FOLLOW_MAX = 8
# Gauss–Newton iterations pushing a sample out of the object, the gap it aims at [m], and the
# largest joint change per iteration [rad].
PUSH_ITERATIONS = 8
PUSH_MARGIN = 1e-12
PUSH_TRUST = 0.2


@cache
@stored
def path_step_kernel(n, samples: int = PATH_SAMPLES) -> Packed:
    """Gaps along the joint-space segment of one continuation step, compiled.

    ``path_step(q_a, q_b, design, object) -> lower, sampled, s_min, gap_a, gap_b``

    ``q_a``, ``q_b`` (n,) [rad]: the ends of the step.  ``lower`` (n,) [m]: a
    lower bound of each phalanx's gap along the whole segment (the sampled
    values less the motion bound between samples); ``sampled`` (n,) [m]: the
    smallest sampled gap, at segment parameter ``s_min`` (n,) in [0, 1];
    ``gap_a``, ``gap_b`` (n,) [m]: the gaps at the ends.
    """
    fs = solver_functions(n)
    key = n
    n, m, object_size, tn = contact_dims(key)
    q_a, q_b = ca.SX.sym("q_a", n), ca.SX.sym("q_b", n)
    d, obj = ca.SX.sym("design", design_size(n)), ca.SX.sym("object", object_size)
    links = d[design_slices(n)["links"]]
    extra = profile_reach(obj, key)
    dq = ca.fabs(q_b - q_a)
    # motion bound of link j over the whole segment [m]
    reach = [sum((links[k] for k in range(i, j + 1)), extra) for j in range(n) for i in range(j + 1)]
    bound, r = [], 0
    for j in range(n):
        bound.append(sum((reach[r + i] * dq[i] for i in range(j + 1)), 0))
        r += j + 1
    B = ca.vertcat(*bound) / samples
    if m != n:  # one bound per pair: its phalanx's
        B = ca.vertcat(*[B[int(j)] for j in pair_phalanx(key)])
    gaps = [fs["free_gaps"](q_a + (k / samples) * (q_b - q_a), d, obj) for k in range(samples + 1)]
    sampled, s_min, lower = gaps[0], ca.SX.zeros(m), gaps[0]
    for k in range(1, samples + 1):
        g = gaps[k]
        lower = ca.fmin(lower, (gaps[k - 1] + g - B) / 2)
        below = g < sampled
        s_min = ca.if_else(below, k / samples, s_min)
        sampled = ca.fmin(sampled, g)
    lower = ca.fmin(lower, sampled)
    fn = ca.Function(
        f"path_step_{tn}_s{samples}",
        [q_a, q_b, d, obj],
        [lower, sampled, s_min, gaps[0], gaps[-1]],
        ["q_a", "q_b", "design", "object"],
        ["lower", "sampled", "s_min", "gap_a", "gap_b"],
    )
    return Packed(fn)


@cache
@stored
def push_out_kernel(n, iterations: int = PUSH_ITERATIONS) -> Packed:
    """The posture nearest a target that the object leaves free, near a start, compiled.

    ``push_out(target, start, lo, hi, free, design, object) -> q_out, gap``

    Gauss–Newton on ``min |q − target|² s.t. gap(q) ≥ 0`` in joint space (free joints
    only, inside the joint box), linearised at the iterate, which begins at ``start``:
    each iteration takes the point nearest ``target`` on the gaps' tangent half-spaces
    whose tangent predicts them below ``PUSH_MARGIN`` there (the closed-form Jacobian of
    :func:`~finger_opt.model.contact.gap_derivatives`), at most ``PUSH_TRUST`` rad from
    the iterate.  Started from the previous sample of a followed path it slides along
    the object on that side, never jumping to the other.  ``gap`` (n,) [m]: at ``q_out``.
    """
    key = n
    n, m, object_size, tn = contact_dims(key)
    s = ca.SX.sym("target", n)
    q = ca.SX.sym("start", n)
    lo, hi, free = ca.SX.sym("lo", n), ca.SX.sym("hi", n), ca.SX.sym("free", n)
    d, obj = ca.SX.sym("design", design_size(n)), ca.SX.sym("object", object_size)
    x = q
    for _ in range(iterations):
        gd = key_gap_derivatives(x, d, obj, key, ca.SX.zeros(m))
        g, J = gd["gap"], gd["dgap"] @ ca.diag(free)
        pred = g + J @ (s - x)  # the gaps at the target, to first order
        w = ca.if_else(pred < PUSH_MARGIN, 1, 0)
        Jw = ca.diag(w) @ J
        # active rows: Jw (s + Jwᵀ y − x) + g = margin; the others: y = 0
        A = Jw @ Jw.T + ca.diag(1 - w) + 1e-14 * ca.SX.eye(m)
        y = spd_solve(A, w * (PUSH_MARGIN - pred), m)
        dx = s + Jw.T @ y - x
        dx = dx * ca.fmin(1, PUSH_TRUST / ca.fmax(ca.norm_inf(dx), 1e-300))
        x = ca.fmin(ca.fmax(x + dx, lo), hi)
    gap = key_gap_derivatives(x, d, obj, key)["gap"]
    fn = ca.Function(
        f"push_out_{tn}_i{iterations}",
        [s, q, lo, hi, free, d, obj],
        [x, gap],
        ["target", "start", "lo", "hi", "free", "design", "object"],
        ["q_out", "gap"],
    )
    return Packed(fn)


def _evaluate(ev, kernel, idx, *cols):
    """Outputs of ``kernel`` for rows ``cols`` (each (m, ·)) of problems ``idx``."""
    return ev.call(kernel, idx, [c.T for c in cols] + [ev.D_rows[idx].T, ev.O_rows[idx].T])


def motion_bound(links: np.ndarray, dq: np.ndarray, extra: np.ndarray | None = None) -> np.ndarray:
    """How far any point of each link can move along a joint-space segment [m], (m, n).

    ``links`` (m, n) [m], ``dq`` (m, n) the segment's joint change [rad]:
    ``B_j = Σ_{i ≤ j} ℓ_ij |Δq_i|``, ``ℓ_ij`` the chain length from joint ``i`` to the
    outboard end of link ``j`` (plus ``extra`` (m,) [m], how far a profile reaches beyond its link:
    :func:`~finger_opt.model.finger_object.profile_reach`).
    """
    C = np.concatenate([np.zeros((links.shape[0], 1)), np.cumsum(links, axis=1)], axis=1)
    if extra is not None and np.any(extra):
        C = C + np.concatenate([np.zeros((links.shape[0], 1)), np.repeat(extra[:, None], links.shape[1], 1)], 1)
    a = np.abs(dq)
    n = links.shape[1]
    return np.stack([sum((C[:, j + 1] - C[:, i]) * a[:, i] for i in range(j + 1)) for j in range(n)], axis=1)


def pair_motion_bound(ev, idx, dq) -> np.ndarray:
    """:func:`motion_bound` of problems ``idx`` for each of their gaps (rows, m): its phalanx's."""
    B = motion_bound(ev.D_rows[idx][:, design_slices(ev.n)["links"]], dq, ev.reach_rows[idx])
    return B if ev.m == ev.n and ev.pair_phalanx is None else B[:, ev.pair_phalanx]


def follow_allowance(ev, idx) -> np.ndarray:
    """How deep a chord of a phalanx in contact may cut [m] (m,): ``FOLLOW_CUT (R + ρ)`` (object and
    pad radius; on shapes ``r_A + r_B``, the smallest over the phalanges)."""
    return FOLLOW_CUT * ev.radius_rows[idx]


def check_segments(ev, idx, q_a, q_b, tol, eps, allowed=None, grow=False):
    """The joint-space segments ``q_a → q_b`` sampled and bounded (finer where undecided):
    ``broken`` (m,) and per phalanx ``lower``, ``sampled``, ``s_min``, ``allowed`` (m, n) and
    ``contact`` (m, n) (in contact at an end: gap ≤ ``eps``), ``near``, ``far`` (m, n) the
    smaller and the larger end gap.  ``allowed`` given: the depth each phalanx may cut [m]
    (m, n), else ``eps`` where in contact (``grow``: plus the deeper end's penetration, as no
    chord cuts shallower than its ends), ``tol`` elsewhere."""
    n = q_a.shape[1]
    lower, sampled, s_min, g_a, g_b = _evaluate(ev, ev.path_kernel(), idx, q_a, q_b)
    near = np.minimum(g_a, g_b)
    contact = near <= eps
    if allowed is None:  # grow: beyond the deeper of the ends (no chord cuts shallower)
        allowed = np.where(contact, eps + (np.maximum(-near, 0.0) if grow else 0.0), tol)
    broken = (sampled < -allowed).any(axis=1)
    unsure = ~broken & (lower < -allowed).any(axis=1)
    if unsure.any():
        # sample the undecided segments PATH_SPLIT times finer
        u = np.flatnonzero(unsure)
        t = np.arange(PATH_SPLIT + 1) / PATH_SPLIT
        da = q_b[u] - q_a[u]
        qa = (q_a[u][:, None] + t[:-1, None] * da[:, None]).reshape(-1, n)
        qb = (q_a[u][:, None] + t[1:, None] * da[:, None]).reshape(-1, n)
        lo2, sa2, sm2, _, _ = _evaluate(ev, ev.path_kernel(), np.repeat(idx[u], PATH_SPLIT), qa, qb)
        m = lower.shape[1]  # gaps: n, or the pairs of a shaped object
        lo2, sa2 = lo2.reshape(u.size, PATH_SPLIT, m), sa2.reshape(u.size, PATH_SPLIT, m)
        sm2 = (sm2.reshape(u.size, PATH_SPLIT, m) + np.arange(PATH_SPLIT)[None, :, None]) / PATH_SPLIT
        k = np.argmin(sa2, axis=1)
        lower[u] = lo2.min(axis=1)
        sampled[u] = np.take_along_axis(sa2, k[:, None], 1)[:, 0]
        s_min[u] = np.take_along_axis(sm2, k[:, None], 1)[:, 0]
        # still undecided: not proven clean, so refined like a broken step
        broken[u] = (lower[u] < -allowed[u]).any(axis=1)
    return broken, lower, sampled, s_min, allowed, contact, near, np.maximum(g_a, g_b)


def pushed_path(ev, idx, q_a, q_b, tol, allowed, lo, hi, fixed):
    """Followed paths of the steps ``q_a → q_b`` (m, n): K − 1 samples of the segment pushed
    out of the object (every gap ≥ −``tol``), each sub-step between them cutting no phalanx
    deeper than ``allowed`` (m, n) [m]; K = 2, 4, ... ``FOLLOW_MAX``.  Returns ``ok`` (m,) and
    the samples (K − 1, n) of each step that has one."""
    m, n = q_a.shape
    kernel = ev.push_kernel()
    ok, samples = np.zeros(m, bool), [None] * m
    todo = np.arange(m)
    K = 2
    free = (~fixed).astype(float)
    last = np.full(m, np.inf)  # the deepest excess cut at the last K [m]
    while todo.size and K <= FOLLOW_MAX:
        c = todo.size
        rows = idx[todo]
        lo_t, hi_t, free_t = lo[todo], hi[todo], free[todo]
        P = np.empty((c, K - 1, n))
        G = np.empty((c, K - 1, ev.m))
        prev = q_a[todo]
        for k in range(1, K):  # each sample from the one before: the path slides on one side
            target = q_a[todo] + (k / K) * (q_b[todo] - q_a[todo])
            P[:, k - 1], G[:, k - 1] = _evaluate(ev, kernel, rows, target, prev, lo_t, hi_t, free_t)
            prev = P[:, k - 1]
        pushed = (G >= -tol).all(axis=(1, 2))
        A = np.concatenate([q_a[todo][:, None], P], axis=1).reshape(-1, n)
        B = np.concatenate([P, q_b[todo][:, None]], axis=1).reshape(-1, n)
        al = np.repeat(allowed[todo], K, axis=0)
        sub, lower = check_segments(ev, np.repeat(rows, K), A, B, tol, 0.0, al)[:2]
        good = pushed & ~sub.reshape(c, K).any(axis=1)
        for j in np.flatnonzero(good):
            ok[todo[j]] = True
            samples[todo[j]] = P[j]
        # a chord's cut falls fourfold as its sub-step halves: where the deepest one fell less
        # than twofold, or a sample could not be pushed out, the path jumps (a snap)
        worst = np.max(-lower - al, axis=1).reshape(c, K).max(axis=1)
        going = ~good & pushed & (worst < 0.5 * last[todo])
        last[todo] = worst
        todo = todo[going]
        K *= 2
    return ok, samples


def descent_path(ev, rows, q_a, q_b, lo, hi, fixed, grad_tol, opt):
    """The followed paths of steps ``q_a → q_b`` (m, n) of problems ``rows`` that are snaps:
    the descent's own iterates (at most ``trust_radius`` apart; the descent is repeated one
    iteration at a time, deterministic, so it ends where the step ended), each pushed out of
    the object, checked as the sub-steps of :func:`pushed_path`.  Returns ``ok`` (m,) and the
    samples of each step that has one."""
    m, n = q_a.shape
    ok, samples = np.zeros(m, bool), [None] * m
    X = ev.descent_iterates(rows, q_a, lo[rows], hi[rows], fixed[rows], grad_tol)  # (m, T, n), NaN once done
    last = np.where(np.isnan(X).all(axis=2), -1, np.arange(X.shape[1])).max(axis=1)
    ends_at = np.abs(X[np.arange(m), np.maximum(last, 0)] - q_b).max(axis=1) <= 1e-12
    eps = follow_allowance(ev, rows)
    g_ends = [ev.gaps_many(q, ev.D_np[:, rows], ev.O_np[:, rows]) for q in (q_a, q_b)]
    near = np.minimum(*g_ends)
    allowed = np.where(near <= eps[:, None], eps[:, None] + np.maximum(-near, 0.0), opt.penetration_tol)
    # all the steps' samples in one push-out and one check: iterates 0 .. T − 1 are the
    # samples of a step whose last iterate T is its end
    cand = np.flatnonzero(ends_at & (last >= 1))
    if cand.size == 0:
        return ok, samples
    T = last[cand]
    who = np.repeat(cand, T)  # the step of each sample
    pos = np.arange(who.size) - np.repeat(np.cumsum(T) - T, T)  # its place in the step
    S = X[who, pos]
    # a sample the object leaves free (every gap ≥ PUSH_MARGIN) is its own push-out (the kernel's
    # Gauss–Newton step from it is zero), so only the others are pushed
    P, G = S.copy(), ev.gaps_many(S, ev.D_np[:, rows[who]], ev.O_np[:, rows[who]])
    inside = np.flatnonzero((G < PUSH_MARGIN).any(axis=1))
    if inside.size:
        r = rows[who[inside]]
        P[inside], G[inside] = _evaluate(
            ev, ev.push_kernel(), r, S[inside], S[inside], lo[r], hi[r], (~fixed[r]).astype(float)
        )
    pushed = np.ones(m, bool)
    np.logical_and.at(pushed, who, (G >= -opt.penetration_tol).all(axis=1))
    # sub-steps: q_a → P_0, P_k → P_k+1, P_last → q_b; those the end gaps and the motion bound
    # prove clean are not sampled
    first = pos == 0
    A = np.where(first[:, None], q_a[who], np.roll(P, 1, axis=0))
    gA = np.where(first[:, None], g_ends[0][who], np.roll(G, 1, axis=0))
    sub_who = np.r_[who, cand]
    A, B = np.vstack([A, P[np.cumsum(T) - 1]]), np.vstack([P, q_b[cand]])
    gA, gB = np.vstack([gA, G[np.cumsum(T) - 1]]), np.vstack([G, g_ends[1][cand]])
    al = allowed[sub_who]
    bound = (gA + gB - pair_motion_bound(ev, rows[sub_who], B - A)) / 2
    unproven = np.flatnonzero((np.minimum(bound, np.minimum(gA, gB)) < -al).any(axis=1))
    broken = np.zeros(sub_who.size, bool)
    if unproven.size:
        u = unproven
        broken[u] = check_segments(ev, rows[sub_who[u]], A[u], B[u], opt.penetration_tol, 0.0, al[u])[0]
    bad = np.zeros(m, bool)
    np.logical_or.at(bad, sub_who, broken)
    starts = np.cumsum(T) - T
    for c, j in enumerate(cand):
        if pushed[j] and not bad[j]:
            ok[j], samples[j] = True, P[starts[c] : starts[c] + T[c]]
    return ok, samples
