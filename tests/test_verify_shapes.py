"""MuJoCo agreement on boxes, polygons and phalanx profiles (issue 19, design §5).

finger-opt's answer on a shaped object is the equilibrium solver's on the vertex–edge pairs; the
independent IPOPT reference of :mod:`finger_opt.verify.reference` (the potential's minimum subject to
every vertex–edge pair gap ≥ 0) cross-checks it and diagnoses MuJoCo's other branches.  Each named
case below is what its name says (the test checks the reference's active pairs and the stops), the
solver gives the reference's answer, and the settled export agrees with it within 0.1° and 2 % of
the force; property tests draw random designs, boxes, polygons and poses.  MuJoCo is part of the
test extra.
"""

from __future__ import annotations

import json

import numpy as np
import pytest
from conftest import ROOT
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st
from test_verify import STOPS, _case, designs, drawn_design

from finger_opt.cli import main
from finger_opt.config.problem import load_problem
from finger_opt.model.design import FingerDesign, design_vector
from finger_opt.model.finger import finger_functions
from finger_opt.model.shape import box, capsule, circle, gap, phalanx_profile, rounded_polygon
from finger_opt.statics.equilibrium import solve_equilibria
from finger_opt.units import DEG_TO_RAD, MM_TO_M
from finger_opt.verify import verify_design
from finger_opt.verify.reference import shape_equilibrium

PINCH = ROOT / "problems" / "aukes2014_pinch.yaml"


def design(links, pad, limits, radii, k, preload, base, flexion="ccw", profile=None) -> FingerDesign:
    """A design in problem-file units (mm, deg); ``profile = (vertices_mm, radius_mm)`` of the distal phalanx."""
    d = FingerDesign(
        links=np.array(links) * MM_TO_M,
        pad_radius=pad * MM_TO_M,
        joint_limits=np.array(limits) * DEG_TO_RAD,
        pulley_radii=np.array(radii) * MM_TO_M,
        stiffness=k,
        preload=np.array(preload) * DEG_TO_RAD,
        base=np.array([base, 0.0]) * MM_TO_M,
        flexion=flexion,
    )
    if profile is None:
        return d
    prof = phalanx_profile(np.array(profile[0]) * MM_TO_M, profile[1] * MM_TO_M, path="finger.profiles[-1]")
    return d.with_(profiles=(None,) * (d.n - 1) + (prof,))


def mm_box(size, r, center, angle):
    return box(np.array(size) * MM_TO_M, r * MM_TO_M, np.array(center) * MM_TO_M, angle * DEG_TO_RAD)


def mm_polygon(vertices, r, center, angle):
    return rounded_polygon(np.array(vertices) * MM_TO_M, r * MM_TO_M, np.array(center) * MM_TO_M, angle * DEG_TO_RAD)


def contact_kinds(ref, obj) -> set:
    """What the reference's active pairs are: ``flat`` (two object vertices of one face on one pad, or
    two phalanx vertices on one face), ``sharp corner`` / ``rounded corner`` (an object vertex on a pad),
    ``phalanx end`` (a phalanx vertex on an object face), ``stop``."""
    kinds, act = set(), ref.active()
    for j in set(ref.pair_phalanx[act].tolist()):
        pairs = [ref.pairs[i] for i in np.flatnonzero(act) if ref.pair_phalanx[i] == j]
        corners = sorted(p.vertex for p in pairs if p.owner == "a")
        faces = [p.edge for p in pairs if p.owner == "b"]
        k = obj.count
        if any((b - a) % k in (1, k - 1) for a in corners for b in corners if a < b) or len(faces) > len(set(faces)):
            kinds.add("flat")
        if corners:
            kinds.add("sharp corner" if obj.radius == 0 else "rounded corner")
        if faces:
            kinds.add("phalanx end")
    if (np.abs(ref.bound[0]) == 1).any():
        kinds.add("stop")
    return kinds


def NAIL(length):  # noqa: N802 - a shape, named as the cases' constants are
    """A distal outline with a flat palmar side at v = 2 mm and a dorsal bulge (its core) [mm]."""
    return [[0.0, -6.0], [length / 2, -7.0], [length, -3.0], [length, 2.0], [0.0, 2.0]]


