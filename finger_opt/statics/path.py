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

What is guaranteed
------------------
A step joins two postures ``q_a → q_b`` (consecutive levels; the last one
ends at the exact equilibrium).  Every accepted step, and so every answer's
whole path, satisfies the *straight-segment rule*: along the joint-space
segment ``q_a + s (q_b − q_a)`` a phalanx farther than ``SNAP_DEPTH (R + ρ)``
(0.9 of object and pad radius) from the object at both ends penetrates it
nowhere (gap ≥ −``penetration_tol``, 1e-9 m), and one nearer cuts at most
that deep — its link's core stays off the object's centre, which a link
crossing the object passes over (``R + ρ`` deep).  That rule alone cannot
tell a fingertip sliding round an object's edge from one cutting through it,
so with ``SolverOptions.record_path`` every accepted step also gets its
*followed path*: a chain of joint-space segments from ``q_a`` to ``q_b``
along which

* a phalanx clear of the object at both ends of the step (gap above
  ``ε = FOLLOW_CUT (R + ρ)``, 5 % of object and pad radius) penetrates it
  nowhere (1e-9 m);
* a phalanx in contact at an end (gap ≤ ε: held, made or released) slides on
  the object: the chords cut at most ε deeper than the deeper end (the
  accepted postures are penalty solutions, up to ``max_penalty_penetration``
  of the shortest link inside the object);
* every posture where the path bends (a followed sample,
  ``ClosingPath.followed``) is clear of the object to 1e-9 m.

The followed path is, in this order of preference: the straight segment
itself (most steps: the chord of a sliding contact cuts about
``D² / (8 (R + ρ))`` for a slide of length ``D``); where only contacts held at
both ends cut deeper, the segment's samples at ``s = k/K`` (K = 2, 4, 8), each
pushed out of the object by Gauss–Newton in joint space
(:func:`.follow.push_out_kernel`: the posture nearest the sample that the
object leaves free, started from the previous one so that the path slides on
one side of the object; ``K`` doubles while the deepest chord falls at least
twofold); where a contact is made or released — a *snap*, such as a contact
slipping off a fingertip, where the pushed-out samples jump from one side of
the object to the other — the descent's own iterates from ``q_a`` at the new
tension (at most ``trust_radius`` apart; the descent is repeated one
iteration at a time and, being deterministic, ends at ``q_b``), each pushed
out of the object: the path the dissipative finger takes.  A step with none
of them is flagged (``ClosingPath.snap``): it has only the straight-segment
rule, and is not proven to be one the finger can follow.  On the benchmark
fingers' 41² grids (2–4 phalanges) no step is flagged; on 1500 random designs
(0.5 N–5 kN), 35 of 1949 accepted steps are (a descent iterate the push-out
could not free, or a chord deeper than allowed).  The followed paths only
certify — a recorded field takes 2.1–2.6 times as long on the benchmark
grids, so they are built where a path is recorded — and never change an
answer.

Not guaranteed: that the chords between followed samples stay within 1e-9 m
of the object where a phalanx slides on it — that would take a sample every
few micrometres of sliding (a chord cuts ``D² / (8 (R + ρ))``: 1e-9 m for
``D`` ≈ 15 µm), thousands per snap.

How it is checked
-----------------
Along a segment every phalanx–object gap ``g_j`` is sampled at
``PATH_SAMPLES + 1`` points, and between samples bounded below by the finger's
motion: from ``s`` to ``s'`` no point of link ``j`` moves more than
``B_j |s' − s|``, ``B_j = Σ_{i ≤ j} ℓ_ij |Δq_i|`` with ``ℓ_ij`` the length of the
chain from joint ``i`` to the outboard end of link ``j``, so the gap changes by
no more than that (:func:`.follow.path_step_kernel`).  The bound is conservative: a
pass-through cannot hide between samples.  Where the gaps at the two ends
already exceed half the motion bound of the whole segment
(``(g_a + g_b − B) / 2``, also a lower bound along it), it is proven clean
without sampling.  Where the bound cannot decide (samples clean, the bound
between them not), the segment is sampled eight times finer.

A step that breaks the straight-segment rule is refined — the
tension increment halved, the descent repeated from the last accepted posture
— up to ``SolverOptions.path_refinements`` times.  A break that halving does
not remove (the descent jumps through the object at the level's penalty
stiffness: the §4.4 pinch at 45 kN) is tried again with κ tenfold and the
halvings anew, up to the largest stiffness; then the point is reported
not converged, with the tensions and the phalanx where the path broke.  Where
the penalty solution of a level presses deeper than ``max_penalty_penetration``
of the shortest link into the object (at an intermediate level: where its step
is not clean), κ is raised tenfold and the level repeated: with the penetration
bounded relative to the finger, a stiff enough penalty keeps the penalised path
on the object's surface at any tension.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..model.design import design_slices
from ..units import M_TO_MM
from .follow import (
    FOLLOW_CUT,
    check_segments,
    descent_path,
    follow_allowance,
    pair_motion_bound,
    pushed_path,
)

