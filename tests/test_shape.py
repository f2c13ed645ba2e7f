"""Rounded convex shapes: validation, the exact gap, candidate pairs and their closed-form derivatives."""

import math
from functools import cache

import casadi as ca
import numpy as np
import pytest
from conftest import DEG, MM, sri_design
from hypothesis import assume, given, settings
from hypothesis import strategies as st
from shapely.geometry import LineString, MultiPoint, Point, Polygon
from shapely.geometry.polygon import orient

from finger_opt.errors import ConfigError
from finger_opt.model.design import design_vector
from finger_opt.model.finger import finger_functions, mapped
from finger_opt.model.shape import (
    Shape,
    box,
    candidate_pairs,
    capsule,
    circle,
    core_overlap,
    gap,
    pair_gaps,
    phalanx_profile,
    rounded_polygon,
    validate_outline,
)
from finger_opt.model.shape_contact import PAIR_OUTPUTS, build_shape_contacts, shape_contacts


# ---- random shapes ------------------------------------------------------------------------------
@st.composite
def shapes(draw, kinds=("point", "segment", "polygon", "ngon"), count=None):
    """A random shape (SI), grown and placed: a point, a segment, the convex hull of 3–8 random
    points, or a convex ``count``-gon (3–8 vertices) inscribed in a random ellipse."""
    kind = draw(st.sampled_from(kinds))
    xy = st.floats(-0.03, 0.03, allow_nan=False)
    radius = draw(st.floats(0.0, 0.02) if kind == "polygon" else st.floats(1e-4, 0.02))
    center = [draw(st.floats(-0.05, 0.05)), draw(st.floats(-0.05, 0.05))]
    angle = draw(st.floats(-math.pi, math.pi))
    if kind == "point":
        verts = [[draw(xy), draw(xy)]]
    elif kind == "segment":
        verts = [[draw(xy), draw(xy)], [draw(xy), draw(xy)]]
        assume(math.dist(*verts) > 1e-3)
    elif kind == "ngon":
        k = count or draw(st.integers(3, 8))
        steps = np.array(draw(st.lists(st.floats(0.3, 1.0), min_size=k, max_size=k)))
        phi = draw(st.floats(0, 2 * math.pi)) + 2 * math.pi * np.cumsum(steps) / steps.sum()
        axes = [draw(st.floats(0.003, 0.03)), draw(st.floats(0.003, 0.03))]
        verts = np.column_stack([axes[0] * np.cos(phi), axes[1] * np.sin(phi)]) + [draw(xy), draw(xy)]
    else:
        pts = draw(st.lists(st.tuples(xy, xy), min_size=3, max_size=8))
        hull = MultiPoint(pts).convex_hull
        assume(isinstance(hull, Polygon) and hull.area > 1e-6)
        verts = [list(c) for c in orient(hull, 1.0).exterior.coords[:-1]]
    try:
        return Shape(np.array(verts), radius, center, angle)
    except ConfigError:  # a hull vertex turning by less than CONVEX_TOL
        assume(False)


def exact_gap(a: Shape, b: Shape) -> float:
    """Signed distance between two shapes, independently: the signed distance of the origin
    from the cores' Minkowski difference P − Q (shapely's hull and distances), less both radii."""
    va, vb = a.world_vertices(), b.world_vertices()
    diff = MultiPoint([tuple(p - q) for p in va for q in vb]).convex_hull
    origin = Point(0.0, 0.0)
    sd = (
        -diff.exterior.distance(origin)
        if isinstance(diff, Polygon) and diff.contains(origin)
        else diff.distance(origin)
    )
    return sd - a.radius - b.radius


def core_geometry(s: Shape):
    w = [tuple(v) for v in s.world_vertices()]
    return Point(w[0]) if len(w) == 1 else LineString(w) if len(w) == 2 else Polygon(w)


def evaluate(a: Shape, b: Shape) -> dict:
    fn = build_shape_contacts(a.count, b.count)["shape_contacts"]
    out = fn(a.vertices.T, a.radius, a.pose, b.vertices.T, b.radius, b.pose)
    return {k: np.asarray(v) for k, v in zip(PAIR_OUTPUTS, out)}