# name: (design, object, tension [N], kinds the case must show)
CASES = {
    "pad flat on a sharp box face, 2 ccw": (
        design([42.8, 41.4], 9.9, [[-3.6, 100.5], [-1.1, 103.0]], [11.55, 4.33], 0.0373, [-57.9, -16.9], 20.4),
        mm_box([19.14, 19.36], 0.0, [22.64, 52.44], 99.7),
        20.0,
        {"flat", "sharp corner"},
    ),
    "pad flat on a rounded box face, 2 cw": (
        design([46.4, 42.0], 10.1, [[-1.4, 114.9], [-3.6, 112.7]], [6.82, 6.1], 0.0576, [-41.2, -61.2], -21.0, "cw"),
        mm_box([17.24, 26.36], 3.0, [-38.46, 45.93], 93.5),
        25.0,
        {"flat", "rounded corner"},
    ),
    "pad flat on a sharp polygon face, 3 ccw": (
        design([36.6, 33.8, 31.3], 7.4, [[-0.3, 118.6]] * 3, [11.8, 8.01, 5.44], 0.0494, [-60.4, -11.8, -39.0], 3.5),
        mm_polygon([[-10.43, -4.44], [10.43, -4.44], [6.26, 4.44], [-8.35, 4.44]], 0.0, [6.08, 60.38], 140.5),
        15.0,
        {"flat", "sharp corner"},
    ),
    "sharp box corner on a pad, 2 ccw": (
        design([45.9, 36.7], 7.9, [[10.6, 107.0], [-10.1, 86.3]], [11.83, 5.66], 0.0529, [-13.3, -12.0], 33.1),
        mm_box([28.58, 27.84], 0.0, [10.37, 68.15], 63.2),
        22.6,
        {"sharp corner"},
    ),
    "rounded box corner on a pad, 3 cw": (
        design(
            [56.7, 54.5, 52.4],
            5.7,
            [[1.3, 114.8], [-6.3, 107.2], [-6.3, 107.2]],
            [9.35, 5.23, 2.92],
            0.0314,
            [-52.7, -23.2, -68.8],
            -12.4,
            "cw",
        ),
        mm_box([19.7, 15.98], 5.64, [-14.45, 93.87], 22.2),
        35.6,
        {"rounded corner"},
    ),
    "rounded box corner, distal and middle joints at their upper stops, 3 cw": (
        design(
            [42.0, 40.7, 39.5],
            6.8,
            [[11.8, 95.0], [-0.6, 82.7], [-0.6, 82.7]],
            [12.23, 5.67, 2.63],
            0.0516,
            [-40.4, -12.1, -24.2],
            -25.0,
            "cw",
        ),
        mm_box([11.02, 16.58], 4.25, [32.76, 92.11], -81.4),
        25.6,
        {"rounded corner", "stop"},
    ),
    # with the capsules touching this vertex directly (no MESH_SKIN) MuJoCo 4.0.1 never comes to rest
    "sharp polygon vertex on a pad, 3 cw": (
        design(
            [26.12, 24.11, 22.25],
            10.51,
            [[17.46, 119.03], [0.11, 101.68], [0.11, 101.68]],
            [7.31, 3.03, 1.25],
            0.0346,
            [-12.13, -31.26, -13.19],
            -30.21,
            "cw",
        ),
        mm_polygon(
            [[17.41, 6.38], [-13.96, 12.21], [-17.91, 4.83], [-17.22, -6.88], [9.69, -15.81], [18.14, -3.86]],
            0.0,
            [5.07, 52.32],
            20.67,
        ),
        13.75,
        {"sharp corner"},
    ),
    "rounded polygon: a corner on one pad, a fingertip on a face, a joint at its stop, 3 ccw": (
        design(
            [33.1, 31.0, 29.0],
            7.7,
            [[19.2, 120.9], [-1.2, 100.4], [-1.2, 100.4]],
            [10.17, 5.95, 3.49],
            0.0577,
            [-13.5, -57.9, -10.7],
            14.4,
        ),
        mm_polygon(
            [[24.84, 2.64], [6.32, 24.17], [-8.24, 23.58], [-23.39, 8.79], [-0.28, -24.98], [20.66, -14.04]],
            0.75,
            [-5.45, 98.64],
            -174.0,
        ),
        14.2,
        {"rounded corner", "phalanx end", "stop"},
    ),
    "flat distal profile on a sharp box corner, distal joint at its stop, 3 ccw": (
        design(
            [59.3, 37.8, 24.2],
            7.3,
            [[6.5, 75.8], [-19.1, 50.2], [-19.1, 50.2]],
            [12.39, 10.79, 9.39],
            0.0746,
            [-15.9, -24.7, -52.1],
            13.6,
            profile=([[0.0, -4.61], [24.16, -4.61], [24.16, 4.61], [0.0, 4.61]], 2.66),
        ),
        mm_box([11.38, 27.28], 0.0, [-0.83, 85.19], 88.1),
        24.8,
        {"sharp corner", "stop"},
    ),
    "flat distal profile on a rounded box, a joint at its stop, 2 cw": (
        design(
            [51.3, 36.7],
            7.9,
            [[-4.7, 105.6], [-1.9, 108.4]],
            [12.23, 11.74],
            0.0482,
            [-27.9, -62.4],
            -21.6,
            "cw",
            profile=([[0.0, -3.89], [36.71, -3.89], [36.71, 3.89], [0.0, 3.89]], 4.03),
        ),
        mm_box([15.7, 23.64], 3.02, [32.11, 40.82], -33.3),
        39.0,
        {"rounded corner", "stop"},
    ),
    "pointed distal profile (a mesh) on a sharp pentagon (a mesh), 2 cw": (
        design(
            [59.6, 58.7],
            10.3,
            [[17.4, 110.6], [9.6, 102.8]],
            [7.16, 6.51],
            0.0577,
            [-51.2, -39.9],
            -10.6,
            "cw",
            profile=([[0.0, -5.3], [46.93, -5.3], [58.66, 0.0], [46.93, 5.3], [0.0, 5.3]], 4.97),
        ),
        mm_polygon(
            [[17.53, 0.77], [5.18, 16.77], [-17.1, 3.93], [1.12, -17.51], [4.34, -17.0]], 0.0, [-1.12, 26.45], 84.2
        ),
        20.5,
        {"sharp corner"},
    ),
    # the profile is asymmetric (a flat palmar side, a dorsal bulge): a cw finger's is reflected
    "asymmetric distal profile, its corner on a sharp box face, two joints at their stops, 3 cw": (
        design(
            [52.2, 36.5, 25.6],
            9.8,
            [[-2.8, 66.8], [3.8, 73.4], [3.8, 73.4]],
            [13.07, 5.64, 2.43],
            0.0449,
            [-30.6, -48.4, -60.2],
            -20.9,
            "cw",
            profile=(NAIL(25.56), 7.78),
        ),
        mm_box([27.86, 24.44], 0.0, [24.33, 55.58], 54.7),
        36.6,
        {"phalanx end", "stop"},
    ),
    "asymmetric distal profile on a rounded pentagon, 3 cw": (
        design(
            [31.4, 23.5, 17.6],
            8.7,
            [[17.1, 130.8], [-20.0, 93.7], [-20.0, 93.7]],
            [6.45, 3.74, 2.17],
            0.0302,
            [-11.8, -12.3, -44.0],
            -2.0,
            "cw",
            profile=(NAIL(17.59), 6.68),
        ),
        mm_polygon(
            [[7.54, 8.52], [-11.36, -0.69], [-7.65, -8.42], [-6.04, -9.65], [-2.25, -11.16]], 0.58, [5.51, 56.8], -7.4
        ),
        27.7,
        {"rounded corner"},
    ),
}


