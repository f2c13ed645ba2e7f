"""The exact polish (step 3 of :mod:`finger_opt.statics.equilibrium`): Newton's method on the KKT
equations of the active set the penalty solution suggests, corrected until it is consistent."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..model.design import design_slices
from .evaluator import Evaluator
from .options import SolverOptions, residual_tolerance, torque_scale


@dataclass
class Polished:
    """The polish of a batch of N points, n phalanges (shapes in brackets).

    ``q`` (N, n) [rad]; ``lam`` (N, n) contact normal forces [N]; ``active`` (N, n) contacts held;
    ``hold`` (N, n) stop and lock torques [N·m]; ``bound`` (N, n) −1 lower stop, +1 upper, 0 off,
    2 locked; ``ok`` (N,) a consistent active set was found; ``why`` N strings, the reason where
    not; ``merged`` (N, n) a contact on phalanx j also touching phalanx j+1 at their joint;
    ``iterations`` (N,) KKT Newton steps taken.
    """

    q: np.ndarray
    lam: np.ndarray
    active: np.ndarray
    hold: np.ndarray
    bound: np.ndarray
    ok: np.ndarray
    why: list
    merged: np.ndarray
    iterations: np.ndarray


def polish(ev: Evaluator, q, lo, hi, fixed, is_locked, valid, opt: SolverOptions):
    """Exact KKT solve on the active set suggested by the penalty solution ``q`` (N, n) of the points
    flagged in ``valid``."""
    N, n = q.shape
    m = ev.m  # contacts: one per phalanx against a circle, else the candidate pairs
    # our own copy: the caller keeps the penalty solution (the κ retry restarts from it)
    q = np.array(q, dtype=float, copy=True)
    # KKT data of the points to polish only (a retry polishes a few of the batch)
    gV, gap, dgap, hL = np.zeros((N, n)), np.full((N, m), np.inf), np.zeros((N, m, n)), np.zeros((N, n, n))
    t = np.zeros((N, m))
    rows0 = np.flatnonzero(valid)
    if rows0.size:
        for arr, new in zip((gV, gap, dgap, hL, t), ev.kkt(q[rows0], np.zeros((rows0.size, m)), rows0)):
            arr[rows0] = new
    # A contact belongs to the initial active set if it penetrates, or if its gap
    # is within a few penalty penetrations of zero (the polish moves the finger by
    # about that much); a contact clearly open in the penalty solution is open.
    depth = np.maximum(-gap.min(axis=1), 0.0)
    near_gap = np.minimum(opt.active_gap, np.maximum(3.0 * depth, opt.penetration_tol))
    active = (gap < near_gap[:, None]) & valid[:, None]
    if ev.pair_phalanx is not None:
        thin_pairs(ev.key, active, gap, t)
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
    links_min = ev.D_np[design_slices(n)["links"]].min(axis=0)
    radius = np.maximum(opt.polish_radius, 5.0 * np.maximum(-gap.min(axis=1), 0.0) / links_min)
    ok = np.zeros(N, bool)
    why = [""] * N
    merged = np.zeros((N, m), bool)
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
    cols_c = np.arange(m)[None]
    for _round in range(opt.max_polish):
        w = np.flatnonzero(valid & ~ok)
        # A contact exactly at the joint between phalanges j and j+1 is one contact
        # touching both capsules' end caps: their gap functions coincide there, so
        # keep it on phalanx j only, or the KKT matrix is singular.
        if _round:
            # (in the first round the data at the descent solution are current: only
            # t is read before the next refresh, and it does not depend on lam)
            refresh(w)
        merged[w] &= active[w]  # a merged contact stays merged while it is held
        act_w, lam_w, mrg_w, t_w = active[w], lam[w], merged[w], t[w]
        if ev.pair_phalanx is None:
            for j in range(n - 1):
                dup = act_w[:, j] & act_w[:, j + 1] & (t_w[:, j] >= 1.0) & (t_w[:, j + 1] <= 0.0)
                mrg_w[:, j] |= dup
                act_w[:, j + 1] &= ~dup
                lam_w[:, j] += np.where(dup, lam_w[:, j + 1], 0.0)
                lam_w[:, j + 1] = np.where(dup, 0.0, lam_w[:, j + 1])
        else:
            merge_pairs(ev.key, act_w, lam_w, mrg_w, t_w)
        active[w], lam[w], merged[w] = act_w, lam_w, mrg_w
        newton_w = np.zeros(w.size, bool)
        if ev.polish_loop is not None and w.size:
            # all blocks in one call, each point stopping when it converges
            qn, ln, newton_w, blocks = ev.polish_all(w, q[w], lam[w], active[w], bound_set[w], bound_val[w])
            q[w], lam[w] = qn, ln
            iters[w] += opt.polish_block * blocks
        for _call in range(opt.polish_calls if ev.polish_loop is None else 0):
            sub = np.flatnonzero(~newton_w)
            if sub.size == 0:
                break
            idx = w[sub]
            qn, ln, conv = ev.polish(idx, q[idx], lam[idx], active[idx], bound_set[idx], bound_val[idx])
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
        wrong_lo = atlo_w & (hold_w > opt.force_tol)  # lower stop must push in flexion: hold ≤ 0
        wrong_hi = athi_w & (hold_w < -opt.force_tol)  # upper stop resists flexion: hold ≥ 0
        out_lo = ~bset_w & (q_w < lo_w - 1e-12)
        out_hi = ~bset_w & (q_w > hi_w + 1e-12)
        consistent = ~(neg | pen).any(axis=1) & ~(wrong_lo | wrong_hi | out_lo | out_hi).any(axis=1)
        near_w = np.max(np.abs(q_w - q_descent[w]), axis=1) <= radius[w]
        ok_w = consistent & newton_w & near_w
        ok[w] = ok_w
        if ok_w.all():
            break
        # the rows to change: every working row that is not ok yet
        ch = ~ok_w
        c = w[ch]
        neg, pen, wrong_lo, wrong_hi, out_lo, out_hi = (x[ch] for x in (neg, pen, wrong_lo, wrong_hi, out_lo, out_hi))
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
        drop = cstall[:, None] & (cols_c == most_open[:, None])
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
        sol = _overdetermined(
            ev, k, q_descent[k], lo[k], hi[k], fixed[k], active_init[k], at_lo_init[k], at_hi_init[k], opt, radius[k]
        )
        if sol is not None:
            q[k], lam[k], active[k], hold[k], at_lo[k], at_hi[k] = sol
            ok[k] = True
            merged[k] = False
    near = np.max(np.abs(q - q_descent), axis=1) <= radius
    for k in np.flatnonzero(valid & ~ok):
        why[k] = (
            "exact solve left the basin of the descent solution"
            if not near[k]
            else "no consistent active set (contacts and joint stops) found"
        )
    bound = np.where(fixed, 2, np.where(at_hi, 1, np.where(at_lo, -1, 0)))
    return Polished(q, lam, active, hold, bound, ok, why, merged, iters)


def thin_pairs(layout, active, gap, t) -> None:
    """The initial active set on shapes, in place (rows, m): of the pairs of one phalanx that share a
    body vertex only the nearest is guessed active.  Near a corner of the object, a corner on the
    flat of a pad (t inside its edge) and the same corner against the pad's end (t clipped) are both
    within a few penalty depths of touching; held together they over-determine the posture (they
    touch together only at the pad's very end) and the KKT Newton iteration leaves the descent's
    basin.  A pair left out that the answer penetrates is added back by the polish's consistency
    check, so a corner wedged between two phalanges (two phalanges, not thinned) still gets both."""
    ph = layout.pair_phalanx
    for r in np.flatnonzero(active.sum(axis=1) > 1):
        cols = np.flatnonzero(active[r])
        for j in np.unique(ph[cols]):
            on = cols[ph[cols] == j]
            if on.size < 2:
                continue
            order = on[np.argsort(gap[r, on], kind="stable")]
            kept: list[set] = []
            for c in order:
                v, e0, e1 = layout.vertex_ids(int(c))
                tc = t[r, c]
                ids = {v} | ({e0} if tc <= 0.0 else set()) | ({e1} if tc >= 1.0 else set())
                if any(ids & k for k in kept):
                    active[r, c] = False
                else:
                    kept.append(ids)


def merge_pairs(layout, active, lam, merged, t) -> None:
    """The pair merge of design §3.2, in place on rows of a batch (arrays (rows, m)): among active
    pairs with equal merge keys (vertex against vertex: the two body vertices; a vertex on a flat:
    the pair itself) only the first stays active, with the others' multipliers added to it and
    ``merged`` set.  This is today's joint merge (two capsules' end caps at their joint) for pairs."""
    clipped = active & ((t <= 0.0) | (t >= 1.0))
    for r in np.flatnonzero(clipped.sum(axis=1) > 1):
        first = {}
        for c in np.flatnonzero(clipped[r]):
            key = layout.merge_key(int(c), float(t[r, c]))
            if key in first:
                k = first[key]
                lam[r, k] += lam[r, c]
                lam[r, c] = 0.0
                active[r, c] = False
                merged[r, k] = True
            else:
                first[key] = c


def _overdetermined(ev: Evaluator, k: int, q0, lo, hi, fixed, active, at_lo, at_hi, opt: SolverOptions, radius: float):
    """Exact equilibrium of point ``k`` when its contacts and stops over-determine the posture.

    Gauss–Newton puts the active contacts exactly on the object with the held
    joints fixed; the multipliers come from ``scipy.optimize.nnls`` on the
    free joints' stationarity (the forces are then one of many that balance —
    the rigid model does not decide between them).  Returns ``(q, lam,
    active, hold, at_lo, at_hi)`` or None if this is not a consistent
    equilibrium either.
    """
    n, m = q0.size, ev.m
    held = fixed | at_lo | at_hi
    free = ~held
    if not active.any() or active.sum() < free.sum():
        return None  # not over-determined: the regular polish applies
    # (imported here, past that test: scipy.optimize costs 0.3 s to import)
    from scipy.optimize import nnls

    idx = np.array([k])
    q = q0.copy()
    A = np.flatnonzero(active)
    for _ in range(30):
        gV, gap, dgap, _, _ = (a[0] for a in ev.kkt(q[None], np.zeros((1, m)), idx))
        g = gap[A]
        if np.max(np.abs(g)) <= 1e-15:
            break
        Jf = dgap[np.ix_(A, np.flatnonzero(free))]
        dq = np.zeros(n)
        dq[free] = -np.linalg.lstsq(Jf, g, rcond=None)[0]
        q = np.clip(q + dq, lo, hi)
    gV, gap, dgap, _, _ = (a[0] for a in ev.kkt(q[None], np.zeros((1, m)), idx))
    if np.max(np.abs(gap[A])) > opt.penetration_tol or np.max(np.abs(q - q0)) > radius:
        return None
    lam_a, res = nnls(dgap[np.ix_(A, np.flatnonzero(free))].T, gV[free])
    lam = np.zeros(m)
    lam[A] = lam_a
    stat = gV - dgap.T @ lam
    d, sl = ev.D_np[:, k], design_slices(n)
    scale = torque_scale(q[None], d[sl["stiffness"]], d[sl["preload"]], d[sl["pulley_radii"]], ev.F[0, k])
    if np.max(np.abs(stat[free])) > residual_tolerance(opt, scale)[0]:
        return None
    hold = np.where(held, -stat, 0.0)
    if (at_lo & (hold > opt.force_tol)).any() or (at_hi & (hold < -opt.force_tol)).any():
        return None
    if (~active & (gap < -opt.penetration_tol)).any():
        return None
    return q, lam, active, hold, at_lo, at_hi
