"""Equilibria on shaped objects: the circle dispatch pinned to the bit, boxes and polygons solved
and proved (design §2–3)."""

from pathlib import Path

import numpy as np
from conftest import design_strategy, random_design, sri_design
from hypothesis import given, settings
from hypothesis import strategies as st

from finger_opt.analyses.field import force_field
from finger_opt.model.design import design_vector
from finger_opt.model.finger import finger_functions
from finger_opt.model.finger_object import ObjectPoses, encode_objects
from finger_opt.model.hand import Hand
from finger_opt.model.shape import Shape, box, capsule, circle, gap, phalanx_profile, rounded_polygon
from finger_opt.statics.equilibrium import SolverOptions, solve_equilibria, solve_equilibrium
from finger_opt.statics.residual import statics_function

PIN = Path(__file__).parent / "data" / "table3_field_circle.npz"


def _table3_field(obj):
    xs, ys = np.linspace(-0.02, 0.10, 15), np.linspace(0.005, 0.12, 15)
    return force_field(Hand((sri_design(),), (np.full(3, np.nan),)), xs, ys, obj, 10.0, progress=False)


def test_table3_circle_field_is_bit_for_bit_the_one_before_shapes():
    """A 15×15 field of the Table 3 finger on a 20 mm circle equals, with ``np.array_equal``, the
    arrays the solver gave before the shaped kernels (written by main at 4b345b4): the circle with
    capsules dispatches to today's kernels, and none of the generalised code changed a bit."""
    ref = np.load(PIN)
    ff = _table3_field(0.02)
    b = ff.forces.batches[0]
    for name, mine in [
        ("q", b.q),
        ("lam", b.lam),
        ("force", ff.forces.force),
        ("converged", b.converged),
        ("residual", b.residual),
        ("hold", b.hold),
        ("palm_force", ff.palm.force),
    ]:
        assert np.array_equal(mine, ref[name], equal_nan=True), name


def test_a_circle_given_as_a_shape_is_todays_circle():
    """The object given as a ``Shape`` (a circle) solves exactly as the row ``[cx, cy, R]``."""
    d = sri_design()
    pts = np.array([[0.05, 0.06], [0.07, 0.03], [0.02, 0.09]])
    rows = solve_equilibria(d, np.c_[pts, np.full(3, 0.02)], 10.0)
    shapes = solve_equilibria(d, [circle(0.02, p) for p in pts], 10.0)
    assert shapes.pairs is None
    for name in ("q", "lam", "force_on_object", "residual"):
        assert np.array_equal(getattr(rows, name), getattr(shapes, name), equal_nan=True)


# ---- equilibria on boxes and polygons, checked independently ------------------------------------
PENTAGON = np.array([[-12, -6], [10, -9], [16, 3], [2, 13], [-11, 7]]) * 1e-3


def independent_residual(eq, design) -> float:
    """max |eq. 25| [N·m] of an answer from its own contacts (points in the phalanx frames, normal
    forces), its stop and brake torques and the tension, by :func:`statics_function` with as many
    contacts per phalanx as the answer has: nothing the solver computed on the way is reused."""
    n = design.n
    per = max([sum(c.phalanx == j + 1 for c in eq.contacts) for j in range(n)] + [1])
    u, v, phi, f = np.zeros(per * n), np.zeros(per * n), np.zeros(per * n), np.zeros(2 * per * n)
    seen = [0] * n
    for c in eq.contacts:
        j = c.phalanx - 1
        s = seen[j] * n + j
        seen[j] += 1
        u[s], v[s], phi[s], f[2 * s] = c.u, c.v, c.phi, c.normal_force
    fn = statics_function(n, per) if per > 1 else statics_function(n)
    r = fn(eq.q, design_vector(design), u, v, phi, f, eq.tendon, eq.brake_torque, eq.joint_limit_torque)
    return float(np.max(np.abs(np.asarray(r))))


def exact_gaps(eq, design, obj) -> np.ndarray:
    """Each phalanx's exact gap to the object (n,) [m]: its capsule placed by the kinematics,
    :func:`~finger_opt.model.shape.gap` (which also sees overlapping cores)."""
    joints = np.asarray(finger_functions(design.n).joint_positions(eq.q, design_vector(design)))
    theta = np.cumsum(eq.q)
    out = []
    profiles = design.profiles or (None,) * design.n
    for j in range(design.n):
        angle = theta[j] if design.mirror > 0 else np.pi - theta[j]
        if profiles[j] is None:
            body = capsule(design.links[j], design.pad_radius)
        else:  # a cw finger's phalanx frame is a reflection: the profile reflected, kept ccw
            v = profiles[j].vertices if design.mirror > 0 else profiles[j].vertices[::-1] * [1, -1]
            body = Shape(v, profiles[j].radius)
        out.append(gap(obj, body.placed(joints[:, j], angle)))
    return np.array(out)


