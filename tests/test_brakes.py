"""Brake torques under changed grip loads (IJRR 2014 §4.4) and electrolaminate brake sizing."""

from __future__ import annotations

import itertools
import json
import math
from pathlib import Path

import numpy as np
import pytest
from badconfig import assert_config_error
from hypothesis import given, settings
from hypothesis import strategies as st

from finger_opt.analyses.brakes import (
    BrakeAnalysisError,
    LoadCase,
    brake_coefficients,
    brake_requirements,
    brakes_for_problem,
)
from finger_opt.cli import main
from finger_opt.config.problem import load_problem, problem_from_text
from finger_opt.model.brake import ElectrolaminateModel, size_brake
from finger_opt.model.design import design_vector
from finger_opt.model.finger import finger_functions
from finger_opt.statics.equilibrium import solve_equilibrium
from finger_opt.statics.residual import joint_load_function, statics_function

ROOT = Path(__file__).resolve().parents[1]

PINCH = ROOT / "problems" / "aukes2014_pinch.yaml"


def _residual_with_brakes(design, eq, gamma, lam, tau_brake, extra=None):
    """Independent eq. 25: apply the scaled loads to the locked finger, brakes holding tau."""
    n = design.n
    u, v, phi, f = np.zeros(n), np.zeros(n), np.zeros(n), np.zeros(2 * n)
    for k, c in enumerate(eq.contacts):
        j = c.phalanx - 1
        u[j], v[j], phi[j] = c.u, c.v, c.phi
        f[2 * j] = gamma * c.normal_force
        f[2 * j + 1] = gamma * lam[k] * c.normal_force
        if extra and c.phalanx in extra:
            # palm-frame extra force → contact frame via the model's own rotation
            R = np.asarray(finger_functions(n).contact_rotation(eq.q, design_vector(design), phi))
            f[2 * j : 2 * j + 2] += R[2 * j : 2 * j + 2, 2 * j : 2 * j + 2].T @ extra[c.phalanx]
    res = statics_function(n)(eq.q, design_vector(design), u, v, phi, f, eq.tendon, tau_brake, np.zeros(n))
    return np.asarray(res).ravel()


def _wrap_case():
    """An SRI finger wrapping a large object low in the hand: several contacts."""
    prob = load_problem(PINCH)
    return prob.design, np.array([0.0, 0.055]), 0.03, 25.0


def test_required_torques_satisfy_eq25_independently(sri):
    for centre, radius in [((0, 0.09), 0.02), ((0.0, 0.055), 0.03)]:
        eq = solve_equilibrium(sri, centre, radius, 25.0)
        assert eq.converged and eq.contacts
        coef = brake_coefficients(sri, eq)
        rng = np.random.default_rng(1)
        for _ in range(10):
            gamma = rng.uniform(0, 3)
            lam = rng.uniform(-0.8, 0.8, len(eq.contacts))
            tau = coef.holding_torque(gamma, lam)
            assert np.max(np.abs(_residual_with_brakes(sri, eq, gamma, lam, tau))) <= 1e-9


def test_extra_forces_satisfy_eq25(sri):
    eq = solve_equilibrium(sri, (0, 0.09), 0.02, 25.0)
    coef = brake_coefficients(sri, eq)
    extra = {3: np.array([0.7, -1.3])}
    tau = coef.holding_torque(1.2, [0.1], extra)
    assert np.max(np.abs(_residual_with_brakes(sri, eq, 1.2, [0.1], tau, extra))) <= 1e-9
    with pytest.raises(BrakeAnalysisError, match="no contact"):
        coef.holding_torque(1.0, [0.0], {1: np.array([1.0, 0.0])})


def test_reference_load_needs_no_brake(sri):
    for centre, radius in [((0, 0.09), 0.02), ((0.0, 0.055), 0.03)]:
        eq = solve_equilibrium(sri, centre, radius, 25.0)
        coef = brake_coefficients(sri, eq)
        tau = coef.brake_torque(coef.holding_torque(1.0, 0.0))
        assert np.max(np.abs(tau)) <= 1e-9 + eq.residual


