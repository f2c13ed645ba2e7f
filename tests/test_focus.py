"""Grasp-force-focus maps (Zayas 1992): forces, codes, fingers, rotation, robust moment."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import numpy as np
import pytest
from badconfig import assert_config_error
from hypothesis import given, settings
from hypothesis import strategies as st

from finger_opt.analyses.focus import focus_map, most_robust_focus, robust_maximum_moment
from finger_opt.cli import main
from finger_opt.config.focus import focus_problem_from_text, load_focus_problem
from finger_opt.errors import ConfigError
from finger_opt.model import utah_mit as U
from finger_opt.model.focus_hand import TendonFocusHand
from finger_opt.model.grasp import Grasp, contact_codes, focus_grid, internal_forces, particular_forces

ROOT = Path(__file__).resolve().parents[1]
PSI = np.radians([90, -50, -130])
R = U.RADIUS


def _frames(psi):
    p = R * np.c_[-np.sin(psi), np.cos(psi)]
    xc = np.c_[-np.cos(psi), -np.sin(psi)]
    zc = np.c_[np.sin(psi), -np.cos(psi)]
    return p, xc, zc


def test_particular_solution_balances_the_moment():
    XE = particular_forces(PSI, 1.2, R)
    np.testing.assert_allclose(XE, [-18.95, -12.37, -12.37], atol=0.005)  # thesis Table 5-1
    p, xc, zc = _frames(PSI)
    f = XE[:, None] * xc
    np.testing.assert_allclose(f.sum(axis=0), 0, atol=1e-12)
    moment = np.sum(p[:, 0] * f[:, 1] - p[:, 1] * f[:, 0])
    assert moment == pytest.approx(-1.2)  # the fingers balance a +1.2 N·m (CCW) external moment


@settings(max_examples=60, deadline=None)
@given(st.floats(-0.8, 0.8), st.floats(-0.8, 0.8), st.floats(1.0, 100.0))
def test_internal_forces_are_internal_and_through_the_focus(xr, yr, mg):
    xg, yg = xr * R, yr * R
    X, Z = internal_forces(PSI, [xg], [yg], mg, R)
    X, Z = X[0], Z[0]
    if not np.all(np.isfinite(X)):
        return
    p, xc, zc = _frames(PSI)
    f = X[:, None] * xc + Z[:, None] * zc
    np.testing.assert_allclose(f.sum(axis=0), 0, atol=1e-9 * mg)
    assert abs(np.sum(p[:, 0] * f[:, 1] - p[:, 1] * f[:, 0])) <= 1e-9 * mg * R
    for j in range(3):  # each line of action passes through the focus
        d = np.array([xg, yg]) - p[j]
        assert abs(d[0] * f[j, 1] - d[1] * f[j, 0]) <= 1e-9 * mg * R
    assert np.hypot(X, Z).sum() == pytest.approx(mg)
    assert Z[2] > 0


def test_centre_focus_matches_the_thesis():
    X, Z = internal_forces(PSI, [0.0], [0.0], 89.33, R)
    np.testing.assert_allclose(X[0], 0, atol=1e-9)
    np.testing.assert_allclose(np.hypot(X, Z)[0], [38.75, 25.29, 25.29], atol=0.01)
    g = Grasp(R, PSI, 0.59, 1.2, 89.33)
    Xt, Zt = g.forces([0.0], [0.0])
    np.testing.assert_allclose(np.abs(Xt[0]) / Zt[0], g.c_map, rtol=1e-9)  # one slip potential


def test_codes_match_a_brute_force_per_point_solve():
    g = Grasp(R, PSI, 0.59, 0.9, 67.0)
    xs = focus_grid(R, 0.8, 31)
    fm = focus_map(g, xs)
    p, xc, zc = _frames(PSI)
    XE = particular_forces(PSI, 0.9, R)
    for iy in range(0, 31, 3):
        for ix in range(0, 31, 3):
            xg, yg = xs[ix], xs[iy]
            # independent: SVD null space of the full 6 × 6 system
            A = np.zeros((6, 6))
            A[0, 0::2], A[0, 1::2] = xc[:, 0], zc[:, 0]
            A[1, 0::2], A[1, 1::2] = xc[:, 1], zc[:, 1]
            A[2, 0::2] = 1
            for j in range(3):
                d = np.array([xg, yg]) - p[j]
                A[3 + j, 2 * j] = d[0] * xc[j, 1] - d[1] * xc[j, 0]
                A[3 + j, 2 * j + 1] = d[0] * zc[j, 1] - d[1] * zc[j, 0]
            v = np.linalg.svd(A)[2][-1]
            v *= 67.0 / np.hypot(v[0::2], v[1::2]).sum()
            v = -v if v[5] < 0 else v
            code = contact_codes((v[0::2] + XE)[None], v[1::2][None], 0.59)[0]
            assert fm.code[iy, ix] == 100 * code[0] + 10 * code[1] + code[2]


def test_maps_unchanged_at_constant_c_map():
    xs = focus_grid(R, 1.0, 101)
    a = focus_map(Grasp(R, PSI, 0.59, 0.9, 67.0), xs)
    b = focus_map(Grasp(R, PSI, 0.59, 1.8, 134.0), xs)
    c = focus_map(Grasp(2 * R, PSI, 0.59, 1.8, 67.0), focus_grid(2 * R, 1.0, 101))
    np.testing.assert_array_equal(a.code, b.code)
    np.testing.assert_array_equal(a.code, c.code)


def test_thesis_stable_region():
    fp = load_focus_problem(ROOT / "problems" / "zayas1992_stable_region.yaml")
    fm = focus_map(fp.grasp, fp.xs)
    assert fm.stable[200, 200]  # the centre is stable
    assert fm.stable.sum() * fm.cell_area * 1e6 == pytest.approx(33.9, abs=0.5)


def test_utah_mit_inverse_kinematics():
    """Joint angles legible in the thesis's figure captions (deg, rounded)."""
    fs = U.fingers()
    c, xb, yb = U.cylinder_frame(U.D3["neutral"], U.D4["intermediate"])
    expect = {
        0.0: [(0, 4, -45), (90, -40, 45), (90, -40, 45)],
        -50.0: [(16, None, None), (None, -41, 41), (84, -20, 37)],
    }
    for phi, rows in expect.items():
        for f, psi, row in zip(fs, np.degrees(PSI), rows):
            th = np.radians(phi + psi)
            q, ok = f.ik(c + R * (-np.sin(th) * xb + np.cos(th) * yb))
            assert ok
            for got, want in zip(np.degrees(q[:3]), row):
                if want is not None:
                    assert abs(got - want) <= 0.6
            assert abs(q[3] - q[2]) < 1e-12  # coupled distal joints


