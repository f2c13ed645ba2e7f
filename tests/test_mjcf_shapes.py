"""MuJoCo export of shapes (design §5): each shape's core as a geom, the radii the geoms do not carry
as the pair margin; MuJoCo honouring those margins; circles and capsules exported as before."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest
from conftest import ROOT, sri_design

from finger_opt.config.hand import load_hand_problem
from finger_opt.config.problem import load_problem
from finger_opt.export import geoms
from finger_opt.export.mjcf import hand_spec, problem_spec
from finger_opt.model.design import design_vector
from finger_opt.model.finger import finger_functions
from finger_opt.model.shape import Shape, box, circle, phalanx_profile, rotation, rounded_polygon

PINCH = ROOT / "problems" / "aukes2014_pinch.yaml"
PULLOUT = ROOT / "problems" / "aukes2014_pullout_44mm.yaml"
GOLDEN = ROOT / "tests" / "data" / "mjcf"
GOLDEN_MUJOCO = "4.0.1"  # the release that wrote the golden files (before shapes were exported)
T = mujoco.mjtGeom


def _compiled(spec):
    m = spec.compile()
    d = mujoco.MjData(m)
    mujoco.mj_resetDataKeyframe(m, d, 0)
    mujoco.mj_forward(m, d)
    return m, d


def _id(m, kind, name):
    i = mujoco.mj_name2id(m, kind, name)
    assert i >= 0, name
    return i


def _pair_margin(m, name):
    return float(m.pair_margin[_id(m, mujoco.mjtObj.mjOBJ_PAIR, name)])


def _mesh_world_xy(m, d, geom):
    """The world (x, y) of a mesh geom's vertices, each once (the prism's two ends coincide)."""
    g = _id(m, mujoco.mjtObj.mjOBJ_GEOM, geom)
    mesh = m.geom_dataid[g]
    v = m.mesh_vert[m.mesh_vertadr[mesh] : m.mesh_vertadr[mesh] + m.mesh_vertnum[mesh]]
    w = d.geom_xpos[g] + v @ d.geom_xmat[g].reshape(3, 3).T
    return np.unique(np.round(w[:, :2], 12), axis=0), w[:, 2]


def _same_points(a, b, tol=1e-7):  # MuJoCo keeps mesh vertices in single precision
    a, b = np.asarray(a), np.asarray(b)
    assert a.shape == b.shape, (a.shape, b.shape)
    for p in b:
        assert np.min(np.hypot(*(a - p).T)) < tol, p


@pytest.mark.parametrize(
    "make, name",
    [
        (lambda: problem_spec(load_problem(PINCH), quasi_static=True), "aukes2014_pinch.xml"),
        (lambda: problem_spec(load_hand_problem(PULLOUT), free_object=True), "aukes2014_pullout_44mm_free.xml"),
    ],
)
def test_circles_and_capsules_export_as_before(make, name):
    """The bundled problems' models are the ones written before shapes were exported: the same MJCF
    text (where the MuJoCo release is the one that wrote it) and the same compiled model."""
    spec = make()
    golden = (GOLDEN / name).read_text()
    if mujoco.__version__ == GOLDEN_MUJOCO:
        assert spec.to_xml() == golden
    a, b = mujoco.MjModel.from_xml_string(spec.to_xml()), mujoco.MjModel.from_xml_string(golden)
    for field in (
        "geom_type",
        "geom_size",
        "geom_pos",
        "geom_quat",
        "pair_margin",
        "pair_gap",
        "body_pos",
        "jnt_range",
    ):
        np.testing.assert_allclose(getattr(a, field), getattr(b, field), rtol=1e-6, atol=1e-9, err_msg=field)
    assert a.nmesh == 0 and not np.any(a.pair_margin)


@pytest.mark.parametrize("corner", [0.0, 0.004])
def test_a_box_is_a_box_geom_of_its_core_with_the_corner_radius_as_margin(corner):
    d = sri_design()
    obj = box([0.05, 0.03], corner, [0.01, 0.09], 0.5)
    m, data = _compiled(hand_spec([d], obj, None, 20.0))
    g = _id(m, mujoco.mjtObj.mjOBJ_GEOM, "object")
    assert m.geom_type[g] == T.mjGEOM_BOX and m.nmesh == 0
    np.testing.assert_allclose(m.geom_size[g], [0.025 - corner, 0.015 - corner, geoms.OBJECT_LENGTH / 2])
    corners = (
        data.geom_xpos[g][:2]
        + np.array([[sx, sy] for sx in (-1, 1) for sy in (-1, 1)])
        * m.geom_size[g][:2]
        @ data.geom_xmat[g].reshape(3, 3)[:2, :2].T
    )
    _same_points(corners, obj.world_vertices())
    for j in range(3):
        assert _pair_margin(m, f"object_f0_capsule{j + 1}") == pytest.approx(corner, abs=1e-15)
        c = _id(m, mujoco.mjtObj.mjOBJ_GEOM, f"f0_capsule{j + 1}")
        assert m.geom_size[c][0] == d.pad_radius  # a box keeps today's capsules
    assert _pair_margin(m, "object_palm") == pytest.approx(corner, abs=1e-15)


def test_a_polygon_is_its_core_prism_mesh_and_capsules_leave_the_skin_to_the_margin():
    d = sri_design()
    core = [[0.02, 0.0], [0.006, 0.019], [-0.016, 0.012], [-0.016, -0.012], [0.006, -0.019]]
    obj = rounded_polygon(core, 0.002, [0.0, 0.09], 0.7)
    m, data = _compiled(hand_spec([d], obj, None, 20.0))
    g = _id(m, mujoco.mjtObj.mjOBJ_GEOM, "object")
    assert m.geom_type[g] == T.mjGEOM_MESH and m.nmesh == 1
    xy, z = _mesh_world_xy(m, data, "object")
    _same_points(xy, obj.world_vertices())
    assert z.min() == pytest.approx(-geoms.OBJECT_LENGTH / 2) and z.max() == pytest.approx(geoms.OBJECT_LENGTH / 2)
    for j in range(3):
        c = _id(m, mujoco.mjtObj.mjOBJ_GEOM, f"f0_capsule{j + 1}")
        assert m.geom_size[c][0] + geoms.MESH_SKIN == pytest.approx(d.pad_radius)
        assert _pair_margin(m, f"object_f0_capsule{j + 1}") == pytest.approx(0.002 + geoms.MESH_SKIN)
    assert _pair_margin(m, "object_palm") == pytest.approx(0.002)


def test_a_stadium_is_a_box_between_two_cylinders():
    obj = box([0.04, 0.02], 0.01, [0.0, 0.08], 0.3)  # 2r = the height: the core is a segment
    assert obj.count == 2
    m, data = _compiled(hand_spec([sri_design()], obj, None, 20.0))
    g = _id(m, mujoco.mjtObj.mjOBJ_GEOM, "object")
    assert m.geom_type[g] == T.mjGEOM_BOX
    np.testing.assert_allclose(m.geom_size[g][:2], [0.01, 0.01])
    ends = [data.geom_xpos[_id(m, mujoco.mjtObj.mjOBJ_GEOM, f"object_end{i}")][:2] for i in (1, 2)]
    _same_points(ends, obj.world_vertices())
    for e in ("object_end1", "object_end2"):
        assert m.geom_type[_id(m, mujoco.mjtObj.mjOBJ_GEOM, e)] == T.mjGEOM_CYLINDER
        assert _pair_margin(m, f"{e}_f0_capsule1") == 0 and _pair_margin(m, f"{e}_palm") == 0
    assert m.npair == 3 * 4


@pytest.mark.parametrize("flexion", ["ccw", "cw"])
def test_a_profiled_phalanx_is_the_mesh_of_its_core_where_the_kinematics_put_it(flexion):
    """The profile's core lands at ``J + u a_x + v a_y`` (the phalanx frame of ``model.phalanx``; for a
    ``cw`` finger a reflection) at the keyframe, and its pairs' margin is the profile's radius."""
    d = sri_design()
    if flexion == "cw":
        d = d.mirrored()
    core = np.array([[0.0, -0.006], [0.014, -0.007], [0.028, -0.003], [0.028, 0.002], [0.0, 0.002]])  # asymmetric
    prof = phalanx_profile(core, 0.006, path="finger.profiles[2]")
    d = d.with_(profiles=(None, None, prof))
    obj = box([0.04, 0.03], 0.002, [0.0, 0.1], 0.0)
    m, data = _compiled(hand_spec([d], obj, None, 20.0))
    xy, _ = _mesh_world_xy(m, data, "f0_profile3")
    q = d.open_posture
    J = np.asarray(finger_functions(3).joint_positions(q, design_vector(d)))
    th = np.sum(q)
    ax = np.array([d.mirror * np.cos(th), np.sin(th)])
    ay = np.array([-d.mirror * np.sin(th), np.cos(th)])
    _same_points(xy, J[:, 2] + core[:, :1] * ax + core[:, 1:] * ay)
    assert _pair_margin(m, "object_f0_profile3") == pytest.approx(0.006 + 0.002)
    assert _pair_margin(m, "object_f0_capsule1") == pytest.approx(0.002)


def test_the_object_description():
    assert geoms.describe(circle(0.02)) == "object radius 20 mm"
    assert geoms.describe(box([0.04, 0.03], 0.0)) == "object box 40 × 30 mm, sharp (a MuJoCo box)"
    tri = rounded_polygon([[0, 0], [0.02, 0], [0, 0.02]], 0.001, angle=np.radians(15))
    assert geoms.describe(tri) == "object 3-vertex polygon, corner radius 1 mm, turned 15° (a MuJoCo mesh)"
    assert geoms.rectangle(tri.vertices) is None
    turned = Shape(np.array([[0, 0], [0.02, 0], [0.02, 0.01], [0, 0.01]]) @ rotation(0.3).T, 0.0)
    c, ang, half = geoms.rectangle(turned.vertices)
    assert ang == pytest.approx(0.3) and half == pytest.approx([0.01, 0.005])


# ---- MuJoCo honours pair margins (design §5: the export depends on it) ------------------------------
def _settle_on(kind: str, margin: float):
    """A free body dropped under gravity onto a fixed prism (along z) or the palm plane, with a pair of
    ``margin``: its rest height [m] and the contacts' ``dist`` [m]."""
    s = mujoco.MjSpec()
    s.option.gravity = [0.0, -1.0, 0.0]
    s.option.timestep = 1e-3
    s.worldbody.add_geom(
        name="palm", type=T.mjGEOM_PLANE, size=[0.3, 0.3, 0.01], zaxis=[0, 1, 0], contype=0, conaffinity=0
    )
    hexagon = 0.02 * np.c_[np.cos(np.arange(6) * np.pi / 3), np.sin(np.arange(6) * np.pi / 3)]
    geoms.add_prism_mesh(s, "hexagon", hexagon, geoms.OBJECT_LENGTH)
    geoms.add_prism_mesh(s, "pad", [[-0.01, -0.003], [0.01, -0.003], [0.012, 0.0], [0.01, 0.003], [-0.01, 0.003]], 0.02)
    top = 0.02 * np.sin(np.pi / 3)
    free = {"contype": 0, "conaffinity": 0, "mass": 0.01}
    if kind == "mesh-plane":
        b = s.worldbody.add_body(name="b", pos=[0, 0.04, 0])
        b.add_geom(name="g", type=T.mjGEOM_MESH, meshname="hexagon", **free)
        other, top = "palm", top
    else:
        fixed = (
            {"type": T.mjGEOM_BOX, "size": [0.02, top, geoms.OBJECT_LENGTH / 2]}
            if kind == "box-mesh"
            else {"type": T.mjGEOM_MESH, "meshname": "hexagon"}
        )
        s.worldbody.add_geom(name="obj", contype=0, conaffinity=0, **fixed)
        b = s.worldbody.add_body(name="b", pos=[0.002, top + 0.012, 0])
        if kind == "capsule-mesh":
            b.add_geom(name="g", type=T.mjGEOM_CAPSULE, fromto=[-0.01, 0, 0, 0.01, 0, 0], size=[0.005, 0, 0], **free)
        else:
            b.add_geom(name="g", type=T.mjGEOM_MESH, meshname="pad", **free)
        other = "obj"
    b.add_joint(type=mujoco.mjtJoint.mjJNT_FREE)
    s.add_pair(geomname1="g", geomname2=other, margin=margin, condim=1)
    m = s.compile()
    d = mujoco.MjData(m)
    for _ in range(4000):
        mujoco.mj_step(m, d)
    return float(d.qpos[1]), [float(d.contact[i].dist) for i in range(d.ncon)]


