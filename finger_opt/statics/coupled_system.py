"""The numeric hand of the coupled solver (:mod:`.coupled`): unknowns, limits, the hand's Functions
(:mod:`.coupled_model`) as packed kernels, the exact gaps and the motion bounds.

The hand's Functions are evaluated as :class:`~.packed.Packed` kernels: one stacked input row
per evaluation instead of nine arguments converted to ``DM`` and back (most of a call's cost in
CasADi's virtual machine).  ``hand_value``, called 200–400 times a solve, is compiled (0.4 s per
hand layout, kept across processes by :func:`~.packed.stored`) with a C loop over rows, so that
a segment's samples cost one call.  Without a compiler it runs in the virtual machine (same
answers).
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np

from ..model.design import design_vector
from ..model.hand import Hand
from ..model.shape import Shape, gap
from .coupled_model import (
    body_pairs,
    hand_functions,
    layout,
    phalanx_shapes,
    proper_outlines,
    stacked_designs,
    stacked_outlines,
)
from .options import SolverOptions
from .packed import Packed, stored

# A joint within this of a limit [rad] is at it; the polish starts with the joints within
# NEAR_LIMIT of a stop held at it.
AT_LIMIT = 1e-12
NEAR_LIMIT = 1e-6


@lru_cache(maxsize=None)
@stored
def hand_value_kernel(layouts: tuple[tuple[int, ...], ...], object_count: int, compile: bool = True) -> Packed:
    """Packed ``hand_value`` (:func:`~.coupled_model.hand_functions`): ``V`` and every pair's gap."""
    return Packed(hand_functions(layouts, object_count)["hand_value"], scalars=("V",), compile=compile)


@lru_cache(maxsize=None)
def hand_kkt_kernel(layouts: tuple[tuple[int, ...], ...], object_count: int) -> Packed:
    """Packed ``hand_kkt`` (:func:`~.coupled_model.hand_functions`), its matrices as matrices, in
    CasADi's virtual machine: compiling it costs 6–17 s per hand layout and, once its call
    converts one stacked column instead of nine arguments, gains nothing measurable (it is
    called about 70 times a solve, ``hand_value`` 200–400 times)."""
    matrices = ("dgap", "hess_L", "normal", "point_a", "point_b")
    return Packed(hand_functions(layouts, object_count)["hand_kkt"], scalars=("V",), matrices=matrices, compile=False)


def _evaluate(kernel: Packed, rows: np.ndarray) -> list[np.ndarray]:
    """``kernel`` at each row of ``rows`` (m, inputs stacked): its outputs split, first axis m."""
    if kernel.batch is not None:
        return kernel.split(kernel.batch(rows).T)
    fn = kernel.fn if rows.shape[0] == 1 else kernel.fn.map(rows.shape[0])
    return kernel.split(np.asarray(fn(rows.T)))


class NotConverged(Exception):
    """A stage of the solve failed; the message is the reason reported."""


class Dependent(NotConverged):
    """The active contacts' gradients (with the held joints) are linearly dependent."""


