"""Tolerance analysis (studies.tolerance, studies.montecarlo, config.tolerances) and its command."""

from __future__ import annotations

import copy
import json
import subprocess
import sys

import pytest
import yaml
from conftest import ROOT

from finger_opt.config.problem import parse_problem
from finger_opt.config.tolerances import TolerancesSpec
from finger_opt.errors import ConfigError
from finger_opt.objectives.evaluation import evaluate
from finger_opt.objectives.registry import resolve
from finger_opt.studies import parameters as P
from finger_opt.studies.montecarlo import deviations, evaluate_states, sample_evaluation
from finger_opt.studies.tolerance import coordinates, resolve_tolerances, tolerance_analysis

PINCH_TOL = {
    "finger.links_mm": 0.2,
    "finger.pulley_radii_mm[0]": 0.05,
    "finger.stiffness_Nm_per_rad": "5%",
    "finger.preload_deg": 1.0,
    "object.center_mm[1]": 0.5,
    "tendon_N": "2%",
}


def _pinch():
    return yaml.safe_load((ROOT / "problems/aukes2014_pinch.yaml").read_text())


def test_monte_carlo_samples_are_the_files_they_stand_for():
    """A sample moves the SI state along the coordinates' directions; the same deviations written
    into the problem file (its units) and evaluated as a study would give the same metrics."""
    data = _pinch()
    spec = TolerancesSpec(quantities=PINCH_TOL)
    tols = resolve_tolerances(spec, data, "finger")
    co = coordinates(data, "finger", tols)
    dev = deviations(co.widths, 6, "uniform", 3.0, seed=4)
    states = co.dirs.state.vector()[None] + dev @ co.dirs.matrix.T
    refs = [resolve(m, "finger", "t") for m in ("tip_force_N", "brake_torque_Nm[1]", "tendon_travel_mm")]
    from finger_opt.objectives.evaluation import DesignEvaluation

    batch = evaluate_states(DesignEvaluation.of(data, "finger").problem, "finger", states, refs)
    for k in range(dev.shape[0]):
        d = copy.deepcopy(data)
        for t, x in zip(tols, dev[k]):
            parts = P.parse_path(t.path)
            P.set_path(d, parts, float(P.get_path(data, parts)) + float(x))
        res = evaluate(d, "finger", refs)
        for r in refs:
            assert batch.values[r.label][k] == pytest.approx(res.values[r.label], rel=1e-9, abs=1e-12)


def test_batch_equals_a_loop_of_single_solves():
    """The Monte Carlo's batch of sampled hands gives the metrics a loop of single solves gives."""
    data = P.apply(
        yaml.safe_load((ROOT / "problems/aukes2014_study1.yaml").read_text()), "hand", {"beta1": 0.7, "beta2": 0.3}
    )
    spec = TolerancesSpec(
        quantities={"hand.finger.links_mm": 0.2, "hand.finger.preload_deg": 1.0, "hand.base_spacing_mm": 0.2}
    )
    co = coordinates(data, "hand", resolve_tolerances(spec, data, "hand"))
    assert len(co.names) == 3 * 2 + 3 * 2 + 1  # each finger its own draw, the spacing one
    dev = deviations(co.widths, 8, "normal", 3.0, seed=1)
    states = co.dirs.state.vector()[None] + dev @ co.dirs.matrix.T
    refs = [resolve(m, "hand", "t") for m in ("pull_in_N", "tip_force_N", "max_pull_in_N")]
    from finger_opt.objectives.evaluation import DesignEvaluation
    from finger_opt.studies.montecarlo import sample_problem

    p = DesignEvaluation.of(data, "hand").problem
    batch = evaluate_states(p, "hand", states, refs)
    for k in range(states.shape[0]):
        sp, why = sample_problem(p, "hand", co.dirs.state, states[k])
        assert not why
        ev = sample_evaluation(sp, "hand")  # nothing seeded: it solves on its own
        for r in refs:
            assert batch.values[r.label][k] == pytest.approx(r(ev), rel=1e-10, abs=1e-12)


def test_first_order_worst_case_against_the_exact_corners_and_the_samples():
    """Small tolerances on the pinch: the exact metric at the corners that attain the first-order
    worst case is that worst case to second order; the Monte Carlo's spread is the first-order
    standard deviation; its samples follow the first-order model to second order."""
    data = _pinch()
    spec = TolerancesSpec(quantities=PINCH_TOL, samples=400, seed=2)
    refs = [resolve(m, "finger", "t") for m in ("tip_force_N", "brake_torque_Nm[1]")]
    ta = tolerance_analysis(data, "finger", refs, spec)
    for m in ta.metrics:
        half = m.high - m.nominal
        assert m.smooth and half > 0
        assert abs(m.corner_high - m.high) <= 0.05 * half and abs(m.corner_low - m.low) <= 0.05 * half
        assert m.low <= m.mc["min"] and m.mc["max"] <= m.high
        assert m.mc["std"] == pytest.approx(m.std, rel=0.1)
        assert m.linear_residual <= 0.05 * half
        assert m.mc["min"] == pytest.approx(m.mc["linear_min"], abs=0.05 * half)
    js = ta.to_json()
    assert js["samples"] == 400 and len(js["tolerances"]) == len(ta.coordinates) == 3 + 1 + 1 + 3 + 1 + 1