def test_worst_case_equals_brute_force_scan():
    design, c, r, f = _wrap_case()
    eq = solve_equilibrium(design, c, r, f)
    coef = brake_coefficients(design, eq)
    K = len(coef.phalanges)
    assert K >= 2
    for gamma, mu in [(2.0, 0.5), (0.5, 0.3), (1.0, 1.0)]:
        req, signed, lam = coef.worst_case(LoadCase(gamma=gamma, mu=mu))
        grid = np.linspace(-mu, mu, 11)
        best = np.zeros(coef.n)
        for lam_v in itertools.product(grid, repeat=K):
            best = np.maximum(best, np.abs(coef.brake_torque(coef.holding_torque(gamma, lam_v))))
        np.testing.assert_allclose(req, best, atol=1e-12)
        for i in range(coef.n):  # the reported vertex produces the reported torque
            t = coef.brake_torque(coef.holding_torque(gamma, lam[i]))[i]
            assert abs(t - signed[i]) <= 1e-12 and np.all(np.abs(lam[i]) == mu)


def test_stops_take_their_share(sri):
    eq = solve_equilibrium(sri, (0, 0.09), 0.02, 25.0)
    coef = brake_coefficients(sri, eq)
    coef.stop = np.array([1, -1, 0])
    tau = np.array([0.2, 0.2, 0.2])
    np.testing.assert_allclose(coef.brake_torque(tau), [0.0, 0.2, 0.2])
    np.testing.assert_allclose(coef.brake_torque(-tau), [-0.2, 0.0, -0.2])


def test_tangent_matches_contact_rotation(sri):
    for design in (sri, sri.mirrored()):
        centre = (0, 0.09) if design.flexion == "ccw" else (0, 0.09)
        eq = solve_equilibrium(design, centre, 0.02, 25.0)
        coef = brake_coefficients(design, eq)
        n = design.n
        phi = np.zeros(n)
        for c in eq.contacts:
            phi[c.phalanx - 1] = c.phi
        R = np.asarray(finger_functions(n).contact_rotation(eq.q, design_vector(design), phi))
        for k, c in enumerate(eq.contacts):
            j = c.phalanx - 1
            np.testing.assert_allclose(coef.palm_to_contact[k], R[2 * j : 2 * j + 2, 2 * j : 2 * j + 2].T, atol=1e-12)


def test_paper_coefficients_at_the_published_state():
    """Eqs. 30–32 from the published posture and force: the paper's numbers to its rounding.

    The paper's λ is the opposite sign of ours (its tangential force on the object
    points towards the base); b is the paper's at 26.4 N (see README)."""
    prob = load_problem(PINCH)
    d = prob.design
    q = np.radians([76, 32, 17])
    u, v, phi = np.array([0, 0, 19e-3]), np.array([0, 0, 10e-3]), np.array([0, 0, np.pi / 2])
    fn = math.hypot(1.66, 1.18)
    hf, JR = joint_load_function(3)(q, design_vector(d), u, v, phi, 26.4)
    hf, JR = np.asarray(hf).ravel(), np.asarray(JR)
    a_n, a_t = JR[:, 4] * fn, JR[:, 5] * fn
    np.testing.assert_allclose(a_n, [0.19, 0.12, 0.04], atol=0.005)
    assert np.all(np.abs(-a_t - [-0.09, -0.003, 0.02]) <= [0.005, 0.0005, 0.005])
    np.testing.assert_allclose(hf, [0.19, 0.12, 0.03], atol=0.005)
    frictionless = np.abs(hf - 2 * a_n)
    with_friction = np.abs(hf - 2 * a_n) + 2 * 0.5 * np.abs(a_t)
    np.testing.assert_allclose(frictionless, [0.20, 0.11, 0.05], atol=0.005)
    np.testing.assert_allclose(with_friction, [0.29, 0.12, 0.07], atol=0.005)


def test_worked_example_from_our_equilibrium():
    """The same analysis at finger-opt's own equilibrium (q = 74.3/36.7/11.6°, 25 N)."""
    prob = load_problem(PINCH)
    res = brakes_for_problem(prob, gamma=2.0, mu=0.0)
    coef = res.coefficients
    np.testing.assert_allclose(coef.constant, coef.normal[:, 0], atol=1e-9)  # γ=1 needs nothing
    np.testing.assert_allclose(res.design_case.required, [0.1744, 0.1037, 0.0307], atol=5e-5)
    res = brakes_for_problem(prob, gamma=2.0, mu=0.5)
    np.testing.assert_allclose(res.design_case.required, [0.2500, 0.1073, 0.0494], atol=5e-5)


