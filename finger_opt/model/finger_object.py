"""Finger–object contact over vertex–edge pairs: a finger of capsules or profiles against a fixed
rounded convex object (a box, a rounded box, a rounded polygon), in joint space and in closed form.

Today's kernels (:mod:`.contact`) have one gap per phalanx, a capsule against a circle.  A shaped
object or a profiled phalanx has several candidate pairs per phalanx (:mod:`.shape`): every object
vertex against every edge of the phalanx's core, every core vertex of the phalanx against every
object edge.  A capsule's core is its link segment ``J_{j−1} J_j`` grown by the pad radius; its
distal vertex is the next capsule's proximal one (the joint), listed once, on the inboard phalanx.
A 3-phalanx capsule finger against a box has 4·3 + 4·4 = 28 pairs.

The :class:`ContactLayout` names the pairs; it is the kernels' key in place of today's ``n`` (a
circle with capsules keeps ``n`` and today's kernels).  The object enters the kernels as one
column (:func:`object_vector`)::

    [c_x, c_y, θ, r, ξ_1x, ξ_1y, …, ξ_kx, ξ_ky,  (per profiled phalanx) r_j, ζ_1u, ζ_1v, …]

centre and turn of the object in the palm frame [m, rad], its radius and core vertices in its own
frame, then each profile's radius and core vertices in its phalanx frame (u along the link, v
palmar).  Columns 0:2 are the centre, as in today's ``[c_x, c_y, R]``, so code that moves the object
moves those two.

:func:`shaped_gap_derivatives` works, like :func:`.contact.gap_derivatives`, in the frame reflected
so that every finger flexes counter-clockwise (``x̃ = m x``; the phalanx frame is proper there, so a
profile enters unreflected; the object's vertices are reflected, which leaves every pair's distance
unchanged).  For a pair on link ``j`` let ``n`` be the unit normal from the finger into the object,
``x_f`` the finger's point (a core vertex, or the foot on a core edge), ``x_o`` the object's point,
``w = x_o − x_f = |w| n``, and ``e_k = x_f − J_{k−1}`` for ``k ≤ j`` (0 beyond).  Then (design §2.1)

    ∂g/∂q_k = n × e_k,
    ∂²g/∂q_k∂q_m = −n·(x_o − J_{min(k,m)−1})               object vertex on the flat of a finger edge,
                 = +n·e_{max(k,m)}                          finger vertex on the flat of an object edge,
                 = (n·e_k)(n·e_m)/|w| + n·e_{max(k,m)}       vertex against vertex (``t`` clipped).

The first is the envelope theorem (the closest point's slide drops out); the flat cases are the
curvature of a distance to a line that turns with the link (first) or stays fixed (second), the
last the curvature of a point–point distance with ``∂²x_f/∂q_k∂q_m = −(x_f − J_{max(k,m)−1})``.
``tests/test_finger_object.py`` checks all three against CasADi's automatic derivatives of
:func:`~.shape_contact.shape_contacts` composed with the phalanx poses.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property
from typing import NamedTuple

import casadi as ca
import numpy as np

from .contact import add_symmetric, derivative_outputs
from .phalanx import absolute_angles, unpack
from .shape import Shape, edges


class FingerPair(NamedTuple):
    """One candidate finger–object pair.

    ``phalanx`` 0-based link; ``kind`` ``"object"`` (an object vertex against a finger edge) or
    ``"finger"`` (a finger vertex against an object edge); ``vertex`` the vertex's index (object or
    finger core) and ``edge`` the edge's ``(start, end)`` on the other body.  A finger core vertex of
    a capsule is 0 (inboard joint) or 1 (outboard joint).
    """

    phalanx: int
    kind: str
    vertex: int
    edge: tuple[int, int]


@dataclass(frozen=True)
class ContactLayout:
    """The candidate pairs of an ``n``-phalanx finger against an object of ``object_count`` core
    vertices; ``profiles[j]`` the core vertex count of phalanx ``j``'s profile, 0 for today's capsule.
    The kernels' key (hashable, with a stable ``repr`` for the kernel store)."""

    n: int
    object_count: int
    profiles: tuple[int, ...]

    @cached_property
    def pairs(self) -> tuple[FingerPair, ...]:
        out = []
        obj_edges = edges(self.object_count)
        for j, k in enumerate(self.profiles):
            count = 2 if k == 0 else k
            for a in range(self.object_count):
                for e in edges(count):
                    out.append(FingerPair(j, "object", a, e))
            for b in range(count):
                # a capsule's inboard joint is the previous capsule's outboard one: listed there
                if k == 0 and b == 0 and j > 0 and self.profiles[j - 1] == 0:
                    continue
                for e in obj_edges:
                    out.append(FingerPair(j, "finger", b, e))
        return tuple(out)

    @property
    def m(self) -> int:
        """Number of pairs (the kernels' gap count)."""
        return len(self.pairs)

    @property
    def object_size(self) -> int:
        """Rows of the object column (:func:`object_vector`)."""
        return 4 + 2 * self.object_count + sum(1 + 2 * k for k in self.profiles if k)

    @property
    def tag(self) -> str:
        """Part of the kernels' names: ``n3_o4_p000`` (profile vertex counts, ``x``-separated where one
        has two digits)."""
        sep = "x" if any(k > 9 for k in self.profiles) else ""
        return f"n{self.n}_o{self.object_count}_p{sep.join(map(str, self.profiles))}"

    @cached_property
    def pair_phalanx(self) -> np.ndarray:
        """Phalanx (0-based) of each pair (m,)."""
        return np.array([p.phalanx for p in self.pairs], int)

    def vertex_ids(self, c: int) -> tuple[tuple, tuple | None, tuple | None]:
        """Body-vertex identities of pair ``c``: its vertex, and its edge's two ends.  A capsule's
        vertices are joints (``("J", i)``, shared by two links), a profile's ``("p", j, b)``, the
        object's ``("o", a)``."""
        p = self.pairs[c]

        def finger(b):
            return ("J", p.phalanx + b) if self.profiles[p.phalanx] == 0 else ("p", p.phalanx, b)

        if p.kind == "object":
            return ("o", p.vertex), finger(p.edge[0]), finger(p.edge[1])
        return finger(p.vertex), ("o", p.edge[0]), ("o", p.edge[1])

    def merge_key(self, c: int, t: float):
        """Pairs with equal keys are the same function near a contact (design §3.2): vertex against
        vertex (``t`` clipped) is keyed by its two body vertices, a vertex on a flat by the pair."""
        v, e0, e1 = self.vertex_ids(c)
        if t <= 0.0 or t >= 1.0:
            return frozenset((v, e0 if t <= 0.0 else e1))
        return ("pair", c)