def check_answer(eq, design, obj, opt=None) -> None:
    """A converged answer is a proved equilibrium, checked here without the solver's own numbers;
    a failed one carries its reason and no posture."""
    opt = opt or SolverOptions()
    if not eq.converged:
        assert eq.reason and np.isnan(eq.q).all()
        return
    assert independent_residual(eq, design) <= eq.residual_tol
    assert exact_gaps(eq, design, obj).min() >= -opt.penetration_tol
    assert all(c.normal_force >= -opt.force_tol for c in eq.contacts)
    assert np.all(eq.q >= design.lower - 1e-12) and np.all(eq.q <= design.upper + 1e-12)
    assert eq.min_reduced_eig >= -opt.hessian_tol


@settings(max_examples=25, deadline=None)
@given(
    p=design_strategy(n=st.just(3), cx=st.floats(-40, 110), cy=st.floats(10, 130)),
    kind=st.sampled_from(["box", "rounded box", "pentagon"]),
    w=st.floats(15, 70),
    h=st.floats(15, 70),
    angle=st.floats(-np.pi, np.pi),
    flexion=st.sampled_from(["ccw", "cw"]),
)
def test_equilibria_on_boxes_and_polygons_are_proved(p, kind, w, h, angle, flexion):
    """Random designs, boxes (sharp and rounded), a pentagon, poses and tensions, ccw and cw: every
    converged answer passes the proof as checked independently (eq. 25 from its own contacts below
    the tolerance, the exact gap of every phalanx, forces ≥ 0, joints inside their limits, a local
    minimum); every other one is reported with its reason and no posture."""
    d, obj_row = random_design(p)
    if flexion == "cw":
        d = d.mirrored()
    c = [obj_row[0] * d.mirror, obj_row[1]]
    if kind == "pentagon":
        obj = rounded_polygon(PENTAGON * w / 25, 2e-3, c, angle)
    else:
        obj = box([w * 1e-3, h * 1e-3], 0.0 if kind == "box" else min(w, h) * 2e-4, c, angle)
    eq = solve_equilibrium(d, obj, None, p["f"])
    check_answer(eq, d, obj)


def _box_field():
    """A batch of the Table 3 finger closing on a sharp 60 × 60 mm box turned 30° (25 N), 12 × 12
    positions."""
    d = sri_design()
    obj = box([0.06, 0.06], 0.0, angle=np.radians(30))
    b = solve_equilibria(d, ObjectPoses.at(obj, CENTERS), 25.0)
    return d, obj, b


_X, _Y = np.meshgrid(np.linspace(0.01, 0.12, 12), np.linspace(0.03, 0.14, 12))
CENTERS = np.c_[_X.ravel(), _Y.ravel()]


def test_box_batch_has_corner_contacts_flat_pads_and_stops_all_proved():
    """On a box the answers include a box corner on a phalanx, a flat pad on a face (two active pairs
    on one phalanx, each end of the pad on the same face) and joints at their stops; every answer
    passes the independent checks, and the per-phalanx arrays are the phalanx's strongest pair."""
    d, obj, b = _box_field()
    corner = flat = stop = 0
    for k in np.flatnonzero(b.valid):
        eq = b.point_result(k)
        check_answer(eq, d, obj.placed(CENTERS[k], obj.angle))
        if not eq.converged:
            continue
        pairs = [c.pair for c in eq.contacts if c.normal_force > 1e-6]
        corner += any(pr.kind == "object" for pr in pairs)
        flat += bool(flat_pads(eq))
        stop += any(a is not None for a in eq.at_limit) and bool(eq.contacts)
        strongest = max((c for c in eq.contacts), key=lambda c: c.normal_force, default=None)
        if strongest is not None:
            j = strongest.phalanx - 1
            assert b.lam[k, j] == max(c.normal_force for c in eq.contacts if c.phalanx == j + 1)
    assert b.converged.sum() >= 0.95 * b.valid.sum()
    assert corner and flat and stop, (corner, flat, stop)


def flat_pads(eq) -> list:
    """The capsule pads of an answer lying flat on a face: pairs of active contacts at the two joints of
    one link (``J_i``, ``J_{i+1}``; a joint's pair is listed on its inboard link) against one object edge."""
    at = {}
    for c in eq.contacts:
        if c.pair.kind == "finger" and c.normal_force > 1e-6:
            at[(c.pair.phalanx + c.pair.vertex, c.pair.edge)] = c
    return [(c, at[(i + 1, e)]) for (i, e), c in at.items() if (i + 1, e) in at]


def test_a_flat_pad_pressed_on_a_face_has_two_parallel_forces():
    """A pad flat on a box face carries two contacts, one at each end of the pad (its two joints'
    pairs against the same face): their normals are the face's, and with them eq. 25 holds."""
    d, obj, b = _box_field()
    found = 0
    for k in np.flatnonzero(b.converged):
        eq = b.point_result(k)
        for c0, c1 in flat_pads(eq):
            found += 1
            np.testing.assert_allclose(c0.normal, c1.normal, atol=1e-12)
            assert independent_residual(eq, d) <= eq.residual_tol
            # each alone would leave eq. 25 unbalanced: both forces carry load
            assert min(c0.normal_force, c1.normal_force) > 1e-6
    assert found


