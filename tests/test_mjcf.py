"""MuJoCo export: the model is the problem file (MuJoCo is part of the test extra: nothing is skipped)."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import mujoco
import numpy as np
import pytest

from finger_opt.cli import main
from finger_opt.config.hand import hand_problem_from_text, load_hand_problem
from finger_opt.config.problem import load_problem, problem_from_text
from finger_opt.export import mjcf
from finger_opt.export.mjcf import (
    hand_mjcf,
    hand_spec,
    problem_spec,
    quasi_static_damping,
)
from finger_opt.model.friction import FrictionModel

ROOT = Path(__file__).resolve().parents[1]
PINCH = ROOT / "problems" / "aukes2014_pinch.yaml"
PULLOUT = ROOT / "problems" / "aukes2014_pullout_44mm.yaml"


def _id(m, kind, name):
    i = mujoco.mj_name2id(m, kind, name)
    assert i >= 0, name
    return i


def test_export_carries_the_finger_file():
    text = PINCH.read_text().replace("tendon_N: 25", "tendon_N: 25\nlocked_deg: [null, 30, null]")
    p = problem_from_text(text)
    d = p.design
    m = problem_spec(p).compile()
    assert m.nu == 1 and m.neq == 1 and m.njnt == 3  # the object is welded: no joints
    for j in range(3):
        jid = _id(m, mujoco.mjtObj.mjOBJ_JOINT, f"f0_q{j + 1}")
        assert m.jnt_stiffness[jid] == pytest.approx(d.stiffness[j])
        assert m.qpos_spring[m.jnt_qposadr[jid]] == pytest.approx(d.preload[j])
        assert list(m.jnt_range[jid]) == pytest.approx(list(d.joint_limits[j]))
        assert m.dof_damping[m.jnt_dofadr[jid]] == pytest.approx(0.001)  # the file's damping_Nms_per_rad
        # stiff limits: MuJoCo's default (0.02 s, 0.9/0.95) lets a loaded joint sink degrees past its stop
        assert list(m.jnt_solref[jid]) == pytest.approx(list(mjcf.LIMIT_SOLREF))
        assert m.jnt_solimp[jid][0] >= 0.999
    tid = _id(m, mujoco.mjtObj.mjOBJ_TENDON, "f0_tendon")
    adr = m.tendon_adr[tid]
    assert list(m.wrap_prm[adr : adr + 3]) == pytest.approx(list(d.pulley_radii))
    eq = _id(m, mujoco.mjtObj.mjOBJ_EQUALITY, "f0_brake2")
    assert m.eq_type[eq] == mujoco.mjtEq.mjEQ_JOINT and m.eq_data[eq, 0] == pytest.approx(np.radians(30))
    assert m.eq_solimp[eq][0] >= 0.999
    nid = _id(m, mujoco.mjtObj.mjOBJ_NUMERIC, "f0_brake_limit_Nm")
    assert list(m.numeric_data[m.numeric_adr[nid] : m.numeric_adr[nid] + 3]) == pytest.approx([0.3, 0.15, 0.08])
    key = m.key_qpos[0]
    assert key[1] == pytest.approx(np.radians(30)) and m.key_ctrl[0][0] == pytest.approx(25.0)
    # frictionless without a friction: block; explicit pairs: object–phalanx and object–palm only
    assert m.npair == 4 and (m.pair_dim == 1).all()
    assert (m.geom_contype == 0).all() and (m.geom_conaffinity == 0).all()


def test_export_carries_the_friction_block_per_phalanx_and_palm():
    text = (
        PULLOUT.read_text()
        .replace("  mu: 0.5                    #", "  mu: [0.3, 0.5, 0.8]        #")
        .replace("  palm_mu: 0.5", "  palm_mu: 0.2")
    )
    hp = hand_problem_from_text(text)
    m = problem_spec(hp, free_object=True).compile()
    for f in range(2):
        for j, mu in enumerate([0.3, 0.5, 0.8]):
            pid = _id(m, mujoco.mjtObj.mjOBJ_PAIR, f"object_f{f}_capsule{j + 1}")
            assert m.pair_friction[pid][:2] == pytest.approx([mu, mu]) and m.pair_dim[pid] == 3
    pid = _id(m, mujoco.mjtObj.mjOBJ_PAIR, "object_palm")
    assert m.pair_friction[pid][0] == pytest.approx(0.2)
    assert m.opt.cone == mujoco.mjtCone.mjCONE_ELLIPTIC and m.opt.noslip_iterations > 0


def test_the_object_turns_when_the_file_says_free_and_only_slides_when_fixed():
    hp = load_hand_problem(PULLOUT)
    assert hp.friction.rotation == "free"
    free = problem_spec(hp, free_object=True).compile()
    names = {mujoco.mj_id2name(free, mujoco.mjtObj.mjOBJ_JOINT, j) for j in range(free.njnt)}
    assert {"object_x", "object_y", "object_rotation"} <= names
    rot = free.jnt_type[_id(free, mujoco.mjtObj.mjOBJ_JOINT, "object_rotation")]
    assert rot == mujoco.mjtJoint.mjJNT_HINGE
    fixed = hand_problem_from_text(PULLOUT.read_text().replace("object_rotation: free", "object_rotation: fixed"))
    m = problem_spec(fixed, free_object=True).compile()
    names = {mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_JOINT, j) for j in range(m.njnt)}
    assert {"object_x", "object_y"} <= names and "object_rotation" not in names
    welded = problem_spec(hp).compile()
    assert not any(
        mujoco.mj_id2name(welded, mujoco.mjtObj.mjOBJ_JOINT, j).startswith("object") for j in range(welded.njnt)
    )


def test_a_hand_files_locked_joints_and_cw_finger():
    text = PULLOUT.read_text().replace("  base_spacing_mm: 33", "  base_spacing_mm: 33\n  locked_deg: [null, 40, null]")
    hp = hand_problem_from_text(text)
    m = problem_spec(hp).compile()
    assert m.neq == 2
    for f in range(2):
        assert m.eq_data[_id(m, mujoco.mjtObj.mjOBJ_EQUALITY, f"f{f}_brake2"), 0] == pytest.approx(np.radians(40))
    axis = m.jnt_axis[_id(m, mujoco.mjtObj.mjOBJ_JOINT, "f1_q1")]
    assert list(axis) == pytest.approx([0, 0, -1])  # the cw finger flexes about −z


def test_frictionloss_brakes():
    p = problem_from_text(PINCH.read_text().replace("tendon_N: 25", "tendon_N: 25\nlocked_deg: [null, 30, null]"))
    m = problem_spec(p, brakes="frictionloss").compile()
    assert m.neq == 0
    assert m.dof_frictionloss[m.jnt_dofadr[_id(m, mujoco.mjtObj.mjOBJ_JOINT, "f0_q2")]] == pytest.approx(0.15)
    assert m.dof_frictionloss[m.jnt_dofadr[_id(m, mujoco.mjtObj.mjOBJ_JOINT, "f0_q1")]] == 0


def test_quasi_static_damping_overdamps_every_joint():
    p = load_problem(PINCH)
    (c,) = quasi_static_damping([p.design])
    m = hand_spec([p.design], p.object_center, p.object_radius, p.tendon).compile()
    d = mujoco.MjData(m)
    mujoco.mj_resetDataKeyframe(m, d, 0)
    mujoco.mj_forward(m, d)
    M = np.zeros((m.nv, m.nv))
    mujoco.mj_fullM(m, d, M)
    critical = 2 * np.sqrt(p.design.stiffness * np.diag(M))
    assert (c >= mjcf.QUASI_STATIC_DAMPING_RATIO * critical - 1e-12).all()
    assert (c >= p.design.damping).all()
    assert (p.design.damping < critical).all()  # the file's 0.001 alone would ring: why verify overdamps
    qs = problem_spec(p, quasi_static=True).compile()
    assert qs.dof_damping == pytest.approx(c)


def test_xml_round_trip_is_the_same_model():
    hp = load_hand_problem(PULLOUT)
    spec = problem_spec(hp, free_object=True)
    a = spec.compile()
    b = mujoco.MjModel.from_xml_string(spec.to_xml())
    for field in (
        "jnt_stiffness",
        "jnt_range",
        "jnt_solref",
        "dof_damping",
        "pair_friction",
        "geom_size",
        "wrap_prm",
        "eq_data",
        "key_qpos",
        "body_pos",
    ):
        assert np.allclose(getattr(a, field), getattr(b, field)), field
    assert hand_mjcf(hp.hand.fingers, hp.object_center, hp.object_radius, hp.tendon).startswith("<mujoco")


def test_cli_export(tmp_path, capsys):
    out = tmp_path / "m" / "hand.xml"
    assert main(["export-mjcf", str(PULLOUT), "-o", str(out), "--free-object"]) == 0
    m = mujoco.MjModel.from_xml_path(str(out))
    assert m.nu == 2 and mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, "object_rotation") >= 0
    assert m.pair_friction[0][0] == pytest.approx(0.5)
    assert main(["export-mjcf", str(PULLOUT), "-o", str(out), "--friction", "0"]) == 0
    assert (mujoco.MjModel.from_xml_path(str(out)).pair_dim == 1).all()
    assert main(["export-mjcf", str(PINCH), "-o", str(out), "--quasi-static"]) == 0
    assert mujoco.MjModel.from_xml_path(str(out)).dof_damping[0] > 0.001
    capsys.readouterr()
    assert main(["export-mjcf", str(PINCH), "-o", str(tmp_path / "x.txt")]) == 2
    assert main(["export-mjcf", str(PINCH), "-o", str(tmp_path / "x.xml"), "--friction", "-1"]) == 2
    assert capsys.readouterr().err.count("\n") == 2


def test_the_package_works_without_mujoco():
    """Everything but the export and verify imports and runs without MuJoCo (it is imported lazily)."""
    code = (
        "import sys; sys.modules['mujoco'] = None\n"
        "import finger_opt.api, finger_opt.cli, finger_opt.verify, finger_opt.export.mjcf\n"
        "from finger_opt.cli import main\n"
        f"sys.exit(main(['equilibrium', {str(PINCH)!r}, '--json']))\n"
    )
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT, check=False)
    assert r.returncode == 0, r.stderr
    assert '"converged": true' in r.stdout


def test_settled_export_is_the_equilibrium_of_a_wrap_and_a_mirror():
    """Two quick settles beyond the pinch: a two-contact wrap and the mirrored (cw) finger."""
    from finger_opt.verify import verify_design

    p = load_problem(PINCH)
    for d, c, R in (
        (p.design, np.array([0.0, 0.055]), 0.03),
        (p.design.mirrored(), p.object_center * np.array([-1, 1]), p.object_radius),
    ):
        v = verify_design(d, c, R, p.tendon)
        assert v.agrees, [(r.quantity, r.error) for r in v.disagreeing()]
    friction = FrictionModel.uniform(load_hand_problem(PULLOUT).hand, 0.5)
    assert hand_spec([p.design] * 2, [0, 0.05], 0.02, 10.0, friction=friction).compile().npair == 7
