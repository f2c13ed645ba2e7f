"""Rounded convex shapes: a convex polygon grown by a radius.

A shape is the Minkowski sum of a convex polygon ``P`` (its *core*, given by
its vertices in the shape's own frame) with a disc of radius ``r``: every
point within ``r`` of ``P``.  Degenerate cores cover today's geometry
exactly: a circle of radius ``R`` is a point grown by ``R``; a phalanx capsule
is its link segment grown by the pad radius ``ρ``.  A sharp box is a
rectangle grown by 0, a CAD box with rounded corners a smaller rectangle
grown by the corner radius.

The shape's pose ``(x, y, θ)`` places its frame in the palm frame: a point
``ξ`` of the shape's frame is at ``c + R(θ) ξ``.  The pose is a proper
rotation; a mirror-image (``cw``) finger's phalanx frame is a reflection,
so its profile enters reflected (see ``docs/design/shapes.md``).

Gap
---
For two shapes ``A = P ⊕ D(r_A)`` and ``B = Q ⊕ D(r_B)`` whose cores are
disjoint, the distance between them is ``dist(P, Q) − r_A − r_B``, and the
distance between two convex polygons is the smallest distance from a vertex
of one to an edge (a segment) of the other.  Each such *vertex–edge pair* is
itself the distance between a disc (the vertex grown by ``r_A``) and a
capsule (the edge grown by ``r_B``) — today's capsule–circle gap — so it is
continuously differentiable wherever the vertex is off the edge, and it is
negative only where that disc and that capsule, parts of ``A`` and ``B``,
really overlap.  :func:`candidate_pairs` lists the pairs,
:func:`pair_gaps` evaluates them in numpy, :func:`gap` is the exact signed
gap (it also covers cores that overlap) and :mod:`.shape_contact` builds the
pairs' symbolic gaps, normals, contact points and derivatives.

All lengths are in metres and angles in radians; problem files give them in
mm and deg and are converted once, at load.  The constructors take the key
path of the problem-file block they are built from, so a mistake is reported
as ``object.vertices_mm[2]: ...`` (a :class:`~finger_opt.errors.ConfigError`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import NamedTuple

import numpy as np

from ..errors import ConfigError, NeedsCircle

# Two vertices closer than this fraction of the outline's extent are one vertex.
REPEAT_TOL = 1e-9
# Smallest sine of the turn at a vertex of a strictly convex outline: a vertex
# turning less lies on the line through its neighbours and is no corner at all.
CONVEX_TOL = 1e-9


# ---- the shape ----------------------------------------------------------------------------------
@dataclass(frozen=True)
class Shape:
    """A convex polygon grown by a radius, placed in the palm frame.

    Attributes
    ----------
    vertices : ndarray, shape (k, 2)
        The core polygon in the shape's own frame [m]: one vertex (a point),
        two (a segment) or ``k ≥ 3`` of a strictly convex outline listed
        counter-clockwise.
    radius : float
        Radius the core is grown by [m], ``>= 0`` (``> 0`` for a point or a
        segment, which have no area).
    center : ndarray, shape (2,)
        Origin of the shape's frame in the palm frame [m].
    angle : float
        Counter-clockwise turn of the shape's frame from the palm frame [rad].
    """

    vertices: np.ndarray
    radius: float
    center: np.ndarray = field(default_factory=lambda: np.zeros(2))
    angle: float = 0.0

    def __post_init__(self):
        v = validate_outline(self.vertices, self.radius)
        object.__setattr__(self, "vertices", v)
        object.__setattr__(self, "radius", float(self.radius))
        center = np.asarray(self.center, float)
        if center.shape != (2,) or not np.all(np.isfinite(center)):
            raise ConfigError("center", "must be two finite numbers [x, y]")
        if not math.isfinite(float(self.angle)):
            raise ConfigError("angle", "must be a finite number")
        object.__setattr__(self, "center", center)
        object.__setattr__(self, "angle", float(self.angle))

    @property
    def count(self) -> int:
        """Number of core vertices ``k``."""
        return len(self.vertices)

    @property
    def is_circle(self) -> bool:
        """A circle: a one-point core grown by its radius."""
        return len(self.vertices) == 1

    @property
    def pose(self) -> np.ndarray:
        """``[x, y, θ]`` (3,) [m, m, rad], the pose input of :mod:`.shape_contact`."""
        return np.array([self.center[0], self.center[1], self.angle])

    def placed(self, center, angle: float) -> Shape:
        """The same shape at another pose."""
        return replace(self, center=np.asarray(center, float), angle=float(angle))

    def world_vertices(self) -> np.ndarray:
        """Core vertices in the palm frame (k, 2) [m]."""
        return self.center + self.vertices @ rotation(self.angle).T


def circle_radius(shape: Shape, what: str = "this analysis") -> float:
    """The radius of a circular object [m]; a ``TypeError`` naming ``what`` for any other shape."""
    if not shape.is_circle:
        raise NeedsCircle(what, shape.count)
    return shape.radius


class HoldsObject:
    """A problem or scene whose object is its ``object`` attribute (a placed :class:`Shape`)."""

    object: Shape

    @property
    def object_center(self) -> np.ndarray:
        """The object's centre (2,) [m]."""
        return self.object.center

    @property
    def object_radius(self) -> float:
        """A circular object's radius [m] (:class:`~finger_opt.errors.NeedsCircle` for another shape)."""
        return circle_radius(self.object)


