"""Objects of real shapes and phalanx profiles in problem files: parsing to SI, and one-line errors."""

import math
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml
from badconfig import assert_config_error

from finger_opt.config.hand import hand_problem_from_text, load_hand_problem
from finger_opt.config.problem import load_problem, parse_problem, problem_from_text
from finger_opt.model.shape import box, rotation

ROOT = Path(__file__).parents[1]
PINCH = (ROOT / "problems" / "aukes2014_pinch.yaml").read_text(encoding="utf-8")
SPACING = (ROOT / "problems" / "aukes2014_spacing_33.yaml").read_text(encoding="utf-8")
CIRCLE_BLOCK = "object:\n  radius_mm: 20\n  center_mm: [0, 90]\n"
HAND_BLOCK = "object:\n  radius_mm: 45\n"


def finger_text(block: str) -> str:
    assert PINCH.count(CIRCLE_BLOCK) == 1
    return PINCH.replace(CIRCLE_BLOCK, block)


def hand_text(block: str) -> str:
    assert SPACING.count(HAND_BLOCK) == 1
    return SPACING.replace(HAND_BLOCK, block)


# ---- every bundled problem reads as before ---------------------------------------------------------
@pytest.mark.parametrize("name", ["aukes2014_pinch"])
def test_bundled_finger_objects_are_circles(name):
    p = load_problem(ROOT / "problems" / f"{name}.yaml")
    assert p.object.is_circle and p.object.angle == 0.0
    assert p.object_radius == p.spec.object.radius_mm * 1e-3
    np.testing.assert_array_equal(p.object_center, np.array(p.spec.object.center_mm) * 1e-3)
    assert p.design.profiles is None
    scene = p.scene()
    assert scene.object is p.object and scene.object_radius == p.object_radius


@pytest.mark.parametrize(
    "name",
    [
        "aukes2014_spacing_33",
        "aukes2014_spacing_60",
        "aukes2014_pullout_44mm",
        "aukes2014_hand_search",
        "aukes2014_study1",
    ],
)
def test_bundled_hand_objects_are_circles(name):
    p = load_hand_problem(ROOT / "problems" / f"{name}.yaml")
    r = p.spec.object.radius_mm * 1e-3
    assert p.object.is_circle and p.object_radius == r
    expect = np.array([0.0, r]) if p.spec.object.center_mm is None else np.array(p.spec.object.center_mm) * 1e-3
    np.testing.assert_array_equal(p.object_center, expect)
    assert p.coupled is None  # auto


# ---- boxes and polygons --------------------------------------------------------------------------
def test_box_object_in_si():
    p = problem_from_text(
        finger_text(
            "object:\n  shape: box\n  size_mm: [60, 40]\n  corner_radius_mm: 2\n  center_mm: [5, 90]\n  angle_deg: 30\n"
        )
    )
    s = p.object
    assert s.count == 4 and s.radius == pytest.approx(0.002, abs=1e-15)
    assert s.angle == pytest.approx(math.radians(30), abs=1e-15)
    np.testing.assert_allclose(s.center, [0.005, 0.090], rtol=0, atol=1e-15)
    # the outer size is the core grown by the corner radius: core 56 x 36 mm
    np.testing.assert_allclose(np.ptp(s.vertices, axis=0), [0.056, 0.036], rtol=0, atol=1e-15)
    ref = box([0.060, 0.040], 0.002, [0.005, 0.090], math.radians(30))
    np.testing.assert_allclose(s.world_vertices(), ref.world_vertices(), rtol=0, atol=1e-15)
    with pytest.raises(TypeError, match="works on circular objects only"):
        _ = p.object_radius
    with pytest.raises(TypeError, match="works on circular objects only"):
        _ = p.scene().object_radius


