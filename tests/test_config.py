"""Problem files: loading, conversion to SI, and one-line errors with key paths."""

import copy
import math
from pathlib import Path

import numpy as np
import pytest
import yaml
from badconfig import assert_config_error

from finger_opt.config.problem import load_problem, parse_problem, problem_from_text
from finger_opt.errors import ConfigError
from finger_opt.units import DEG_TO_RAD

PROBLEM = Path(__file__).parents[1] / "problems" / "aukes2014_pinch.yaml"
TEXT = PROBLEM.read_text(encoding="utf-8")


def _edit(old: str, new: str) -> str:
    """The bundled file's text with one exact substring replaced (which must exist once)."""
    assert TEXT.count(old) == 1, f"{old!r} not found exactly once in the bundled problem"
    return TEXT.replace(old, new)


def _data() -> dict:
    return copy.deepcopy(yaml.safe_load(TEXT))


# ---- the bundled problem --------------------------------------------------------------------
@pytest.fixture(scope="module")
def prob():
    return load_problem(PROBLEM)


def test_bundled_problem_links_pad_base(prob):
    d = prob.design
    assert d.n == 3
    np.testing.assert_allclose(d.links, [0.057, 0.040, 0.028], rtol=0, atol=1e-15)
    assert d.pad_radius == pytest.approx(0.010, abs=1e-15)
    np.testing.assert_allclose(d.base, [0.033, 0.0], rtol=0, atol=1e-15)
    np.testing.assert_allclose(d.pulley_radii, [0.012, 0.0084, 0.0035], rtol=0, atol=1e-15)


def test_bundled_problem_angles_in_radians(prob):
    d = prob.design
    np.testing.assert_allclose(d.joint_limits, np.deg2rad([[0, 120], [-20, 100], [0, 100]]), rtol=0, atol=1e-14)
    assert d.joint_limits[0, 1] == pytest.approx(2 * math.pi / 3)
    np.testing.assert_allclose(d.preload, np.deg2rad([-40, -60, -40]), rtol=0, atol=1e-14)
    assert d.preload[1] == pytest.approx(-math.pi / 3)


def test_bundled_problem_scalar_stiffness_broadcast(prob):
    d = prob.design
    assert d.stiffness.shape == (3,)
    np.testing.assert_allclose(d.stiffness, [0.063] * 3, rtol=0, atol=1e-15)
    assert d.damping.shape == (3,)
    np.testing.assert_allclose(d.damping, [0.001] * 3, rtol=0, atol=1e-15)
    np.testing.assert_allclose(d.brake_limit, [0.3, 0.15, 0.08], rtol=0, atol=1e-15)


def test_bundled_problem_object_tendon_flexion(prob):
    assert prob.object_radius == pytest.approx(0.020, abs=1e-15)
    np.testing.assert_allclose(prob.object_center, [0.0, 0.090], rtol=0, atol=1e-15)
    assert prob.tendon == 25.0
    assert prob.design.flexion == "ccw"
    assert prob.design.mirror == 1.0
    assert np.isnan(prob.locked).all() and prob.locked.shape == (3,)
    assert prob.name == "aukes2014-pinch"
    assert prob.source == str(PROBLEM)


def test_text_and_dict_paths_agree(prob):
    a = problem_from_text(TEXT)
    b = parse_problem(_data())
    for p in (a, b):
        np.testing.assert_array_equal(p.design.links, prob.design.links)
        np.testing.assert_array_equal(p.design.joint_limits, prob.design.joint_limits)
        np.testing.assert_array_equal(p.object_center, prob.object_center)
        assert p.tendon == prob.tendon


def test_locked_deg_with_nulls():
    p = problem_from_text(TEXT + "locked_deg: [null, 30, null]\n")
    assert p.locked.shape == (3,)
    assert np.isnan(p.locked[0]) and np.isnan(p.locked[2])
    assert p.locked[1] == pytest.approx(30 * DEG_TO_RAD, abs=1e-15)


def test_locked_deg_at_limit_is_accepted():
    p = problem_from_text(TEXT + "locked_deg: [120, -20, null]\n")
    np.testing.assert_allclose(p.locked[:2], [120 * DEG_TO_RAD, -20 * DEG_TO_RAD])
    assert np.isnan(p.locked[2])


def test_flexion_cw_mirrors():
    p = problem_from_text(_edit("flexion: ccw", "flexion: cw"))
    assert p.design.flexion == "cw"
    assert p.design.mirror == -1.0


