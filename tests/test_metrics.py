"""Every registered metric: its contract, and its value pinned on the bundled problems.

The golden values are what the metrics give on the bundled problem files (small maps and one pull
direction, to keep the run short), each with the tolerance its analysis states: an equilibrium to its
solver's precision, a pullout force to the problem's ``tolerance_N``, a grid area to the cell, the
bisected robust moment to its relative tolerance.  A metric that never has a value on any of them
fails the contract.
"""

from __future__ import annotations

import copy
import math

import pytest
from conftest import ROOT

from finger_opt.config.yaml_io import load_yaml
from finger_opt.objectives import REGISTRY, evaluate, resolve


def _problem(name: str) -> dict:
    return load_yaml(ROOT / "problems" / f"{name}.yaml")


def _search_hand() -> dict:
    d = _problem("aukes2014_hand_search")
    d["pullout"] = {"angles_deg": [0], "increment_N": 0.25, "max_force_N": 10, "tolerance_N": 0.05}
    d["friction"] = {"mu": 0.3}
    return d


def _zayas() -> dict:
    d = _problem("zayas1992_robust_50deg")
    d["focus"]["map"] = {"half_width_radii": 0.3, "points": 41}
    d["focus"]["rotation_deg"] = {"start": 50, "stop": 0, "count": 3}
    return d


def _sri_brakes() -> dict:
    d = _problem("sri_focus_brakes")
    d["focus"]["map"] = {"half_width_radii": 1.0, "points": 41}
    return d


# case → (problem kind, its mapping)
CASES = {
    "pinch": ("finger", lambda: _problem("aukes2014_pinch")),
    "spacing60": ("hand", lambda: _problem("aukes2014_spacing_60")),
    "search": ("hand", _search_hand),
    "zayas50": ("focus", _zayas),  # the Utah/MIT hand: torques linear in the forces, exact moment
    "sri_brakes": ("focus", _sri_brakes),  # planar tendon fingers with brakes: the moment by bisection
}

EQ = dict(rel=1e-7)  # an equilibrium's output, to the solver's precision
EXACT = dict(rel=1e-12)  # counts and sums of discrete choices (cells, layers, brake sizes)
PULL = dict(abs=0.05)  # a pullout force, to the case's pullout.tolerance_N
CELL_60 = dict(abs=3.0 * 3.75)  # acquisition on spacing_60's 41 × 41 grid: one 3 × 3.75 mm cell
BISECT = dict(rel=2e-3)  # robust_maximum_moment_search's relative tolerance (1e-3), twice

# (case, metric label) → (value, tolerance)
GOLDEN = {
    ("pinch", "tip_force_N"): (1.862421075241657, EQ),
    ("pinch", "contact_force_N"): (1.862421075241657, EQ),
    ("pinch", "brake_torque_Nm[2]"): (0.15556993714138956, EQ),
    ("pinch", "brake_torque_total_Nm"): (0.4664747648720489, EQ),
    ("pinch", "brake_volume_mm3"): (5346.362377879111, EXACT),
    ("pinch", "brake_layers_total"): (28.0, EXACT),
    ("pinch", "tendon_travel_mm"): (48.83431247080134, EXACT),
    ("spacing60", "pull_in_N"): (3.652692368253153, EQ),
    ("spacing60", "max_pull_in_N"): (3.652692368253153, EQ),
    ("spacing60", "acquisition_area_mm2"): (8178.749999999933, CELL_60),
    ("spacing60", "convex_hull_area_mm2"): (7728.75, CELL_60),
    ("spacing60", "tip_force_N"): (1.9975919615660294, EQ),
    ("search", "pullout_N[0]"): (2.605859375, PULL),
    ("search", "pullout_min_N"): (2.605859375, PULL),
    ("search", "friction_pullout_N[0]"): (4.25, PULL),
    ("search", "friction_pullout_min_N"): (4.25, PULL),
    ("search", "brake_torque_Nm[2]"): (0.12227129016280146, EQ),
    ("search", "brake_torque_total_Nm"): (0.4475361075713984, EQ),
    ("search", "brake_volume_mm3"): (11165.793631517407, EXACT),
    ("search", "brake_layers_total"): (42.0, EXACT),
    ("search", "tendon_travel_mm"): (48.83431247080134, EXACT),
    ("zayas50", "stable_area_mm2"): (33.08401394999996, EXACT),
    ("zayas50", "sas_area_mm2"): (33.08401394999996, EXACT),
    ("zayas50", "net_sas_area_mm2"): (33.08401394999996, EXACT),
    ("zayas50", "robust_max_moment_Nm"): (1.1784266537511727, EQ),
    ("sri_brakes", "tendon_travel_mm"): (48.83431247080134, EXACT),
    ("sri_brakes", "stable_area_mm2"): (471.00000000000085, EXACT),
    ("sri_brakes", "sas_area_mm2"): (400.00000000000074, EXACT),
    ("sri_brakes", "net_sas_area_mm2"): (370.0000000000007, EXACT),
    ("sri_brakes", "robust_max_moment_Nm"): (0.037880859375, BISECT),
}


