"""The ``finger-opt`` command line: output formats, exit status, one-line user errors."""

import json
import math
import subprocess
import sys
from pathlib import Path

import pytest

from finger_opt.cli import main

ROOT = Path(__file__).parents[1]
PROBLEM = ROOT / "problems" / "aukes2014_pinch.yaml"
TEXT = PROBLEM.read_text(encoding="utf-8")
PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


def _write(tmp_path, text, name="problem.yaml"):
    path = tmp_path / name
    path.write_text(text, encoding="utf-8")
    return path


def _edit(old, new):
    assert TEXT.count(old) == 1
    return TEXT.replace(old, new)


def _run_json(capsys, path):
    rc = main(["equilibrium", str(path), "--json"])
    out, err = capsys.readouterr()
    lines = [ln for ln in out.splitlines() if ln.strip()]
    assert len(lines) == 1, out
    return rc, json.loads(lines[0]), err


def _is_vec2(v):
    return isinstance(v, list) and len(v) == 2 and all(isinstance(x, float) and math.isfinite(x) for x in v)


# ---- --json --------------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def bundled_json():
    """One in-process solve of the bundled problem, shared by the JSON-shape tests."""
    import contextlib
    import io

    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        rc = main(["equilibrium", str(PROBLEM), "--json"])
    return rc, out.getvalue(), err.getvalue()


def test_json_is_exactly_one_object(bundled_json):
    rc, out, err = bundled_json
    assert rc == 0
    assert err == ""
    assert out.endswith("\n") and out.count("\n") == 1
    data = json.loads(out)  # raises on anything but a single JSON document
    assert isinstance(data, dict)


def test_json_keys_and_types(bundled_json):
    data = json.loads(bundled_json[1])
    for key in ("converged", "q_deg", "residual_Nm", "contacts", "force_on_object_N", "joint_limit_torque_Nm"):
        assert key in data, key
    assert data["converged"] is True
    q = data["q_deg"]
    assert isinstance(q, list) and len(q) == 3
    assert all(isinstance(v, float) and math.isfinite(v) for v in q)
    assert isinstance(data["residual_Nm"], float)
    assert 0 <= data["residual_Nm"] <= 1e-9
    assert _is_vec2(data["force_on_object_N"])
    jl = data["joint_limit_torque_Nm"]
    assert isinstance(jl, list) and len(jl) == 3 and all(isinstance(v, float) for v in jl)


def test_json_contacts(bundled_json):
    data = json.loads(bundled_json[1])
    contacts = data["contacts"]
    assert isinstance(contacts, list) and len(contacts) >= 1
    for c in contacts:
        assert isinstance(c, dict)
        for key in ("phalanx", "point_mm", "normal", "normal_force_N", "force_on_object_N"):
            assert key in c, key
        assert isinstance(c["phalanx"], int) and 1 <= c["phalanx"] <= 3
        assert _is_vec2(c["point_mm"]) and _is_vec2(c["normal"]) and _is_vec2(c["force_on_object_N"])
        assert math.hypot(*c["normal"]) == pytest.approx(1.0, abs=1e-9)
        assert c["normal_force_N"] > 0
        # force on the object = normal force along the contact normal (frictionless)
        assert c["force_on_object_N"] == pytest.approx([c["normal_force_N"] * n for n in c["normal"]], abs=1e-9)
    # the resultant is the sum of the contact forces
    total = [sum(c["force_on_object_N"][i] for c in contacts) for i in range(2)]
    assert data["force_on_object_N"] == pytest.approx(total, abs=1e-9)


def test_json_units_are_user_units(bundled_json):
    data = json.loads(bundled_json[1])
    # angles in degrees within the (degree) joint limits of the file, not radians
    limits = [[0, 120], [-20, 100], [0, 100]]
    for q, (lo, hi) in zip(data["q_deg"], limits):
        assert lo - 1e-6 <= q <= hi + 1e-6
    assert max(abs(v) for v in data["q_deg"]) > 2 * math.pi  # radians would all be small
    # contact points in mm on the 20 mm radius object centred at (0, 90) mm
    for c in data["contacts"]:
        x, y = c["point_mm"]
        assert math.hypot(x - 0.0, y - 90.0) == pytest.approx(20.0, abs=1e-3)


# ---- table view ------------------------------------------------------------------------------------
def test_table_view(capsys):
    rc = main(["equilibrium", str(PROBLEM)])
    out, err = capsys.readouterr()
    assert rc == 0
    assert err == ""
    assert "eq. 25 residual" in out
    assert "aukes2014-pinch" in out
    assert "resultant force on object" in out
    with pytest.raises(json.JSONDecodeError):
        json.loads(out)


# ---- --plot ----------------------------------------------------------------------------------------
def test_plot_writes_png(tmp_path, capsys):
    png = tmp_path / "out" / "pinch.png"
    rc = main(["equilibrium", str(PROBLEM), "--plot", str(png)])
    out, err = capsys.readouterr()
    assert rc == 0
    assert png.is_file() and png.stat().st_size > 1000
    assert png.read_bytes()[:8] == PNG_MAGIC
    assert str(png) in out
    # no temporary files left beside the plot
    assert sorted(p.name for p in png.parent.iterdir()) == ["pinch.png"]


def test_plot_with_json_keeps_stdout_pure(tmp_path, capsys):
    png = tmp_path / "pinch.png"
    rc = main(["equilibrium", str(PROBLEM), "--json", "--plot", str(png)])
    out, _ = capsys.readouterr()
    assert rc == 0
    assert json.loads(out)["converged"] is True
    assert png.read_bytes()[:8] == PNG_MAGIC


