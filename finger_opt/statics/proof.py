"""The proof of every answer (step 4 of :mod:`finger_opt.statics.equilibrium`): the eq. 25 residual from
Kane's contact Jacobian, penetration, the joint limits and the reduced Hessian."""

from __future__ import annotations

import numpy as np

from . import kernels
from .evaluator import Evaluator
from .options import SolverOptions, residual_tolerance, torque_scale
from .polish import Polished
from .shaped_proof import exact_min_gap, pair_slots
from .solution import BatchEquilibrium, PairArrays


def prove(
    ev: Evaluator,
    opt: SolverOptions,
    res: Polished,
    converged,
    valid,
    reason,
    lo,
    hi,
    k,
    p,
    r,
    tendon,
    iterations,
    brake_limit,
) -> BatchEquilibrium:
    """Check the polished equilibria ``res`` of a batch and return them as a :class:`BatchEquilibrium`.

    A point flagged ``converged`` (N,) that fails a check is not converged, with the check as its
    ``reason`` (N strings, updated in place).  ``lo``, ``hi`` (N, n) the effective joint limits;
    ``k``, ``p``, ``r`` (N, n) stiffness, preload, pulley radii; ``tendon`` (N,) [N].
    """
    q, lam, active, hold, bound = res.q, res.lam, res.active, res.hold, res.bound
    N, n = q.shape
    all_idx = np.arange(N)
    shaped = ev.pair_phalanx is not None
    geo = ev.call(kernels.geometry_kernel(ev.key), all_idx, [q.T, ev.D_np, ev.O_np])
    gap, t, normal, point, uu, vv, phi = geo[:7]
    # the contacts of eq. 25 in slots: contact s·n + j is the s-th pair of phalanx j
    slot = pair_slots(ev.pair_phalanx, n) if shaped else np.arange(n)
    per = int(slot.max()) // n + 1
    U, V, PHI = (np.zeros((N, per * n)) for _ in range(3))
    U[:, slot], V[:, slot], PHI[:, slot] = uu, vv, phi
    f_c = np.zeros((N, 2 * per * n))
    f_c[:, 2 * slot] = np.where(active, lam, 0.0)
    tau_lim = np.where(np.abs(bound) == 1, hold, 0.0)
    tau_brk = np.where(bound == 2, hold, 0.0)
    # eq. 25 from Kane's contact Jacobian: independent of the gap gradients the solver used
    resid = ev.call(
        kernels.statics_kernel(n, per) if per > 1 else kernels.statics_kernel(n),
        all_idx,
        [q.T, ev.D_np, U.T, V.T, PHI.T, f_c.T, tendon.reshape(1, -1), tau_brk.T, tau_lim.T],
    )[0]
    resid_max = np.max(np.abs(resid), axis=1)
    res_tol = residual_tolerance(opt, torque_scale(q, k, p, r, tendon, hold))
    # on shapes the exact gap (it also sees cores that overlap, which no pair does)
    min_gap = gap.min(axis=1) if not shaped else exact_min_gap(ev, q, gap)
    eig = reduced_min_eig(ev, q, lam, active, bound, opt, np.flatnonzero(converged))
    with np.errstate(invalid="ignore"):
        bad_res = converged & ~(np.isfinite(resid_max) & (resid_max <= res_tol))
        bad_pen = converged & ~bad_res & (min_gap < -opt.penetration_tol)
        bad_eig = converged & ~bad_res & ~bad_pen & (eig < -opt.hessian_tol)
        bad_lim = converged & ~bad_res & ~bad_pen & ~bad_eig & ((q < lo - 1e-12) | (q > hi + 1e-12)).any(axis=1)
    for j in np.flatnonzero(bad_res):
        reason[j] = f"eq. 25 residual {resid_max[j]:.2e} N·m above its tolerance {res_tol[j]:.2e} N·m"
    for j in np.flatnonzero(bad_pen):
        reason[j] = f"penetration {-min_gap[j]:.2e} m above tolerance"
    for j in np.flatnonzero(bad_eig):
        reason[j] = "saddle point: not a stable equilibrium"
    for j in np.flatnonzero(bad_lim):
        reason[j] = "joint outside its limits"
    converged = converged & ~(bad_res | bad_pen | bad_eig | bad_lim)
    force = np.einsum("kij,kj->ki", normal, np.where(active, lam, 0.0))
    pairs = None
    if shaped:
        pairs = PairArrays(ev.key, lam=np.where(active, lam, 0.0), active=active, normal=normal, point=point, t=t)
        pairs.point_object = geo[7]
        pairs.u, pairs.v, pairs.phi = uu, vv, phi
        lam, active, normal, point, uu, vv, t, phi, merged = pairs.per_phalanx(gap, res.merged)
    else:
        merged = res.merged
    return BatchEquilibrium(
        q=q,
        lam=np.where(active, lam, 0.0),
        active=active,
        hold=hold,
        bound=bound,
        converged=converged,
        valid=valid,
        reason=reason,
        residual=resid_max,
        min_gap=min_gap,
        min_reduced_eig=eig,
        force_on_object=force,
        normal=normal,
        point=point,
        u=uu,
        v=vv,
        t=t,
        phi=phi,
        tendon=tendon,
        iterations=iterations,
        merged=merged,
        brake_limit=brake_limit,
        residual_tol=res_tol,
        pairs=pairs,
    )


