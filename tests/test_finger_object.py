"""Finger–object pairs in joint space: the closed-form gap derivatives of shaped objects and
profiled phalanges against CasADi's automatic derivatives of the pose-level pairs."""

import math
from functools import cache

import casadi as ca
import numpy as np
from conftest import DEG, MM, sri_design
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from finger_opt.model.design import design_size, design_vector
from finger_opt.model.finger_object import (
    ContactLayout,
    layout_of,
    object_vector,
    shaped_gap_derivatives,
    shaped_geometry,
)
from finger_opt.model.phalanx import absolute_angles, joint_positions
from finger_opt.model.shape import Shape, box, capsule, circle, pair_gaps, phalanx_profile, rounded_polygon
from finger_opt.model.shape_contact import shape_contacts

PENTAGON = [[-12, -6], [10, -9], [16, 3], [2, 13], [-11, 7]]
PAD = [[0, -4], [30, -4], [30, 6], [0, 6]]  # a flat pad, 4 mm behind and 6 mm in front of the link


def _object(kind: str, angle: float, center) -> Shape:
    if kind == "box":
        return box([40 * MM, 30 * MM], 0.0, center, angle)
    if kind == "rounded box":
        return box([40 * MM, 30 * MM], 5 * MM, center, angle)
    if kind == "polygon":
        return rounded_polygon(np.array(PENTAGON) * MM, 2 * MM, center, angle)
    return circle(20 * MM, center)


@cache
def _functions(layout: ContactLayout):
    """Closed forms and the reference (pose-level pairs composed with the phalanx poses, AD)."""
    n = layout.n
    q = ca.SX.sym("q", n)
    d = ca.SX.sym("d", design_size(n))
    obj = ca.SX.sym("obj", layout.object_size)
    w = ca.SX.sym("w", layout.m)
    cf = shaped_gap_derivatives(q, d, obj, layout, w)
    closed = ca.Function("closed", [q, d, obj, w], [cf["gap"], cf["t"], cf["dgap"], cf["hess"]])
    geo = shaped_geometry(q, d, obj, layout)
    geometry = ca.Function("geo", [q, d, obj], [geo["normal"], geo["point"], geo["point_object"]])
    return closed, geometry


def _reference(design, shape: Shape, profiles, q0: np.ndarray, layout: ContactLayout):
    """Gap, Jacobian and weighted-Hessian operands of every pair by automatic differentiation of
    :func:`shape_contacts` (object A, phalanx B) through each phalanx's proper pose: ``(J_{j−1}, θ)``
    on a ccw finger, ``(J_{j−1}, π − θ)`` with the profile reflected (v → −v, order reversed) on a cw
    one (design §0)."""
    n = design.n
    dv = ca.DM(design_vector(design))
    q = ca.SX.sym("q", n)
    joints = joint_positions(q, dv, n)
    ov = ca.DM(shape.vertices.T)
    pose_a = ca.DM(shape.pose)
    mirror = design.mirror < 0
    gaps, t_ref = [], []
    index = {}
    for j, th in enumerate(absolute_angles(q)):
        prof = profiles[j] if profiles else None
        core = np.array([[0.0, 0.0], [design.links[j], 0.0]]) if prof is None else prof.vertices.copy()
        r_b = design.pad_radius if prof is None else prof.radius
        k = len(core)
        order = np.arange(k)
        if mirror and prof is not None:  # reflect across the axis, keep counter-clockwise
            core = core[::-1] * [1, -1]
            order = order[::-1]
        pose_b = ca.vertcat(joints[j], th if not mirror else math.pi - th)
        sc = shape_contacts(ov, shape.radius, pose_a, ca.DM(core.T), r_b, pose_b)
        from finger_opt.model.shape import candidate_pairs

        for c, pr in enumerate(candidate_pairs(shape.count, k)):
            if pr.owner == "a":  # object vertex against a phalanx edge (its ends in our order)
                key = (j, "object", pr.vertex, frozenset(int(order[e]) for e in pr.edge))
            else:
                key = (j, "finger", int(order[pr.vertex]), frozenset(pr.edge))
            index[key] = (len(gaps), c)
            gaps.append(sc["gap"][c])
            t_ref.append(sc["t"][c])
    g = ca.vertcat(*gaps)
    fn = ca.Function("ref", [q], [g, ca.jacobian(g, q)])
    g0, J0 = (np.asarray(x) for x in fn(q0))
    rows = []
    for pr in layout.pairs:
        i, _ = index[(pr.phalanx, pr.kind, pr.vertex, frozenset(pr.edge))]
        rows.append(i)
    hess = [ca.Function("h", [q], [ca.hessian(g[i], q)[0]]) for i in rows]
    return g0.ravel()[rows], J0[rows], np.stack([np.asarray(h(q0)) for h in hess])


