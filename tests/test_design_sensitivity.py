"""Design sensitivities by key path (studies.sensitivity, objectives.gradients) and the CLI command.

Each metric's derivative is checked against central differences of the metric itself, evaluated
as a study evaluates it (the problem mapping changed, parsed, solved), in the file's units:
≤ 1e-6 relative where the step keeps every equilibrium's active set.
"""

from __future__ import annotations

import copy
import json
import subprocess
import sys

import numpy as np
import pytest
import yaml
from conftest import ROOT

from finger_opt.errors import ConfigError
from finger_opt.objectives.evaluation import DesignEvaluation, evaluate
from finger_opt.objectives.gradients import SMOOTHNESS, GradientContext, metric_gradient
from finger_opt.objectives.registry import REGISTRY, Infeasible, resolve
from finger_opt.studies import parameters as P
from finger_opt.studies.sensitivity import default_parameters, design_sensitivity, directions, parameter_value

RTOL = 1e-6


def _load(name):
    return yaml.safe_load((ROOT / "problems" / name).read_text())


def _moved(data, kind, path, value):
    if P.is_derived(path):
        return P.apply(data, kind, {path: value})
    d = copy.deepcopy(data)
    P.set_path(d, P.parse_path(path), value)
    return d


def _signature(data, kind):
    ev = DesignEvaluation.of(data, kind)
    eqs = [ev.equilibrium] if kind == "finger" else [b.point_result(0) for b in ev.reference_forces.batches]
    return [([c.phalanx for c in e.contacts], list(e.at_limit)) for e in eqs]


def _check_against_differences(data, kind, labels, params=None):
    refs = [resolve(m, kind, "test") for m in labels]
    params = params or default_parameters(data, kind)
    sens = design_sensitivity(data, kind, refs, params)
    base = _signature(data, kind)
    compared = 0
    for j, p in enumerate(params):
        v0 = parameter_value(data, kind, p)
        h = 1e-6 * max(abs(v0), 1.0)
        up, down = _moved(data, kind, p, v0 + h), _moved(data, kind, p, v0 - h)
        try:
            if _signature(up, kind) != base or _signature(down, kind) != base:
                continue
        except ConfigError:
            continue  # the value is at the edge of its range (a friction bound μ = 0)
        ru, rd = evaluate(up, kind, refs), evaluate(down, kind, refs)
        for m in labels:
            if not sens.smooth[m] and not np.isfinite(sens.derivative(m)[j]):
                continue
            fd = (ru.values[m] - rd.values[m]) / (2 * h)
            ex = sens.derivative(m)[j]
            # the differences' rounding: ~1e-13 of the metric over the step
            noise = 1e-12 * max(abs(sens.values[m]), 1.0) / h
            scale = max(
                np.nanmax(np.abs(sens.derivative(m) * np.maximum(np.abs(sens.parameter_values), 1.0)))
                / max(abs(v0), 1.0),
                noise,
            )
            assert abs(fd - ex) <= RTOL * max(abs(ex), 1e-3 * scale) + noise, (m, p, fd, ex)
            compared += 1
    return sens, compared


def test_pinch_metrics_against_differences_in_every_key_path():
    """The §4.4 pinch: posture-free metrics (tip and contact force, brake torques, tendon travel) in
    every design quantity of the file and the derived study parameters."""
    labels = ["tip_force_N", "contact_force_N", "brake_torque_Nm[3]", "tendon_travel_mm"]
    sens, n = _check_against_differences(_load("aukes2014_pinch.yaml"), "finger", labels)
    assert n >= 100
    assert sens.smooth["tip_force_N"] and sens.smooth["tendon_travel_mm"]