def test_stiffness_list_kept_per_joint():
    p = problem_from_text(_edit("stiffness_Nm_per_rad: 0.063", "stiffness_Nm_per_rad: [0.1, 0.2, 0.3]"))
    np.testing.assert_allclose(p.design.stiffness, [0.1, 0.2, 0.3])


def test_defaults_when_optional_keys_absent():
    d = _data()
    for k in ("base_mm", "flexion", "damping_Nms_per_rad", "brake_limit_Nm"):
        del d["finger"][k]
    del d["name"]
    p = parse_problem(d)
    np.testing.assert_array_equal(p.design.base, [0.0, 0.0])
    assert p.design.flexion == "ccw"
    np.testing.assert_array_equal(p.design.damping, [0.0, 0.0, 0.0])
    assert p.design.brake_limit is None
    assert p.name == ""


def test_name_defaults_to_file_stem(tmp_path):
    path = tmp_path / "my_pinch.yaml"
    path.write_text(_edit("name: aukes2014-pinch\n", ""), encoding="utf-8")
    assert load_problem(path).name == "my_pinch"


# ---- bad input: text edits of the bundled file -------------------------------------------------
F = "finger."
TEXT_CASES = [
    # id, text, expected prefix, keyword(s) in the message
    ("unknown-top-level", TEXT + "colour: red\n", "colour:", ["unknown key", "valid keys", "tendon_N"]),
    (
        "unknown-nested",
        _edit("  flexion: ccw\n", "  flexion: ccw\n  thickness_mm: 3\n"),
        F + "thickness_mm:",
        ["unknown key", "valid keys", "links_mm", "pad_radius_mm"],
    ),
    (
        "unknown-in-object",
        _edit("  radius_mm: 20\n", "  radius_mm: 20\n  mass_kg: 1\n"),
        "object.mass_kg:",
        ["unknown key", "radius_mm, center_mm"],
    ),
    ("duplicate-top-level", TEXT + "tendon_N: 30\n", "tendon_N:", ["duplicate key", f"line {TEXT.count(chr(10)) + 1}"]),
    (
        "duplicate-nested",
        _edit("  flexion: ccw\n", "  flexion: ccw\n  flexion: cw\n"),
        F + "flexion:",
        ["duplicate key", "line 8"],
    ),
    (
        "duplicate-in-object",
        _edit("  radius_mm: 20\n", "  radius_mm: 20\n  radius_mm: 21\n"),
        "object.radius_mm:",
        ["duplicate key"],
    ),
    ("zero-link", _edit("links_mm: [57, 40, 28]", "links_mm: [57, 0, 28]"), F + "links_mm[1]:", ["must be > 0"]),
    ("negative-link", _edit("links_mm: [57, 40, 28]", "links_mm: [57, 40, -28]"), F + "links_mm[2]:", ["must be > 0"]),
    ("empty-links", _edit("links_mm: [57, 40, 28]", "links_mm: []"), F + "links_mm:", ["at least 1 item"]),
    ("zero-pad-radius", _edit("pad_radius_mm: 10", "pad_radius_mm: 0"), F + "pad_radius_mm:", ["must be > 0"]),
    (
        "negative-pulley",
        _edit("pulley_radii_mm: [12, 8.4, 3.5]", "pulley_radii_mm: [12, -8.4, 3.5]"),
        F + "pulley_radii_mm[1]:",
        ["must be > 0"],
    ),
    (
        "limit-order",
        _edit("[-20, 100]", "[100, -20]"),
        F + "joint_limits_deg[1]:",
        ["lower limit 100", "above upper limit -20"],
    ),
    (
        "pulley-length",
        _edit("pulley_radii_mm: [12, 8.4, 3.5]", "pulley_radii_mm: [12, 8.4]"),
        F + "pulley_radii_mm:",
        ["must have 3 items", "got 2"],
    ),
    (
        "preload-length",
        _edit("preload_deg: [-40, -60, -40]", "preload_deg: [-40, -60, -40, 0]"),
        F + "preload_deg:",
        ["must have 3 items", "got 4"],
    ),
    (
        "limits-length",
        _edit("[[0, 120], [-20, 100], [0, 100]]", "[[0, 120], [-20, 100]]"),
        F + "joint_limits_deg:",
        ["must have 3 items", "got 2"],
    ),
    (
        "stiffness-length",
        _edit("stiffness_Nm_per_rad: 0.063", "stiffness_Nm_per_rad: [0.063, 0.063]"),
        F + "stiffness_Nm_per_rad:",
        ["must have 3 items", "got 2"],
    ),
    (
        "brake-length",
        _edit("brake_limit_Nm: [0.3, 0.15, 0.08]", "brake_limit_Nm: [0.3]"),
        F + "brake_limit_Nm:",
        ["must have 3 items", "got 1"],
    ),
    (
        "limit-pair-of-three",
        _edit("[-20, 100]", "[-20, 100, 5]"),
        F + "joint_limits_deg[1]:",
        ["[lower, upper]", "got 3"],
    ),
    ("nan", _edit("links_mm: [57, 40, 28]", "links_mm: [57, .nan, 28]"), F + "links_mm[1]:", ["finite"]),
    ("inf", _edit("radius_mm: 20", "radius_mm: .inf"), "object.radius_mm:", ["finite"]),
    ("minus-inf-tendon", _edit("tendon_N: 25", "tendon_N: -.inf"), "tendon_N:", ["finite"]),
    (
        "string-number",
        _edit("links_mm: [57, 40, 28]", 'links_mm: ["57", 40, 28]'),
        F + "links_mm[0]:",
        ["must be a number", "str"],
    ),
    (
        "bool-number",
        _edit("pad_radius_mm: 10", "pad_radius_mm: true"),
        F + "pad_radius_mm:",
        ["must be a number", "bool"],
    ),
    (
        "yes-is-not-a-number",
        _edit("pad_radius_mm: 10", "pad_radius_mm: yes"),
        F + "pad_radius_mm:",
        ["must be a number"],
    ),
    ("flexion-up", _edit("flexion: ccw", "flexion: up"), F + "flexion:", ["one of", "'ccw'", "'cw'"]),
    ("flexion-on", _edit("flexion: ccw", "flexion: on"), F + "flexion:", ["one of"]),
    (
        "missing-links",
        _edit("  links_mm: [57, 40, 28]           # proximal -> distal\n", ""),
        F + "links_mm:",
        ["required", "missing"],
    ),
    ("missing-tendon", _edit("tendon_N: 25\n", ""), "tendon_N:", ["required", "missing"]),
    ("missing-object", _edit("object:\n  radius_mm: 20\n  center_mm: [0, 90]", ""), "object:", ["required", "missing"]),
    ("negative-tendon", _edit("tendon_N: 25", "tendon_N: -1"), "tendon_N:", ["must be >= 0"]),
    (
        "locked-outside-limits",
        TEXT + "locked_deg: [null, 110, null]\n",
        "locked_deg[1]:",
        ["joint limits", "[-20, 100]"],
    ),
    ("locked-length", TEXT + "locked_deg: [null, 30]\n", "locked_deg:", ["must have 3 items", "got 2"]),
    (
        "center-three-items",
        _edit("center_mm: [0, 90]", "center_mm: [0, 90, 5]"),
        "object.center_mm:",
        ["at most 2 items", "got 3"],
    ),
]