@settings(max_examples=40, deadline=None)
@given(
    flexion=st.sampled_from(["ccw", "cw"]),
    kind=st.sampled_from(["box", "rounded box", "polygon", "circle"]),
    profiled=st.sampled_from([(), (2,), (0, 2), (1, 2)]),
    q=st.lists(st.floats(-0.3, 1.6), min_size=3, max_size=3),
    angle=st.floats(-math.pi, math.pi),
    cx=st.floats(-0.06, 0.12),
    cy=st.floats(0.0, 0.12),
)
def test_shaped_gap_derivatives_match_automatic_differentiation(flexion, kind, profiled, q, angle, cx, cy):
    """Gaps, Jacobians and weighted Hessians of every pair equal CasADi's automatic derivatives of
    the pose-level pairs composed with the phalanx poses: ccw and cw fingers, boxes (sharp,
    rounded), a pentagon, a circle, capsules and flat-pad profiles (a rectangle core, or a
    pentagon on the proximal phalanx)."""
    design = sri_design(flexion=flexion)
    if flexion == "cw":
        cx = -cx
    shape = _object(kind, angle, [cx, cy])
    profiles = [None] * 3
    for j in profiled:
        core = np.array(PAD) * MM if j != 1 else np.array(PENTAGON) * MM * 0.6 + [20 * MM, 0]
        profiles[j] = phalanx_profile(core, 3 * MM, path=f"finger.profiles[{j}]")
    layout = layout_of(3, shape, profiles)
    assume(isinstance(layout, ContactLayout))
    closed, _ = _functions(layout)
    q0 = np.array(q)
    dv = design_vector(design)
    ov = object_vector(shape, profiles)
    w = np.random.default_rng(7).uniform(-2, 2, layout.m)
    g, t, J, H = (np.asarray(x) for x in closed(q0, dv, ov, w))
    g_ref, J_ref, H_ref = _reference(design, shape, profiles, q0, layout)
    # the closest point must sit clear of an edge end for the curvature to be one-sided smooth
    assume(np.all((np.abs(t) < 1e-9) | (np.abs(t - 1) < 1e-9) | ((t > 1e-7) & (t < 1 - 1e-7))))
    assume(np.all(g_ref + shape.radius + 3 * MM > 1e-5))  # vertex off the edge
    np.testing.assert_allclose(g.ravel(), g_ref, rtol=0, atol=1e-14)
    np.testing.assert_allclose(J, J_ref, rtol=0, atol=1e-12)
    np.testing.assert_allclose(H, np.einsum("c,cij->ij", w, H_ref), rtol=0, atol=1e-10)


def test_layout_of_a_box_against_capsules_has_28_pairs_and_circles_keep_todays_kernels():
    """A 3-phalanx capsule finger against a box: 4·3 object vertices against links and 4·4 joints
    against the box's edges; the joints are listed once.  A circle with capsules is today's key."""
    lay = layout_of(3, box([0.04, 0.04]))
    assert lay.m == 28
    joints = {lay.vertex_ids(c)[0] for c, p in enumerate(lay.pairs) if p.kind == "finger"}
    assert joints == {("J", 0), ("J", 1), ("J", 2), ("J", 3)}
    assert layout_of(3, circle(0.02)) == 3
    pad = phalanx_profile(np.array(PAD) * MM, 3 * MM, path="p")
    assert layout_of(3, circle(0.02), [None, None, pad]).m == 2 + 4  # the point against each edge


def test_pair_gaps_equal_the_shapes_pair_gaps():
    """Each pair's gap is one of :func:`pair_gaps` of the object and the placed phalanx, and each
    phalanx's smallest pair gap is the shapes' gap (ccw finger, a turned box)."""
    design = sri_design()
    shape = box([40 * MM, 30 * MM], 0.0, [60 * MM, 70 * MM], 20 * DEG)
    lay = layout_of(3, shape)
    closed, geometry = _functions(lay)
    q = np.array([0.3, 0.6, 0.4])
    g = np.asarray(closed(q, design_vector(design), object_vector(shape), np.zeros(lay.m))[0]).ravel()
    joints = np.asarray(joint_positions(ca.DM(q), ca.DM(design_vector(design)), 3)[0]).ravel()
    js = [np.asarray(x).ravel() for x in joint_positions(ca.DM(q), ca.DM(design_vector(design)), 3)]
    del joints
    theta = np.cumsum(q)
    for j in range(3):
        link = capsule(design.links[j], design.pad_radius).placed(js[j], theta[j])
        ref = pair_gaps(shape, link)
        mine = g[lay.pair_phalanx == j]
        for x in mine:
            assert np.min(np.abs(ref - x)) <= 1e-15
        assert abs(mine.min() - ref.min()) <= 1e-15
    normal, point, point_o = (np.asarray(x) for x in geometry(q, design_vector(design), object_vector(shape)))
    # the two surface points are one gap apart along the normal
    np.testing.assert_allclose(point_o - point, normal * g, rtol=0, atol=1e-15)
