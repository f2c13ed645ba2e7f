"""The proof's pieces on shaped objects and profiled phalanges (design §3.3): the exact gap, in numpy,
and the slots of the eq. 25 residual.

The solver works with the candidate pairs, whose smallest gap is the gap between the object and a
phalanx only while their cores are disjoint; a penetration deeper than ``r_A + r_B`` can overlap the
cores with every pair gap positive.  :func:`exact_min_gap` therefore also measures the cores'
overlap, by the separating-axis theorem over the edge normals of both cores (the support of their
Minkowski difference, as :func:`~finger_opt.model.shape.core_overlap`), for every point of a batch
at once.
"""

from __future__ import annotations

import numpy as np

from ..model.design import design_slices


def pair_slots(pair_phalanx: np.ndarray, n: int) -> np.ndarray:
    """Slot of each pair in the eq. 25 residual's contacts (m,): ``s·n + j`` for the ``s``-th pair of
    phalanx ``j`` (see :func:`~.residual.statics_function`)."""
    rank = np.zeros_like(pair_phalanx)
    seen = np.zeros(n, int)
    for c, j in enumerate(pair_phalanx):
        rank[c] = seen[j]
        seen[j] += 1
    return rank * n + pair_phalanx


def _cores(ev, q: np.ndarray):
    """The object's core (N, k, 2) and radius (N,), and per phalanx its core (N, k_j, 2) and radius
    (N,), in the palm frame."""
    lay = ev.key
    n = ev.n
    D, Ob = ev.D_rows, ev.O_rows
    sl = design_slices(n)
    links, m = D[:, sl["links"]], D[:, sl["mirror"]]
    k = lay.object_count
    xi = Ob[:, 4 : 4 + 2 * k].reshape(-1, k, 2)
    ca_, sa = np.cos(Ob[:, 2])[:, None], np.sin(Ob[:, 2])[:, None]
    obj = np.stack(
        [Ob[:, 0:1] + ca_ * xi[..., 0] - sa * xi[..., 1], Ob[:, 1:2] + sa * xi[..., 0] + ca_ * xi[..., 1]], -1
    )
    theta = np.cumsum(q, axis=1)
    J = [np.stack([D[:, sl["base_x"]], D[:, sl["base_y"]]], -1)]
    for i in range(n):
        J.append(J[-1] + links[:, i : i + 1] * np.stack([m * np.cos(theta[:, i]), np.sin(theta[:, i])], -1))
    cores, r = [], 4 + 2 * k
    for j, kj in enumerate(lay.profiles):
        if kj == 0:
            cores.append((np.stack([J[j], J[j + 1]], 1), D[:, sl["pad_radius"]]))
            continue
        uv = Ob[:, r + 1 : r + 1 + 2 * kj].reshape(-1, kj, 2)
        ax = np.stack([m * np.cos(theta[:, j]), np.sin(theta[:, j])], -1)[:, None]
        ay = np.stack([-m * np.sin(theta[:, j]), np.cos(theta[:, j])], -1)[:, None]
        cores.append((J[j][:, None] + uv[..., :1] * ax + uv[..., 1:] * ay, Ob[:, r]))
        r += 1 + 2 * kj
    return obj, Ob[:, 3], cores


def _axes(core: np.ndarray) -> np.ndarray:
    """Unit normals of a core's edges (N, e, 2); none for a point."""
    k = core.shape[1]
    if k == 1:
        return np.zeros((core.shape[0], 0, 2))
    e = (np.roll(core, -1, axis=1) - core) if k >= 3 else core[:, 1:] - core[:, :1]
    nrm = np.stack([e[..., 1], -e[..., 0]], -1)
    return nrm / np.linalg.norm(nrm, axis=-1, keepdims=True)


def core_depth(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """How deep two convex cores (N, k_a, 2), (N, k_b, 2) overlap [m] (N,), 0 where they are apart:
    the smallest overlap of their projections on the edge normals of either (separating axes)."""
    axes = np.concatenate([_axes(a), _axes(b)], axis=1)
    if axes.shape[1] == 0:
        return np.zeros(a.shape[0])
    pa = np.einsum("nkd,nad->nka", a, axes)
    pb = np.einsum("nkd,nad->nka", b, axes)
    over = np.minimum(pa.max(1) - pb.min(1), pb.max(1) - pa.min(1))
    return np.maximum(over.min(axis=1), 0.0)


def exact_min_gap(ev, q: np.ndarray, pair_gap: np.ndarray) -> np.ndarray:
    """The smallest exact gap between the object and any phalanx (N,) [m]: the smallest pair gap of a
    phalanx where its core is apart from the object's, ``−depth − r_A − r_B`` where they overlap."""
    obj, r_obj, cores = _cores(ev, q)
    out = np.full(q.shape[0], np.inf)
    for j, (core, r_j) in enumerate(cores):
        with np.errstate(invalid="ignore"):
            depth = core_depth(obj, core)
        g = pair_gap[:, ev.pair_phalanx == j].min(axis=1)
        out = np.minimum(out, np.where(depth > 0, -depth - r_obj - r_j, g))
    return out
