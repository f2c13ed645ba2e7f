"""Coupled hands in the field: which points are re-solved, and everything else unchanged bit for bit."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from conftest import sri_design

from finger_opt.analyses.coupling import (
    finger_gap_after,
    fingers_can_touch,
    superposed_finger_gaps,
    swept_boxes,
)
from finger_opt.analyses.field import force_field, hand_forces
from finger_opt.analyses.field_analysis import force_field_for_problem
from finger_opt.cli import main
from finger_opt.config.hand import hand_problem_from_text, load_hand_problem
from finger_opt.model.hand import opposed_pair
from finger_opt.model.shape import phalanx_profile
from finger_opt.statics.coupled_model import phalanx_shapes

ROOT = Path(__file__).resolve().parents[1]
SPACING_33 = ROOT / "problems" / "aukes2014_spacing_33.yaml"


def _arrays(h):
    return (h.force, h.finger_force, h.contacts, h.valid, h.ok)


def test_bundled_field_is_superposition_bit_for_bit():
    """The bundled Study II field (hand.coupled: auto) is today's superposed field, array for array."""
    p = load_hand_problem(SPACING_33)
    assert p.coupled is None
    ff = force_field_for_problem(p, progress=False)
    ref = force_field(p.hand, p.xs, p.ys, p.object_radius, p.tendon, progress=False, coupled=False)
    for a, b in zip(_arrays(ff.forces), _arrays(ref.forces)):
        assert np.array_equal(a, b)
    assert not ff.forces.coupled.any() and np.array_equal(ff.forces.superposition_force, ref.forces.force)
    assert "method" not in ff.columns()


def test_auto_re_solves_only_where_superposed_fingers_cross():
    """Auto on a coarse Study II grid: the points whose superposed fingers pass through each other
    are solved as one hand (and their answers differ); every other point is superposition's, bit for bit."""
    p = load_hand_problem(SPACING_33)
    X, Y = np.meshgrid(np.linspace(-0.06, 0.06, 5), np.linspace(0.09, 0.15, 3))
    pts = np.c_[X.ravel(), Y.ravel()]
    sup = hand_forces(p.hand, pts, p.object_radius, p.tendon, coupled=False)
    auto = hand_forces(p.hand, pts, p.object_radius, p.tendon, coupled=None)
    q = [np.where(b.converged[:, None], b.q, np.nan) for b in sup.batches]
    with np.errstate(invalid="ignore"):
        crossing = sup.ok & (superposed_finger_gaps(p.hand, q) < 0)
    assert crossing.sum() >= 3
    assert np.array_equal(auto.coupled, crossing)
    keep = np.flatnonzero(~auto.coupled)
    for a, b in zip(_arrays(auto.rows(keep)), _arrays(sup.rows(keep))):
        assert np.array_equal(a, b)
    assert np.array_equal(auto.superposition_force, sup.force)
    solved = auto.coupled & auto.ok
    assert solved.sum() >= 2
    assert np.linalg.norm(auto.force[solved] - sup.force[solved], axis=1).max() > 0.1


def test_fingers_far_apart_cannot_touch():
    far = opposed_pair(sri_design(), 0.2)
    assert not fingers_can_touch(far)
    assert fingers_can_touch(opposed_pair(sri_design(), 0.033))
    pts = np.array([[0.2, 0.05], [-0.2, 0.05]])
    a = hand_forces(far, pts, 0.02, 10.0, coupled=True)
    b = hand_forces(far, pts, 0.02, 10.0, coupled=False)
    assert not a.coupled.any() and all(np.array_equal(x, y) for x, y in zip(_arrays(a), _arrays(b)))


def test_swept_boxes_hold_every_posture():
    rng = np.random.default_rng(5)
    pad = phalanx_profile([[0.0, -0.004], [0.026, -0.004], [0.026, 0.006], [0.004, 0.008]], 0.004, path="p")
    for d in (sri_design(), sri_design().mirrored(), sri_design(profiles=(None, None, pad)).mirrored()):
        boxes = swept_boxes(d)
        for _ in range(200):
            q = rng.uniform(d.lower, d.upper)
            for j, s in enumerate(phalanx_shapes(d, q)):
                w = s.world_vertices()
                assert np.all(w[:, 0] - s.radius >= boxes[j, 0] - 1e-12) and np.all(
                    w[:, 0] + s.radius <= boxes[j, 1] + 1e-12
                )
                assert np.all(w[:, 1] - s.radius >= boxes[j, 2] - 1e-12) and np.all(
                    w[:, 1] + s.radius <= boxes[j, 3] + 1e-12
                )


def test_superposed_finger_gaps_equal_the_exact_gap():
    """The vectorised capsule gaps equal model.shape.gap where the cores are apart, and have its sign."""
    rng = np.random.default_rng(6)
    hand = opposed_pair(sri_design(), 0.02)
    q = [rng.uniform(d.lower, d.upper, (300, d.n)) for d in hand.fingers]
    g = superposed_finger_gaps(hand, q)
    exact = np.array([finger_gap_after(hand, [q[0][k], q[1][k]]) for k in range(300)])
    assert np.all(np.sign(g) == np.sign(exact))
    apart = exact > -2 * hand.fingers[0].pad_radius
    assert np.abs(g[apart] - exact[apart]).max() < 1e-12
    assert (exact < 0).sum() > 20 and (exact > 0).sum() > 20


HAND = """name: coupled-tips
hand:
  coupled: true
  finger:
    links_mm: [57, 40, 28]
    pad_radius_mm: 10
    joint_limits_deg: [[0, 120], [-20, 100], [0, 100]]
    pulley_radii_mm: [12, 8.4, 3.5]
    stiffness_Nm_per_rad: 0.063
    preload_deg: [-40, -60, -40]
  base_spacing_mm: 33
tendon_N: 20
object:
  radius_mm: 12
  center_mm: [10, 80]
field:
  x_mm: [0, 20, 2]
  y_mm: [70, 80, 2]
"""


def test_cli_field_says_how_many_points_changed(tmp_path, capsys):
    p = tmp_path / "hand.yaml"
    p.write_text(HAND)
    assert hand_problem_from_text(HAND).coupled is True
    assert main(["field", str(p), "--out", str(tmp_path / "o"), "--no-plots", "--refine", "0"]) == 0
    out = capsys.readouterr().out
    s = json.loads((tmp_path / "o" / "summary.json").read_text())
    assert s["coupled_points"] >= 4 and s["coupled_changed_points"] >= 1
    assert f"finger–finger contact: {s['coupled_points']} points solved as one hand" in out
    header = (tmp_path / "o" / "field.csv").read_text().splitlines()[0].split(",")
    assert {"method", "superposition_fx_N", "superposition_fy_N"} <= set(header)


def test_coupled_problem_exports_finger_pairs():
    pytest.importorskip("mujoco")
    from finger_opt.export.mjcf import problem_spec

    assert 'name="f0_f1_capsule1_1"' in problem_spec(hand_problem_from_text(HAND)).to_xml()
    auto = hand_problem_from_text(HAND.replace("  coupled: true\n", ""))
    assert "f0_f1_capsule" not in problem_spec(auto).to_xml()