def layout_of(n: int, obj: Shape, profiles=None) -> ContactLayout | int:
    """The kernels' key of an ``n``-phalanx finger against ``obj``: ``n`` itself (today's kernels)
    for a circle with capsules, else a :class:`ContactLayout`."""
    prof = tuple(0 if p is None else p.count for p in (profiles or (None,) * n))
    if len(prof) != n:
        raise ValueError(f"{len(prof)} profiles for {n} phalanges")
    if obj.count == 1 and not any(prof):
        return n
    return ContactLayout(n, obj.count, prof)


def object_vector(obj: Shape, profiles=None) -> np.ndarray:
    """The object column of a :class:`ContactLayout` kernel (see the module docstring)."""
    parts = [obj.center, [obj.angle, obj.radius], obj.vertices.ravel()]
    for p in profiles or ():
        if p is not None:
            parts += [[p.radius], p.vertices.ravel()]
    return np.concatenate([np.asarray(x, float).ravel() for x in parts])


def _unpack_object(obj, layout: ContactLayout):
    """Object pose, radius and vertices (2, k) in its frame; per phalanx ``(radius, (2, k))`` or None."""
    k = layout.object_count
    verts = ca.reshape(obj[4 : 4 + 2 * k], 2, k)
    r = 4 + 2 * k
    profiles = []
    for kj in layout.profiles:
        if kj == 0:
            profiles.append(None)
            continue
        profiles.append((obj[r], ca.reshape(obj[r + 1 : r + 1 + 2 * kj], 2, kj)))
        r += 1 + 2 * kj
    return obj[0:2], obj[2], obj[3], verts, profiles