def test_all_joints_locked_is_rejected(sri):
    with pytest.raises(BrakeAnalysisError, match="indeterminate"):
        brake_requirements(sri, (0, 0.09), 0.02, 25.0, locked=np.radians([70, 30, 10]))


def test_partial_lock_then_lock_all(sri):
    res = brake_requirements(sri, (0, 0.09), 0.02, 25.0, locked=np.array([np.radians(70), np.nan, np.nan]))
    assert abs(res.coefficients.q[0] - np.radians(70)) < 1e-12
    # the proximal brake already holds at γ = 1
    tau = res.coefficients.brake_torque(res.coefficients.holding_torque(1.0, 0.0))
    assert abs(tau[0]) > 1e-4 and np.max(np.abs(tau[1:])) <= 1e-9
    np.testing.assert_allclose(tau[0], res.equilibrium.brake_torque[0], atol=1e-9)


# ---- sizing ---------------------------------------------------------------------------------------
def test_paper_brake_holding_torque():
    m = ElectrolaminateModel()
    # ½ ε0 εr (V/t)² with 3.4, 1000 V, 25 µm
    assert abs(m.pressure - 0.5 * 8.8541878128e-12 * 3.4 * (1000 / 25e-6) ** 2) < 1e-6
    ro, ri = 12e-3, 4e-3
    by_hand = 12 * 0.4 * m.pressure * 2 * math.pi / 3 * (ro**3 - ri**3)
    assert abs(m.holding_torque(12, 24e-3) - by_hand) < 1e-12


@settings(max_examples=80, deadline=None)
@given(st.floats(0.0, 0.6), st.floats(1.0, 3.0), st.floats(10e-3, 30e-3), st.integers(1, 20))
def test_sizing_holds_and_is_monotone(torque, safety, od_max, layers_max):
    m = ElectrolaminateModel()
    a = size_brake(m, torque * safety, od_max, layers_max)
    b = size_brake(m, torque * safety * 1.1 + 1e-4, od_max, layers_max)
    if a.feasible:
        assert a.holding_torque >= a.design_torque - 1e-15 and a.outer_diameter <= od_max + 1e-12
        assert a.layers <= layers_max
    else:
        assert a.margin < 0 and "short by" in a.note or "no active area" in a.note
    # more torque (or a larger safety factor) never gives a smaller brake or feasibility back
    if b.feasible:
        assert a.feasible
        assert a.layers * a.outer_diameter**2 <= b.layers * b.outer_diameter**2 + 1e-15
    if not a.feasible:
        assert not b.feasible


def test_infeasible_packaging_reported():
    s = size_brake(ElectrolaminateModel(), 5.0, 16e-3, 8)
    assert not s.feasible and s.margin < 0 and "short by" in s.note


# ---- problem files --------------------------------------------------------------------------------
BASE = PINCH.read_text()


@pytest.mark.parametrize(
    "block, path",
    [
        ("brakes: {gama: 2}", "brakes.gama"),
        ("brakes: {gamma: -1}", "brakes.gamma"),
        ("brakes: {mu: .nan}", "brakes.mu"),
        ("brakes: {safety_factor: 0.5}", "brakes.safety_factor"),
        ("brakes: {max_layers: [12, 0, 3]}", "brakes.max_layers[1]"),
        ("brakes: {max_layers: [12, 3]}", "brakes.max_layers"),
        ("brakes: {max_outer_diameter_mm: [24, 20, 8]}", "brakes.max_outer_diameter_mm[2]"),
        ("brakes: {gamma_curve: {start: 2, stop: 1}}", "brakes.gamma_curve.stop"),
        (
            "brakes: {load_cases: [{gamma: 1, extra_forces: [{phalanx: 4, force_N: [0, 1]}]}]}",
            "brakes.load_cases[0].extra_forces[0].phalanx",
        ),
        (
            "brakes: {load_cases: [{extra_forces: [{phalanx: 3, force_N: [0, 1]}, {phalanx: 3, force_N: [1, 0]}]}]}",
            "brakes.load_cases[0].extra_forces[1].phalanx",
        ),
        (
            "brakes: {load_cases: [{extra_forces: [{phalanx: 3, force_N: [0]}]}]}",
            "brakes.load_cases[0].extra_forces[0].force_N",
        ),
        ("brakes: {pressure: {model: magnetic}}", "brakes.pressure"),
        ("brakes: {pressure: {model: calibrated}}", "brakes.pressure.calibrated.holding_stress_kPa"),
        ("brakes: {pressure: {model: electrostatic, voltage_V: 0}}", "brakes.pressure.electrostatic.voltage_V"),
    ],
)
def test_bad_brake_blocks(block, path):
    text = BASE[: BASE.index("brakes:")] + block + "\n"
    assert_config_error(problem_from_text, text, path + ":")