def test_a_kink_of_a_minimum_gets_a_bound_from_its_one_sided_slopes():
    """The smallest tip force of two tied fingers, each made separately: no gradient, so no
    first-order standard deviation, but its directional derivative is concave and the one-sided
    slopes bound it over the box; every sample and the corners it points to lie within the bound
    (and the Monte Carlo mean sits below the design's: either finger's error lowers it)."""
    data = P.apply(
        yaml.safe_load((ROOT / "problems/aukes2014_study1.yaml").read_text()), "hand", {"beta1": 0.7, "beta2": 0.3}
    )
    spec = TolerancesSpec(quantities={"hand.finger.links_mm": 0.2}, samples=200, seed=1)
    ta = tolerance_analysis(data, "hand", [resolve("tip_force_N", "hand", "t")], spec)
    m = ta.metrics[0]
    assert m.std is None and not m.smooth and "not differentiable" in m.note and "bound" in m.note
    assert m.low < m.nominal < m.high
    # the bound is first order: the solved values may step past it by a second-order amount
    slack = 0.05 * (m.high - m.low)
    assert m.low - slack <= m.mc["min"] and m.mc["max"] <= m.high + slack
    assert m.low - slack <= m.corner_low <= m.corner_high <= m.high + slack
    assert m.mc["mean"] < m.nominal


@pytest.mark.parametrize(
    "quantities, message",
    [
        ({"finger.linkz_mm": 0.2}, "tolerances.quantities.finger.linkz_mm: no key 'linkz_mm' there"),
        ({"finger.links_mm[3]": 0.2}, "tolerances.quantities.finger.links_mm[3]: index 3 is out of range"),
        ({"finger.links_mm": "ten"}, "must be a number (in the key's unit) or a percentage"),
        ({"finger.links_mm": -0.1}, "must be >= 0"),
        ({"finger.base_mm[1]": "5%"}, "a percentage of 0 is 0"),
        ({"finger.flexion": 1.0}, "must name a number or a list of numbers"),
    ],
)
def test_tolerances_block_is_validated_with_key_paths(quantities, message):
    data = _pinch()
    data["tolerances"] = {"quantities": quantities}
    with pytest.raises(ConfigError, match=None) as exc:
        parse_problem(data)
    assert message in str(exc.value)


def test_tolerances_of_no_design_quantity_or_twice():
    data = _pinch()
    with pytest.raises(ConfigError, match="not a design quantity"):
        resolve_tolerances(TolerancesSpec(quantities={"finger.damping_Nms_per_rad": 0.1}), data, "finger")
    with pytest.raises(ConfigError, match="already has a tolerance"):
        resolve_tolerances(
            TolerancesSpec(quantities={"finger.links_mm": 0.1, "finger.links_mm[1]": 0.2}), data, "finger"
        )


def test_tolerance_command_on_a_problem_file(tmp_path):
    data = _pinch()
    data["tolerances"] = {"samples": 300, "seed": 3, "quantities": PINCH_TOL}
    path = tmp_path / "pinch.yaml"
    path.write_text(yaml.safe_dump(data))
    r = subprocess.run(
        [
            sys.executable,
            "-m",
            "finger_opt",
            "tolerance",
            str(path),
            "--json",
            "--metrics",
            "tip_force_N",
            "--out",
            str(tmp_path / "out"),
        ],
        capture_output=True,
        text=True,
        cwd=ROOT,
    )
    assert r.returncode == 0, r.stderr
    out = json.loads(r.stdout)
    assert out["samples"] == 300 and out["metrics"][0]["label"] == "tip_force_N"
    assert out["metrics"][0]["mc"]["n"] == 300
    assert (tmp_path / "out" / "histogram_tip_force_N.png").is_file()
    assert (tmp_path / "out" / "tolerance_samples.csv").read_text().count("\n") == 301
    r = subprocess.run(
        [sys.executable, "-m", "finger_opt", "tolerance", "problems/aukes2014_pinch.yaml"],
        capture_output=True,
        text=True,
        cwd=ROOT,
    )
    assert r.returncode == 2 and "no tolerances: block" in r.stderr