def rotation(angle: float) -> np.ndarray:
    """``R(θ)`` (2, 2): turns a vector counter-clockwise by ``θ`` [rad]."""
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[c, -s], [s, c]])


def edges(count: int) -> list[tuple[int, int]]:
    """The core's edges as vertex-index pairs ``(start, end)``, counter-clockwise.

    A polygon (``count ≥ 3``) has ``count`` edges, a segment one (its two
    sides are the same segment), a point none.
    """
    if count >= 3:
        return [(i, (i + 1) % count) for i in range(count)]
    return [(0, 1)] if count == 2 else []


# ---- validation ---------------------------------------------------------------------------------
def _noun(k: int) -> str:
    return f"{k} vertex" if k == 1 else f"{k} vertices"


def validate_outline(vertices, radius, vertices_path: str = "vertices", radius_path: str = "radius") -> np.ndarray:
    """The core vertices as a (k, 2) float array, or a :class:`ConfigError` naming the key.

    Checks: at least one vertex, each a pair of finite numbers; no vertex
    repeated (within ``REPEAT_TOL`` of the outline's extent); three or more
    vertices go counter-clockwise round a strictly convex outline that
    winds once (every turn at least ``CONVEX_TOL`` in sine); the radius is
    finite and ``>= 0``, and ``> 0`` where the core has no area.

    Parameters
    ----------
    vertices : array_like, shape (k, 2)
        [m] (the checks are scale-free: any unit works).
    radius : float
        [m]
    vertices_path, radius_path : str
        Key paths the errors name, e.g. ``object.vertices_mm``.
    """
    try:
        r = float(radius)
    except (TypeError, ValueError):
        raise ConfigError(radius_path, "must be a number") from None
    if not math.isfinite(r):
        raise ConfigError(radius_path, "must be a finite number")
    if r < 0:
        raise ConfigError(radius_path, "must be >= 0")
    seq = (list, tuple, np.ndarray)
    rows = list(vertices) if isinstance(vertices, seq) else []
    if len(rows) == 0:
        raise ConfigError(vertices_path, "must list at least 1 vertex [x, y]")
    for i, row in enumerate(rows):
        if not isinstance(row, seq) or np.ndim(row) != 1 or len(row) != 2:
            raise ConfigError(f"{vertices_path}[{i}]", "must be a vertex [x, y]")
        if not all(isinstance(x, (int, float, np.floating, np.integer)) and math.isfinite(x) for x in row):
            raise ConfigError(f"{vertices_path}[{i}]", "must be two finite numbers [x, y]")
    v = np.array(rows, float)
    k = len(v)
    if k <= 2 and r == 0:
        raise ConfigError(radius_path, f"must be > 0 for an outline of {_noun(k)} (a point or a segment has no area)")
    if k == 1:
        return v
    diff = v[:, None, :] - v[None, :, :]
    dist = np.hypot(diff[..., 0], diff[..., 1])
    tol = REPEAT_TOL * dist.max()
    for j in range(1, k):
        i = int(np.argmin(dist[j, :j]))
        if dist[j, i] <= tol:
            raise ConfigError(f"{vertices_path}[{j}]", f"repeats {vertices_path.rsplit('.', 1)[-1]}[{i}]")
    if k == 2:
        return v
    e = np.roll(v, -1, axis=0) - v  # e[i]: vertex i -> i+1
    e_in = np.roll(e, 1, axis=0)  # edge arriving at vertex i
    cross = e_in[:, 0] * e[:, 1] - e_in[:, 1] * e[:, 0]
    dot = np.einsum("ij,ij->i", e_in, e)
    sine = cross / (np.hypot(*e_in.T) * np.hypot(*e.T))
    if np.all(sine < -CONVEX_TOL):
        raise ConfigError(vertices_path, "runs clockwise: list the vertices counter-clockwise")
    for i in range(k):
        if abs(sine[i]) < CONVEX_TOL:
            raise ConfigError(
                f"{vertices_path}[{i}]",
                "lies on the line through its neighbours: a convex outline has a corner at every vertex (remove it)",
            )
        if sine[i] < 0:
            raise ConfigError(
                f"{vertices_path}[{i}]", "turns clockwise: the outline must be convex, its vertices counter-clockwise"
            )
    turns = round(float(np.sum(np.arctan2(cross, dot))) / (2 * math.pi))
    if turns != 1:
        raise ConfigError(vertices_path, f"winds round {turns} times: a convex outline winds round once")
    return v