# A step no followed path was found for (a snap: a contact slipping off a fingertip, where the
# path jumps) may have its segment cut at most this fraction of R + ρ into the object where a
# phalanx is that near it at an end (the link's core stays off the object's centre).
SNAP_DEPTH = 0.9
# Largest penalty stiffness, as a multiple of SolverOptions.kappa.
KAPPA_MAX_FACTOR = 1e6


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


def check_steps(
    ev,
    idx: np.ndarray,
    q_a: np.ndarray,
    q_b: np.ndarray,
    tol: float,
    g_a: np.ndarray | None = None,
    g_b: np.ndarray | None = None,
    box=None,
) -> StepCheck:
    """Check the steps ``q_a → q_b`` (m, n) of problems ``idx`` (see the module docstring).

    ``clean``: the straight segment keeps every phalanx within ``SNAP_DEPTH (R + ρ)`` of the
    object at an end within that depth of it and every other clear to ``tol`` (the rule
    every accepted step satisfies).  With the gaps at both ends, ``g_a``, ``g_b`` (m, n)
    [m], a step that the motion bound alone proves clean (each gap at least
    ``(g_a + g_b − B) / 2`` along it) is not sampled.  ``box``: ``(lo, hi, fixed)`` (m, n)
    of the steps' joints; with it each clean step also gets its followed path
    (``followed``, None where the segment itself is one), or ``snap`` where it has none
    from the segment (:func:`follow_path` then tries the descent's own path).
    """
    m, n = q_a.shape
    if m == 0:
        return StepCheck(np.ones(0, bool), np.zeros(0, int), np.zeros(0), np.zeros(0), [], np.zeros(0, bool))
    eps = follow_allowance(ev, idx)[:, None]
    deep = (SNAP_DEPTH / FOLLOW_CUT) * eps
    out = StepCheck(np.ones(m, bool), np.zeros(m, int), np.zeros(m), np.zeros(m), [None] * m, np.zeros(m, bool))
    rest = np.arange(m)
    if g_a is not None and g_b is not None:
        allowed = np.where(np.minimum(g_a, g_b) <= deep, deep, tol)
        bound = (g_a + g_b - pair_motion_bound(ev, idx, q_b - q_a)) / 2
        lower = np.minimum(bound, np.minimum(g_a, g_b))
        proven = (lower >= -allowed).all(axis=1)
        # (a step proven clean by the strict allowance needs no followed path either)
        strict = (lower >= -np.where(np.minimum(g_a, g_b) <= eps, eps, tol)).all(axis=1)
        rest = np.flatnonzero(~proven)
        if box is not None:
            rest = np.flatnonzero(~strict)
    if rest.size:
        q_a, q_b, ids = q_a[rest], q_b[rest], idx[rest]
        # the rule: a phalanx near the object at an end (within SNAP_DEPTH (R + ρ)) may cut that deep
        broken, lower, sampled, s_min, allowed = check_segments(ev, ids, q_a, q_b, tol, deep[rest])[:5]
        excess = np.where(broken[:, None] & (lower < -allowed), -lower - allowed, -np.inf)
        worst = np.argmax(excess, axis=1)
        rows = np.arange(rest.size)
        out.clean[rest] = ~broken
        out.phalanx[rest] = np.where(broken, ev.phalanx_of(worst) + 1, 0)
        out.depth[rest] = np.where(broken, np.maximum(-sampled[rows, worst], -lower[rows, worst]), 0.0)
        out.s[rest] = np.where(broken, s_min[rows, worst], 0.0)
        if box is not None:
            _certify(ev, ids, q_a, q_b, tol, eps[rest], ~broken, [b[rest] for b in box], out, rest)
    return out


def _certify(ev, idx, q_a, q_b, tol, eps, clean, box, out, rows):
    """The followed paths of the clean steps ``q_a → q_b`` (into ``out`` at ``rows``): the
    segment where it cuts contacts at most ``eps``, else its samples pushed out (contacts
    held at both ends); ``snap`` where neither."""
    broken, lower, _, _, allowed, contact, _, far = check_segments(ev, idx, q_a, q_b, tol, eps, grow=True)
    # a step that only contacts held at both ends cut too deep: the segment pushed out of the
    # object (where a contact is made or released it jumps: a snap, see follow_path)
    cut = clean & broken & ~((lower < -allowed) & ~(contact & (far <= eps))).any(axis=1)
    if cut.any():
        r = np.flatnonzero(cut)
        ok, samples = pushed_path(ev, idx[r], q_a[r], q_b[r], tol, allowed[r], *(b[r] for b in box))
        broken[r[ok]] = False
        for j in np.flatnonzero(ok):
            out.followed[rows[r[j]]] = samples[j]
    out.snap[rows] = clean & broken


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