def at_poses(a: Shape, b: Shape, x: np.ndarray) -> dict:
    return evaluate(a.placed(x[0:2], x[2]), b.placed(x[3:5], x[5]))


# ---- the gap ------------------------------------------------------------------------------------
@settings(max_examples=300, deadline=None)
@given(a=shapes(), b=shapes())
def test_gap_equals_exact_signed_distance(a, b):
    """The gap is the shapes' signed distance: their distance apart, or minus their penetration
    depth; with disjoint cores it is the smallest candidate pair gap, and shapely's distance
    between the cores less the radii."""
    g = gap(a, b)
    assert g == pytest.approx(exact_gap(a, b), abs=1e-12)
    if core_overlap(a, b) == 0:
        assert pair_gaps(a, b).min() == g
        dist = core_geometry(a).distance(core_geometry(b))
        assert g == pytest.approx(dist - a.radius - b.radius, abs=1e-12)
    assert gap(b, a) == pytest.approx(g, abs=1e-15)


@settings(max_examples=100, deadline=None)
@given(a=shapes(), b=shapes())
def test_every_pair_is_a_disc_against_a_capsule(a, b):
    """Each candidate's symbolic gap equals the numpy pair gap; a negative one is a real overlap
    (never below the shapes' signed distance); the contact points are one gap apart along the
    unit normal, which points from B to A."""
    out = evaluate(a, b)
    np.testing.assert_allclose(out["gap"].ravel(), pair_gaps(a, b), rtol=0, atol=1e-15)
    assert out["gap"].min() >= gap(a, b) - 1e-15 or core_overlap(a, b) > 0
    # the normal is defined where the vertex is off the edge (as today: the centre off the link)
    off = out["gap"].ravel() + a.radius + b.radius > 1e-9
    n = out["normal"][:, off]
    np.testing.assert_allclose(np.hypot(*n), 1.0, atol=1e-14)
    np.testing.assert_allclose((out["point_a"] - out["point_b"])[:, off], n * out["gap"].ravel()[off], atol=1e-15)
    # Moving A along the normal of a pair opens that pair's gap at unit rate.
    np.testing.assert_allclose(out["dgap"][off, 0:2], n.T, atol=1e-14)
    np.testing.assert_allclose(out["dgap"][off, 3:5], -n.T, atol=1e-14)


def test_gap_by_hand():
    """A 60 × 40 mm box with 5 mm corners against circles beside a face and off a corner."""
    b = box([60 * MM, 40 * MM], 5 * MM, center=[0.0, 0.1], angle=0.0)
    face = circle(10 * MM, [0.0, 0.1 + 20 * MM + 3 * MM + 10 * MM])
    assert gap(b, face) == pytest.approx(3 * MM, abs=1e-15)
    # off the corner: the rounded corner's centre is at (25, 15) mm from the box centre
    corner = circle(10 * MM, [25 * MM + 20 * MM, 0.1 + 15 * MM + 20 * MM])
    assert gap(b, corner) == pytest.approx(math.hypot(20, 20) * MM - 15 * MM, abs=1e-15)
    # turned by 90°, the 60 mm side stands up
    up = b.placed(b.center, 90 * DEG)
    assert gap(up, face) == pytest.approx(3 * MM - 10 * MM, abs=1e-15)
    # a sharp box has its corner at the outer size
    sharp = box([60 * MM, 40 * MM], center=[0.0, 0.0])
    assert gap(sharp, circle(1 * MM, [32 * MM, 22 * MM])) == pytest.approx((math.sqrt(8) - 1) * MM, abs=1e-15)


def test_box_degenerates_to_circle_and_stadium():
    """``size_mm`` is the outer size: corners as round as the box is wide leave a segment, as
    round as both sides a point; the gaps are those of the equal circle and capsule."""
    other = rounded_polygon(np.array([[0, 0], [8, 1], [3, 6]]) * MM, 1 * MM, center=[30 * MM, 5 * MM], angle=0.4)
    round_box = box([20 * MM, 20 * MM], 10 * MM, center=[1 * MM, 2 * MM], angle=0.7)
    assert round_box.count == 1
    assert gap(round_box, other) == pytest.approx(gap(circle(10 * MM, [1 * MM, 2 * MM]), other), abs=1e-15)
    stadium = box([20 * MM, 50 * MM], 10 * MM, center=[1 * MM, 2 * MM], angle=0.7)
    assert stadium.count == 2
    cap = Shape(np.array([[0.0, -15 * MM], [0.0, 15 * MM]]), 10 * MM, [1 * MM, 2 * MM], 0.7)
    assert gap(stadium, other) == pytest.approx(gap(cap, other), abs=1e-15)