# ---- constructors (the problem file's keys) -----------------------------------------------------
def circle(radius: float, center=(0.0, 0.0), *, path: str = "object") -> Shape:
    """``object: {shape: circle, radius_mm, center_mm}``: a point grown by ``radius`` [m]."""
    validate_outline([[0.0, 0.0]], radius, f"{path}.radius_mm", f"{path}.radius_mm")
    return Shape(np.zeros((1, 2)), radius, center, 0.0)


def box(size, corner_radius: float = 0.0, center=(0.0, 0.0), angle: float = 0.0, *, path: str = "object") -> Shape:
    """``object: {shape: box, size_mm: [w, h], corner_radius_mm, center_mm, angle_deg}``.

    ``size`` is the *outer* size [m], as in CAD: the box is the rectangle
    ``(w − 2r) × (h − 2r)`` centred on ``center`` grown by the corner radius
    ``r``, so ``2r ≤ min(w, h)``.  Where ``2r`` equals a side the core is a
    segment (a stadium), where it equals both a point (a circle).
    """
    size_path, r_path = f"{path}.size_mm", f"{path}.corner_radius_mm"
    if np.ndim(size) != 1 or len(size) != 2:
        raise ConfigError(size_path, "must be [width, height]")
    for i, s in enumerate(size):
        if not (isinstance(s, (int, float, np.floating, np.integer)) and math.isfinite(s)):
            raise ConfigError(f"{size_path}[{i}]", "must be a finite number")
        if not s > 0:
            raise ConfigError(f"{size_path}[{i}]", "must be > 0")
    r = float(corner_radius)
    if not math.isfinite(r):
        raise ConfigError(r_path, "must be a finite number")
    if r < 0:
        raise ConfigError(r_path, "must be >= 0")
    half = []
    for i, s in enumerate(size):
        h = float(s) / 2 - r
        if h < -REPEAT_TOL * float(s):
            raise ConfigError(
                r_path, f"must be <= half of {size_path}[{i}] (the corners are rounded inside the outer size)"
            )
        half.append(h if h > REPEAT_TOL * float(s) else 0.0)
    a, b = half
    if a > 0 and b > 0:
        core = [[-a, -b], [a, -b], [a, b], [-a, b]]
    elif a > 0:
        core = [[-a, 0.0], [a, 0.0]]
    elif b > 0:
        core = [[0.0, -b], [0.0, b]]
    else:
        core = [[0.0, 0.0]]
    return Shape(np.array(core), r, center, angle)


def rounded_polygon(
    vertices, corner_radius: float = 0.0, center=(0.0, 0.0), angle: float = 0.0, *, path: str = "object"
) -> Shape:
    """``object: {shape: rounded_polygon, vertices_mm, corner_radius_mm, center_mm, angle_deg}``.

    ``vertices`` [m] is the convex outline before it is grown, in the object
    frame, counter-clockwise; the shape is that outline grown by
    ``corner_radius`` (the Minkowski sum), so it is ``corner_radius`` larger
    all round.
    """
    v = validate_outline(vertices, corner_radius, f"{path}.vertices_mm", f"{path}.corner_radius_mm")
    return Shape(v, corner_radius, center, angle)


def phalanx_profile(vertices, radius: float, *, path: str) -> Shape:
    """A phalanx's ``profile: {vertices_mm, radius_mm}`` in the phalanx frame.

    ``u`` runs along the link from the inboard joint, ``v`` across it to the
    palmar side (see :mod:`.phalanx`); the pose is the phalanx's own and is
    given by the kinematics.  ``path`` is the profile block's key path, e.g.
    ``finger.profiles[2]``.

    The radius must be ``> 0``, as the capsule's pad radius is: every
    finger–object pair then has ``r_A + r_B > 0``, so a penetrating contact
    shows as a negative pair gap even against a sharp box (two sharp cores
    could overlap with every vertex–edge distance positive).
    """
    v = validate_outline(vertices, radius, f"{path}.vertices_mm", f"{path}.radius_mm")
    if not float(radius) > 0:
        raise ConfigError(
            f"{path}.radius_mm", "must be > 0 (a phalanx's profile is grown by its pad radius, as the capsule is)"
        )
    return Shape(v, radius)