def test_serial_jacobian_matches_finite_differences():
    f = U.fingers()[1]
    th = np.radians([85, -30, 40, 40])
    J = f.jacobian(th)
    h = 1e-7
    for k in range(4):
        e = np.zeros(4)
        e[k] = h
        np.testing.assert_allclose((f.fk(th + e) - f.fk(th - e)) / (2 * h), J[:, k], atol=1e-8)


@pytest.fixture(scope="module")
def thesis_maps():
    fp = load_focus_problem(ROOT / "problems" / "zayas1992_max_moment_100deg.yaml")
    fm100 = focus_map(fp.grasp, fp.xs, fp.hand, fp.rotations)
    fp50 = load_focus_problem(ROOT / "problems" / "zayas1992_robust_50deg.yaml")
    fm50 = focus_map(fp50.grasp, fp50.xs, fp50.hand, fp50.rotations)
    return fp, fm100, fp50, fm50


def test_thesis_maximum_moments(thesis_maps):
    """Thesis: 1.07 N·m at 79.65 N over 100° (single focus), 1.2 N·m at 89.33 N over 50° with
    ±1 mm about the centre.  The thesis read these off plots by hand (a few grid points, an error
    region drawn to about 1 mm); the exact values here agree within 1 % and 3 %."""
    fp, fm100, fp50, fm50 = thesis_maps
    r100 = robust_maximum_moment(fm100, 0.0)
    assert r100.best_point_moment == pytest.approx(1.07, rel=0.01)
    r50 = robust_maximum_moment(fm50, 1e-3)
    assert r50.moment == pytest.approx(1.2, rel=0.03)
    assert r50.grasp_force == pytest.approx(89.33, rel=0.03)
    assert r50.limiting.startswith("J2")
    # the thesis's claim that the centre is the best focus for torque does not hold over 100°:
    assert r100.moment < 0.95 * r100.best_point_moment
    assert np.hypot(*r100.best_point) > 3e-3