def _chain(q, d, obj, layout: ContactLayout):
    """The finger and object in the reflected frame: joints, link directions, finger core vertices
    and radius per phalanx, object vertices and radius."""
    n = layout.n
    p = unpack(d, n)
    m = p["mirror"]
    c, ang, r_obj, verts, profiles = _unpack_object(obj, layout)
    co, so = ca.cos(ang), ca.sin(ang)
    ov = []
    for a in range(layout.object_count):
        x = c[0] + co * verts[0, a] - so * verts[1, a]
        y = c[1] + so * verts[0, a] + co * verts[1, a]
        ov.append(ca.vertcat(m * x, y))
    joints = [ca.vertcat(m * p["base_x"], p["base_y"])]
    dirs = []
    for j, th in enumerate(absolute_angles(q)):
        e = ca.vertcat(ca.cos(th), ca.sin(th))
        dirs.append(e)
        joints.append(joints[-1] + p["links"][j] * e)
    fverts, fradius = [], []
    for j in range(n):
        if profiles[j] is None:
            fverts.append([joints[j], joints[j + 1]])
            fradius.append(p["pad_radius"])
            continue
        rj, pv = profiles[j]
        e = dirs[j]
        en = ca.vertcat(-e[1], e[0])
        fverts.append([joints[j] + pv[0, b] * e + pv[1, b] * en for b in range(pv.shape[1])])
        fradius.append(rj)
    return joints, dirs, fverts, fradius, ov, r_obj, m


def _pair_geometry(pair: FingerPair, fverts, ov):
    """``x_f, x_o, t, flat`` of one pair in the reflected frame (``flat``: the foot is inside its edge)."""
    if pair.kind == "object":
        P, A, B = ov[pair.vertex], fverts[pair.phalanx][pair.edge[0]], fverts[pair.phalanx][pair.edge[1]]
    else:
        P, A, B = fverts[pair.phalanx][pair.vertex], ov[pair.edge[0]], ov[pair.edge[1]]
    seg = B - A
    t_raw = ca.dot(P - A, seg) / ca.dot(seg, seg)
    t = ca.fmin(ca.fmax(t_raw, 0), 1)
    s = A + t * seg
    x_f, x_o = (s, P) if pair.kind == "object" else (P, s)
    return x_f, x_o, t, t == t_raw


def shaped_gap_derivatives(q, d, obj, layout: ContactLayout, weights=None) -> dict[str, ca.SX]:
    """Every pair's gap, with its Jacobian and weighted Hessian in closed form (symbolic).

    The shaped counterpart of :func:`.contact.gap_derivatives` (formulas in the module docstring).

    Parameters
    ----------
    q : SX (n,)
    d : SX, design vector
    obj : SX (layout.object_size,), :func:`object_vector`
    layout : ContactLayout
    weights : SX (m,), optional
        ``w`` of ``Σ_c w_c ∇²g_c``; omitted: gaps and ``t`` only.

    Returns
    -------
    dict of SX
        ``gap`` (m,) [m], ``t`` (m,) along each pair's edge; with ``weights`` also ``dgap`` (m, n)
        [m/rad] and ``hess`` (n, n).
    """
    n = layout.n
    joints, _dirs, fverts, fradius, ov, r_obj, _m = _chain(q, d, obj, layout)
    gaps, ts, rows = [], [], []
    hess = ca.SX.zeros(n, n) if weights is not None else None
    for c, pair in enumerate(layout.pairs):
        j = pair.phalanx
        x_f, x_o, t, flat = _pair_geometry(pair, fverts, ov)
        w = x_o - x_f
        dist = ca.norm_2(w)
        gaps.append(dist - r_obj - fradius[j])
        ts.append(t)
        if weights is None:
            continue
        nx, ny = w[0] / dist, w[1] / dist
        e = [x_f - joints[k] for k in range(j + 1)]
        rows.append(ca.horzcat(*[nx * e[k][1] - ny * e[k][0] for k in range(j + 1)], *([0] * (n - j - 1))))
        ne = [nx * ek[0] + ny * ek[1] for ek in e]
        wc = weights[c]
        if pair.kind == "object":
            no = [nx * (x_o[0] - joints[k][0]) + ny * (x_o[1] - joints[k][1]) for k in range(j + 1)]
        for k in range(j + 1):
            for i in range(k + 1):  # i ≤ k: min(i, k) = i, max(i, k) = k
                vv = ne[k] * ne[i] / dist + ne[k]
                on_flat = -no[i] if pair.kind == "object" else ne[k]
                add_symmetric(hess, k, i, wc * ca.if_else(flat, on_flat, vv))
    return derivative_outputs(gaps, ts, rows, hess)