def capsule(length: float, radius: float, *, path: str = "finger") -> Shape:
    """Today's phalanx: the link segment ``(0, 0)–(length, 0)`` grown by the pad radius [m]."""
    if not (math.isfinite(length) and length > 0):
        raise ConfigError(f"{path}.links_mm", "must be > 0")
    v = validate_outline([[0.0, 0.0], [float(length), 0.0]], radius, f"{path}.links_mm", f"{path}.pad_radius_mm")
    return Shape(v, radius)


# ---- candidate contact pairs and the gap, in numpy ----------------------------------------------
class Pair(NamedTuple):
    """One candidate contact: a vertex of one shape against an edge of the other.

    ``owner`` is ``"a"`` where the vertex is ``A``'s (the edge then is
    ``B``'s) and ``"b"`` the other way round; ``vertex`` indexes the owner's
    core vertices and ``edge = (start, end)`` the other shape's.  A point
    against a point is the one pair with ``start == end``.
    """

    owner: str
    vertex: int
    edge: tuple[int, int]


def candidate_pairs(count_a: int, count_b: int) -> list[Pair]:
    """The vertex–edge pairs whose smallest gap is the gap between two shapes.

    Every vertex of ``A`` against every edge of ``B``, then every vertex of
    ``B`` against every edge of ``A`` (a point has no edges; two points are
    one vertex–vertex pair).  A circle against a capsule is one pair, a
    capsule against a capsule four, a box against a capsule twelve.
    """
    ea, eb = edges(count_a), edges(count_b)
    if not ea and not eb:
        return [Pair("a", 0, (0, 0))]
    return [Pair("a", i, e) for i in range(count_a) for e in eb] + [Pair("b", j, e) for j in range(count_b) for e in ea]


def _point_segment(p: np.ndarray, a: np.ndarray, b: np.ndarray) -> float:
    e = b - a
    ee = float(e @ e)
    t = 0.0 if ee == 0 else min(max(float((p - a) @ e) / ee, 0.0), 1.0)
    return float(np.hypot(*(p - a - t * e)))


def pair_gaps(a: Shape, b: Shape) -> np.ndarray:
    """Gap of every candidate pair (m,) [m], in the order of :func:`candidate_pairs`.

    Each is the distance from the vertex to the edge minus both radii: the
    gap between the vertex's disc and the edge's capsule.
    """
    va, vb = a.world_vertices(), b.world_vertices()
    out = []
    for pr in candidate_pairs(a.count, b.count):
        p, (s, e), other = (va[pr.vertex], pr.edge, vb) if pr.owner == "a" else (vb[pr.vertex], pr.edge, va)
        out.append(_point_segment(p, other[s], other[e]) - a.radius - b.radius)
    return np.array(out)


def _outward_normals(world: np.ndarray) -> np.ndarray:
    """Unit outward normals of a core's edges (m, 2); both sides of a segment, none for a point."""
    k = len(world)
    if k == 1:
        return np.zeros((0, 2))
    e = (np.roll(world, -1, axis=0) - world) if k >= 3 else (world[1:] - world[:1])
    nrm = np.column_stack([e[:, 1], -e[:, 0]]) / np.hypot(*e.T)[:, None]
    return nrm if k >= 3 else np.vstack([nrm, -nrm])


def core_overlap(a: Shape, b: Shape) -> float:
    """Penetration depth of the two cores [m]: > 0 where their interiors overlap, else 0.

    The cores overlap where the origin lies inside their Minkowski
    difference ``P − Q``, whose support in a direction ``n`` is
    ``h_P(n) + h_Q(−n)``; its faces are normal to the edges of ``P`` and of
    ``Q``, and the depth is the smallest support over those normals.
    Cores without area (points, segments) never overlap in this sense.
    """
    va, vb = a.world_vertices(), b.world_vertices()
    axes = np.vstack([_outward_normals(va), -_outward_normals(vb)])
    if len(axes) == 0:
        return 0.0
    support = (va @ axes.T).max(axis=0) - (vb @ axes.T).min(axis=0)
    return max(float(support.min()), 0.0)


def gap(a: Shape, b: Shape) -> float:
    """The signed gap between two shapes [m]: their distance, or minus their penetration depth.

    With disjoint cores it is the smallest candidate pair gap
    (:func:`pair_gaps`); where the cores themselves overlap it is
    ``−depth − r_A − r_B`` (:func:`core_overlap`), which no vertex–edge
    pair sees.  This is the check the proofs use; the solvers work with the
    pairs.
    """
    depth = core_overlap(a, b)
    if depth > 0:
        return -depth - a.radius - b.radius
    return float(pair_gaps(a, b).min())