@pytest.fixture(scope="module")
def results() -> dict:
    """Case → PointResult of every pinned metric of the case (one evaluation per case)."""
    out = {}
    for case, (kind, data) in CASES.items():
        labels = [label for c, label in GOLDEN if c == case]
        out[case] = evaluate(data(), kind, [resolve(label, kind, f"{case}") for label in labels])
    return out


@pytest.mark.parametrize("case, label", sorted(GOLDEN))
def test_golden_value(results, case, label):
    res = results[case]
    value, tol = GOLDEN[case, label]
    assert res.status == "ok", res.reason
    assert res.values[label] == pytest.approx(value, **tol), (case, label)


def test_every_metric_is_pinned_with_a_value():
    """The contract a metric cannot pass by never having a value: each one is pinned, with a
    number, on a bundled problem of every kind it declares."""
    for m in REGISTRY.values():
        for kind in m.kinds:
            pinned = [
                label
                for (case, label), (v, _) in GOLDEN.items()
                if CASES[case][0] == kind and label.split("[")[0] == m.name and v is not None
            ]
            assert pinned, f"{m.name} has no value pinned on a {kind} problem"


def test_metric_registry_contract(results):
    """Declared units, directions, kinds and words; every value finite, every absence with its reason."""
    assert len(REGISTRY) >= 15
    for m in REGISTRY.values():
        assert m.direction in ("maximize", "minimize") and m.kinds and m.doc and m.unit and m.quantity
    for case, res in results.items():
        for label, v in res.values.items():
            assert (v is not None and math.isfinite(v)) or f"{label}:" in res.reason, (case, label)


def test_metric_without_a_value_says_why():
    """The Utah/MIT fingers are DH chains: no pulley radii, so no tendon travel, and the reason says so."""
    res = evaluate(_zayas(), "focus", [resolve("tendon_travel_mm", "focus", "m")])
    assert res.status == "infeasible" and res.values["tendon_travel_mm"] is None
    assert res.reason == "tendon_travel_mm: the problem's fingers have no pulley radii"


def test_metric_values_match_analyses(results):
    from finger_opt.analyses.brakes import brakes_for_problem
    from finger_opt.config.problem import parse_problem

    req = brakes_for_problem(parse_problem(_problem("aukes2014_pinch")))
    res = results["pinch"]
    assert res.values["brake_torque_Nm[2]"] == pytest.approx(req.required[1], rel=1e-12)
    assert res.values["brake_torque_total_Nm"] == pytest.approx(req.required.sum(), rel=1e-12)
    # eq. 36 by hand: Σ r_i (q_i⁺ − q_i⁻), Table 3's radii [mm] and ranges [rad]
    assert res.values["tendon_travel_mm"] == pytest.approx(12 * 2.0944 + 8.4 * 2.0944 + 3.5 * 1.74533, rel=1e-4)
    for case in ("zayas50", "sri_brakes"):
        v = results[case].values
        assert v["net_sas_area_mm2"] <= v["sas_area_mm2"] <= v["stable_area_mm2"]
    assert results["search"].values["friction_pullout_N[0]"] >= results["search"].values["pullout_N[0]"]


def test_a_metric_asking_another_kind_is_infeasible():
    """A metric that asks a design for an analysis its kind has not is told so, not crashed."""
    from finger_opt.objectives.evaluation import DesignEvaluation
    from finger_opt.objectives.registry import Infeasible

    ev = DesignEvaluation.of(copy.deepcopy(_problem("aukes2014_pinch")), "finger")

    with pytest.raises(Infeasible, match="needs a hand problem"):
        _ = ev.field
    with pytest.raises(Infeasible, match="needs a focus problem"):
        _ = ev.focus_map
