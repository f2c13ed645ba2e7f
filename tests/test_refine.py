"""Gradient-based refinement of a study's design (studies.refine) and its command, end to end.

A 3 × 3 grid of Study I around its knee (β1 = 0.7, β2 = 0.3) is swept into a temporary folder;
the refinement of the knee's fingertip force under the ε-constraint on its pull-in force must
improve on it, stay within the grid's bounds and the constraints, record every iterate, stop
where the metrics have a kink (the middle phalanx starts to touch the 70 mm object) and say so,
and appear in the study's report.
"""

from __future__ import annotations

import json
import subprocess
import sys

import pandas as pd
import pytest
import yaml
from conftest import ROOT

STUDY = {
    "name": "refine_small",
    "problem": str(ROOT / "problems/aukes2014_study1.yaml"),
    "parameters": [{"path": "beta1", "values": [0.65, 0.7, 0.75]}, {"path": "beta2", "values": [0.25, 0.3, 0.35]}],
    "metrics": ["pull_in_N", "tip_force_N"],
    "objectives": {"pull_in_N": "maximize", "tip_force_N": "maximize"},
    "constraints": [{"metric": "pull_in_N", "min": 0}],
    "report": {"designs": False},
    "tolerances": {
        "samples": 200,
        "seed": 1,
        "quantities": {"hand.finger.links_mm": 0.2, "hand.finger.pulley_radii_mm": 0.05},
    },
}


def _run(*args, cwd):
    return subprocess.run([sys.executable, "-m", "finger_opt", *args], cwd=cwd, capture_output=True, text=True)


@pytest.fixture(scope="module")
def swept(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("refine")
    (tmp / "study.yaml").write_text(yaml.safe_dump(STUDY))
    r = _run("sweep", "study.yaml", "--results-dir", "res", cwd=tmp)
    assert r.returncode == 0, r.stderr
    return tmp


def test_refine_improves_the_knee_under_its_epsilon_constraint(swept):
    table = pd.read_parquet(swept / "res/refine_small/results.parquet")
    start = int(table[(table.beta1 == 0.7) & (table.beta2 == 0.3)]["index"].iloc[0])
    r = _run(
        "refine",
        "study.yaml",
        "--from",
        str(start),
        "--objective",
        "tip_force_N",
        "--results-dir",
        "res",
        "--json",
        cwd=swept,
    )
    assert r.returncode == 0, r.stderr
    out = json.loads(r.stdout)["refinements"][0]
    a, b = out["start_design"], out["refined"]
    assert b["tip_force_N"] > a["tip_force_N"] + 0.1  # about +0.13 N
    assert b["pull_in_N"] >= a["pull_in_N"] * (1 - 1e-10)  # the ε-constraint holds
    assert 0.65 <= b["beta1"] <= 0.75 and 0.25 <= b["beta2"] <= 0.35
    assert "contact on phalanx 2" in out["stop"] and "not differentiable" in out["stop"]
    assert out["evaluations"] <= 30
    path = pd.read_csv(swept / "res/refine_small/refine.csv")
    assert len(path) == out["iterations"] + 1 and path["refined"].sum() == 1
    # iterates may cut a curved constraint a little (the merit function allows it); the refined one meets it
    assert (path["pull_in_N"] >= a["pull_in_N"] * (1 - 1e-3)).all()
    assert bool(path.loc[path["refined"], "feasible"].iloc[0])
    md = (swept / "res/refine_small/report.md").read_text()
    assert "## Refinement" in md and "Refined (finger-opt refine" in md


def test_refine_the_front_and_the_report_cards(swept):
    r = _run("refine", "study.yaml", "--front", "--results-dir", "res", cwd=swept)
    assert r.returncode == 0, r.stderr
    ref = json.loads((swept / "res/refine_small/refine.json").read_text())["refinements"]
    front = json.loads((swept / "res/refine_small/decision.json").read_text())["front"]
    assert [x["start"] for x in ref] == front
    for x in ref:
        assert x["refined"]["pull_in_N"] >= x["start_design"]["pull_in_N"] - 1e-9
        assert x["refined"]["tip_force_N"] >= x["start_design"]["tip_force_N"] * (1 - 1e-10)
    md = (swept / "res/refine_small/report.md").read_text()
    assert "Exact sensitivities" in md and "Tolerance analysis" in md and "front before and after" in md
    sens = json.loads((swept / "res/refine_small/sensitivities.json").read_text())
    knee = f"design_{json.loads((swept / 'res/refine_small/decision.json').read_text())['knee']}"
    assert set(sens[knee]["gradient"]["pull_in_N"]) == {"beta1", "beta2"}


def test_tolerance_and_sensitivity_of_a_study_design(swept):
    r = _run("tolerance", "study.yaml", "--from", "knee", "--results-dir", "res", "--json", cwd=swept)
    assert r.returncode == 0, r.stderr
    out = json.loads(r.stdout)
    assert out["samples"] == 200 and out["constraints"][0]["metric"] == "pull_in_N"
    assert 0.0 <= out["constraints"][0]["probability"] <= 1.0
    r = _run("sensitivity", "study.yaml", "--from", "knee", "--results-dir", "res", "--json", cwd=swept)
    assert r.returncode == 0, r.stderr
    assert json.loads(r.stdout)["parameters"] == ["beta1", "beta2"]


def test_refine_refuses(swept):
    r = _run("refine", "study.yaml", "--objective", "max_pull_in_N", "--results-dir", "res", cwd=swept)
    assert r.returncode == 2 and "--objective: must be one of the study's objectives" in r.stderr
    r = _run("refine", "study.yaml", "--from", "99", "--results-dir", "res", cwd=swept)
    assert r.returncode == 2 and "design 99 is not in the study's results" in r.stderr
    r = _run("refine", "study.yaml", "--results-dir", "elsewhere", cwd=swept)
    assert r.returncode == 2 and "run finger-opt sweep" in r.stderr