def reduced_min_eig(
    ev: Evaluator, q, lam, active, bound, opt: SolverOptions, rows: np.ndarray | None = None
) -> np.ndarray:
    """Smallest eigenvalue of the Lagrangian Hessian on the tangent space of the active set.

    The tangent space is the null space of ``C``: the strongly active contact
    gradients and the unit rows of the joints held at a stop or locked.  It is
    taken from one batched ``eigh`` of the Gram matrix ``CᵀC = V Λ Vᵀ`` (n×n:
    a third of the cost of an SVD of the 2n×n matrix ``C``): the columns of
    ``V`` whose eigenvalue is zero to the eigensolver's accuracy
    (≤ 1e-14·max(1, Λ_max), a singular value of ``C`` below 1e-7 of the
    largest) span it.  A constraint that close to the span of the others
    counts as dependent, so the tangent space is, if anything, taken larger:
    the test can only err towards reporting a saddle.  The Hessian in the
    ``V`` basis is made block-diagonal by replacing the range-space block
    with a large multiple of the identity, so one batched ``eigvalsh`` gives
    the smallest tangent-space eigenvalue of every point.  ``inf`` where the
    tangent space is trivial; NaN outside ``rows`` (default: all points).
    """
    N, n = q.shape
    out = np.full(N, np.nan)
    rows = np.arange(N) if rows is None else np.asarray(rows)
    if rows.size == 0:
        return out
    q, lam, active, bound = q[rows], lam[rows], active[rows], bound[rows]
    _, _, dgap, hL, _ = ev.kkt(q, np.where(active, lam, 0.0), rows)
    strong = active & (lam > opt.force_tol)
    held = bound != 0
    As = np.nan_to_num(np.where(strong[:, :, None], dgap, 0.0))
    gram = As.transpose(0, 2, 1) @ As + held[:, :, None] * np.eye(n)[None]
    w, V = np.linalg.eigh(gram)  # w (m, n) ascending, V (m, n, n)
    null = w <= 1e-14 * np.maximum(1.0, w[:, -1:])
    B = V.transpose(0, 2, 1) @ hL @ V
    big = 1e6 * (1.0 + np.abs(hL).max(axis=(1, 2)))
    both = null[:, :, None] & null[:, None, :]
    B = np.where(both, B, 0.0) + np.where(~null, big[:, None], 0.0)[:, :, None] * np.eye(n)[None]
    finite = np.isfinite(B).all(axis=(1, 2))  # failed points carry NaN postures
    eig = np.linalg.eigvalsh(np.where(finite[:, None, None], B, 0.0))[:, 0]
    out[rows] = np.where(finite, np.where(null.any(axis=1), eig, np.inf), np.nan)
    return out