def record_step(path: list, tension: float, followed, q, snap: bool = False) -> None:
    """Append an accepted step to a recorded closing path: its followed samples (flag 1), then
    its end (flag 2 after a snap, else 0)."""
    for p in () if followed is None else followed:
        path.append((float(tension), p.copy(), 1))
    path.append((float(tension), q.copy(), 2 if snap else 0))


def _follow_broken(ev, idx, q, q_new, lo, hi, fixed, tol, opt, chk, halvings):
    """On a shaped object, a step whose straight segment breaks the rule after its tension increment
    was halved ``path_refinements`` times is accepted where the descent's own path is a followed
    path (:func:`descent_path`: its iterates pushed out of the object, every sub-step checked).  A
    fingertip rolling round a box's corner snaps; the segment between its postures before and after
    cuts the corner deeper than ``SNAP_DEPTH (r_A + r_B)`` (the pad radius alone on a sharp corner),
    although the finger's own path stays outside.  (Circles keep today's rule.)"""
    bad = np.flatnonzero(~chk.clean & (halvings[idx] >= opt.path_refinements))
    if bad.size == 0:
        return
    rows = idx[bad]
    fol, smp = descent_path(ev, rows, q[rows], q_new[rows], lo, hi, fixed, tol[rows], opt)
    for j, k in enumerate(bad):
        if fol[j]:
            chk.clean[k] = True
            chk.snap[k] = False
            if chk.followed is not None:
                chk.followed[k] = smp[j]


def follow_path(ev, descend, q, f_start, f_final, lo, hi, fixed, todo, opt, progress=None, record=None):
    """Raise the tension from ``f_start`` to ``f_final`` on the points ``todo``, checking each step.

    Parameters
    ----------
    ev : evaluator.Evaluator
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
    links_min = ev.D_np[design_slices(n)["links"]].min(axis=0)
    kappa_max = opt.kappa * KAPPA_MAX_FACTOR
    active = todo.copy()
    g_acc = np.zeros((N, ev.m))  # gaps at the last accepted posture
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
        chk = check_steps(
            ev,
            idx,
            q[idx],
            q_new[idx],
            opt.penetration_tol,
            g_acc[idx],
            g_new,
            None if record is None else (lo[idx], hi[idx], fixed[idx]),
        )
        # a snap (no followed path from the segment): the path the descent itself took (before
        # any change of the penalty, so that repeating it ends where the step ended)
        sn = np.flatnonzero(chk.snap)
        if sn.size:
            fol, smp = descent_path(ev, idx[sn], q[idx[sn]], q_new[idx[sn]], lo, hi, fixed, tol[idx[sn]], opt)
            chk.snap[sn[fol]] = False
            for j in np.flatnonzero(fol):
                chk.followed[sn[j]] = smp[j]
        if ev.pair_phalanx is not None:
            _follow_broken(ev, idx, q, q_new, lo, hi, fixed, tol, opt, chk, halvings)
        depth = -g_new.min(axis=1)
        deep = (depth > opt.max_penalty_penetration * links_min[idx]) & (ev.kappa[idx] < kappa_max)
        # at an intermediate level a deep penalty solution matters only where it breaks the path
        deep &= ~chk.clean | (lam_try[idx] >= 1.0)
        # a penalty too soft for the tension: stiffen it and repeat the level (from
        # the new posture if the step to it is clean, else from the last accepted one)
        ev.kappa[idx[deep]] *= 10.0
        ok = chk.clean
        acc = idx[ok]
        q[acc] = q_new[acc]
        g_acc[acc] = g_new[ok]
        stalled[acc] |= bad[acc]
        if record is not None:
            for j, k in zip(np.flatnonzero(ok), acc):
                record_step(record[k], f_try[k], chk.followed[j], q_new[k], chk.snap[j])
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
        # a break that halving did not remove: the descent jumped through the object at the
        # level's stiffness; a stiffer penalty holds it to the surface (κ tenfold, the
        # halvings begin again), up to the largest stiffness
        stiffer = give_up[ev.kappa[give_up] < kappa_max]
        ev.kappa[stiffer] *= 10.0
        halvings[stiffer] = 0
        give_up = give_up[ev.kappa[give_up] >= kappa_max] if stiffer.size else give_up
        quit_ = np.zeros(N, bool)
        quit_[give_up] = True
        for j, k in zip(np.flatnonzero(~ok), bad_idx):
            if quit_[k]:
                fa = f_start[k] + (f_final[k] - f_start[k]) * lam_acc[k]
                broken[k] = (
                    f"closing path broke between {fa:.6g} and {f_try[k]:.6g} N: phalanx "
                    f"{chk.phalanx[j]} would pass {chk.depth[j] * M_TO_MM:.3g} mm into the object "
                    f"(at {chk.s[j] * 100:.0f} % of the step)"
                )
        active[give_up] = False
        if progress is not None and todo.any():
            progress(float(np.mean(np.where(active, lam_acc, 1.0)[todo])))
    ev.set_tendon(f_final)
    return q, iters, stalled, broken