def test_candidate_pairs_counts():
    assert len(candidate_pairs(1, 1)) == 1  # circle–circle: centre to centre
    assert len(candidate_pairs(1, 2)) == 1  # circle–capsule: today's one gap
    assert len(candidate_pairs(2, 2)) == 4  # capsule–capsule (finger against finger)
    assert len(candidate_pairs(4, 2)) == 12  # box–capsule
    assert len(candidate_pairs(4, 4)) == 32


# ---- today's circle and capsule, exactly ----------------------------------------------------------
@settings(max_examples=60, deadline=None)
@given(
    q=st.lists(st.floats(-0.3, 1.8), min_size=3, max_size=3),
    c=st.tuples(st.floats(-0.08, 0.12), st.floats(0.0, 0.15)),
    R=st.floats(0.005, 0.05),
    flexion=st.sampled_from(["ccw", "cw"]),
)
def test_circle_against_capsule_is_todays_gap(q, c, R, flexion):
    """A circle (a point grown by R) against each phalanx's capsule (its link grown by ρ, placed
    at the inboard joint) gives today's capsule–circle gap, contact parameter, normal and contact
    point; the mirror-image finger's phalanx frame is a reflection, which the proper pose
    ``(J, π − θ)`` with the profile reflected across its axis (v → −v: the capsule is unchanged)
    reproduces.  The gap's chain rule through the phalanx pose gives today's gap Jacobian."""
    d = sri_design(flexion=flexion)
    dv, q = design_vector(d), np.array(q)
    fns = finger_functions(3)
    obj = np.array([c[0], c[1], R])
    today = [np.asarray(x) for x in fns.phalanx_gaps(q, dv, obj)]
    joints = np.asarray(fns.joint_positions(q, dv))
    theta = np.cumsum(q)
    ball = circle(R, c)
    # the phalanx pose as a symbolic function of q, for the chain rule
    qs = ca.SX.sym("q", 3)
    from finger_opt.model.phalanx import absolute_angles, joint_positions

    js = joint_positions(qs, ca.DM(dv), 3)
    pose_jac = []
    for i, th in enumerate(absolute_angles(qs)):
        angle = th if flexion == "ccw" else math.pi - th
        pose_jac.append(ca.Function("pj", [qs], [ca.jacobian(ca.vertcat(js[i], angle), qs)]))
    dgap_dq = np.asarray(fns.gap_jacobian(q, dv, obj))
    for i in range(3):
        angle = theta[i] if flexion == "ccw" else math.pi - theta[i]
        link = capsule(d.links[i], d.pad_radius).placed(joints[:, i], angle)
        out = evaluate(ball, link)
        assert out["gap"].shape == (1, 1)
        assume(out["gap"][0, 0] + R + d.pad_radius > 1e-6)  # centre off the link axis
        np.testing.assert_allclose(out["gap"][0, 0], today[0][i, 0], rtol=0, atol=1e-15)
        np.testing.assert_allclose(out["t"][0, 0], today[1][i, 0], rtol=0, atol=1e-12)
        np.testing.assert_allclose(out["normal"][:, 0], today[2][:, i], rtol=0, atol=1e-13)
        np.testing.assert_allclose(out["point_b"][:, 0], today[3][:, i], rtol=0, atol=1e-15)
        chain = out["dgap"][:, 3:6] @ np.asarray(pose_jac[i](q))
        np.testing.assert_allclose(chain.ravel(), dgap_dq[i], rtol=0, atol=1e-13)