def test_study1_hand_metrics_against_differences():
    """Study I's hand: pull-in (both fingers summed), tip force (smallest over the fingers),
    the largest pull-in over the field, in the file's paths and beta1, beta2 at constant travel."""
    data = _load("aukes2014_study1.yaml")
    params = [
        "beta1",
        "beta2",
        "tendon_travel_mm",
        "finger_length_mm",
        "hand.finger.links_mm[1]",
        "hand.finger.pulley_radii_mm[0]",
        "hand.finger.stiffness_Nm_per_rad",
        "hand.base_spacing_mm",
        "tendon_N",
        "object.radius_mm",
        "object.center_mm[1]",
    ]
    sens, n = _check_against_differences(data, "hand", ["pull_in_N", "tip_force_N", "max_pull_in_N"], params)
    assert n >= 25


def test_phalanx_ratio_of_a_geometric_finger():
    """phalanx_ratio exists where the links are a geometric series (the study map's image)."""
    data = _load("aukes2014_pinch.yaml")
    data = P.apply(data, "finger", {"phalanx_ratio": 0.7, "finger_length_mm": 125.0})
    assert "phalanx_ratio" in default_parameters(data, "finger")
    _, n = _check_against_differences(data, "finger", ["tip_force_N"], ["phalanx_ratio", "finger_length_mm"])
    assert n == 2
    assert "phalanx_ratio" not in default_parameters(_load("aukes2014_pinch.yaml"), "finger")


def test_symmetric_hand_tip_force_is_one_sided_in_the_object_position():
    """Two mirrored fingers tie in tip force: along the object's x the smallest one has two
    one-sided derivatives (each finger's), equal to the one-sided differences; along beta1 (both
    fingers alike) it is differentiable."""
    data = _load("aukes2014_study1.yaml")
    refs = [resolve("tip_force_N", "hand", "t")]
    sens = design_sensitivity(data, "hand", refs, ["object.center_mm[0]", "beta1"])
    plus, minus = sens.plus["tip_force_N"][0], sens.minus["tip_force_N"][0]
    assert plus == pytest.approx(-minus) and plus < 0
    assert not sens.smooth["tip_force_N"] and np.isfinite(sens.derivative("tip_force_N")[1])
    h = 1e-6
    f0 = sens.values["tip_force_N"]
    fu = evaluate(_moved(data, "hand", "object.center_mm[0]", h), "hand", refs).values["tip_force_N"]
    fd = evaluate(_moved(data, "hand", "object.center_mm[0]", -h), "hand", refs).values["tip_force_N"]
    assert (fu - f0) / h == pytest.approx(plus, rel=1e-5)
    assert (f0 - fd) / h == pytest.approx(minus, rel=1e-5)
    assert sens.to_json()["gradient"]["tip_force_N"]["object.center_mm[0]"] is None


def test_every_registered_metric_states_its_smoothness():
    """The contract: each registry metric has a smoothness entry; each smooth one a gradient; a
    non-smooth one is refused with the reason, never differentiated."""
    from finger_opt.objectives import gradients

    gradients._check_registry()
    assert set(REGISTRY) <= set(SMOOTHNESS)
    ev = DesignEvaluation.of(_load("aukes2014_study1.yaml"), "hand")
    ctx = GradientContext(ev, directions(ev.data, "hand", ["beta1"]))
    with pytest.raises(Infeasible, match="not smooth: counts grid cells"):
        metric_gradient(resolve("acquisition_area_mm2", "hand", "t"), ctx)
    for name in ("acquisition_area_mm2", "convex_hull_area_mm2", "brake_volume_mm3", "stable_area_mm2"):
        assert not SMOOTHNESS[name].smooth
    for name in ("pull_in_N", "tip_force_N", "brake_torque_Nm", "tendon_travel_mm", "pullout_N"):
        assert SMOOTHNESS[name].smooth


def _cli(*args, cwd=ROOT):
    return subprocess.run([sys.executable, "-m", "finger_opt", *args], cwd=cwd, capture_output=True, text=True)