def test_exact_maximum_moment_is_the_edge_of_the_net_region(thesis_maps):
    _, _, fp50, fm50 = thesis_maps
    r = robust_maximum_moment(fm50, 1e-3)
    Xg, Yg = np.meshgrid(fp50.xs, fp50.xs)
    disk = Xg**2 + Yg**2 <= 1e-6
    for scale, inside in ((0.995, True), (1.005, False)):
        g = dataclasses.replace(fp50.grasp, grasp_force=r.grasp_force * scale, moment=r.moment * scale)
        net = focus_map(g, fp50.xs, fp50.hand, fp50.rotations).net_sas()
        assert bool(np.all(net[disk])) == inside


def test_most_robust_focus():
    region = np.zeros((21, 21), bool)
    region[5:16, 3:10] = True
    xs = np.linspace(-1, 1, 21)
    p, clear = most_robust_focus(region, xs)
    assert p[0] == pytest.approx(xs[6]) and xs[8] - 1e-12 <= p[1] <= xs[12] + 1e-12  # a 7-wide band
    assert clear == pytest.approx(3.5 * 0.1)  # from the centre cell to the region's edge


def test_tendon_finger_feasibility_matches_a_tension_scan():
    """The best tendon tension and brake utilisation equal a brute-force scan of f_t."""
    from finger_opt.config.problem import load_problem
    from finger_opt.model.design import design_vector
    from finger_opt.model.finger import finger_functions

    d = load_problem(ROOT / "problems" / "aukes2014_pinch.yaml").design
    hand = TendonFocusHand((d, d, d), np.array([0.0, 0.065]), 0.5, tendon_max=40.0, brakes=True)
    g = Grasp(0.02, np.radians([-20, -25, -30]), 0.8, 0.0, 10.0)
    rng = np.random.default_rng(0)
    X, Z = rng.normal(0, 3, (50, 3)), rng.uniform(0, 8, (50, 3))
    out, ok, qs = hand.evaluate(g, 0.0, X, Z)
    assert ok.all()
    for f in range(3):
        q = qs[f]
        th = g.angles[f]
        xc, zc = np.array([-np.cos(th), -np.sin(th)]), np.array([np.sin(th), -np.cos(th)])
        u, v = np.array([0, 0, 0.5 * d.links[2]]), np.array([0, 0, d.pad_radius])
        J = np.asarray(finger_functions(3).contact_jacobian(q, design_vector(d), u, v))[4:]
        ft = np.linspace(0, 40, 40001)
        for k in range(0, 50, 7):
            force = X[k, f] * xc + Z[k, f] * zc
            c = d.stiffness * (q - d.preload) + J.T @ force
            util = np.max(np.abs(d.pulley_radii[:, None] * ft[None] - c[:, None]) / d.brake_limit[:, None], axis=0)
            assert out[f, :3, k].max() == pytest.approx(util.min(), abs=2e-3)


def test_without_brakes_nearly_nothing_is_feasible():
    from finger_opt.config.problem import load_problem

    d = load_problem(ROOT / "problems" / "aukes2014_pinch.yaml").design
    g = Grasp(0.02, np.radians([-20, -25, -30]), 0.8, 0.0, 10.0)
    rng = np.random.default_rng(1)
    X, Z = rng.normal(0, 3, (400, 3)), rng.uniform(0, 8, (400, 3))
    with_b = TendonFocusHand((d, d, d), np.array([0.0, 0.065]), 0.5, tendon_max=40.0, brakes=True).evaluate(g, 0, X, Z)[
        0
    ]
    without = TendonFocusHand((d, d, d), np.array([0.0, 0.065]), 0.5, tendon_max=40.0, brakes=False).evaluate(
        g, 0, X, Z
    )[0]
    assert np.mean(np.all(with_b <= 1, axis=1)) > 0.05
    assert np.mean(np.all(without <= 1, axis=1)) == 0.0


TEXT = (ROOT / "problems" / "zayas1992_robust_50deg.yaml").read_text()