@pytest.mark.parametrize("kind", ["capsule-mesh", "mesh-mesh", "box-mesh", "mesh-plane"])
def test_mujoco_honours_mesh_pair_margins(kind):
    """A body resting on a mesh (or a mesh on the palm) with ``margin = 4 mm`` rests 4 mm higher than
    with none, every contact at ``dist = margin``.  If a MuJoCo release stops honouring mesh margins
    this fails: the export's rounded polygons and profiles would then be wrong (design §5 gives the
    fallback: grow the mesh itself, arcs as chords)."""
    y0, dist0 = _settle_on(kind, 0.0)
    y1, dist1 = _settle_on(kind, 0.004)
    assert dist0 and dist1, "nothing touched"
    assert y1 - y0 == pytest.approx(0.004, abs=2e-6), f"MuJoCo {mujoco.__version__} ignores a {kind} pair margin"
    assert np.mean(dist1) - np.mean(dist0) == pytest.approx(0.004, abs=2e-6)  # the same soft overlap, 4 mm out


def test_a_coupled_hands_finger_pairs_add_the_radii_their_geoms_leave_out():
    """Finger–finger pairs of a coupled hand are between the phalanges' own geoms (a profile's mesh)
    with the margins those leave out: a profile's radius, the capsules' skin against a mesh object."""
    core = np.array([[0.0, -0.006], [0.014, -0.007], [0.028, -0.003], [0.028, 0.002], [0.0, 0.002]])
    a = sri_design().with_(profiles=(None, None, phalanx_profile(core, 0.006, path="finger.profiles[2]")))
    b = sri_design().mirrored()
    polygon = rounded_polygon([[0.02, 0.0], [-0.01, 0.02], [-0.01, -0.02]], 0.0, [0.0, 0.1], 0.3)  # a mesh
    m = hand_spec([a, b], polygon, None, 20.0, coupled=True).compile()
    skin = geoms.MESH_SKIN
    assert _pair_margin(m, "f0_f1_capsule1_1") == pytest.approx(2 * skin)  # capsule–capsule
    assert _pair_margin(m, "f0_f1_capsule3_2") == pytest.approx(0.006 + skin)  # profile–capsule
    pid = _id(m, mujoco.mjtObj.mjOBJ_PAIR, "f0_f1_capsule3_2")
    assert m.pair_geom1[pid] == _id(m, mujoco.mjtObj.mjOBJ_GEOM, "f0_profile3")
    circle_hand = hand_spec([sri_design(), b], circle(0.02, [0.0, 0.1]), None, 20.0, coupled=True).compile()
    assert not np.any(circle_hand.pair_margin)  # circles and capsules: no margins anywhere