def test_brake_block_converted_to_si():
    prob = load_problem(PINCH)
    b = prob.brakes
    np.testing.assert_allclose(b.max_outer_diameter, [24e-3, 20e-3, 16e-3])
    assert list(b.max_layers) == [12, 12, 12] and b.safety_factor == 1.25
    assert b.model.inner_diameter == 8e-3 and b.load_cases[0].gamma == 2.5
    cal = problem_from_text(
        BASE[: BASE.index("brakes:")] + "brakes: {pressure: {model: calibrated, holding_stress_kPa: 12}}\n"
    )
    assert cal.brakes.model.shear_stress == 12e3


# ---- command line ---------------------------------------------------------------------------------
def test_cli_json(capsys):
    assert main(["brakes", str(PINCH), "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    for key in ("locked_q_deg", "coefficients", "required_torque_Nm", "worst_case", "holds", "sizing"):
        assert key in out
    c = out["coefficients"][0]
    assert {"constant_Nm", "contacts"} <= set(c) and {"phalanx", "normal_Nm", "tangential_Nm"} <= set(c["contacts"][0])
    assert len(out["worst_case"][0]["lambda"]) == len(out["contacts"])
    assert out["sizing"][0]["layers"] >= 1


def test_cli_overrides_and_outputs(tmp_path, capsys):
    assert main(["brakes", str(PINCH), "--gamma", "2", "--mu", "0", "--safety", "2", "--out", str(tmp_path / "b")]) == 0
    text = capsys.readouterr().out
    assert "required brake torque" in text and "electrolaminate" in text
    names = sorted(p.name for p in (tmp_path / "b").iterdir())
    assert names == ["aukes2014-pinch_brakes.csv", "aukes2014-pinch_brakes.png", "aukes2014-pinch_brakes_curve.csv"]
    import pandas as pd

    df = pd.read_csv(tmp_path / "b" / "aukes2014-pinch_brakes.csv")
    assert list(df.joint) == [1, 2, 3] and (df.design_torque_Nm >= 2 * 0.17 - 1e-3).iloc[0]


@pytest.mark.parametrize(
    "args, msg",
    [
        (["--gamma", "-1"], "--gamma: must be"),
        (["--safety", "0.5"], "--safety: must be"),
        (["--mu", "nan"], "--mu: must be"),
        (["--lock-deg", "70,30"], "--lock-deg: must have 3"),
        (["--lock-deg", "70,30,x"], "--lock-deg[2]: must be a number"),
        (["--lock-deg", "70,30,150"], "--lock-deg[2]: must lie within"),
        (["--lock-deg", "70,30,10"], "--lock-deg: every joint locked"),
    ],
)
def test_cli_bad_arguments(args, msg, capsys):
    assert main(["brakes", str(PINCH), *args]) == 2
    err = capsys.readouterr().err
    assert msg in err and "Traceback" not in err and len(err.strip().splitlines()) == 1


def test_cli_without_brake_block(tmp_path, capsys):
    p = tmp_path / "p.yaml"
    p.write_text(BASE[: BASE.index("# Brake sizing")])
    assert main(["brakes", str(p), "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["sizing"] is None and out["gamma"] == 2.0 and out["mu"] == 0.5