def shaped_geometry(q, d, obj, layout: ContactLayout) -> dict[str, ca.SX]:
    """Every pair's contact geometry in the palm frame (symbolic), as :func:`.contact.phalanx_gaps`
    per pair: ``gap``, ``t`` (m,); ``normal`` (2, m) from the finger into the object; ``point``
    (2, m) on the finger surface; ``point_object`` (2, m) on the object surface [m]; ``u``, ``v``
    (m,) the finger point in its phalanx frame [m]; ``phi`` (m,) the normal's angle from ``a_x``."""
    joints, dirs, fverts, fradius, ov, r_obj, m = _chain(q, d, obj, layout)
    cols = {k: [] for k in ("gap", "t", "normal", "point", "point_object", "u", "v", "phi")}
    for pair in layout.pairs:
        j = pair.phalanx
        x_f, x_o, t, _flat = _pair_geometry(pair, fverts, ov)
        w = x_o - x_f
        dist = ca.norm_2(w)
        nrm = w / dist
        cp = x_f + fradius[j] * nrm
        co = x_o - r_obj * nrm
        e = dirs[j]
        en = ca.vertcat(-e[1], e[0])
        rel = cp - joints[j]
        cols["gap"].append(dist - r_obj - fradius[j])
        cols["t"].append(t)
        cols["normal"].append(ca.vertcat(m * nrm[0], nrm[1]))
        cols["point"].append(ca.vertcat(m * cp[0], cp[1]))
        cols["point_object"].append(ca.vertcat(m * co[0], co[1]))
        cols["u"].append(ca.dot(rel, e))
        cols["v"].append(ca.dot(rel, en))
        cols["phi"].append(ca.atan2(ca.dot(nrm, en), ca.dot(nrm, e)))
    mats = ("normal", "point", "point_object")
    return {k: (ca.horzcat if k in mats else ca.vertcat)(*v) for k, v in cols.items()}


def palm_clearance(rows: np.ndarray, layout) -> np.ndarray:
    """Gap between the object and the palm half-plane ``y ≤ 0`` [m] (N,) from object columns
    (N, ·): ``min_i (c + R(θ) ξ_i)_y − r``, one candidate per object vertex (design §4)."""
    rows = np.atleast_2d(rows)
    if not isinstance(layout, ContactLayout):
        return rows[:, 1] - rows[:, 2]
    k = layout.object_count
    xi = rows[:, 4 : 4 + 2 * k].reshape(-1, k, 2)
    ang = rows[:, 2:3]
    y = rows[:, 1:2] + np.sin(ang) * xi[:, :, 0] + np.cos(ang) * xi[:, :, 1]
    return y.min(axis=1) - rows[:, 3]