@pytest.mark.parametrize(
    "old, new, path",
    [
        ("  friction: 0.59", "  friction: -1", "focus.friction"),
        ("  contact_angles_deg: [90, -50, -130]", "  contact_angles_deg: [90, -50]", "focus.contact_angles_deg"),
        ("  contact_angles_deg: [90, -50, -130]", "  contact_angles_deg: [90, 90, -130]", "focus.contact_angles_deg"),
        (
            "  map: {half_width_radii: 0.3, points: 201}",
            "  map: {half_width_radii: 0.3, points: 2}",
            "focus.map.points",
        ),
        ("  error_radius_mm: 1.0", "  error_radius_mm: -1.0", "focus.error_radius_mm"),
        ("  utah_mit: {d3_mm: 38.96, d4_mm: 76.6996}", "  utah_mit: {d3_mm: 38.96}", "fingers.utah_mit.d4_mm"),
        ("  grasp_force_N: 67", "  grasp_force_N: 67\n  grip: 1", "focus.grip"),
    ],
)
def test_bad_focus_files(old, new, path):
    assert old in TEXT
    assert_config_error(focus_problem_from_text, TEXT.replace(old, new), path + ":")


def test_cli_focus(tmp_path, capsys):
    out = tmp_path / "f"
    assert main(["focus", str(ROOT / "problems" / "zayas1992_robust_50deg.yaml"), "--out", str(out), "--json"]) == 0
    s = json.loads(capsys.readouterr().out)
    for key in (
        "stable_area_mm2",
        "sas_area_mm2",
        "net_sas_area_mm2",
        "limiting_joints",
        "max_moment_Nm",
        "max_moment_grasp_force_N",
        "robust_focus_mm",
        "clearance_mm",
    ):
        assert key in s
    assert len(s["sas_area_mm2"]) == 11
    assert {"summary.json", "focus_map.csv", "focus.png"} <= {p.name for p in out.iterdir()}


def test_tendon_feasibility_equals_an_lp():
    """min over f_t ∈ [0, f_max] of the largest brake utilisation, by scipy's linprog."""
    from scipy.optimize import linprog

    from finger_opt.model.focus_hand import minimax_tension

    rng = np.random.default_rng(5)
    r = np.array([[0.012], [0.0084], [0.0035]])
    L = np.array([[0.3], [0.15], [0.08]])
    c = rng.normal(0, 0.2, (3, 30))
    f_best, val = minimax_tension(c, r, L, 40.0)
    for k in range(30):
        # variables (f, t): min t s.t. ±(r f − c)/L ≤ t, 0 ≤ f ≤ 40
        A = np.r_[np.c_[r[:, 0] / L[:, 0], -np.ones(3)], np.c_[-r[:, 0] / L[:, 0], -np.ones(3)]]
        b = np.r_[c[:, k] / L[:, 0], -c[:, k] / L[:, 0]]
        res = linprog([0, 1], A_ub=A, b_ub=b, bounds=[(0, 40), (0, None)], method="highs")
        assert val[k] == pytest.approx(res.fun, abs=1e-9)


def test_jacobian_torques_equal_virtual_work():
    """τ·δθ = f·δp for a small joint motion of a thesis finger at its contact posture."""
    f = U.fingers()[2]
    c, xb, yb = U.cylinder_frame(U.D3["neutral"], U.D4["intermediate"])
    th = np.radians(-50)
    q, ok = f.ik(c + R * (-np.sin(th) * xb + np.cos(th) * yb))
    force = np.array([3.0, -7.0, 2.0])
    tau = f.jacobian(q).T @ force
    dq = np.array([1e-6, -2e-6, 1.5e-6, 0.5e-6])
    assert tau @ dq == pytest.approx(force @ (f.fk(q + dq) - f.fk(q)), rel=1e-5)


def test_exact_maximum_moment_equals_the_search(thesis_maps):
    from finger_opt.analyses.focus import robust_maximum_moment_search

    _, _, fp50, fm50 = thesis_maps
    xs = fp50.xs[::4]
    fm = focus_map(fp50.grasp, xs, fp50.hand, fp50.rotations)
    exact = robust_maximum_moment(fm, 1e-3)
    m, mg = robust_maximum_moment_search(fp50.grasp, xs, fp50.hand, fp50.rotations, 1e-3, tol=1e-5)
    assert m == pytest.approx(exact.moment, rel=1e-3) and mg == pytest.approx(exact.grasp_force, rel=1e-3)