def test_a_non_convergence_is_reported_never_returned():
    """A solve starved of iterations does not converge: it says why and returns no posture."""
    d = sri_design()
    opt = SolverOptions(max_newton=1, polish_calls=1, max_polish=1, kappa_rounds=0, path_refinements=0)
    b = solve_equilibria(d, ObjectPoses.at(box([0.04, 0.04]), [[0.06, 0.07], [0.05, 0.06]]), 25.0, options=opt)
    assert not b.converged.any() and b.valid.all()
    for k in range(2):
        eq = b.point_result(k)
        assert eq.reason and np.isnan(eq.q).all() and not eq.contacts


def test_scene_equilibria_and_the_hands_moment_on_a_box():
    """The public path for a Scene with a box: each finger's answer against the box; the field's
    moment on the box is ``Σ (p − c) × λ n`` of the answers' contacts, and 0 on a circle."""
    from finger_opt.analyses.equilibrium import scene_equilibria
    from finger_opt.analyses.field import hand_forces
    from finger_opt.model.scene import Scene

    d = sri_design()
    hand = Hand((d, d.mirrored()), (np.full(3, np.nan), np.full(3, np.nan)))
    obj = box([0.05, 0.04], 0.002, [0.004, 0.07], np.radians(15))
    eqs = scene_equilibria(Scene(hand, obj, 25.0))
    assert len(eqs) == 2 and all(e.converged for e in eqs)
    hf = hand_forces(hand, [obj.center], obj, 25.0)

    def moment(c):
        (ax, ay), (fx, fy) = c.point - obj.center, c.force_on_object
        return ax * fy - ay * fx

    expect = sum(moment(c) for e in eqs for c in e.contacts)
    assert abs(expect) > 1e-4
    np.testing.assert_allclose(hf.moment[0], expect, rtol=1e-12, atol=1e-15)
    for e, b in zip(eqs, hf.batches):
        np.testing.assert_array_equal(e.q, b.q[0])
    assert hand_forces(hand, [obj.center], circle(0.02), 25.0).moment[0] == 0.0


def test_merged_pairs_are_one_contact_and_would_make_the_kkt_matrix_singular():
    """A fingertip end cap on a sharp box corner is one contact met by several pairs (the corner
    against the distal link's end, the tip's joint against both faces at the corner): their
    gradients coincide, so held together they make the KKT matrix singular.  The polish keeps one,
    with the force of all (``merged``)."""
    from finger_opt.statics.evaluator import Evaluator

    d = sri_design()
    b = solve_equilibria(d, ObjectPoses.at(box([0.04, 0.04]), CENTERS), 25.0)
    lay = b.pairs.layout
    found = 0
    for k in np.flatnonzero(b.converged):
        eq = b.point_result(k)
        tips = [c for c in eq.contacts if c.region in ("outboard end",) and c.pair.kind == "object"]
        if not tips or tips[0].normal_force < 1e-3:
            continue
        c0 = [i for i, p in enumerate(lay.pairs) if p == tips[0].pair][0]
        key = lay.merge_key(c0, float(b.pairs.t[k, c0]))
        same = [c for c in range(lay.m) if lay.merge_key(c, float(b.pairs.t[k, c])) == key]
        if len(same) < 2:
            continue
        found += 1
        row = encode_objects(ObjectPoses.at(box([0.04, 0.04]), CENTERS[k : k + 1]), 3, [None])[1]
        ev = Evaluator(lay, design_vector(d)[:, None], row.T.copy(), np.array([25.0]), SolverOptions())
        _, gaps, dgap, _, _ = ev.kkt(eq.q[None], np.zeros((1, lay.m)))
        np.testing.assert_allclose(gaps[0, same], 0.0, atol=1e-12)
        A = dgap[0, same]
        assert np.linalg.matrix_rank(A, tol=1e-9) == 1  # held together: rank-deficient KKT rows
        assert not b.pairs.active[k, [c for c in same if c != c0]].any()
    assert found


def test_a_flat_distal_pad_profile_on_boxes_and_circles():
    """A profiled distal phalanx (a flat pad: a rectangle core grown by 8 mm) on ccw and cw fingers
    against boxes and a circle: every answer passes the independent checks (the exact gap of the
    profile itself), and some touch with the profile."""
    pad = phalanx_profile(np.array([[0, -2], [28, -2], [28, 2], [0, 2]]) * 1e-3, 8e-3, path="finger.profiles[2]")
    touched = 0
    for flexion in ("ccw", "cw"):
        d = sri_design(flexion=flexion, profiles=(None, None, pad))
        s = d.mirror
        for obj in (
            box([0.04, 0.04], 0.0, [s * 0.005, 0.09], 0.35),
            box([0.06, 0.03], 0.003, [s * 0.06, 0.10], -0.2),
            circle(0.02, [s * 0.0, 0.09]),
        ):
            for tendon in (5.0, 25.0):
                eq = solve_equilibrium(d, obj, None, tendon)
                check_answer(eq, d, obj)
                touched += any(c.region.startswith("profile") for c in eq.contacts)
    assert touched