def contact_dims(key) -> tuple[int, int, int, str]:
    """``(n, m, object_size, tag)`` of a kernel key: ``n`` (today's, one gap per phalanx, object
    ``[c_x, c_y, R]``, names ``n{n}``) or a :class:`ContactLayout`."""
    if isinstance(key, ContactLayout):
        return key.n, key.m, key.object_size, key.tag
    from .contact import OBJECT_SIZE

    return key, key, OBJECT_SIZE, f"n{key}"


def key_gap_derivatives(q, d, obj, key, weights=None) -> dict[str, ca.SX]:
    """:func:`.contact.gap_derivatives` for ``n``, :func:`shaped_gap_derivatives` for a layout."""
    if isinstance(key, ContactLayout):
        return shaped_gap_derivatives(q, d, obj, key, weights)
    from .contact import gap_derivatives

    return gap_derivatives(q, d, obj, key, weights)


def pair_phalanx(key) -> np.ndarray:
    """Phalanx (0-based) of each gap of a kernel key (m,)."""
    return key.pair_phalanx if isinstance(key, ContactLayout) else np.arange(key)


def profile_reach(obj, key):
    """How far a profile vertex can lie from its inboard joint beyond the link [m] (symbolic; 0 for
    capsules): motion bounds add it to the chain length, as a point of link ``j`` at ``J_{j−1} + ζ``
    lies within ``Σ ℓ + |ζ|`` of an inboard joint."""
    if not isinstance(key, ContactLayout) or not any(key.profiles):
        return 0
    _c, _a, _r, _v, profiles = _unpack_object(obj, key)
    norms = [ca.norm_2(pv[:, b]) for p in profiles if p is not None for pv in [p[1]] for b in range(pv.shape[1])]
    return ca.mmax(ca.vertcat(*norms))


def profile_reach_rows(rows: np.ndarray, key) -> np.ndarray:
    """:func:`profile_reach` of object columns (N, ·) [m] (N,)."""
    rows = np.atleast_2d(rows)
    out = np.zeros(rows.shape[0])
    if not isinstance(key, ContactLayout):
        return out
    r = 4 + 2 * key.object_count
    for kj in key.profiles:
        if kj:
            v = rows[:, r + 1 : r + 1 + 2 * kj].reshape(-1, kj, 2)
            out = np.maximum(out, np.hypot(v[..., 0], v[..., 1]).max(axis=1))
            r += 1 + 2 * kj
    return out


@dataclass(frozen=True)
class ObjectPoses:
    """One shaped object at N poses, for a batch of solves (a force field moves it over a grid).

    ``shape`` gives the core and radius (its own pose is ignored); ``poses`` (N, 3) ``[x, y, θ]``
    [m, m, rad] in the palm frame."""

    shape: Shape
    poses: np.ndarray

    @classmethod
    def at(cls, shape: Shape, centers, angle: float | None = None) -> ObjectPoses:
        """``shape`` at each of ``centers`` (N, 2) [m], turned by ``angle`` (default: its own)."""
        c = np.atleast_2d(np.asarray(centers, float))
        a = np.full((c.shape[0], 1), shape.angle if angle is None else angle)
        return cls(shape, np.hstack([c, a]))