def test_circle_against_capsule_is_bit_for_bit_on_the_ccw_finger():
    """On the ``ccw`` finger, where the pose angle is θ itself, the gap is today's to the bit."""
    d = sri_design()
    dv = design_vector(d)
    fns = finger_functions(3)
    rng = np.random.default_rng(1)
    for _ in range(50):
        q = rng.uniform(0, 1.5, 3)
        obj = np.array([rng.uniform(-0.05, 0.1), rng.uniform(0.02, 0.12), rng.uniform(0.01, 0.04)])
        today = np.asarray(fns.phalanx_gaps(q, dv, obj)[0]).ravel()
        joints, theta = np.asarray(fns.joint_positions(q, dv)), np.cumsum(q)
        for i in range(3):
            link = capsule(d.links[i], d.pad_radius).placed(joints[:, i], theta[i])
            assert evaluate(circle(obj[2], obj[:2]), link)["gap"][0, 0] == today[i]


# ---- derivatives ----------------------------------------------------------------------------------
def _flat(t: np.ndarray) -> np.ndarray:
    return (t > 0) & (t < 1)


def _state(out: dict) -> np.ndarray:
    """Which piece each pair is on: the flat of its edge, or which end."""
    t = out["t"].ravel()
    return np.where(_flat(t), 0.5, t)


@settings(max_examples=60, deadline=None)
@given(a=shapes(), b=shapes())
def test_pair_derivatives_match_central_differences(a, b):
    """``dgap``, ``dnormal``, ``dpoint_a``, ``dpoint_b`` and ``hess`` against central differences
    in the six pose coordinates, on every pair that stays on one piece (flat or end) and keeps
    its vertex at least 2 mm from its edge across the differences."""
    x0 = np.concatenate([a.pose, b.pose])
    base = at_poses(a, b, x0)
    h = 1e-6
    plus, minus = [], []
    for i in range(6):
        e = np.zeros(6)
        e[i] = h
        plus.append(at_poses(a, b, x0 + e))
        minus.append(at_poses(a, b, x0 - e))
    same = np.all([_state(o) == _state(base) for o in plus + minus], axis=0)
    far = base["gap"].ravel() + a.radius + b.radius > 2e-3
    keep = np.flatnonzero(same & far)
    assume(keep.size)

    def fd(key):
        return np.stack([(p[key] - m[key]) / (2 * h) for p, m in zip(plus, minus)], axis=-1)

    m = base["gap"].size
    np.testing.assert_allclose(fd("gap")[keep, 0], base["dgap"][keep], rtol=1e-6, atol=1e-8)
    for key, sub in (("normal", "dnormal"), ("point_a", "dpoint_a"), ("point_b", "dpoint_b")):
        num = fd(key)  # (2, m, 6)
        ana = base[sub].reshape(m, 2, 6).transpose(1, 0, 2)
        np.testing.assert_allclose(num[:, keep], ana[:, keep], rtol=1e-5, atol=1e-6)
    num_h = fd("dgap")  # (m, 6, 6): column j = d(dgap)/dx_j
    ana_h = base["hess"].reshape(m, 6, 6)
    np.testing.assert_allclose(num_h[keep], ana_h[keep], rtol=1e-5, atol=1e-5)
    np.testing.assert_allclose(ana_h, ana_h.transpose(0, 2, 1), atol=1e-15)


def _line_parameters(a: Shape, b: Shape) -> np.ndarray:
    """Each pair's unclipped parameter along its edge (NaN for a point against a point)."""
    va, vb = a.world_vertices(), b.world_vertices()
    out = []
    for pr in candidate_pairs(a.count, b.count):
        p, other = (va[pr.vertex], vb) if pr.owner == "a" else (vb[pr.vertex], va)
        s, e = other[pr.edge[0]], other[pr.edge[1]]
        out.append(np.nan if pr.edge[0] == pr.edge[1] else (p - s) @ (e - s) / ((e - s) @ (e - s)))
    return np.array(out)