def test_net_region_is_inside_every_sas_region(thesis_maps):
    _, fm100, _, _ = thesis_maps
    net, sas = fm100.net_sas(), fm100.sas()
    assert np.all(~net | sas.all(axis=0)) and np.all(sas <= fm100.stable[None])


def test_sri_examples_show_what_brakes_buy(tmp_path, capsys):
    res = {}
    for name in ("sri_focus_brakes", "sri_focus_no_brakes"):
        fp = load_focus_problem(ROOT / "problems" / f"{name}.yaml")
        fm = focus_map(fp.grasp, fp.xs[::2], fp.hand, fp.rotations)
        assert fm.reachable.all()
        res[name] = fm
    with_b, without = res["sri_focus_brakes"], res["sri_focus_no_brakes"]
    np.testing.assert_array_equal(with_b.stable, without.stable)
    assert with_b.net_sas().sum() > 0.5 * with_b.stable.sum()
    assert without.net_sas().sum() == 0


def test_planar_fully_actuated_hand(tmp_path):
    text = (ROOT / "problems" / "sri_focus_brakes.yaml").read_text()
    text = (
        text.replace("  tendon:", "  planar:")
        .replace("    tendon_max_N: 40\n", "")
        .replace("    brakes: true\n", "    torque_limits_Nm: [0.5, 0.3, 0.15]\n")
    )
    fp = focus_problem_from_text(text)
    fm = focus_map(fp.grasp, fp.xs[::2], fp.hand, fp.rotations)
    assert fm.linear and fm.reachable.all()
    r = robust_maximum_moment(fm, 1e-3)
    assert r.moment > 0
    # torque ratios scale with the grasp force at fixed c_map
    g2 = dataclasses.replace(fp.grasp, grasp_force=2 * fp.grasp.grasp_force, moment=2 * fp.grasp.moment)
    fm2 = focus_map(g2, fp.xs[::2], fp.hand, fp.rotations)
    np.testing.assert_allclose(fm2.torque_ratio, 2 * fm.torque_ratio, rtol=1e-9)


def test_serial_fingers_from_the_file_equal_the_preset():
    """The thesis's hand written out as DH chains in the problem file gives the preset's maps."""
    import yaml

    fs = U.fingers()
    c, xb, yb = U.cylinder_frame(38.96e-3, 76.6996e-3)  # the pose of zayas1992_robust_50deg.yaml
    fingers = []
    for f in fs:
        base = [[*f.base[r, :3], f.base[r, 3] * 1e3] for r in range(3)]
        dh = [[row[0] * 1e3, row[1] * 1e3, np.degrees(row[2])] for row in f.dh]
        fingers.append(
            {
                "name": f.name,
                "base": [[float(v) for v in r] for r in base],
                "dh": [[float(v) for v in r] for r in dh],
                "coupling": f.coupling.tolist(),
                "joint_limits_deg": np.degrees(f.limits).tolist(),
                "torque_limits_Nm": f.torque_limits.tolist(),
            }
        )
    data = yaml.safe_load(TEXT)
    data["fingers"] = {
        "serial": {
            "fingers": fingers,
            "object": {"center_mm": (c * 1e3).tolist(), "x_axis": xb.tolist(), "y_axis": yb.tolist()},
        }
    }
    data["focus"]["map"]["points"] = 41
    from finger_opt.config.focus import parse_focus_problem

    fp = parse_focus_problem(data)
    ref = focus_problem_from_text(TEXT.replace("points: 201", "points: 41"))
    a = focus_map(fp.grasp, fp.xs, fp.hand, fp.rotations)
    b = focus_map(ref.grasp, ref.xs, ref.hand, ref.rotations)
    np.testing.assert_allclose(a.torque_ratio, b.torque_ratio, rtol=1e-9, atol=1e-12)
    bad = dict(data)
    bad["fingers"] = {
        "serial": {
            "fingers": [dict(fingers[0], dh=fingers[0]["dh"][:3])] + fingers[1:],
            "object": data["fingers"]["serial"]["object"],
        }
    }
    with pytest.raises(ConfigError, match=r"fingers.serial.fingers\[0\].coupling"):
        parse_focus_problem(bad)


