"""Every ``finger-opt`` command run as a person runs it, on a small bundled problem: what it prints,
what it writes and its exit status.  A command in the table without a case here fails the suite."""

from __future__ import annotations

import json

import pytest
import yaml
from conftest import ROOT

from finger_opt.cli import COMMANDS, build_parser, main

PINCH = ROOT / "problems" / "aukes2014_pinch.yaml"


def _hand(tmp_path):
    """The hand-search problem with a short pull (one direction, 10 N limit) and friction."""
    d = yaml.safe_load((ROOT / "problems" / "aukes2014_hand_search.yaml").read_text())
    d["pullout"] = {"angles_deg": [0], "increment_N": 0.25, "max_force_N": 10, "tolerance_N": 0.05}
    d["friction"] = {"mu": 0.3}
    p = tmp_path / "hand.yaml"
    p.write_text(yaml.safe_dump(d))
    return p


def _focus(tmp_path):
    d = yaml.safe_load((ROOT / "problems" / "zayas1992_robust_50deg.yaml").read_text())
    d["focus"]["map"] = {"half_width_radii": 0.3, "points": 41}
    d["focus"]["rotation_deg"] = {"start": 50, "stop": 0, "count": 3}
    p = tmp_path / "focus.yaml"
    p.write_text(yaml.safe_dump(d))
    return p


STUDY = f"""
name: tiny
problem: {PINCH}
parameters:
  - {{path: beta1, values: [0.5, 0.7]}}
metrics: [tip_force_N, tendon_travel_mm]
objectives: {{tip_force_N: maximize, tendon_travel_mm: minimize}}
search:
  parameters:
    - {{path: beta1, low: 0.4, high: 0.9}}
  sampler: random
  n_trials: 2
  seed: 3
report: {{designs: false}}
"""


def _study(tmp_path):
    p = tmp_path / "tiny.yaml"
    p.write_text(STUDY)
    return p


def _run(capsys, *argv):
    rc = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return rc, out, err


def case_equilibrium(tmp_path, capsys):
    rc, out, err = _run(capsys, "equilibrium", PINCH, "--json")
    assert rc == 0 and err == ""
    assert json.loads(out)["converged"] is True


def case_brakes(tmp_path, capsys):
    rc, out, _ = _run(capsys, "brakes", PINCH, "--out", tmp_path / "b")
    assert rc == 0 and "required brake torque" in out
    assert (tmp_path / "b" / "aukes2014-pinch_brakes.csv").is_file()


def case_field(tmp_path, capsys):
    rc, out, _ = _run(
        capsys, "field", ROOT / "problems" / "aukes2014_study1.yaml", "--out", tmp_path / "f", "--no-plots"
    )
    assert rc == 0 and "pull-in at" in out and "acquisition (palm goal)" in out
    summary = json.loads((tmp_path / "f" / "summary.json").read_text())
    assert summary["n_points"] == 35 and summary["pull_in_N"] > 0


def case_pullout(tmp_path, capsys):
    hand = _hand(tmp_path)
    rc, out, _ = _run(capsys, "pullout", hand, "--frictionless", "--json")
    assert rc == 0
    data = json.loads(out)
    assert data["runs"][0]["angles_deg"] == [0.0] and data["runs"][0]["pullout_N"][0] > 0
    rc, out, _ = _run(capsys, "pullout", hand, "--out", tmp_path / "p", "--no-plots")
    assert rc == 0 and "frictional pullout" in out
    assert {p.name for p in (tmp_path / "p").iterdir()} == {"pullout.csv", "trajectories.csv", "pullout.json"}


def case_focus(tmp_path, capsys):
    rc, out, _ = _run(capsys, "focus", _focus(tmp_path), "--out", tmp_path / "z", "--no-plots")
    assert rc == 0 and "robust maximum moment" in out and "most robust focus" in out
    assert (tmp_path / "z" / "focus_map.csv").is_file()


def case_export_mjcf(tmp_path, capsys):
    rc, out, _ = _run(capsys, "export-mjcf", PINCH, "-o", tmp_path / "pinch.xml")
    assert rc == 0 and (tmp_path / "pinch.xml").read_text().startswith("<mujoco")
    # a focus file has no MuJoCo model: one line saying so, naming the kinds that have one
    rc, out, err = _run(capsys, "export-mjcf", _focus(tmp_path), "-o", tmp_path / "focus.xml")
    assert rc == 2 and out == "" and not (tmp_path / "focus.xml").exists()
    assert err.strip().endswith(
        "export-mjcf takes a finger problem file (finger:) or a hand problem file "
        "(hand:); this is a focus problem file (focus:)"
    ), err


def case_verify(tmp_path, capsys):
    rc, out, _ = _run(capsys, "verify", PINCH, "--json")
    assert rc == 0 and json.loads(out)["agrees"] is True
    rc, _, err = _run(capsys, "verify", PINCH, "--pullout")
    assert rc == 2 and "--pullout: needs a hand problem file" in err