@cache
def _automatic_and_closed(ka: int, kb: int) -> ca.Function:
    """CasADi's automatic derivatives of the pair gaps, normals and points, then the closed forms."""
    va, vb = ca.SX.sym("va", 2, ka), ca.SX.sym("vb", 2, kb)
    ra, rb, pa, pb = ca.SX.sym("ra"), ca.SX.sym("rb"), ca.SX.sym("pa", 3), ca.SX.sym("pb", 3)
    x = ca.vertcat(pa, pb)
    sc = shape_contacts(va, ra, pa, vb, rb, pb)
    m = sc["gap"].numel()
    auto = [
        ca.jacobian(sc["gap"], x),
        ca.vertcat(*[ca.hessian(sc["gap"][c], x)[0] for c in range(m)]),
        ca.jacobian(ca.vec(sc["normal"]), x),
        ca.jacobian(ca.vec(sc["point_a"]), x),
        ca.jacobian(ca.vec(sc["point_b"]), x),
    ]
    closed = [sc["dgap"], sc["hess"], sc["dnormal"], sc["dpoint_a"], sc["dpoint_b"]]
    return ca.Function("f", [va, ra, pa, vb, rb, pb], auto + closed)


@pytest.mark.parametrize("ka, kb", [(1, 1), (1, 2), (2, 2), (4, 2), (3, 5)])
@settings(max_examples=25, deadline=None)
@given(data=st.data())
def test_closed_form_derivatives_equal_automatic_differentiation(ka, kb, data):
    """The closed-form gap gradient, Hessian and normal and contact-point Jacobians equal
    CasADi's automatic derivatives of the pair gaps, normals and points — the curvature and the
    normal's turn wherever a pair is on one piece, the gradient also where it passes from the
    flat of an edge to its end (the gap is C¹ there)."""
    kinds = {1: ("point",), 2: ("segment",)}
    a = data.draw(shapes(kinds.get(ka, ("ngon",)), ka))
    b = data.draw(shapes(kinds.get(kb, ("ngon",)), kb))
    assert a.count == ka and b.count == kb
    res = [
        np.asarray(r)
        for r in _automatic_and_closed(ka, kb)(a.vertices.T, a.radius, a.pose, b.vertices.T, b.radius, b.pose)
    ]
    m = len(candidate_pairs(ka, kb))
    # (1/distance amplifies rounding in both: compare pairs with the vertex 0.1 mm off its edge)
    far = pair_gaps(a, b) + a.radius + b.radius > 1e-4
    t = _line_parameters(a, b)
    one_piece = far & ~np.isclose(t, 0, rtol=0, atol=1e-9) & ~np.isclose(t, 1, rtol=0, atol=1e-9)
    for k, (au, cl) in enumerate(zip(res[:5], res[5:])):
        rows = np.repeat(far if k == 0 else one_piece, cl.shape[0] // m)
        np.testing.assert_allclose(cl[rows], au[rows], rtol=1e-9, atol=1e-10)


def test_map_equals_loop():
    """``shape_contacts`` mapped over a batch of poses equals a loop over the points."""
    fn = build_shape_contacts(4, 2)["shape_contacts"]
    a = box([60 * MM, 40 * MM], 3 * MM)
    b = capsule(40 * MM, 8 * MM)
    rng = np.random.default_rng(2)
    N = 23
    pa = np.vstack([rng.uniform(-0.05, 0.05, (2, N)), rng.uniform(-3, 3, N)])
    pb = np.vstack([rng.uniform(-0.05, 0.05, (2, N)), rng.uniform(-3, 3, N)])
    batch = mapped(fn, N)(
        np.tile(a.vertices.T, (1, N)), np.full(N, a.radius), pa, np.tile(b.vertices.T, (1, N)), np.full(N, b.radius), pb
    )
    for k in range(N):
        one = fn(a.vertices.T, a.radius, pa[:, k], b.vertices.T, b.radius, pb[:, k])
        for bt, o in zip(batch, one):
            bt, o = np.asarray(bt), np.asarray(o)
            cols = o.shape[1]
            np.testing.assert_array_equal(bt[:, k * cols : (k + 1) * cols], o)


def test_functions_are_named():
    fns = build_shape_contacts(4, 2)
    f = fns["shape_contacts"]
    assert f.name() == "shape_contacts"
    assert f.name_in() == ["vertices_a", "radius_a", "pose_a", "vertices_b", "radius_b", "pose_b"]
    assert f.name_out() == list(PAIR_OUTPUTS)
    assert fns["vertex_edge"].name_in()[0] == "vertex"


# ---- validation -----------------------------------------------------------------------------------
SQUARE = [[0, 0], [1, 0], [1, 1], [0, 1]]


@pytest.mark.parametrize(
    "build, expected",
    [
        (
            lambda: rounded_polygon(SQUARE[::-1]),
            "object.vertices_mm: runs clockwise: list the vertices counter-clockwise",
        ),
        (
            lambda: rounded_polygon([[0, 0], [2, 0], [1, 0.5], [2, 2], [0, 2]]),
            "object.vertices_mm[2]: turns clockwise: the outline must be convex, its vertices counter-clockwise",
        ),
        (
            lambda: rounded_polygon([[0, 0], [1, 0], [2, 0], [1, 1]]),
            "object.vertices_mm[1]: lies on the line through its neighbours",
        ),
        (lambda: rounded_polygon([[0, 0], [1, 0], [1, 1], [1, 0]]), "object.vertices_mm[3]: repeats vertices_mm[1]"),
        (
            lambda: rounded_polygon([[math.cos(4 * math.pi * i / 5), math.sin(4 * math.pi * i / 5)] for i in range(5)]),
            "object.vertices_mm: winds round 2 times: a convex outline winds round once",
        ),
        (lambda: rounded_polygon(SQUARE, -1.0), "object.corner_radius_mm: must be >= 0"),
        (lambda: rounded_polygon(SQUARE, math.nan), "object.corner_radius_mm: must be a finite number"),
        (lambda: rounded_polygon([[0, 0], [1, math.inf], [0, 1]]), "object.vertices_mm[1]: must be two finite numbers"),
        (lambda: rounded_polygon([[0, 0], [1, 0, 0], [0, 1]]), "object.vertices_mm[1]: must be a vertex [x, y]"),
        (lambda: rounded_polygon([]), "object.vertices_mm: must list at least 1 vertex"),
        (
            lambda: rounded_polygon([[0, 0], [1, 0]]),
            "object.corner_radius_mm: must be > 0 for an outline of 2 vertices (a point or a segment has no area)",
        ),
        (lambda: circle(0.0), "object.radius_mm: must be > 0 for an outline of 1 vertex"),
        (lambda: box([0.06, 0.0]), "object.size_mm[1]: must be > 0"),
        (lambda: box([0.06, 0.04, 0.01]), "object.size_mm: must be [width, height]"),
        (
            lambda: box([0.06, 0.04], 0.021),
            "object.corner_radius_mm: must be <= half of object.size_mm[1] (the corners are rounded inside",
        ),
        (lambda: box([0.06, 0.04], -0.001), "object.corner_radius_mm: must be >= 0"),
        (
            lambda: phalanx_profile([[0, 0], [0.04, 0], [0.04, -0.01]], 0.002, path="finger.profiles[1]"),
            "finger.profiles[1].vertices_mm: runs clockwise",
        ),
        (
            lambda: phalanx_profile(SQUARE, -0.002, path="hand.fingers[0].profiles[2]"),
            "hand.fingers[0].profiles[2].radius_mm: must be >= 0",
        ),
        (
            lambda: phalanx_profile(SQUARE, 0.0, path="finger.profiles[0]"),
            "finger.profiles[0].radius_mm: must be > 0 (a phalanx's profile is grown by its pad radius",
        ),
        (lambda: capsule(0.0, 0.01), "finger.links_mm: must be > 0"),
    ],
)
def test_invalid_shapes_name_the_key(build, expected):
    with pytest.raises(ConfigError) as err:
        build()
    assert str(err.value).startswith(expected)
    assert "\n" not in str(err.value)


def test_valid_shapes():
    """A sharp box has four corners at its outer size; degenerate outlines are allowed where grown."""
    sharp = box([60 * MM, 40 * MM])
    np.testing.assert_allclose(np.abs(sharp.vertices), [[30 * MM, 20 * MM]] * 4)
    assert rounded_polygon([[0.0, 0.0]], 0.01).count == 1
    assert validate_outline(np.array(SQUARE, float) * 1e-3, 0.0).shape == (4, 2)
    tri = rounded_polygon(np.array([[0, 0], [30, 0], [0, 20]]) * MM, 2 * MM, center=[0, 0.05], angle=0.5)
    assert tri.radius == 2 * MM and tri.count == 3