def test_polygon_object_and_default_centre_on_the_palm():
    tri = "[[-20, -10], [20, -10], [0, 25]]"
    p = hand_problem_from_text(
        hand_text(f"object:\n  shape: rounded_polygon\n  vertices_mm: {tri}\n  corner_radius_mm: 3\n  angle_deg: 90\n")
    )
    s = p.object
    assert s.count == 3 and s.radius == pytest.approx(0.003)
    # resting on the palm: the lowest point of the grown outline is at y = 0
    low = (s.vertices @ rotation(s.angle).T)[:, 1].min() + s.center[1] - s.radius
    assert low == pytest.approx(0.0, abs=1e-15) and s.center[0] == 0.0


def test_hand_coupled_key():
    assert hand_problem_from_text(SPACING.replace("hand:\n", "hand:\n  coupled: true\n", 1)).coupled is True
    assert hand_problem_from_text(SPACING.replace("hand:\n", "hand:\n  coupled: false\n", 1)).coupled is False
    assert hand_problem_from_text(SPACING.replace("hand:\n", "hand:\n  coupled: auto\n", 1)).coupled is None


def test_profiles_in_phalanx_frames():
    pad = "  profiles:\n    - null\n    - null\n    - {vertices_mm: [[0, 0], [28, 0], [28, 6], [0, 6]], radius_mm: 4}\n"
    p = problem_from_text(PINCH.replace("  brake_limit_Nm:", pad + "  brake_limit_Nm:", 1))
    prof = p.design.profiles
    assert prof[0] is None and prof[1] is None
    np.testing.assert_allclose(prof[2].vertices, np.array([[0, 0], [28, 0], [28, 6], [0, 6]]) * 1e-3, atol=1e-15)
    assert prof[2].radius == pytest.approx(0.004)
    assert p.design.profiled
    none = problem_from_text(PINCH.replace("  brake_limit_Nm:", "  profiles: [null, null, null]\n  brake_limit_Nm:", 1))
    assert none.design.profiles is None and not none.design.profiled


# ---- one line naming the key path ----------------------------------------------------------------
BAD_OBJECTS = [
    ("object:\n  shape: triangle\n  center_mm: [0, 90]\n", "object.shape:", ["circle", "box", "rounded_polygon"]),
    ("object:\n  shape: box\n  center_mm: [0, 90]\n", "object.size_mm:", ["required key is missing", "box"]),
    (
        "object:\n  shape: box\n  size_mm: [60, 40]\n  radius_mm: 3\n  center_mm: [0, 90]\n",
        "object.radius_mm:",
        ["not a key of a box", "size_mm, corner_radius_mm, center_mm, angle_deg"],
    ),
    (
        "object:\n  shape: box\n  size_mm: [60, 40]\n  mass_kg: 1\n  center_mm: [0, 90]\n",
        "object.mass_kg:",
        ["unknown key", "valid keys: shape, size_mm, corner_radius_mm, center_mm, angle_deg"],
    ),
    (
        "object:\n  shape: box\n  size_mm: [60, 40]\n  corner_radius_mm: 21\n  center_mm: [0, 90]\n",
        "object.corner_radius_mm:",
        ["half of object.size_mm[1]"],
    ),
    ("object:\n  shape: box\n  size_mm: [60, -4]\n  center_mm: [0, 90]\n", "object.size_mm[1]:", ["must be > 0"]),
    (
        "object:\n  shape: rounded_polygon\n  vertices_mm: [[0, 0], [0, 10], [10, 0]]\n  center_mm: [0, 90]\n",
        "object.vertices_mm",
        ["clockwise"],
    ),
    (
        "object:\n  shape: rounded_polygon\n  vertices_mm: [[0, 0], [10, 0, 1], [0, 10]]\n  center_mm: [0, 90]\n",
        "object.vertices_mm[1]:",
        ["[x, y]"],
    ),
    (
        "object:\n  radius_mm: 20\n  angle_deg: 10\n  center_mm: [0, 90]\n",
        "object.angle_deg:",
        ["not a key of a circle"],
    ),
    (
        "object:\n  shape: box\n  size_mm: [60, 40]\n  center_mm: [0, 90]\n  angle_deg: .nan\n",
        "object.angle_deg:",
        ["finite"],
    ),
]