def test_sensitivity_command_json_shape_and_table():
    r = _cli(
        "sensitivity",
        "problems/aukes2014_pinch.yaml",
        "--json",
        "--metrics",
        "tip_force_N,brake_volume_mm3",
        "--params",
        "finger.links_mm[0],beta1,tendon_N",
    )
    assert r.returncode == 0, r.stderr
    out = json.loads(r.stdout)
    assert list(out) == ["parameters", "metrics", "values", "gradient", "smooth"]
    assert out["parameters"] == ["finger.links_mm[0]", "beta1", "tendon_N"]
    assert out["metrics"][:3] == ["q_deg[1]", "q_deg[2]", "q_deg[3]"]
    assert {"force_on_object_N[x]", "force_on_object_N[y]", "tip_force_N", "brake_volume_mm3"} <= set(out["metrics"])
    assert out["smooth"]["tip_force_N"] and not out["smooth"]["brake_volume_mm3"]
    assert out["gradient"]["brake_volume_mm3"] == {p: None for p in out["parameters"]}
    assert out["values"]["tip_force_N"] == pytest.approx(1.8624, abs=1e-4)
    r = _cli(
        "sensitivity", "problems/aukes2014_pinch.yaml", "--metrics", "tip_force_N", "--params", "finger.links_mm[0]"
    )
    assert r.returncode == 0 and "per mm" in r.stdout and "tip_force_N [N]" in r.stdout
    # the equilibrium's own rows by the names the table gives them
    r = _cli(
        "sensitivity",
        "problems/aukes2014_pinch.yaml",
        "--json",
        "--metrics",
        "q_deg[1],tip_force_N",
        "--params",
        "tendon_N",
    )
    assert r.returncode == 0, r.stderr
    out = json.loads(r.stdout)
    assert "q_deg[1]" in out["metrics"] and out["metrics"].count("q_deg[1]") == 1 and "tip_force_N" in out["metrics"]


@pytest.mark.parametrize(
    "args, message",
    [
        (
            ["--params", "finger.damping_Nms_per_rad"],
            "--params[0]: 'finger.damping_Nms_per_rad' is not a design quantity",
        ),
        (["--params", "finger.linkz_mm[0]"], "--params[0]: unknown parameter path"),
        (["--metrics", "acquisition_area_mm2"], "needs a hand problem"),
        (["--from", "knee"], "--from: takes a study file"),
    ],
)
def test_sensitivity_command_refuses_bad_arguments(args, message):
    r = _cli("sensitivity", "problems/aukes2014_pinch.yaml", *args)
    assert r.returncode == 2 and message in r.stderr and len(r.stderr.strip().splitlines()) == 1, r.stderr


def test_plots_name_quantities_not_key_paths():
    """The tornado's bars and axis name the parameters and metrics in words with units, never by key."""
    from finger_opt.report.sensitivity import tornado_data
    from finger_opt.studies.sensitivity import output_quantity, parameter_quantity

    assert parameter_quantity("finger.links_mm[0]") == "length of link 1"
    assert parameter_quantity("hand.finger.pulley_radii_mm[1]") == "radius of pulley 2"
    assert parameter_quantity("hand.fingers[1].base_mm[0]") == "finger 2: finger base x"
    assert parameter_quantity("finger.joint_limits_deg[2][1]") == "upper limit of joint 3"
    assert parameter_quantity("brakes.load_cases[0].mu") == "friction coefficient μ of load case 1"
    assert parameter_quantity("beta2") == "pulley ratio β2"
    assert output_quantity("q_deg[2]") == "angle of joint 2"
    data = yaml.safe_load((ROOT / "problems/aukes2014_pinch.yaml").read_text())
    params = default_parameters(data, "finger")
    sens = design_sensitivity(data, "finger", [resolve("tip_force_N", "finger", "t")], params)
    widths = {"finger.links_mm[0]": 0.2, "tendon_N": 0.5}
    for w in (None, widths):
        labels = [b[0] for b in tornado_data(sens, "q_deg[2]", w)["bars"]]
        assert labels and not any("_" in lab for lab in labels), labels
    assert {b[0] for b in tornado_data(sens, "tip_force_N", widths)["bars"]} == {
        "length of link 1 ±0.2 mm",
        "tendon tension ±0.5 N",
    }