def same_answer(b, ref, what="") -> None:
    """finger-opt's solver (``b``) and the IPOPT reference give one equilibrium: posture, force on
    the object, which joints are held and their torques."""
    assert b.converged[0] and ref.converged[0], (what, b.reason[0], ref.reason[0])
    np.testing.assert_allclose(b.q[0], ref.q[0], atol=1e-7, err_msg=what)
    held = int(np.sum(b.bound[0] != 0))
    contacts = int(b.pairs.active[0].sum()) if b.pairs is not None else int(b.active[0].sum())
    if contacts + held > b.q.shape[1]:
        # more active constraints than joints (a flat pad on a face beside a stop): the forces are
        # not unique, and each answer is one distribution of them (both proved by eq. 25)
        np.testing.assert_array_equal(np.sign(b.bound[0]), np.sign(ref.bound[0]), err_msg=what)
        return
    np.testing.assert_allclose(b.force_on_object[0], ref.force_on_object[0], atol=1e-6, err_msg=what)
    np.testing.assert_array_equal(np.sign(b.bound[0]), np.sign(ref.bound[0]), err_msg=what)
    np.testing.assert_allclose(b.hold[0], ref.hold[0], atol=1e-7, err_msg=what)


@pytest.mark.parametrize("name", list(CASES))
def test_shaped_cases_settle_where_the_reference_says(name):
    d, obj, f, kinds = CASES[name]
    ref = shape_equilibrium(d, obj, f)
    assert ref.converged[0], ref.reason
    assert kinds <= contact_kinds(ref, obj)  # the case is what its name says
    b = solve_equilibria(d, obj, f)
    same_answer(b, ref, name)
    v = verify_design(d, obj, None, f, name=name)
    assert v.rows[0].finger_opt == tuple(np.degrees(b.q[0]).tolist())  # verify's answer is the solver's
    assert v.agrees, [(r.quantity, r.finger_opt, r.mujoco, r.error, r.tolerance, r.note) for r in v.disagreeing()]
    posture, force = v.rows[0], v.rows[1]
    assert posture.error <= 0.1 and force.error <= 0.02 * np.linalg.norm(force.finger_opt) + 1e-3
    stops = [r for r in v.rows if "torque" in r.quantity]
    assert len(stops) == int(np.sum(ref.bound[0] != 0))  # every stop's torque compared
    assert v.notes and "equilibrium solver" in v.notes[0]