# ---- user errors: exit 2, one stderr line, no traceback ---------------------------------------------
BAD = [
    ("link", _edit("links_mm: [57, 40, 28]", "links_mm: [57, -40, 28]"), "finger.links_mm[1]: must be > 0"),
    ("unknown", TEXT + "colour: red\n", "colour: unknown key"),
    ("duplicate", _edit("  flexion: ccw\n", "  flexion: ccw\n  flexion: cw\n"), "finger.flexion: duplicate key"),
    ("yaml", _edit("center_mm: [0, 90]", "center_mm: [0, 90"), "invalid YAML"),
    ("locked", TEXT + "locked_deg: [200, null, null]\n", "locked_deg[0]:"),
]


@pytest.mark.parametrize("text, needle", [b[1:] for b in BAD], ids=[b[0] for b in BAD])
def test_bad_problem_exit_2(tmp_path, capsys, text, needle):
    path = _write(tmp_path, text)
    rc = main(["equilibrium", str(path), "--json"])
    out, err = capsys.readouterr()
    assert rc == 2
    assert out == ""
    lines = err.splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith("finger-opt: ")
    assert needle in lines[0]
    assert "Traceback" not in err


def test_bad_problem_writes_no_plot(tmp_path, capsys):
    path = _write(tmp_path, _edit("pad_radius_mm: 10", "pad_radius_mm: 0"))
    png = tmp_path / "never.png"
    assert main(["equilibrium", str(path), "--plot", str(png)]) == 2
    assert "finger.pad_radius_mm" in capsys.readouterr().err
    assert not png.exists()


def test_missing_file_exit_2(tmp_path, capsys):
    path = tmp_path / "does_not_exist.yaml"
    rc = main(["equilibrium", str(path)])
    out, err = capsys.readouterr()
    assert rc == 2
    assert out == ""
    assert err == f"finger-opt: {path}: no such file\n"


# ---- analysis without a valid answer: exit 1 --------------------------------------------------------
def test_object_overlapping_palm_exit_1(tmp_path, capsys):
    # radius 20 mm, centre y = 10 mm < radius: the object cuts the palm (y = 0)
    path = _write(tmp_path, _edit("center_mm: [0, 90]", "center_mm: [0, 10]"))
    rc, data, err = _run_json(capsys, path)
    assert rc == 1
    assert err == ""
    assert data["converged"] is False
    assert "palm" in data["reason"]
    assert data["q_deg"] is None and data["contacts"] == []


def test_object_overlapping_palm_table(tmp_path, capsys):
    path = _write(tmp_path, _edit("center_mm: [0, 90]", "center_mm: [0, 10]"))
    rc = main(["equilibrium", str(path)])
    out, err = capsys.readouterr()
    assert rc == 1
    assert "palm" in out
    assert "Traceback" not in err


def test_object_overlapping_open_finger_exit_1(tmp_path, capsys):
    # the open finger lies along the palm's +x axis from (33, 0) mm; an object
    # resting on the palm right above the proximal phalanx overlaps it
    path = _write(tmp_path, _edit("center_mm: [0, 90]", "center_mm: [60, 21]"))
    rc, data, _ = _run_json(capsys, path)
    assert rc == 1
    assert data["converged"] is False
    assert "open finger" in data["reason"]


# ---- help and argument errors ------------------------------------------------------------------------
@pytest.mark.parametrize("argv", [["--help"], ["equilibrium", "--help"]], ids=["main", "equilibrium"])
def test_help(capsys, argv):
    with pytest.raises(SystemExit) as ei:
        main(argv)
    assert ei.value.code == 0
    out = capsys.readouterr().out
    assert "example" in out
    assert "finger-opt equilibrium" in out


def test_unknown_subcommand_exit_2(capsys):
    with pytest.raises(SystemExit) as ei:
        main(["frobnicate", str(PROBLEM)])
    assert ei.value.code == 2
    err = capsys.readouterr().err
    assert err.startswith("finger-opt: ")
    assert len(err.splitlines()) == 1
    assert "frobnicate" in err


def test_no_subcommand_exit_2(capsys):
    with pytest.raises(SystemExit) as ei:
        main([])
    assert ei.value.code == 2
    err = capsys.readouterr().err
    assert err.startswith("finger-opt: ") and len(err.splitlines()) == 1


def test_missing_problem_argument_exit_2(capsys):
    with pytest.raises(SystemExit) as ei:
        main(["equilibrium"])
    assert ei.value.code == 2
    assert len(capsys.readouterr().err.splitlines()) == 1


# ---- as a real process --------------------------------------------------------------------------------
def _proc(*args, cwd=None):
    return subprocess.run(
        [sys.executable, "-m", "finger_opt", *args], capture_output=True, text=True, timeout=120, cwd=cwd
    )


def test_subprocess_json(tmp_path):
    r = _proc("equilibrium", str(PROBLEM), "--json", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    assert r.stdout.count("\n") == 1
    data = json.loads(r.stdout)
    assert data["converged"] is True and len(data["q_deg"]) == 3
    assert data["residual_Nm"] <= 1e-9


def test_subprocess_bad_file(tmp_path):
    path = _write(tmp_path, _edit("pulley_radii_mm: [12, 8.4, 3.5]", "pulley_radii_mm: [12, 8.4]"))
    r = _proc("equilibrium", str(path), cwd=tmp_path)
    assert r.returncode == 2
    assert r.stdout == ""
    assert "Traceback" not in r.stderr
    lines = r.stderr.splitlines()
    assert len(lines) == 1
    assert lines[0].startswith("finger-opt: finger.pulley_radii_mm: ")


def test_subprocess_unknown_subcommand(tmp_path):
    r = _proc("frobnicate", cwd=tmp_path)
    assert r.returncode == 2
    assert "Traceback" not in r.stderr
    assert r.stderr.startswith("finger-opt: ")
