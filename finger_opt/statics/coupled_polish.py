"""Stage 3 of the coupled solver (:mod:`.coupled`): the exact equilibrium and its active set, by
Newton's method on the KKT equations, from the penalty solution."""

from __future__ import annotations

import numpy as np

from .coupled_model import merge_key
from .coupled_system import AT_LIMIT, NEAR_LIMIT, Dependent, HandSystem, NotConverged

# Newton iterations of one KKT solve, and rounds of active-set corrections.
KKT_ITERATIONS = 40


def _merged(active, keys) -> np.ndarray:
    """Active pairs with one kept per merge key (the lowest index)."""
    out, seen = active.copy(), set()
    for c in np.flatnonzero(active):
        if keys[c] in seen:
            out[c] = False
        seen.add(keys[c])
    return out


def _keys(sys: HandSystem, t) -> list:
    return [
        merge_key(bp, pr, float(t[bp.offset + i]), cnt)
        for bp, cnt in zip(sys.bps, sys.counts)
        for i, pr in enumerate(bp.pairs)
    ]


def _kkt_solve(sys: HandSystem, z, lam, active, held):
    """Newton on the KKT equations with ``active`` pairs as equalities and ``held`` joints fixed."""
    f = sys.tendon
    fr = ~held
    A = np.flatnonzero(active)
    for _ in range(KKT_ITERATIONS):
        kd = sys.kkt(z, np.where(active, lam, 0.0), f)
        G = kd["dgap"][A]
        r = kd["grad_V"] - G.T @ lam[A]
        scale = max(1.0, float(np.max(np.abs(sys.r * f))))
        res_r, res_g = np.max(np.abs(r[fr]), initial=0.0), np.max(np.abs(kd["gap"][A]), initial=0.0)
        sys.iterations += 1
        if res_r <= 1e-14 * scale and res_g <= 1e-15:
            return z, lam, kd
        nf = int(fr.sum())
        K = np.zeros((nf + A.size, nf + A.size))
        K[:nf, :nf] = kd["hess_L"][np.ix_(fr, fr)]
        K[:nf, nf:] = -G[:, fr].T
        K[nf:, :nf] = G[:, fr]
        rhs = -np.r_[r[fr], kd["gap"][A]]
        if np.linalg.matrix_rank(K) < K.shape[0]:
            raise Dependent("singular KKT matrix: the active contacts are dependent")
        step = np.linalg.solve(K, rhs)
        z = z.copy()
        z[fr] += step[:nf]
        lam = lam.copy()
        lam[A] += step[nf:]
    # the last iterate: accept where the residual is at rounding level
    kd = sys.kkt(z, np.where(active, lam, 0.0), f)
    r = kd["grad_V"] - kd["dgap"][A].T @ lam[A]
    if (
        np.max(np.abs(r[fr]), initial=0.0) <= 1e-11 * max(1.0, sys.tendon)
        and np.max(np.abs(kd["gap"][A]), initial=0.0) <= 1e-13
    ):
        return z, lam, kd
    raise NotConverged("the exact KKT solve did not converge")


def polish(sys: HandSystem, z_pen):
    """Stage 3: the exact equilibrium and its active set from the penalty solution."""
    opt = sys.opt
    f = sys.tendon
    _, g = sys.value(z_pen, f)
    depth = max(0.0, -float(g.min()))
    thr = min(opt.active_gap, max(3.0 * depth, opt.penetration_tol))
    kd = sys.kkt(z_pen, sys.kappa * np.maximum(-g, 0.0), f)
    active = _merged(g < thr, _keys(sys, kd["t"]))
    lam = sys.kappa * np.maximum(-g, 0.0)
    # a joint the descent left within NEAR_LIMIT of a stop is held there (the polish frees it
    # again if the stop's torque has the wrong sign)
    held = sys.fixed | (z_pen <= sys.lo_eff + NEAR_LIMIT) | (z_pen >= sys.hi_eff - NEAR_LIMIT)
    shortest = min(float(d.links.min()) for d in sys.hand.fingers)
    radius = max(opt.polish_radius, 5.0 * depth / shortest)
    z = z_pen.copy()
    for _ in range(4 * opt.max_polish):
        near_hi = z - sys.lo_eff > sys.hi_eff - z
        z = np.where(held, np.where(near_hi, sys.hi_eff, sys.lo_eff), z)
        try:
            z, lam, kd = _kkt_solve(sys, z, lam, active, held)
        except Dependent:
            # more contacts than the joints can tell apart (a fingertip in the crook of another
            # finger): the one pressed least is not part of the answer; if it was, it
            # penetrates and comes back below
            A = np.flatnonzero(active)
            if A.size == 0:
                raise
            c = A[np.argmin(lam[A])]
            active[c], lam[c] = False, 0.0
            continue
        if np.max(np.abs(z - z_pen)) > radius:
            raise NotConverged("the exact solve left the penalty solution's basin")
        A = np.flatnonzero(active)
        tau = -(kd["grad_V"] - kd["dgap"][A].T @ lam[A])
        keys = _keys(sys, kd["t"])
        # keep one pair per key (a pair may have slid onto another's end)
        merged = _merged(active, keys)
        if (merged != active).any():
            lam = np.where(merged, lam + 0.0, 0.0)
            active = merged
            continue
        if A.size and lam[A].min() < -opt.force_tol:
            c = A[np.argmin(lam[A])]
            active[c], lam[c] = False, 0.0
            continue
        akeys = {keys[c] for c in A}
        pen = np.flatnonzero(~active & (kd["gap"] < -opt.penetration_tol))
        pen = [c for c in pen if keys[c] not in akeys]
        if pen:
            c = min(pen, key=lambda c: kd["gap"][c])
            active[c], lam[c] = True, 0.0
            continue
        out = ~held & ((z < sys.lo_eff) | (z > sys.hi_eff))
        if out.any():
            held |= out
            continue
        at_hi = held & ~sys.fixed & (z >= sys.hi_eff - AT_LIMIT)
        at_lo = held & ~sys.fixed & ~at_hi
        wrong = np.where(at_hi, -tau, 0.0) + np.where(at_lo, tau, 0.0)
        if wrong.max(initial=0.0) > opt.force_tol:
            held[int(np.argmax(wrong))] = False
            continue
        return z, np.where(active, lam, 0.0), active, held, tau
    raise NotConverged("no consistent active set")