@pytest.mark.parametrize("text, prefix, keywords", [c[1:] for c in TEXT_CASES], ids=[c[0] for c in TEXT_CASES])
def test_bad_problem_text(text, prefix, keywords):
    err = assert_config_error(problem_from_text, text, prefix, *keywords)
    # the exception's path attribute is the prefix without the colon
    assert err.path == prefix[:-1]


# ---- bad input: dicts through parse_problem -----------------------------------------------------
def _set(*keys, value):
    def mod(d):
        cur = d
        for k in keys[:-1]:
            cur = cur[k]
        cur[keys[-1]] = value

    return mod


def _pop(*keys):
    def mod(d):
        cur = d
        for k in keys[:-1]:
            cur = cur[k]
        del cur[keys[-1]]

    return mod


DICT_CASES = [
    ("unknown-top-level", _set("solver", value={}), "solver:", ["unknown key", "valid keys"]),
    (
        "unknown-nested",
        _set("finger", "colour", value="red"),
        "finger.colour:",
        ["unknown key", "valid keys", "links_mm"],
    ),
    ("nonpositive-link", _set("finger", "links_mm", value=[57, 40, 0.0]), "finger.links_mm[2]:", ["> 0"]),
    ("zero-pad", _set("finger", "pad_radius_mm", value=0.0), "finger.pad_radius_mm:", ["> 0"]),
    ("negative-pulley", _set("finger", "pulley_radii_mm", value=[-1, 8.4, 3.5]), "finger.pulley_radii_mm[0]:", ["> 0"]),
    (
        "limit-order",
        _set("finger", "joint_limits_deg", value=[[0, 120], [-20, 100], [50, 10]]),
        "finger.joint_limits_deg[2]:",
        ["above upper limit"],
    ),
    (
        "limits-length",
        _set("finger", "joint_limits_deg", value=[[0, 120]] * 4),
        "finger.joint_limits_deg:",
        ["3 items", "got 4"],
    ),
    (
        "stiffness-list-length",
        _set("finger", "stiffness_Nm_per_rad", value=[0.1] * 4),
        "finger.stiffness_Nm_per_rad:",
        ["3 items", "got 4"],
    ),
    (
        "stiffness-zero-entry",
        _set("finger", "stiffness_Nm_per_rad", value=[0.1, 0.0, 0.1]),
        "finger.stiffness_Nm_per_rad[1]:",
        ["> 0"],
    ),
    (
        "stiffness-scalar-zero",
        _set("finger", "stiffness_Nm_per_rad", value=0.0),
        "finger.stiffness_Nm_per_rad:",
        ["> 0"],
    ),
    ("damping-negative", _set("finger", "damping_Nms_per_rad", value=-0.1), "finger.damping_Nms_per_rad:", [">= 0"]),
    ("brake-negative", _set("finger", "brake_limit_Nm", value=[0.3, -0.1, 0.1]), "finger.brake_limit_Nm[1]:", [">= 0"]),
    (
        "brake-length",
        _set("finger", "brake_limit_Nm", value=[0.3, 0.1, 0.1, 0.1]),
        "finger.brake_limit_Nm:",
        ["3 items", "got 4"],
    ),
    (
        "limit-pair-of-three",
        _set("finger", "joint_limits_deg", value=[[0, 120, 1], [-20, 100], [0, 100]]),
        "finger.joint_limits_deg[0]:",
        ["[lower, upper]", "got 3"],
    ),
    (
        "limit-not-a-list",
        _set("finger", "joint_limits_deg", value=[[0, 120], 5, [0, 100]]),
        "finger.joint_limits_deg[1]:",
        ["must be a list", "int"],
    ),
    (
        "limit-nan",
        _set("finger", "joint_limits_deg", value=[[0, 120], [-20, float("nan")], [0, 100]]),
        "finger.joint_limits_deg[1][1]:",
        ["finite"],
    ),
    ("nan-scalar", _set("finger", "pad_radius_mm", value=float("nan")), "finger.pad_radius_mm:", ["finite"]),
    ("inf-center", _set("object", "center_mm", value=[0.0, float("inf")]), "object.center_mm[1]:", ["finite"]),
    ("inf-tendon", _set("tendon_N", value=float("inf")), "tendon_N:", ["finite"]),
    ("string-number", _set("tendon_N", value="25"), "tendon_N:", ["must be a number", "str"]),
    ("string-radius", _set("object", "radius_mm", value="20"), "object.radius_mm:", ["must be a number"]),
    ("bool-number", _set("tendon_N", value=True), "tendon_N:", ["must be a number", "bool"]),
    (
        "bool-in-list",
        _set("finger", "links_mm", value=[57, False, 28]),
        "finger.links_mm[1]:",
        ["must be a number", "bool"],
    ),
    ("scalar-for-list", _set("finger", "links_mm", value=57), "finger.links_mm:", ["must be a list"]),
    ("flexion-up", _set("finger", "flexion", value="up"), "finger.flexion:", ["one of"]),
    ("missing-links", _pop("finger", "links_mm"), "finger.links_mm:", ["missing"]),
    ("missing-pad", _pop("finger", "pad_radius_mm"), "finger.pad_radius_mm:", ["missing"]),
    ("missing-tendon", _pop("tendon_N"), "tendon_N:", ["missing"]),
    ("missing-object", _pop("object"), "object:", ["missing"]),
    ("missing-object-radius", _pop("object", "radius_mm"), "object.radius_mm:", ["missing"]),
    ("negative-tendon", _set("tendon_N", value=-0.5), "tendon_N:", [">= 0"]),
    ("locked-above", _set("locked_deg", value=[None, None, 101]), "locked_deg[2]:", ["joint limits"]),
    ("locked-below", _set("locked_deg", value=[-1, None, None]), "locked_deg[0]:", ["joint limits", "[0, 120]"]),
    ("locked-length", _set("locked_deg", value=[None] * 4), "locked_deg:", ["3 items", "got 4"]),
    ("center-three", _set("object", "center_mm", value=[0, 90, 0]), "object.center_mm:", ["at most 2"]),
    ("center-one", _set("object", "center_mm", value=[0]), "object.center_mm:", ["at least 2"]),
    ("base-three", _set("finger", "base_mm", value=[33, 0, 0]), "finger.base_mm:", ["at most 2"]),
    ("empty-links", _set("finger", "links_mm", value=[]), "finger.links_mm:", ["at least 1"]),
    ("finger-null", _set("finger", value=None), "finger:", ["mapping"]),
    ("name-not-string", _set("name", value=3), "name:", ["string"]),
]


