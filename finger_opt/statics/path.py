"""The closing path: the wrapping continuation, every step checked for passing through the object.

The answer of :mod:`.equilibrium` is where the finger comes to rest as the
tendon tension rises from zero.  After the exact contact-free closing to the
first contact, the solver follows that path by continuation in tension: at
each level it descends on the penalised potential from the previous level's
posture.  A descent with bounded steps stays in the basin it starts in, but
two postures one level apart can still lie on either side of the object — a
penalty too soft for the tension (the penalised equilibrium sinks into the
object and comes out through it), or a level spacing too coarse.  So every
accepted step is checked here, and a point is converged only when its whole
path is clean.

What is checked
---------------
A step joins two postures ``q_a → q_b`` (consecutive levels; the last one
ends at the exact equilibrium).  Along the joint-space segment
``q(s) = q_a + s (q_b − q_a)`` every phalanx–object gap ``g_j(q(s))`` is
sampled at ``PATH_SAMPLES + 1`` points, and between samples bounded below by
the finger's motion: from ``s`` to ``s'`` no point of link ``j`` moves more than
``B_j |s' − s|``, ``B_j = Σ_{i ≤ j} ℓ_ij |Δq_i|`` with ``ℓ_ij`` the length of the
chain from joint ``i`` to the outboard end of link ``j``, so the gap changes by
no more than that (:func:`path_step_kernel`).  The bound is conservative: a
pass-through cannot hide between samples.  Most steps need no samples: where the
gaps at the two ends already exceed half the motion bound of the whole step
(``(g_a + g_b − B) / 2``, also a lower bound along it), the step is proven clean
from the gaps the continuation computes anyway.

* A phalanx **clear** of the object at both ends (gap above the following
  depth ``δ``, below) must stay clear along the segment: gap ≥ −``penetration_tol``.
* A phalanx **in contact** at either end (gap ≤ ``δ``: held, made or released
  during the step) slides along the object's surface, which the straight
  segment cuts by a second-order amount (up to 6 mm for the 4-level
  continuation on random designs, more across a snap where a contact slips
  off a fingertip).  The path the finger follows is the segment pushed out of
  the object where it presses into it.  That push-out is well defined while
  the link's core (the segment inside the capsule) stays off the object's
  centre, so the segment may cut at most ``δ = 0.9 (R + ρ)`` (object and pad
  radius) into the object.  A link crossing the object passes its core over
  the centre: ``R + ρ`` deep (the lower bound between samples sees it).  This
  is a test of the straight segment, not a construction of the sliding path:
  across a snap (a contact slipping off a fingertip, a step no refinement
  shortens; on the benchmark grids such segments cut 15–25 mm into a 20 mm
  object with 10 mm pads) it does not tell a fingertip sliding round the
  object's edge from one cutting through the edge.

Where the bound cannot decide (samples clean, the bound between them not),
the segment is sampled eight times finer.  A step that is not clean is
refined — the tension increment halved, the descent repeated from the last
accepted posture — up to ``SolverOptions.path_refinements`` times; then the
point is reported not converged, with the tensions and the phalanx where the
path broke.  Where the penalty solution of a level presses deeper than
``max_penalty_penetration`` of the shortest link into the object, κ is raised
tenfold and the level repeated: with the penetration bounded relative to the
finger, a stiff enough penalty keeps the penalised path on the object's
surface at any tension.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cache

import casadi as ca
import numpy as np

from ..model.contact import OBJECT_SIZE, gap_derivatives
from ..model.design import design_size
from .kernels import Packed, _spd_solve, stored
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
# A step no followed path was found for (a snap: a contact slipping off a fingertip, where the
# path jumps) may have its segment cut at most this fraction of R + ρ into the object where a
# phalanx is that near it at an end (the link's core stays off the object's centre).
SNAP_DEPTH = 0.9
# Gauss–Newton iterations pushing a sample out of the object, the gap it aims at [m], and the
# largest joint change per iteration [rad].
PUSH_ITERATIONS = 8
PUSH_MARGIN = 1e-12
PUSH_TRUST = 0.2
# Largest penalty stiffness, as a multiple of SolverOptions.kappa.
KAPPA_MAX_FACTOR = 1e6


@cache
@stored
def path_step_kernel(n: int, samples: int = PATH_SAMPLES) -> Packed:
    """Gaps along the joint-space segment of one continuation step, compiled.

    ``path_step(q_a, q_b, design, object) -> lower, sampled, s_min, gap_a, gap_b``

    ``q_a``, ``q_b`` (n,) [rad]: the ends of the step.  ``lower`` (n,) [m]: a
    lower bound of each phalanx's gap along the whole segment (the sampled
    values less the motion bound between samples); ``sampled`` (n,) [m]: the
    smallest sampled gap, at segment parameter ``s_min`` (n,) in [0, 1];
    ``gap_a``, ``gap_b`` (n,) [m]: the gaps at the ends.
    """
    fs = solver_functions(n)
    q_a, q_b = ca.SX.sym("q_a", n), ca.SX.sym("q_b", n)
    d, obj = ca.SX.sym("design", design_size(n)), ca.SX.sym("object", OBJECT_SIZE)
    links = d[0:n]
    dq = ca.fabs(q_b - q_a)
    # motion bound of link j over the whole segment [m]
    reach = [sum((links[m] for m in range(i, j + 1)), 0) for j in range(n) for i in range(j + 1)]
    bound, r = [], 0
    for j in range(n):
        bound.append(sum((reach[r + i] * dq[i] for i in range(j + 1)), 0))
        r += j + 1
    B = ca.vertcat(*bound) / samples
    gaps = [fs["free_gaps"](q_a + (k / samples) * (q_b - q_a), d, obj) for k in range(samples + 1)]
    sampled, s_min, lower = gaps[0], ca.SX.zeros(n), gaps[0]
    for k in range(1, samples + 1):
        g = gaps[k]
        lower = ca.fmin(lower, (gaps[k - 1] + g - B) / 2)
        below = g < sampled
        s_min = ca.if_else(below, k / samples, s_min)
        sampled = ca.fmin(sampled, g)
    lower = ca.fmin(lower, sampled)
    fn = ca.Function(f"path_step_n{n}_s{samples}", [q_a, q_b, d, obj],
                     [lower, sampled, s_min, gaps[0], gaps[-1]],
                     ["q_a", "q_b", "design", "object"], ["lower", "sampled", "s_min", "gap_a", "gap_b"])
    return Packed(fn)


@cache
@stored
def push_out_kernel(n: int, iterations: int = PUSH_ITERATIONS) -> Packed:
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
    s = ca.SX.sym("target", n)
    q = ca.SX.sym("start", n)
    lo, hi, free = ca.SX.sym("lo", n), ca.SX.sym("hi", n), ca.SX.sym("free", n)
    d, obj = ca.SX.sym("design", design_size(n)), ca.SX.sym("object", OBJECT_SIZE)
    x = q
    for _ in range(iterations):
        gd = gap_derivatives(x, d, obj, n, ca.SX.zeros(n))
        g, J = gd["gap"], gd["dgap"] @ ca.diag(free)
        pred = g + J @ (s - x)                       # the gaps at the target, to first order
        w = ca.if_else(pred < PUSH_MARGIN, 1, 0)
        Jw = ca.diag(w) @ J
        # active rows: Jw (s + Jwᵀ y − x) + g = margin; the others: y = 0
        A = Jw @ Jw.T + ca.diag(1 - w) + 1e-14 * ca.SX.eye(n)
        y = _spd_solve(A, w * (PUSH_MARGIN - pred), n)
        dx = s + Jw.T @ y - x
        dx = dx * ca.fmin(1, PUSH_TRUST / ca.fmax(ca.norm_inf(dx), 1e-300))
        x = ca.fmin(ca.fmax(x + dx, lo), hi)
    gap = gap_derivatives(x, d, obj, n)["gap"]
    fn = ca.Function(f"push_out_n{n}_i{iterations}", [s, q, lo, hi, free, d, obj], [x, gap],
                     ["target", "start", "lo", "hi", "free", "design", "object"], ["q_out", "gap"])
    return Packed(fn)


@dataclass
class StepCheck:
    """The check of a batch of steps (arrays over the steps).

    ``clean`` (m,): the step is free of penetration (contacts followed);
    ``phalanx`` (m,) 1-based phalanx of the worst violation (0 when clean);
    ``depth`` (m,) [m] how deep it goes into the object there; ``s`` (m,) where
    along the step (0 = start, 1 = end); ``followed`` (m,) list: for a step whose
    segment a contact cut deeper than allowed, the followed path's samples
    (K − 1, n) [rad] between its ends, each pushed out of the object, else None;
    ``snap`` (m,): not clean, but a snap (no followed path; clear phalanges clean,
    contacts cut at most ``SNAP_DEPTH (R + ρ)``).
    """

    clean: np.ndarray
    phalanx: np.ndarray
    depth: np.ndarray
    s: np.ndarray
    followed: list | None = None
    snap: np.ndarray | None = None


def _evaluate(ev, kernel, idx, *cols):
    """Outputs of ``kernel`` for rows ``cols`` (each (m, ·)) of problems ``idx``."""
    return ev._call(kernel, idx, [c.T for c in cols] + [ev.D_rows[idx].T, ev.O_rows[idx].T])


def motion_bound(links: np.ndarray, dq: np.ndarray) -> np.ndarray:
    """How far any point of each link can move along a joint-space segment [m], (m, n).

    ``links`` (m, n) [m], ``dq`` (m, n) the segment's joint change [rad]:
    ``B_j = Σ_{i ≤ j} ℓ_ij |Δq_i|``, ``ℓ_ij`` the chain length from joint ``i`` to the
    outboard end of link ``j``.
    """
    C = np.concatenate([np.zeros((links.shape[0], 1)), np.cumsum(links, axis=1)], axis=1)
    a = np.abs(dq)
    n = links.shape[1]
    return np.stack([sum((C[:, j + 1] - C[:, i]) * a[:, i] for i in range(j + 1)) for j in range(n)], axis=1)


def follow_allowance(ev, idx) -> np.ndarray:
    """How deep a chord of a phalanx in contact may cut [m] (m,): ``FOLLOW_CUT (R + ρ)``."""
    n = ev.n
    return FOLLOW_CUT * (ev.O_rows[idx][:, 2] + ev.D_rows[idx][:, 5 * n])


def check_steps(ev, idx: np.ndarray, q_a: np.ndarray, q_b: np.ndarray, tol: float,
                g_a: np.ndarray | None = None, g_b: np.ndarray | None = None,
                box=None) -> StepCheck:
    """Check the steps ``q_a → q_b`` (m, n) of problems ``idx`` (see the module docstring).

    With the gaps at both ends, ``g_a``, ``g_b`` (m, n) [m], a step that the motion bound
    alone proves clean (each gap at least ``(g_a + g_b − B) / 2`` along it) is not sampled.
    ``box``: ``(lo, hi, fixed)`` (m, n) of the steps' joints; with it, a step whose
    segment only phalanges in contact cut deeper than allowed gets a followed path.
    """
    m, n = q_a.shape
    if m == 0:
        return StepCheck(np.ones(0, bool), np.zeros(0, int), np.zeros(0), np.zeros(0), [], np.zeros(0, bool))
    eps = follow_allowance(ev, idx)[:, None]
    if g_a is not None and g_b is not None:
        allowed = np.where(np.minimum(g_a, g_b) <= eps, eps, tol)
        bound = (g_a + g_b - motion_bound(ev.D_rows[idx][:, :n], q_b - q_a)) / 2
        proven = (np.minimum(bound, np.minimum(g_a, g_b)) >= -allowed).all(axis=1)
        out = StepCheck(np.ones(m, bool), np.zeros(m, int), np.zeros(m), np.zeros(m), [None] * m,
                        np.zeros(m, bool))
        rest = np.flatnonzero(~proven)
        if rest.size:
            sub = check_steps(ev, idx[rest], q_a[rest], q_b[rest], tol,
                              box=None if box is None else [b[rest] for b in box])
            for name in ("clean", "phalanx", "depth", "s", "snap"):
                getattr(out, name)[rest] = getattr(sub, name)
            for j, r in enumerate(rest):
                out.followed[r] = sub.followed[j]
        return out
    broken, lower, sampled, s_min, allowed, contact, near, far = _straight(ev, idx, q_a, q_b, tol, eps)
    followed = [None] * m
    # a step that only contacts held at both ends cut too deep: the path the finger follows,
    # the segment pushed out of the object (where a contact is made or released, it jumps: the
    # snaps, followed below by the descent's own path)
    cut = broken & ~((lower < -allowed) & ~(contact & (far <= eps))).any(axis=1)
    if box is not None and cut.any():
        r = np.flatnonzero(cut)
        ok, samples = _follow(ev, idx[r], q_a[r], q_b[r], tol, np.where(contact[r], eps[r], tol),
                              *(b[r] for b in box))
        broken[r[ok]] = False
        for j in np.flatnonzero(ok):
            followed[r[j]] = samples[j]
    # no followed path: a snap, where a phalanx within SNAP_DEPTH (R + ρ) of the object at an end
    # may cut that deep, the others stay clear
    snap_depth = (SNAP_DEPTH / FOLLOW_CUT) * eps
    snap = np.zeros(m, bool)
    r = np.flatnonzero(broken)
    if r.size:
        snap_allowed = np.where(near[r] <= snap_depth[r], snap_depth[r], tol)
        snap[r] = ~_straight(ev, idx[r], q_a[r], q_b[r], tol, eps[r], snap_allowed)[0]
    excess = np.where(broken[:, None] & (lower < -allowed), -lower - allowed, -np.inf)
    worst = np.argmax(excess, axis=1)
    rows = np.arange(m)
    return StepCheck(clean=~broken, phalanx=np.where(broken, worst + 1, 0),
                     depth=np.where(broken, np.maximum(-sampled[rows, worst], -lower[rows, worst]), 0.0),
                     s=np.where(broken, s_min[rows, worst], 0.0), followed=followed, snap=snap)


def _straight(ev, idx, q_a, q_b, tol, eps, allowed=None):
    """The joint-space segments ``q_a → q_b`` sampled and bounded (finer where undecided):
    ``broken`` (m,) and per phalanx ``lower``, ``sampled``, ``s_min``, ``allowed`` (m, n) and
    ``contact`` (m, n) (in contact at an end: gap ≤ ``eps``), ``near``, ``far`` (m, n) the
    smaller and the larger end gap.  ``allowed`` given: the depth each phalanx may cut [m] (m, n), else ``eps`` where in
    contact, ``tol`` elsewhere."""
    m, n = q_a.shape
    lower, sampled, s_min, g_a, g_b = _evaluate(ev, ev.path_kernel(), idx, q_a, q_b)
    near = np.minimum(g_a, g_b)
    contact = near <= eps
    if allowed is None:
        allowed = np.where(contact, eps, tol)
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
        lo2, sa2 = lo2.reshape(u.size, PATH_SPLIT, n), sa2.reshape(u.size, PATH_SPLIT, n)
        sm2 = (sm2.reshape(u.size, PATH_SPLIT, n) + np.arange(PATH_SPLIT)[None, :, None]) / PATH_SPLIT
        k = np.argmin(sa2, axis=1)
        lower[u] = lo2.min(axis=1)
        sampled[u] = np.take_along_axis(sa2, k[:, None], 1)[:, 0]
        s_min[u] = np.take_along_axis(sm2, k[:, None], 1)[:, 0]
        # still undecided: not proven clean, so refined like a broken step
        broken[u] = (lower[u] < -allowed[u]).any(axis=1)
    return broken, lower, sampled, s_min, allowed, contact, near, np.maximum(g_a, g_b)


def _follow(ev, idx, q_a, q_b, tol, allowed, lo, hi, fixed):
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
    last = np.full(m, np.inf)          # the deepest excess cut at the last K [m]
    while todo.size and K <= FOLLOW_MAX:
        c = todo.size
        rows = idx[todo]
        lo_t, hi_t, free_t = lo[todo], hi[todo], free[todo]
        P = np.empty((c, K - 1, n))
        G = np.empty((c, K - 1, n))
        prev = q_a[todo]
        for k in range(1, K):   # each sample from the one before: the path slides on one side
            target = q_a[todo] + (k / K) * (q_b[todo] - q_a[todo])
            P[:, k - 1], G[:, k - 1] = _evaluate(ev, kernel, rows, target, prev, lo_t, hi_t, free_t)
            prev = P[:, k - 1]
        pushed = (G >= -tol).all(axis=(1, 2))
        A = np.concatenate([q_a[todo][:, None], P], axis=1).reshape(-1, n)
        B = np.concatenate([P, q_b[todo][:, None]], axis=1).reshape(-1, n)
        al = np.repeat(allowed[todo], K, axis=0)
        sub, lower = _straight(ev, np.repeat(rows, K), A, B, tol, 0.0, al)[:2]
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


@dataclass
class ClosingPath:
    """The checked closing path of one problem, from first contact to the answer.

    ``tension`` (K,) [N] and ``q`` (K, n) [rad]: the free closing ends at the
    first entry (the first contact); each later entry is an accepted
    continuation posture (a penalty solution, which sits up to
    ``max_penalty_penetration`` of the shortest link inside the object), the
    last one the exact equilibrium; between them, where a step's segment cut a
    contact deeper than allowed, the samples of its followed path (pushed out of
    the object), flagged in ``followed`` (K,); ``snap`` (K,) flags the ends of
    the steps accepted as snaps (no followed path).  Empty where the finger never
    touches the object.
    """

    tension: np.ndarray
    q: np.ndarray
    followed: np.ndarray | None = None
    snap: np.ndarray | None = None


def _descent_path(ev, rows, q_a, q_b, lo, hi, fixed, grad_tol, opt):
    """The followed paths of steps ``q_a → q_b`` (m, n) of problems ``rows`` that are snaps:
    the descent's own iterates (at most ``trust_radius`` apart; the descent is repeated one
    iteration at a time, deterministic, so it ends where the step ended), each pushed out of
    the object, checked as the sub-steps of :func:`_follow`.  Returns ``ok`` (m,) and the
    samples of each step that has one."""
    m, n = q_a.shape
    ok, samples = np.zeros(m, bool), [None] * m
    x, done = q_a.copy(), np.zeros(m, bool)
    its = []
    for _ in range(opt.max_newton):
        x, done_new = ev.descent_step(rows, x, lo[rows], hi[rows], fixed[rows], done, grad_tol)
        its.append(np.where(done[:, None], np.nan, x))
        done = done_new
        if done.all():
            break
    X = np.stack(its, axis=1)                                     # (m, T, n), NaN once done
    last = np.where(np.isnan(X).all(axis=2), -1, np.arange(X.shape[1])).max(axis=1)
    ends_at = np.abs(X[np.arange(m), np.maximum(last, 0)] - q_b).max(axis=1) <= 1e-12
    eps = follow_allowance(ev, rows)
    g_ends = [ev.gaps_many(q, ev.D_np[:, rows], ev.O_np[:, rows]) for q in (q_a, q_b)]
    allowed = np.where(np.minimum(*g_ends) <= eps[:, None], eps[:, None], opt.penetration_tol)
    # all the steps' samples in one push-out and one check: iterates 0 .. T − 1 are the
    # samples of a step whose last iterate T is its end
    cand = np.flatnonzero(ends_at & (last >= 1))
    if cand.size == 0:
        return ok, samples
    T = last[cand]
    who = np.repeat(cand, T)                                      # the step of each sample
    pos = np.arange(who.size) - np.repeat(np.cumsum(T) - T, T)    # its place in the step
    S = X[who, pos]
    P, G = _evaluate(ev, ev.push_kernel(), rows[who], S, S, lo[rows[who]], hi[rows[who]],
                     (~fixed[rows[who]]).astype(float))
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
    bound = (gA + gB - motion_bound(ev.D_rows[rows[sub_who]][:, :n], B - A)) / 2
    unproven = np.flatnonzero((np.minimum(bound, np.minimum(gA, gB)) < -al).any(axis=1))
    broken = np.zeros(sub_who.size, bool)
    if unproven.size:
        u = unproven
        broken[u] = _straight(ev, rows[sub_who[u]], A[u], B[u], opt.penetration_tol, 0.0, al[u])[0]
    bad = np.zeros(m, bool)
    np.logical_or.at(bad, sub_who, broken)
    starts = np.cumsum(T) - T
    for c, j in enumerate(cand):
        if pushed[j] and not bad[j]:
            ok[j], samples[j] = True, P[starts[c]:starts[c] + T[c]]
    return ok, samples


def record_step(path: list, tension: float, followed, q, snap: bool = False) -> None:
    """Append an accepted step to a recorded closing path: its followed samples (flag 1), then
    its end (flag 2 after a snap, else 0)."""
    for p in () if followed is None else followed:
        path.append((float(tension), p.copy(), 1))
    path.append((float(tension), q.copy(), 2 if snap else 0))


def follow_path(ev, descend, q, f_start, f_final, lo, hi, fixed, todo, opt, progress=None,
                record=None):
    """Raise the tension from ``f_start`` to ``f_final`` on the points ``todo``, checking each step.

    Parameters
    ----------
    ev : equilibrium._Evaluator
    descend : callable
        ``descend(ev, q, lo, hi, fixed, work, opt, grad_tol) -> q, iterations, failed``
        (the projected-Newton descent; ``grad_tol`` per point).
    q : ndarray, shape (N, n)
        Postures at ``f_start`` [rad] (the first contact).
    f_start, f_final : ndarray, shape (N,)
        [N]
    todo : ndarray of bool, shape (N,)
    record : list of lists, optional
        Per point, ``(tension, q)`` of every accepted posture is appended.

    Returns
    -------
    q : ndarray, shape (N, n)
        The penalty solutions at ``f_final``.
    iterations : ndarray of int, shape (N,)
    stalled : ndarray of bool, shape (N,)
        A descent stalled on an accepted step.
    broken : list of str
        Per point, why the path broke ('' where it did not).
    """
    N, n = q.shape
    S = opt.continuation_steps
    levels = (np.arange(1, S + 1) / S) ** 2
    lam_acc = np.zeros(N)
    lam_try = np.full(N, levels[0])
    halvings = np.zeros(N, int)
    iters = np.zeros(N, int)
    stalled = np.zeros(N, bool)
    broken = [""] * N
    q = q.copy()
    links_min = ev.D_np[0:n].min(axis=0)
    kappa_max = opt.kappa * KAPPA_MAX_FACTOR
    active = todo.copy()
    g_acc = np.zeros((N, n))                 # gaps at the last accepted posture
    first = np.flatnonzero(todo)
    if first.size:
        g_acc[first] = ev.gaps_many(q[first], ev.D_np[:, first], ev.O_np[:, first])
    while active.any():
        idx = np.flatnonzero(active)
        f_try = np.where(lam_try >= 1.0, f_final, f_start + (f_final - f_start) * lam_try)
        ev.set_tendon(np.where(active, f_try, f_final))
        tol = np.where(lam_try >= 1.0, opt.grad_tol, opt.level_grad_tol)
        q_new, it, bad = descend(ev, q, lo, hi, fixed, active, opt, tol)
        iters += it
        g_new = ev.gaps_many(q_new[idx], ev.D_np[:, idx], ev.O_np[:, idx])
        chk = check_steps(ev, idx, q[idx], q_new[idx], opt.penetration_tol, g_acc[idx], g_new,
                          (lo[idx], hi[idx], fixed[idx]))
        # a snap (no followed path from the segment): the path the descent itself took (before
        # any change of the penalty, so that repeating it ends where the step ended)
        sn = np.flatnonzero(chk.snap & ~chk.clean)
        if sn.size:
            fol, smp = _descent_path(ev, idx[sn], q[idx[sn]], q_new[idx[sn]], lo, hi, fixed,
                                     tol[idx[sn]], opt)
            chk.clean[sn[fol]] = True
            for j in np.flatnonzero(fol):
                chk.followed[sn[j]] = smp[j]
        depth = -g_new.min(axis=1)
        deep = (depth > opt.max_penalty_penetration * links_min[idx]) & (ev.kappa[idx] < kappa_max)
        # at an intermediate level a deep penalty solution matters only where it breaks the path
        deep &= ~chk.clean | (lam_try[idx] >= 1.0)
        # a penalty too soft for the tension: stiffen it and repeat the level (from
        # the new posture if the step to it is clean, else from the last accepted one)
        ev.kappa[idx[deep]] *= 10.0
        # a step with no followed path that is a snap within SNAP_DEPTH is accepted as such,
        # unless its penalty solution sank too deep (then the level is repeated stiffer)
        ok = chk.clean | (chk.snap & ~deep)
        acc = idx[ok]
        q[acc] = q_new[acc]
        g_acc[acc] = g_new[ok]
        stalled[acc] |= bad[acc]
        if record is not None:
            for j, k in zip(np.flatnonzero(ok), acc):
                record_step(record[k], f_try[k], chk.followed[j], q_new[k], not chk.clean[j])
        lam_acc[acc] = lam_try[acc]
        reached = acc[~deep[ok] & (lam_try[acc] >= 1.0)]
        active[reached] = False
        nxt = acc[~deep[ok] & (lam_try[acc] < 1.0)]
        lam_try[nxt] = levels[np.minimum(np.searchsorted(levels, lam_acc[nxt], side="right"), S - 1)]
        # the refinements of one scheduled step count together (a break that halving cannot
        # remove, such as a snap, is given up after path_refinements tries, not bisected)
        halvings[acc[np.isin(lam_try[acc], levels)]] = 0
        # a broken step: with a stiffer penalty repeat it, else halve the tension increment
        bad_idx = idx[~ok]
        refine = bad_idx[~deep[~ok]]
        halvings[refine] += 1
        lam_try[refine] = 0.5 * (lam_acc[refine] + lam_try[refine])
        give_up = refine[halvings[refine] > opt.path_refinements]
        quit_ = np.zeros(N, bool)
        quit_[give_up] = True
        for j, k in zip(np.flatnonzero(~ok), bad_idx):
            if quit_[k]:
                fa = f_start[k] + (f_final[k] - f_start[k]) * lam_acc[k]
                broken[k] = (f"closing path broke between {fa:.6g} and {f_try[k]:.6g} N: phalanx "
                             f"{chk.phalanx[j]} would pass {chk.depth[j] * 1e3:.3g} mm into the object "
                             f"(at {chk.s[j] * 100:.0f} % of the step)")
        active[give_up] = False
        if progress is not None and todo.any():
            progress(float(np.mean(np.where(active, lam_acc, 1.0)[todo])))
    ev.set_tendon(f_final)
    return q, iters, stalled, broken