@pytest.mark.parametrize("block, key, words", BAD_OBJECTS, ids=[b[1] + str(i) for i, b in enumerate(BAD_OBJECTS)])
def test_bad_object_is_one_line(block, key, words):
    assert_config_error(problem_from_text, finger_text(block), key, *words)


def test_box_into_the_palm_is_refused():
    block = "object:\n  shape: box\n  size_mm: [60, 40]\n  center_mm: [0, 10]\n  angle_deg: 90\n"
    assert_config_error(hand_problem_from_text, hand_text(block), "object.center_mm[1]:", ">= 30", "overlap the palm")


def test_bad_profiles_are_one_line():
    def with_profiles(text):
        return PINCH.replace("  brake_limit_Nm:", text + "  brake_limit_Nm:", 1)

    assert_config_error(
        problem_from_text, with_profiles("  profiles: [null, null]\n"), "finger.profiles:", "must have 3 items"
    )
    sharp = "  profiles: [null, null, {vertices_mm: [[0, 0], [28, 0], [28, 6]], radius_mm: 0}]\n"
    assert_config_error(problem_from_text, with_profiles(sharp), "finger.profiles[2].radius_mm:", "must be > 0")
    cw = "  profiles: [null, null, {vertices_mm: [[0, 0], [28, 6], [28, 0]], radius_mm: 2}]\n"
    assert_config_error(problem_from_text, with_profiles(cw), "finger.profiles[2].vertices_mm", "clockwise")
    extra = "  profiles: [null, null, {vertices_mm: [[0, 0], [28, 0], [28, 6]], radius_mm: 2, shell: 1}]\n"
    assert_config_error(problem_from_text, with_profiles(extra), "finger.profiles[2].shell:", "unknown key")


def test_cli_refuses_a_bad_box_with_exit_code_2(tmp_path):
    f = tmp_path / "bad.yaml"
    f.write_text(
        finger_text("object:\n  shape: box\n  size_mm: [60, 40]\n  corner_radius_mm: 30\n  center_mm: [0, 90]\n")
    )
    r = subprocess.run(
        [sys.executable, "-m", "finger_opt", "equilibrium", str(f)], capture_output=True, text=True, check=False
    )
    assert r.returncode == 2, r.stderr[-2000:]
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and "object.corner_radius_mm: must be <= half of object.size_mm[1]" in lines[0], r.stderr


def test_an_analysis_for_circles_refuses_a_box_in_one_line(tmp_path):
    """An analysis that reads a circle's radius refuses another shape with one line at object.shape."""
    f = tmp_path / "box.yaml"
    f.write_text(finger_text("object:\n  shape: box\n  size_mm: [40, 40]\n  center_mm: [0, 90]\n"))
    r = subprocess.run(
        [sys.executable, "-m", "finger_opt", "sensitivity", str(f)], capture_output=True, text=True, check=False
    )
    assert r.returncode == 2, r.stderr[-2000:]
    assert r.stderr.strip().splitlines() == [
        "finger-opt: object.shape: the state of exact derivatives and Monte Carlo samples (sensitivity, "
        "tolerance, refine) works on circular objects only (shape: circle); this object is a 4-vertex outline"
    ]


def test_readme_object_and_profile_examples_parse():
    """The README's examples of the new keys are valid problem-file text."""
    readme = (ROOT / "README.md").read_text(encoding="utf-8")
    block = re.search(r"The object is a circle unless.*?```yaml\n(.*?)```", readme, re.S).group(1)
    entries = re.split(r"\n(?=object:)", block.strip())
    assert len(entries) == 3, entries
    for entry in entries:
        data = yaml.safe_load(PINCH)
        data["object"] = yaml.safe_load(entry)["object"]
        assert parse_problem(data).object.count in (1, 3, 4)
    line = re.search(r"^  profiles: (\[.*\])\s+#", readme, re.M).group(1)
    data = yaml.safe_load(PINCH)
    data["finger"]["profiles"] = yaml.safe_load(line)
    assert parse_problem(data).design.profiles[2].count == 4