def test_the_reference_is_the_equilibrium_solver_on_circles():
    """On circles and capsules the IPOPT reference and finger-opt's solver are two independent answers
    of one problem: the same posture, force and stop torques (designs at stops, ccw and cw)."""
    for name in STOPS:
        d, c, R, f, _ = _case(name)
        b = solve_equilibria(d, np.r_[c, R][None], f)
        ref = shape_equilibrium(d, circle(R, c), f)
        assert ref.converged[0], (name, ref.reason)
        np.testing.assert_allclose(ref.q[0], b.q[0], atol=1e-7, err_msg=name)
        np.testing.assert_allclose(ref.force_on_object[0], b.force_on_object[0], atol=1e-6, err_msg=name)
        np.testing.assert_array_equal(np.sign(ref.bound[0]), np.sign(b.bound[0]))
        np.testing.assert_allclose(ref.hold[0], b.hold[0], atol=1e-7, err_msg=name)


def test_a_finger_that_starts_inside_the_object_is_not_solved():
    d, obj, f, _ = CASES["sharp box corner on a pad, 2 ccw"]
    inside = obj.placed(d.base + np.array([0.0, 0.005]), 0.0)
    ref = shape_equilibrium(d, inside, f)
    assert not ref.converged[0] and not ref.valid[0] and "overlaps" in ref.reason[0]


def test_the_reference_from_mujocos_posture_is_the_same_minimum():
    """Started at MuJoCo's settled posture (how verify diagnoses another branch), IPOPT stays there."""
    d, obj, f, _ = CASES["pad flat on a rounded box face, 2 cw"]
    v = verify_design(d, obj, None, f)
    q_mj = np.radians(v.rows[0].mujoco)
    ref = shape_equilibrium(d, obj, f, start=q_mj)
    assert ref.converged[0]
    assert np.degrees(np.max(np.abs(ref.q[0] - q_mj))) < 0.01
    np.testing.assert_allclose(ref.q[0], shape_equilibrium(d, obj, f).q[0], atol=1e-8)


