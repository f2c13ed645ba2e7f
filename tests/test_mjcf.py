"""MuJoCo export: the MJCF is the model, and a damped simulation settles at the quasi-static answer."""

from __future__ import annotations

import importlib.util
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest

from finger_opt.cli import main
from finger_opt.config.hand import load_hand_problem
from finger_opt.config.problem import load_problem
from finger_opt.export.mjcf import hand_mjcf, settle
from finger_opt.statics.equilibrium import solve_equilibrium

ROOT = Path(__file__).resolve().parents[1]
PINCH = ROOT / "problems" / "aukes2014_pinch.yaml"


def test_mjcf_holds_the_design():
    p = load_problem(PINCH)
    d = p.design
    lk = np.array([np.nan, np.radians(30), np.nan])
    root = ET.fromstring(hand_mjcf([d], p.object_center, p.object_radius, p.tendon, locked=[lk]))
    joints = root.findall(".//joint[@type='hinge']")
    assert len(joints) == 3
    for j, el in enumerate(joints):
        assert float(el.get("springref")) == pytest.approx(d.preload[j])
        assert float(el.get("stiffness")) == pytest.approx(d.stiffness[j])
        assert [float(v) for v in el.get("range").split()] == pytest.approx(list(d.joint_limits[j]))
    coefs = [float(e.get("coef")) for e in root.findall(".//tendon/fixed/joint")]
    assert coefs == pytest.approx(list(d.pulley_radii))
    eq = root.findall(".//equality/joint")
    assert len(eq) == 1 and eq[0].get("joint1") == "f0_q2"
    assert float(eq[0].get("polycoef").split()[0]) == pytest.approx(np.radians(30))
    cyl = root.find(".//geom[@name='object']")
    assert float(cyl.get("size").split()[0]) == pytest.approx(p.object_radius)


def test_cli_export(tmp_path, capsys):
    out = tmp_path / "m" / "hand.xml"
    assert main(["export-mjcf", str(ROOT / "problems" / "aukes2014_spacing_33.yaml"), "-o", str(out),
                 "--free-object"]) == 0
    root = ET.parse(out).getroot()
    assert len(root.findall(".//actuator/general")) == 2
    assert root.find(".//joint[@name='object_x']") is not None
    assert main(["export-mjcf", str(PINCH), "-o", str(tmp_path / "x.txt")]) == 2
    assert main(["export-mjcf", str(PINCH), "-o", str(tmp_path / "x.xml"), "--friction", "-1"]) == 2


HAVE_MUJOCO = importlib.util.find_spec("mujoco") is not None
needs_mujoco = pytest.mark.skipif(not HAVE_MUJOCO, reason="MuJoCo is optional: pip install '.[sim]'")


@needs_mujoco
@pytest.mark.parametrize("case", ["pinch", "mirrored", "wrap", "locked"])
def test_settles_at_the_quasi_static_equilibrium(case):
    p = load_problem(PINCH)
    d, c, R, lk = p.design, p.object_center, p.object_radius, np.full(3, np.nan)
    if case == "mirrored":
        d, c = d.mirrored(), c * np.array([-1, 1])
    elif case == "wrap":
        c, R = np.array([0.0, 0.055]), 0.03
    elif case == "locked":
        lk = np.array([np.nan, np.radians(20), np.nan])
    eq = solve_equilibrium(d, c, R, p.tendon, locked=lk)
    assert eq.converged
    q, F = settle(hand_mjcf([d], c, R, p.tendon, locked=[lk]), p.tendon, seconds=3.0)
    np.testing.assert_allclose(q, eq.q, atol=np.radians(0.2))
    np.testing.assert_allclose(F, eq.force_on_object, atol=0.02 * max(1.0, np.linalg.norm(eq.force_on_object)))


@needs_mujoco
def test_hand_settles_like_the_field():
    from finger_opt.analyses.field import hand_forces
    hp = load_hand_problem(ROOT / "problems" / "aukes2014_spacing_33.yaml")
    x = np.array([0.0, 0.07])
    hf = hand_forces(hp.hand, x[None], hp.object_radius, hp.tendon)
    q, F = settle(hand_mjcf(hp.hand.fingers, x, hp.object_radius, hp.tendon), hp.tendon, seconds=3.0)
    np.testing.assert_allclose(q[:3], hf.batches[0].q[0], atol=np.radians(0.3))
    np.testing.assert_allclose(q[3:], hf.batches[1].q[0], atol=np.radians(0.3))
    np.testing.assert_allclose(F, hf.force[0], atol=0.03 * max(1.0, np.linalg.norm(hf.force[0])))