def test_fingers_with_different_joint_counts():
    """A finger with fewer joints pads its torque rows; the padding must not fail every focus."""
    from finger_opt.model.focus_hand import FocusHand
    from finger_opt.model.serial_chain import SerialFinger

    fs = list(U.fingers())
    t = fs[0]
    # the thumb with its last two joints merged (3 joints, coupling identity)
    three = SerialFinger(
        "thumb3",
        t.base,
        np.r_[t.dh[:2], [[0, U.L2 + U.L3, 0]]],
        np.eye(3),
        np.r_[t.limits[:2], [[-np.pi / 2, 0]]],
        t.torque_limits[:3],
    )
    c, xb, yb = U.cylinder_frame(38.96e-3, 76.6996e-3)
    hand = FocusHand((three, fs[1], fs[2]), c, xb, yb)
    g = Grasp(R, PSI, 0.59, 0.9, 67.0)
    fm = focus_map(g, focus_grid(R, 0.3, 41), hand, np.radians([10.0, 0.0]))
    assert fm.reachable.all()
    assert fm.net_sas().sum() == fm.stable.sum() > 0  # nothing near a limit at this load
    assert robust_maximum_moment(fm, 0.0).moment > 0


def test_unreachable_fingers_are_reported_not_crashed(tmp_path, capsys):
    text = (ROOT / "problems" / "sri_focus_brakes.yaml").read_text()
    text = (
        text.replace("  tendon:", "  planar:")
        .replace("    tendon_max_N: 40\n", "")
        .replace("    brakes: true\n", "    torque_limits_Nm: [0.5, 0.3, 0.15]\n")
        .replace("object_center_mm: [0, 0]", "object_center_mm: [500, 500]")
    )
    p = tmp_path / "far.yaml"
    p.write_text(text)
    assert main(["focus", str(p), "--out", str(tmp_path / "o"), "--json", "--no-plots"]) == 0
    s = json.loads(capsys.readouterr().out)
    assert s["net_sas_area_mm2"] == 0 and s["max_moment_Nm"] == 0
    assert "cannot reach" in s["max_moment_limited_by"] and s["best_single_focus_mm"] is None


@pytest.mark.parametrize(
    "edit, path",
    [
        (lambda d: d["fingers"]["serial"]["object"].update(x_axis=[0, 0, 0]), "fingers.serial.object.x_axis"),
        (
            lambda d: d["fingers"]["serial"]["fingers"][0].update(coupling=[[1, 0, 0], [0, 1], [0, 0, 1], [0, 0, 1]]),
            "fingers.serial.fingers[0].coupling[1]",
        ),
        (
            lambda d: d["fingers"]["serial"]["fingers"][0].update(coupling=[[1, 0, 0, 0, 0]] * 4),
            "fingers.serial.fingers[0].coupling",
        ),
        (lambda d: d["focus"].update(focus_mm=[50, 50]), "focus.focus_mm"),
        (lambda d: d["focus"].update(moment_Nm=0), "focus.moment_Nm"),
    ],
)
def test_bad_serial_and_focus_values(edit, path):
    import copy

    import yaml

    from finger_opt.config.focus import parse_focus_problem

    fs = U.fingers()
    fingers = [
        {
            "name": f"my {f.name}",
            "base": [[*f.base[r, :3], f.base[r, 3] * 1e3] for r in range(3)],
            "dh": [[row[0] * 1e3, row[1] * 1e3, np.degrees(row[2])] for row in f.dh],
            "coupling": f.coupling.tolist(),
            "joint_limits_deg": np.degrees(f.limits).tolist(),
            "torque_limits_Nm": f.torque_limits.tolist(),
        }
        for f in fs
    ]
    c, xb, yb = U.cylinder_frame(38.96e-3, 76.6996e-3)
    data = yaml.safe_load(TEXT)
    data["fingers"] = {
        "serial": {
            "fingers": fingers,
            "object": {"center_mm": (c * 1e3).tolist(), "x_axis": xb.tolist(), "y_axis": yb.tolist()},
        }
    }
    data = json.loads(json.dumps(data, default=float))
    parse_focus_problem(copy.deepcopy(data))  # names with spaces are fine
    edit(data)
    assert_config_error(parse_focus_problem, data, path + ":")