def case_sweep(tmp_path, capsys):
    rc, out, _ = _run(capsys, "sweep", _study(tmp_path), "--results-dir", tmp_path / "r")
    assert rc == 0 and "sweep tiny: 2 points evaluated" in out and "recommended designs" in out
    assert (tmp_path / "r" / "tiny" / "report.md").is_file()


def case_search(tmp_path, capsys):
    rc, out, _ = _run(capsys, "search", _study(tmp_path), "--results-dir", tmp_path / "r", "--no-report")
    assert rc == 0 and "search tiny: 2 trials evaluated" in out
    assert not (tmp_path / "r" / "tiny" / "report.md").exists()


def case_report(tmp_path, capsys):
    assert _run(capsys, "sweep", _study(tmp_path), "--results-dir", tmp_path / "r", "--no-report")[0] == 0
    folder = tmp_path / "r" / "tiny"
    rc, out, _ = _run(capsys, "report", folder)
    assert rc == 0 and f"written {folder / 'report.html'}" in out
    rc, _, err = _run(capsys, "report", tmp_path)
    assert rc == 2 and "is not a study results folder" in err


def case_metrics(tmp_path, capsys):
    from finger_opt.objectives import REGISTRY

    rc, out, _ = _run(capsys, "metrics", "--json")
    rows = json.loads(out)
    assert rc == 0 and {r["name"].split("[")[0] for r in rows} == set(REGISTRY)
    rc, out, _ = _run(capsys, "metrics")
    lines = out.splitlines()
    assert rc == 0 and len(lines) == len(REGISTRY)
    assert any(ln.startswith("pullout_N[pull angle, deg]") and "maximize" in ln for ln in lines)


def case_sensitivity(tmp_path, capsys):
    rc, out, _ = _run(
        capsys, "sensitivity", PINCH, "--metrics", "tip_force_N", "--params", "finger.links_mm[0],beta1", "--json"
    )
    d = json.loads(out)
    assert rc == 0 and d["parameters"] == ["finger.links_mm[0]", "beta1"] and d["smooth"]["tip_force_N"]
    assert set(d["gradient"]["tip_force_N"]) == {"finger.links_mm[0]", "beta1"}
    rc, out, _ = _run(capsys, "sensitivity", PINCH, "--metrics", "tip_force_N", "--params", "beta1")
    assert rc == 0 and "∂ metric / ∂ parameter" in out and "tip_force_N [N]" in out


def case_tolerance(tmp_path, capsys):
    p = tmp_path / "pinch.yaml"
    data = yaml.safe_load(open(PINCH).read())
    data["tolerances"] = {"samples": 20, "seed": 2, "quantities": {"finger.links_mm": 0.2, "tendon_N": "2%"}}
    p.write_text(yaml.safe_dump(data))
    rc, out, _ = _run(capsys, "tolerance", p, "--metrics", "tip_force_N", "--json")
    d = json.loads(out)
    assert (
        rc == 0 and d["samples"] == 20 and d["metrics"][0]["low"] < d["metrics"][0]["nominal"] < d["metrics"][0]["high"]
    )
    rc, _, err = _run(capsys, "tolerance", PINCH)
    assert rc == 2 and "no tolerances: block" in err


def case_refine(tmp_path, capsys):
    assert _run(capsys, "sweep", _study(tmp_path), "--results-dir", tmp_path / "r", "--no-report")[0] == 0
    rc, out, _ = _run(
        capsys,
        "refine",
        _study(tmp_path),
        "--from",
        "0",
        "--objective",
        "tip_force_N",
        "--max-iter",
        "3",
        "--results-dir",
        tmp_path / "r",
        "--no-report",
        "--json",
    )
    r = json.loads(out)["refinements"][0]
    assert rc == 0 and r["start"] == 0 and r["refined"]["tip_force_N"] >= r["start_design"]["tip_force_N"]
    assert (tmp_path / "r" / "tiny" / "refine.csv").is_file()


CASES = {name[len("case_") :].replace("_", "-"): fn for name, fn in globals().items() if name.startswith("case_")}


def test_every_command_has_a_case():
    assert set(CASES) == set(COMMANDS)


@pytest.mark.parametrize("command", sorted(CASES))
def test_command(command, tmp_path, capsys):
    CASES[command](tmp_path, capsys)


@pytest.mark.parametrize("command", sorted(COMMANDS))
def test_command_help(command, capsys):
    """``finger-opt COMMAND --help`` exits 0 and shows the command's description (and examples)."""
    with pytest.raises(SystemExit) as e:
        build_parser().parse_args([command, "--help"])
    out = capsys.readouterr().out
    assert e.value.code == 0 and out.startswith(f"usage: finger-opt {command}")
    cls = COMMANDS[command]
    assert (cls.description or cls.help).split()[0] in out