def encode_objects(objects, n: int, profiles_per_row) -> tuple[ContactLayout | int, np.ndarray]:
    """The kernels' key and object columns (N, ·) of a batch's objects.

    ``objects``: circle rows ``[c_x, c_y, R]`` (N, 3) or (3,) [m] (today's); a :class:`Shape`
    (every problem); a sequence of Shapes of one vertex count (one per problem); or
    :class:`ObjectPoses`.  ``profiles_per_row``: per problem its design's ``profiles`` (or None),
    a list of N (or of 1, for every problem).  A circle with capsules gives today's key ``n`` and
    rows ``[c_x, c_y, R]``, to the bit the values a caller would have written.
    """
    if isinstance(objects, Shape):
        objects = [objects]
    if isinstance(objects, ObjectPoses):
        shape, poses = objects.shape, np.atleast_2d(np.asarray(objects.poses, float))
    elif isinstance(objects, (list, tuple)) and objects and isinstance(objects[0], Shape):
        shape = objects[0]
        if any(o.count != shape.count for o in objects):
            raise ValueError("all objects of a batch must have the same number of core vertices")
        poses = np.array([o.pose for o in objects])
    else:
        rows = np.atleast_2d(np.asarray(objects, float))
        if rows.shape[1] != 3:
            raise ValueError("circle objects are rows [centre_x, centre_y, radius]; give other shapes as Shapes")
        if any(p is not None and any(x is not None for x in p) for p in profiles_per_row):
            shapes = [Shape(np.zeros((1, 2)), r[2], r[:2]) for r in rows]
            return encode_objects(shapes, n, profiles_per_row)
        return n, rows
    N = poses.shape[0]
    profs = list(profiles_per_row)
    if len(profs) == 1 and N > 1:
        profs = profs * N
    if len(profs) != N and N == 1:
        poses = np.repeat(poses, len(profs), axis=0)
        N = len(profs)
    key = layout_of(n, shape, profs[0])
    if not isinstance(key, ContactLayout):
        if isinstance(objects, (list, tuple)):
            radii = np.array([o.radius for o in objects])
            radii = np.repeat(radii, N // len(radii)) if len(radii) != N else radii
        else:
            radii = np.full(N, shape.radius)
        return n, np.column_stack([poses[:, 0], poses[:, 1], radii])
    if any(layout_of(n, shape, p) != key for p in profs):
        raise ValueError("all designs of a batch must have the same profile vertex counts")
    shapes = objects if isinstance(objects, (list, tuple)) and len(objects) == N else [shape] * N
    rows = np.empty((N, key.object_size))
    same = all(p is profs[0] for p in profs) and all(s is shape for s in shapes)
    if same:
        rows[:] = object_vector(shape, profs[0])
    else:
        for i in range(N):
            rows[i] = object_vector(shapes[i], profs[i])
    rows[:, 0:3] = poses
    return key, rows


def boundary(world: np.ndarray, radius: float, per_turn: int = 64) -> np.ndarray:
    """Points round the boundary of a core (k, 2) grown by ``radius`` [m] (K, 2), counter-clockwise:
    its edges pushed out by the radius, joined by arcs round the vertices (about ``per_turn`` points
    a full turn).  For drawing."""
    v = np.asarray(world, float)
    e1, e2 = (v[1] - v[0], v[2] - v[1]) if len(v) >= 3 else (None, None)
    if e1 is not None and e1[0] * e2[1] - e1[1] * e2[0] < 0:
        v = v[::-1]  # a reflected (cw finger's) profile
    if len(v) == 1:
        t = np.linspace(0, 2 * np.pi, per_turn + 1)
        return v[0] + radius * np.c_[np.cos(t), np.sin(t)]
    k = len(v)
    e = np.roll(v, -1, axis=0) - v
    ang = np.arctan2(-e[:, 0], e[:, 1])  # outward normal of edge i (i → i+1)
    out = []
    for i in range(k):
        a0, a1 = ang[i - 1], ang[i]
        a1 = a1 + 2 * np.pi * np.ceil((a0 - a1) / (2 * np.pi) + 1e-12) if a1 <= a0 else a1
        steps = max(1, int(np.ceil((a1 - a0) / (2 * np.pi) * per_turn))) if radius > 0 else 0
        t = np.linspace(a0, a1, steps + 1) if steps else np.array([a0])
        out.append(v[i] + radius * np.c_[np.cos(t), np.sin(t)])
    pts = np.vstack(out)
    return np.vstack([pts, pts[:1]])


def palm_height(obj: Shape) -> float:
    """Height of the object's centre when it rests on the palm ``y = 0`` at its angle [m]:
    ``r − min_i (R(θ) ξ_i)_y`` (design §4: one candidate per object vertex, always flat)."""
    return float(obj.radius - (obj.vertices @ np.array([math.sin(obj.angle), math.cos(obj.angle)])).min())
