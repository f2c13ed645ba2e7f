"""Brakes per contact on shaped objects (design §4 "Brakes"): a flat pad on a box face carries two
contacts, each scaled by γ with its own friction λ; extra forces act at a phalanx's force-weighted
contact centroid; on a circle every number is today's, to the bit."""

from __future__ import annotations

import json

import numpy as np
from conftest import ROOT, sri_design

from finger_opt.analyses.brakes import brake_coefficients, brakes_for_problem
from finger_opt.cli import main
from finger_opt.config.problem import load_problem
from finger_opt.model.design import design_vector
from finger_opt.model.finger import finger_functions
from finger_opt.model.shape import box
from finger_opt.statics.equilibrium import solve_equilibrium
from finger_opt.statics.residual import joint_load_function, statics_function

PINCH = ROOT / "problems" / "aukes2014_pinch.yaml"
# The Table 3 finger on a sharp 60 × 60 mm box turned 30°, centred at (100, 60) mm: its middle pad
# lies flat on a face (two contacts on phalanx 2, at the pad and at its outboard joint) and the
# fingertip presses the box too.
FLAT_BOX = box([0.06, 0.06], 0.0, [0.10, 0.06], np.radians(30))


def _flat_pad():
    d = sri_design()
    eq = solve_equilibrium(d, FLAT_BOX, None, 25.0)
    assert eq.converged, eq.reason
    return d, eq


def _slots(eq, n):
    """Slot ``s·n + j`` of each contact (its rank ``s`` on phalanx ``j``) and the slot count."""
    per = max([sum(c.phalanx == j + 1 for c in eq.contacts) for j in range(n)] + [1])
    seen, out = [0] * n, []
    for c in eq.contacts:
        out.append(seen[c.phalanx - 1] * n + c.phalanx - 1)
        seen[c.phalanx - 1] += 1
    return out, per


def _holding_by_eq25(d, eq, gamma, lam):
    """The locked finger's holding torque under the scaled loads, from eq. 25's residual with every
    contact at its own material point (``statics_function`` with as many slots as the answer needs):
    τ_hold = −residual(τ_brake = τ_limit = 0)."""
    n = d.n
    slots, per = _slots(eq, n)
    u, v, phi, f = np.zeros(per * n), np.zeros(per * n), np.zeros(per * n), np.zeros(2 * per * n)
    for k, (c, s) in enumerate(zip(eq.contacts, slots)):
        u[s], v[s], phi[s] = c.u, c.v, c.phi
        f[2 * s] = gamma * c.normal_force
        f[2 * s + 1] = gamma * lam[k] * c.normal_force
    fn = statics_function(n, per) if per > 1 else statics_function(n)
    res = fn(eq.q, design_vector(d), u, v, phi, f, eq.tendon, np.zeros(n), np.zeros(n))
    return -np.asarray(res).ravel()


def test_a_flat_pad_on_a_box_face_carries_two_contacts_each_scaled_with_its_own_friction():
    """Each merged active pair is a contact of the load model: the pad's two contacts on phalanx 2
    and the fingertip's; at γ = 1, λ = 0 the load is the equilibrium's own (the holding torque
    vanishes), and at other γ and λ the holding torque is eq. 25 with both pad forces at their own
    points.  Taking one point per phalanx (the model before shapes) fails both."""
    d, eq = _flat_pad()
    coef = brake_coefficients(d, eq)
    assert coef.phalanges.tolist() == [c.phalanx for c in eq.contacts]
    assert (coef.phalanges == 2).sum() == 2, [(c.phalanx, c.region) for c in eq.contacts]
    assert np.all(coef.normal_force > 1e-3)
    scale = float(np.abs(coef.normal).max())
    assert np.abs(coef.holding_torque(1.0, 0.0)).max() <= 1e-9 * scale
    rng = np.random.default_rng(5)
    for gamma in (0.5, 2.0, 3.0):
        lam = rng.uniform(-0.5, 0.5, coef.phalanges.size)
        np.testing.assert_allclose(coef.holding_torque(gamma, lam), _holding_by_eq25(d, eq, gamma, lam), atol=1e-12)
    # the worst case lies at a vertex of the friction box, each contact its own λ
    req, signed, lam = coef.worst_case(type("Case", (), {"gamma": 2.0, "mu": 0.5, "extra_forces": {}})())
    for i in range(d.n):
        assert abs(signed[i]) == req[i]
        np.testing.assert_allclose(coef.brake_torque(_holding_by_eq25(d, eq, 2.0, lam[i]))[i], signed[i], atol=1e-12)
        assert set(np.abs(lam[i])) <= {0.5}