class HandSystem:
    """The numeric hand: unknowns, limits, Functions and the exact gaps (see :mod:`.coupled_model`)."""

    def __init__(self, hand: Hand, obj: Shape, tendon: float, opt: SolverOptions):
        self.hand, self.obj, self.tendon, self.opt = hand, obj, float(tendon), opt
        self.ns = tuple(d.n for d in hand.fingers)
        self.layouts = tuple(layout(d) for d in hand.fingers)
        self.value_kernel = hand_value_kernel(self.layouts, obj.count)
        self.kkt_kernel = hand_kkt_kernel(self.layouts, obj.count)
        self.bps = body_pairs(self.layouts, obj.count)
        self.m = self.bps[-1].offset + len(self.bps[-1].pairs)
        # the kernels' inputs after z (and lam), stacked as Packed stacks them (column-major)
        self.geo = np.concatenate(
            [
                stacked_designs(hand.fingers),
                stacked_outlines(hand.fingers),
                np.asarray(obj.vertices, float).ravel(),
                [obj.radius],
                np.asarray(obj.pose, float),
            ]
        )
        cat = lambda get: np.concatenate([np.asarray(get(d), float) for d in hand.fingers])  # noqa: E731
        self.lo, self.hi = cat(lambda d: d.lower), cat(lambda d: d.upper)
        self.k, self.p, self.r = cat(lambda d: d.stiffness), cat(lambda d: d.preload), cat(lambda d: d.pulley_radii)
        lk = np.concatenate([np.asarray(v, float) for v in hand.locked])
        lk = np.where(np.isnan(lk) & (self.lo >= self.hi), self.lo, lk)
        self.fixed = ~np.isnan(lk)
        self.locked = lk
        self.lo_eff = np.where(self.fixed, lk, self.lo)
        self.hi_eff = np.where(self.fixed, lk, self.hi)
        self.offsets = np.r_[0, np.cumsum(self.ns)]
        # reach of each joint: how far a point outboard of it can be from it
        outlines = [proper_outlines(d) for d in hand.fingers]
        self.reach = np.concatenate([reach(d, o) for d, o in zip(hand.fingers, outlines)])
        radius = lambda b: obj.radius if b == "object" else outlines[b[0]][b[1]][1]  # noqa: E731
        self.radii = np.array([radius(bp.a) + radius(bp.b) for bp in self.bps])
        self.counts = [
            (obj.count if bp.a == "object" else self.layouts[bp.a[0]][bp.a[1]], self.layouts[bp.b[0]][bp.b[1]])
            for bp in self.bps
        ]
        self.mirrored = mirror_images(hand)
        self.kappa = opt.kappa
        # postures (z.tobytes()) that ended a clean checked segment: their cores are apart
        self.apart: set[bytes] = set()
        self.iterations = 0

    def design(self, f: int):
        return self.hand.fingers[f]

    def split(self, z) -> list:
        return [np.asarray(z[a:b], float) for a, b in zip(self.offsets[:-1], self.offsets[1:])]

    def free_posture(self, f: float) -> np.ndarray:
        q = np.clip(self.p + f * self.r / self.k, self.lo_eff, self.hi_eff)
        return np.where(self.fixed, self.locked, q)

    def values(self, Z, f) -> tuple[np.ndarray, np.ndarray]:
        """The potential (m,) [J] and every pair's gap (m, pairs) [m] at each row of ``Z`` (m, Σn)."""
        Z = np.atleast_2d(np.asarray(Z, float))
        rows = np.hstack([Z, np.broadcast_to(np.r_[self.geo, f], (Z.shape[0], self.geo.size + 1))])
        V, g = _evaluate(self.value_kernel, rows)
        return V, g

    def value(self, z, f):
        V, g = self.values(z, f)
        return float(V[0]), g[0]

    def kkt(self, z, lam, f) -> dict:
        row = np.concatenate([np.asarray(z, float), np.asarray(lam, float), self.geo, [f]])[None]
        out = _evaluate(self.kkt_kernel, row)
        names = ("V", "grad_V", "gap", "dgap", "hess_L", "t", "normal", "point_a", "point_b")
        d = {k: v[0] for k, v in zip(names, out)}
        d["V"] = float(d["V"])
        return d

    def shapes(self, z):
        return [phalanx_shapes(d, q) for d, q in zip(self.hand.fingers, self.split(z))]

    def body_gaps(self, z) -> np.ndarray:
        """The exact gap of every body pair (:func:`~finger_opt.model.shape.gap`) [m]."""
        sh = self.shapes(z)
        get = lambda b: self.obj if b == "object" else sh[b[0]][b[1]]  # noqa: E731
        return np.array([gap(get(bp.a), get(bp.b)) for bp in self.bps])

    def pair_body_gaps(self, z) -> np.ndarray:
        """The smallest candidate-pair gap of every body pair [m]: the exact gap where the two
        bodies' cores are apart (see :mod:`finger_opt.model.shape`).  ``z`` (Σn,) gives
        (body pairs,); postures in rows (m, Σn) give (m, body pairs)."""
        g = self.values(z, self.tendon)[1]
        g = np.minimum.reduceat(g, [bp.offset for bp in self.bps], axis=1)
        return g if np.ndim(z) == 2 else g[0]

    def body_motion(self, dz) -> np.ndarray:
        """Bound on each body pair's relative motion for a joint change ``dz`` [m]."""
        per = []
        for f, dq in enumerate(self.split(np.abs(dz))):
            a = self.offsets[f]
            per.append(np.cumsum(self.reach[a : a + len(dq)] * dq))
        move = lambda b: 0.0 if b == "object" else per[b[0]][b[1]]  # noqa: E731
        return np.array([move(bp.a) + move(bp.b) for bp in self.bps])

    def penalty(self, z, f):
        V, g = self.value(z, f)
        pen = np.minimum(g, 0.0)
        return V + 0.5 * self.kappa * float(pen @ pen), g


def mirror_images(hand: Hand) -> bool:
    """Two fingers, each the other's mirror image in the palm's y axis, with the same locks."""
    if len(hand) != 2:
        return False
    a, b = hand.fingers
    la, lb = (np.asarray(v, float) for v in hand.locked)
    same = np.array_equal(design_vector(a), design_vector(b.mirrored())) and a.profiles == b.profiles
    return bool(
        same and np.array_equal(np.isnan(la), np.isnan(lb)) and np.array_equal(la[~np.isnan(la)], lb[~np.isnan(lb)])
    )


def reach(design, outlines) -> np.ndarray:
    """How far a point outboard of each joint can be from it (n,) [m]: for joint ``i`` the largest,
    over the phalanges ``j ≥ i``, of the links between plus phalanx ``j``'s farthest vertex and its
    radius (``Σ_{k≥i} ℓ_k + ρ`` for capsules)."""
    far = np.array([np.hypot(*v.T).max() + r for v, r in outlines])
    n = design.n
    return np.array([max(design.links[i:j].sum() + far[j] for j in range(i, n)) for i in range(n)])