def test_a_box_finger_file_verifies_end_to_end(tmp_path, capsys):
    """`finger-opt verify` and `export-mjcf` on a finger problem file with a box object."""
    text = PINCH.read_text()
    start = text.index("object:")
    end = text.index("\n", text.index("center_mm", start))
    box_text = text[:start] + (
        "object:\n  shape: box\n  size_mm: [40, 30]\n  corner_radius_mm: 3\n  center_mm: [0, 90]\n  angle_deg: 20"
    )
    path = tmp_path / "pinch_box.yaml"
    path.write_text(box_text + text[end:])
    p = load_problem(path)
    assert not p.object.is_circle
    assert main(["verify", str(path), "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["agrees"] and data["kind"] == "finger" and "equilibrium solver" in data["notes"][0]
    b = solve_equilibria(p.design, p.object, p.tendon)
    assert data["rows"][0]["finger_opt"] == pytest.approx(np.degrees(b.q[0]), abs=1e-9)
    same_answer(b, shape_equilibrium(p.design, p.object, p.tendon))
    out = tmp_path / "box.xml"
    assert main(["export-mjcf", str(path), "-o", str(out)]) == 0
    msg = capsys.readouterr().out
    assert "object box 40 × 30 mm, corner radius 3 mm, turned 20° (a MuJoCo box)" in msg
    assert out.read_text().count('margin="0.003"') == 4  # the palm and the three phalanges


# ---- property test ------------------------------------------------------------------------------
shapes = st.fixed_dictionaries(
    {
        "kind": st.sampled_from(["box", "polygon"]),
        "size": st.lists(st.floats(10, 40), min_size=2, max_size=2),
        "corners": st.lists(st.floats(0, 2 * np.pi), min_size=3, max_size=6, unique=True),
        "sharp": st.booleans(),
        "rounding": st.floats(0.05, 0.4),
        "angle": st.floats(-180, 180),
    }
)


def drawn_object(p, o, s):
    """The box or convex polygon of a draw, above the finger's drawn object position (mm → SI)."""
    w, h = o["size"]
    r = 0.0 if o["sharp"] else o["rounding"] * min(w, h) / 2
    center = [s * p["cx"], p["cy"] + max(w, h) / 2]
    if o["kind"] == "box":
        return mm_box([w, h], r, center, o["angle"])
    a = np.sort(o["corners"])
    assume(np.max(np.diff(np.r_[a, a[0] + 2 * np.pi])) < 0.9 * np.pi)  # the centre inside
    assume(np.min(np.diff(np.r_[a, a[0] + 2 * np.pi])) > 0.1)
    return mm_polygon(np.c_[np.cos(a), np.sin(a)] * w / 2, r, center, o["angle"])


@settings(
    max_examples=max(4, settings.default.max_examples // 5),
    deadline=None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much],
)
@given(p=designs, o=shapes)
def test_property_random_boxes_and_polygons(p, o):
    """Random designs (``test_verify``'s draw) against random boxes and convex polygons, sharp or
    rounded, at random poses: finger-opt's solver within 0.1° and 2 % of MuJoCo, or MuJoCo's posture
    shown to be another minimum of the same model.  20 examples by default, 100 with
    ``--hypothesis-profile explore``."""
    d, s = drawn_design(p)
    obj = drawn_object(p, o, s)
    b = solve_equilibria(d, obj, p["f"])
    assume(b.converged[0] and b.active[0].any())
    v = verify_design(d, obj, None, p["f"])
    for row in v.disagreeing():
        assert row.diagnosis.endswith("another branch"), (row.quantity, row.finger_opt, row.mujoco, row.note)
    if v.agrees:
        assert v.rows[0].error <= 0.1
        assert v.rows[1].error <= 0.02 * np.linalg.norm(v.rows[1].finger_opt) + 1e-3


@settings(
    max_examples=max(10, settings.default.max_examples // 2),
    deadline=None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much],
)
@given(p=designs, o=shapes)
def test_property_the_solver_is_the_ipopt_reference_on_boxes_and_polygons(p, o):
    """finger-opt's equilibrium solver (the closing path, the pair kernels, the proof) and the IPOPT
    reference (the potential's minimum with every pair gap ≥ 0, from the open posture) are two
    independent answers of one problem.  On random designs, boxes and polygons they agree on which
    placements are valid; where both converge on one branch they give the same posture, force on the
    object and stop torques; where the closing path ends on another minimum than IPOPT's descent,
    the reference started at the solver's posture stays there (a minimum of the same model); a solve
    that fails says why (never an answer)."""
    d, s = drawn_design(p)
    obj = drawn_object(p, o, s)
    q0 = d.open_posture
    joints = np.asarray(finger_functions(d.n).joint_positions(q0, design_vector(d)))
    theta = np.cumsum(q0) if d.mirror > 0 else np.pi - np.cumsum(q0)
    open_gap = min(gap(obj, capsule(d.links[j], d.pad_radius).placed(joints[:, j], theta[j])) for j in range(d.n))
    assume(abs(open_gap) > 1e-9)  # an object exactly touching the open finger is valid or not by rounding
    ref = shape_equilibrium(d, obj, p["f"])
    b = solve_equilibria(d, obj, p["f"])
    assert bool(b.valid[0]) == bool(ref.valid[0]), (b.reason[0], ref.reason[0])
    assume(ref.converged[0])
    if not b.converged[0]:
        assert b.reason[0] and np.isnan(b.point_result(0).q).all()
        return
    if np.max(np.abs(b.q[0] - ref.q[0])) <= 1e-6:
        same_answer(b, ref)
        return
    again = shape_equilibrium(d, obj, p["f"], start=b.q[0])
    assert again.converged[0] and np.max(np.abs(again.q[0] - b.q[0])) <= 1e-6, (b.q[0], ref.q[0], again.q[0])


def test_without_the_mesh_skin_a_sharp_mesh_vertex_never_settles(monkeypatch):
    """Why the export keeps :data:`~finger_opt.export.geoms.MESH_SKIN` of a capsule's radius in the
    pair margin against a mesh: touching a sharp mesh vertex directly, MuJoCo 4.0.1's multi-contact
    search returns the normal of a face next to the vertex in some steps and not in others, and the
    finger never comes to rest.  (If a MuJoCo release stops doing this, this test fails and the skin
    can go.)"""
    from finger_opt.export import mjcf

    d, obj, f, _ = CASES["sharp polygon vertex on a pad, 3 cw"]
    monkeypatch.setattr(mjcf, "MESH_SKIN", 0.0)
    v = verify_design(d, obj, None, f)
    assert not v.agrees and "did not come to rest" in v.rows[0].note


def test_a_hand_file_with_a_box_verifies_its_field_and_refuses_the_pullout_on_one_line(tmp_path, capsys):
    """A hand file with a box: ``verify`` compares field points (the box held at its angle at each,
    finger-opt's shaped solver against the settled export) and they agree; ``--pullout`` (MuJoCo's
    pull of the free box) is refused in one line at ``object.shape`` (exit 2); the export works."""
    text = (ROOT / "problems" / "aukes2014_pullout_44mm.yaml").read_text()
    text = text.replace(
        "  radius_mm: 22\n  center_mm: [0, 22]",
        "  shape: box\n  size_mm: [40, 30]\n  corner_radius_mm: 2\n  center_mm: [0, 40]\n  angle_deg: 10",
    )
    path = tmp_path / "hand_box.yaml"
    path.write_text(text)
    assert main(["verify", str(path), "--points", "3", "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["kind"] == "field" and data["agrees"], data["rows"]
    cases = {r["case"] for r in data["rows"]}
    assert len(cases) == 3 and any(r["quantity"] == "hand force on the object" for r in data["rows"])
    from finger_opt.config.hand import load_hand_problem
    from finger_opt.verify.compare import field_sample

    p = load_hand_problem(path)
    pts = field_sample(p, 3)
    b = solve_equilibria(p.hand.fingers[0], p.object.placed(pts[0], p.object.angle), p.tendon)
    first = next(r for r in data["rows"] if r["quantity"] == "finger 1 posture")
    assert first["finger_opt"] == pytest.approx(np.degrees(b.q[0]), abs=1e-9)
    assert main(["verify", str(path), "--pullout"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "object.shape: verify --pullout of a hand file" in err
    assert main(["export-mjcf", str(path), "-o", str(tmp_path / "hand.xml")]) == 0
    assert "object box 40 × 30 mm, corner radius 2 mm, turned 10° (a MuJoCo box)" in capsys.readouterr().out


@pytest.mark.xfail(
    strict=True,
    reason="known (MuJoCo 4.0.1): a profile's corner resting on a face within about 3° of parallel to the "
    "profile's next face never comes to rest (multi-contact search); verify says 'MuJoCo did not come to rest'",
)
def test_a_profile_corner_nearly_parallel_to_a_face_settles():
    """The asymmetric profile's fingertip corner on a rounded box face, the profile's end face 2.8° off
    the box face.  Without MuJoCo's multi-contact search it settles where the reference says, but flat
    pads on mesh faces need that search (their two contacts): the export keeps it."""
    d = design(
        [59.96, 39.71, 26.29],
        9.27,
        [[15.12, 89.13], [0.46, 74.47], [0.46, 74.47]],
        [9.36, 8.98, 8.62],
        0.06642,
        [-29.44, -51.48, -22.45],
        31.47,
        profile=(NAIL(26.29), 7.27),
    )
    obj = mm_box([13.1, 11.98], 2.85, [-15.81, 68.02], -151.55)
    v = verify_design(d, obj, None, 14.09)
    assert v.agrees, [(r.quantity, r.error, r.note) for r in v.rows]