def test_extra_forces_act_at_the_force_weighted_contact_centroid():
    """An extra force on phalanx 2 acts at the centroid of its two contacts weighted by their normal
    forces: the joint torques are Kane's Jacobian of that material point, transposed, times the force."""
    d, eq = _flat_pad()
    coef = brake_coefficients(d, eq)
    on2 = [c for c in eq.contacts if c.phalanx == 2]
    w = np.array([c.normal_force for c in on2])
    w = w / w.sum()
    uc = sum(wk * c.u for wk, c in zip(w, on2))
    vc = sum(wk * c.v for wk, c in zip(w, on2))
    u, v = np.zeros(d.n), np.zeros(d.n)
    u[1], v[1] = uc, vc
    J = np.asarray(finger_functions(d.n).contact_jacobian(eq.q, design_vector(d), u, v))[2:4]
    # the centroid is on the phalanx, between the two contact points (the pad's flat)
    pts = np.array([c.point for c in on2])
    x = np.asarray(finger_functions(d.n).contact_points(eq.q, design_vector(d), u, v))[:, 1]
    np.testing.assert_allclose(x, w @ pts, atol=1e-12)
    f = np.array([0.3, -1.2])
    np.testing.assert_allclose(coef.extra_torque({2: f}), J.T @ f, atol=1e-14)
    hit, weights = coef.centroid_weights(2)
    np.testing.assert_allclose(weights, w, rtol=1e-15)
    assert hit.size == 2


def test_on_a_circle_the_brake_numbers_are_todays_to_the_bit():
    """The pinch's coefficients built as before shapes (one contact slot per phalanx,
    ``joint_load_function(n)``) equal today's bit for bit; an extra force acts at the phalanx's single
    contact point, by the same arithmetic as before; the whole analysis from the problem file gives
    the same required torques as a solve at the circle's centre and radius."""
    prob = load_problem(PINCH)
    d = prob.design
    res = brakes_for_problem(prob)
    eq, coef = res.equilibrium, res.coefficients
    n = d.n
    u, v, phi = np.zeros(n), np.zeros(n), np.zeros(n)
    for c in eq.contacts:
        u[c.phalanx - 1], v[c.phalanx - 1], phi[c.phalanx - 1] = c.u, c.v, c.phi
    hold_free, JR = joint_load_function(n)(eq.q, design_vector(d), u, v, phi, eq.tendon)
    ks = [c.phalanx - 1 for c in eq.contacts]
    fn = np.array([c.normal_force for c in eq.contacts])
    assert np.array_equal(coef.constant, np.asarray(hold_free).ravel())
    assert np.array_equal(coef.normal, np.asarray(JR)[:, [2 * k for k in ks]] * fn)
    assert np.array_equal(coef.tangential, np.asarray(JR)[:, [2 * k + 1 for k in ks]] * fn)
    f = np.array([0.4, 0.7])
    k = ks.index(2)
    old = np.zeros(n)
    old += coef.JR[:, 2 * k : 2 * k + 2] @ (coef.palm_to_contact[k] @ f)
    assert np.array_equal(coef.extra_torque({3: f}), old)
    np.testing.assert_allclose(old, np.asarray(JR)[:, 4:6] @ (coef.palm_to_contact[k] @ f), rtol=1e-14)
    # the equilibrium solved from the centre and radius, as the analysis did before shapes
    eq0 = solve_equilibrium(d, prob.object_center, prob.object_radius, prob.tendon)
    assert np.array_equal(eq0.q, eq.q)
    assert np.array_equal(brake_coefficients(d, eq0).normal, coef.normal)


def _box_problem(tmp_path, obj: str):
    text = PINCH.read_text().replace("object:\n  radius_mm: 20\n  center_mm: [0, 90]\n", obj)
    assert "shape: box" in text
    path = tmp_path / "box.yaml"
    path.write_text(text)
    return path


def test_finger_opt_brakes_on_a_box_end_to_end(tmp_path, capsys):
    """``finger-opt brakes`` on a box: the table names each contact (the flat pad's two as 2a, 2b), the
    JSON's coefficients list every contact, the CSV has a column per contact, and the required
    torques are the library's."""
    path = _box_problem(
        tmp_path, "object:\n  shape: box\n  size_mm: [60, 60]\n  center_mm: [100, 60]\n  angle_deg: 30\n"
    )
    assert main(["brakes", str(path)]) == 0
    text = capsys.readouterr().out
    assert "a_n,2a" in text and "a_n,2b" in text and "a_n,3" in text
    out_dir = tmp_path / "out"
    assert main(["brakes", str(path), "--json", "--out", str(out_dir)]) == 0
    data = json.loads(capsys.readouterr().out.splitlines()[0])
    res = brakes_for_problem(load_problem(path))
    assert [c["phalanx"] for c in data["contacts"]] == res.coefficients.phalanges.tolist()
    assert len(data["coefficients"][0]["contacts"]) == len(data["contacts"]) == 3
    np.testing.assert_allclose(data["required_torque_Nm"], res.required, rtol=1e-11)
    import pandas as pd

    csv = next(out_dir.glob("*_brakes.csv"))
    cols = pd.read_csv(csv).columns
    assert {"normal_Nm_phalanx2a", "normal_Nm_phalanx2b", "normal_Nm_phalanx3"} <= set(cols)