@pytest.mark.parametrize("mod, prefix, keywords", [c[1:] for c in DICT_CASES], ids=[c[0] for c in DICT_CASES])
def test_bad_problem_dict(mod, prefix, keywords):
    data = _data()
    mod(data)
    assert_config_error(parse_problem, data, prefix, *keywords)


def test_case_ids_unique():
    assert len({c[0] for c in TEXT_CASES}) == len(TEXT_CASES)
    assert len({c[0] for c in DICT_CASES}) == len(DICT_CASES)


# ---- whole-file errors ---------------------------------------------------------------------------
@pytest.mark.parametrize(
    "text", ["- 1\n- 2\n", "just a string\n", "42\n", ""], ids=["list", "string", "number", "empty"]
)
def test_top_level_not_a_mapping(text):
    with pytest.raises(ConfigError) as ei:
        problem_from_text(text, source="p.yaml")
    msg = str(ei.value)
    assert "\n" not in msg
    assert msg.startswith("p.yaml:")
    assert "mapping" in msg and "top level" in msg


@pytest.mark.parametrize("data", [[1, 2], "x", None, 3.0])
def test_parse_problem_rejects_non_mapping(data):
    with pytest.raises(ConfigError, match="mapping"):
        parse_problem(data)


@pytest.mark.parametrize(
    "text, where",
    [
        ("finger: [1, 2\n", "line 2"),
        ("finger:\n  links_mm: [57, 40\n  pad_radius_mm: 10\n", "line "),
        ("a: b: c\n", "line 1"),
        ("\tfinger: 1\n", "line 1, column 1"),
    ],
    ids=["unclosed-bracket", "unclosed-nested", "nested-colon", "tab"],
)
def test_invalid_yaml_syntax(text, where):
    with pytest.raises(ConfigError) as ei:
        problem_from_text(text, source="bad.yaml")
    msg = str(ei.value)
    assert "\n" not in msg
    assert msg.startswith("bad.yaml: invalid YAML"), msg
    assert where in msg


def test_invalid_yaml_from_file(tmp_path):
    path = tmp_path / "broken.yaml"
    path.write_text(TEXT.replace("links_mm: [57, 40, 28]", "links_mm: [57, 40, 28"), encoding="utf-8")
    with pytest.raises(ConfigError) as ei:
        load_problem(path)
    assert str(ei.value).startswith(f"{path}: invalid YAML")


def test_duplicate_key_inside_list_item_has_index():
    text = "finger:\n  joint_limits_deg:\n    - {a: 1, a: 2}\n"
    with pytest.raises(ConfigError) as ei:
        problem_from_text(text)
    assert str(ei.value).startswith("finger.joint_limits_deg[0].a:")
    assert "duplicate key" in str(ei.value)


def test_duplicate_detected_before_type_errors():
    # a duplicate key is reported even where the rest of the file is also wrong
    text = TEXT.replace("tendon_N: 25", "tendon_N: -5\ntendon_N: 25")
    with pytest.raises(ConfigError) as ei:
        problem_from_text(text)
    assert str(ei.value).startswith("tendon_N: duplicate key")


def test_missing_file(tmp_path):
    path = tmp_path / "nope.yaml"
    with pytest.raises(ConfigError) as ei:
        load_problem(path)
    assert str(ei.value) == f"{path}: no such file"


def test_directory_instead_of_file(tmp_path):
    with pytest.raises(ConfigError) as ei:
        load_problem(tmp_path)
    assert str(ei.value).startswith(f"{tmp_path}: cannot read")


def test_non_utf8_file(tmp_path):
    path = tmp_path / "latin1.yaml"
    path.write_bytes(TEXT.replace("aukes2014-pinch", "pinç").encode("latin-1"))
    with pytest.raises(ConfigError) as ei:
        load_problem(path)
    assert str(ei.value).startswith(f"{path}: cannot read")


def test_config_error_format():
    e = ConfigError("finger.links_mm[1]", "must be > 0")
    assert str(e) == "finger.links_mm[1]: must be > 0"
    assert e.path == "finger.links_mm[1]" and e.message == "must be > 0"
    assert str(ConfigError("", "whole file")) == "whole file"
