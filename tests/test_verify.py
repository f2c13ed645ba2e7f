"""`finger-opt verify`: finger-opt against the exported model settled in MuJoCo.

MuJoCo is part of the test extra, so nothing here is skipped.  The designs below have a
joint at every kind of stop (lower and upper; proximal, middle and distal), ccw and cw,
with 2, 3 and 4 phalanges; with the export's old soft limits they fail (tested).
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from finger_opt.analyses.friction import frictional_pullout
from finger_opt.cli import main
from finger_opt.config.hand import load_hand_problem
from finger_opt.config.problem import load_problem, problem_from_text
from finger_opt.export import mjcf
from finger_opt.model.design import FingerDesign
from finger_opt.model.friction import FrictionModel
from finger_opt.report.verify import verify_markdown, verify_to_dict
from finger_opt.statics.equilibrium import solve_equilibria
from finger_opt.units import DEG_TO_RAD, MM_TO_M
from finger_opt.verify import (
    SettleSettings,
    Tolerances,
    check_posture,
    pull,
    pullout_simulation,
    verify_design,
    verify_field,
    verify_finger,
    verify_pullout,
)

ROOT = Path(__file__).resolve().parents[1]
PINCH = ROOT / "problems" / "aukes2014_pinch.yaml"
PULLOUT = ROOT / "problems" / "aukes2014_pullout_44mm.yaml"


def design(links, pad, limits, radii, k, preload, base, flexion="ccw") -> FingerDesign:
    """A design in problem-file units (mm, deg)."""
    return FingerDesign(
        links=np.array(links) * MM_TO_M,
        pad_radius=pad * MM_TO_M,
        joint_limits=np.array(limits) * DEG_TO_RAD,
        pulley_radii=np.array(radii) * MM_TO_M,
        stiffness=k,
        preload=np.array(preload) * DEG_TO_RAD,
        base=np.array([base, 0.0]) * MM_TO_M,
        flexion=flexion,
    )


# name: (design, object centre [mm], radius [mm], tension [N], expected stops: -1 lower, +1 upper)
STOPS = {
    "proximal lower, 3 ccw": (
        design([42, 33, 26], 9, [[0, 100], [-17, 92], [-9, 97]], [6.0, 8.8, 8.2], 0.078, [-66, -11, -37], 10),
        [30, 66],
        33,
        22,
        [-1, 0, 0],
    ),
    "proximal upper, 3 ccw": (
        design([30, 28, 27], 9, [[14, 87], [-18, 73], [-6, 110]], [13.2, 5.8, 3.1], 0.047, [-46, -16, -30], 24),
        [-37, 52],
        24,
        18,
        [1, 0, 0],
    ),
    "distal lower, 2 ccw": (
        design([52, 39], 11, [[6, 99], [6, 102]], [10.8, 3.1], 0.088, [-52, -63], 33),
        [19, 89],
        11,
        29,
        [0, -1],
    ),
    "distal upper, 4 ccw": (
        design(
            [28, 24, 21, 18],
            11,
            [[-4, 90], [-6, 63], [-1, 116], [6, 120]],
            [8.7, 6.6, 2.9, 9.8],
            0.073,
            [-36, -15, -16, -39],
            11,
        ),
        [17, 82],
        30,
        24,
        [0, 0, 0, 1],
    ),
    "middle lower, 4 ccw": (
        design(
            [33, 26, 21, 17],
            6,
            [[8, 102], [6, 121], [-18, 47], [-10, 89]],
            [9.7, 4.0, 3.8, 6.5],
            0.084,
            [-15, -52, -36, -33],
            6,
        ),
        [-5, 35],
        21,
        20,
        [0, -1, 0, 0],
    ),
    "middle upper, 3 cw, two contacts": (
        design([60, 48, 38], 11, [[17, 107], [9, 74], [3, 121]], [13.9, 11.8, 7.2], 0.048, [-54, -39, -55], -22, "cw"),
        [-6, 39],
        24,
        33,
        [0, 1, 0],
    ),
    "proximal and distal lower, 4 cw": (
        design(
            [50, 47, 44, 42],
            10,
            [[13, 106], [-5, 99], [-14, 86], [1, 108]],
            [6.4, 10.6, 2.4, 0.7],
            0.041,
            [-67, -59, -55, -66],
            -23,
            "cw",
        ),
        [-28, 57],
        27,
        14,
        [-1, 0, 0, -1],
    ),
    "proximal upper, 2 cw": (
        design([30, 19], 7, [[-4, 84], [-2, 96]], [10.6, 3.9], 0.062, [-18, -32], -13, "cw"),
        [22, 31],
        19,
        37,
        [1, 0],
    ),
    "three stops, 4 cw": (
        design(
            [38, 36, 34, 32],
            12,
            [[7, 116], [-17, 69], [-7, 85], [-20, 93]],
            [8.5, 13.7, 7.4, 0.9],
            0.038,
            [-43, -44, -63, -46],
            -21,
            "cw",
        ),
        [1, 92],
        12,
        29,
        [-1, 1, 0, -1],
    ),
}


def _case(name):
    d, c, R, f, stops = STOPS[name]
    return d, np.array(c) * MM_TO_M, R * MM_TO_M, float(f), stops


@pytest.mark.parametrize("name", list(STOPS))
def test_designs_at_their_stops_settle_where_finger_opt_says(name):
    d, c, R, f, stops = _case(name)
    b = solve_equilibria(d, np.r_[c, R][None], f)
    assert b.converged[0]
    assert list(np.sign(b.bound[0])) == stops  # the case is what its name says
    v = verify_design(d, c, R, f, name=name)
    assert v.agrees, [(r.quantity, r.error, r.tolerance) for r in v.disagreeing()]
    posture, force = v.rows[0], v.rows[1]
    assert posture.error <= 0.01 and force.error <= 0.002 * np.linalg.norm(force.finger_opt) + 1e-4
    torques = [r for r in v.rows if "torque" in r.quantity]
    assert len(torques) == sum(s != 0 for s in stops)  # every stop's torque compared
    assert v.soft["stop_overshoot_deg"] < 1e-3 and v.soft["penetration_mm"] < 0.01


@pytest.mark.parametrize("name", list(STOPS))
def test_the_old_soft_limits_fail_at_every_stop(name, monkeypatch):
    """MuJoCo's default limit impedance (the export before this test) lets a loaded joint sink
    past its stop: verify reports every one of the designs above, and MuJoCo's posture is then
    no equilibrium of finger-opt's model (no branch diagnosis)."""
    monkeypatch.setattr(mjcf, "LIMIT_SOLREF", (0.02, 1.0))
    monkeypatch.setattr(mjcf, "LIMIT_SOLIMP", (0.9, 0.95, 0.001, 0.5, 2.0))
    d, c, R, f, _ = _case(name)
    v = verify_design(d, c, R, f)
    assert not v.agrees
    assert v.rows[0].error > 0.3 and not any(r.diagnosis for r in v.rows)
    assert v.soft["stop_overshoot_deg"] > 0.3


def test_pinch_cli_exit_0_and_the_markdown_is_the_library_table(capsys):
    assert main(["verify", str(PINCH)]) == 0
    out = capsys.readouterr().out
    assert "posture [deg]" in out and "All 2 rows agree." in out
    assert main(["verify", str(PINCH), "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["agrees"] and data["kind"] == "finger" and len(data["rows"]) == 2
    assert data["rows"][0]["finger_opt"] == pytest.approx([74.27, 36.66, 11.62], abs=0.005)
    assert data["rows"][0]["mujoco"] == pytest.approx(data["rows"][0]["finger_opt"], abs=0.01)
    assert main(["verify", str(PINCH), "--markdown"]) == 0
    md = capsys.readouterr().out
    assert md.strip() == verify_markdown(verify_finger(load_problem(PINCH))).strip()
    assert "| case | quantity | finger-opt | MuJoCo | difference | tolerance | agrees |" in md


def test_locked_joint_and_its_brake_torque():
    text = PINCH.read_text().replace("tendon_N: 25", "tendon_N: 25\nlocked_deg: [null, 30, null]")
    p = problem_from_text(text)
    v = verify_finger(p)
    assert v.agrees, [(r.quantity, r.error) for r in v.disagreeing()]
    brake = [r for r in v.rows if "locked" in r.quantity]
    assert len(brake) == 1 and abs(brake[0].finger_opt[0]) > 1e-3
    assert v.rows[0].mujoco[1] == pytest.approx(30.0, abs=1e-3)
    assert v.soft["lock_error_deg"] < 1e-3


def test_disagreement_exits_1_with_the_rows(capsys, monkeypatch, tmp_path):
    monkeypatch.setattr(mjcf, "LIMIT_SOLREF", (0.02, 1.0))
    monkeypatch.setattr(mjcf, "LIMIT_SOLIMP", (0.9, 0.95, 0.001, 0.5, 2.0))
    yaml = """finger: {base_mm: [10, 0], links_mm: [42, 33, 26], pad_radius_mm: 9,
         joint_limits_deg: [[0, 100], [-17, 92], [-9, 97]], pulley_radii_mm: [6.0, 8.8, 8.2],
         stiffness_Nm_per_rad: 0.078, preload_deg: [-66, -11, -37]}
tendon_N: 22
object: {radius_mm: 33, center_mm: [30, 66]}
"""
    path = tmp_path / "stop.yaml"
    path.write_text(yaml)
    assert main(["verify", str(path)]) == 1
    out = capsys.readouterr().out
    assert "disagreeing rows:" in out and out.count("posture [deg]") == 2


def _design_268():
    return design(
        [55.22509997980768, 50.20239113825727, 45.63649639240271],
        11.722078309235878,
        [
            [-2.0200679834576167, 80.74691040450138],
            [-11.088837380358639, 71.05062443519436],
            [-3.403026312371214, 106.49343687632016],
        ],
        [11.829851858570489, 5.597580367658973, 9.892482026590418],
        [0.045997450276603624, 0.03570771331417311, 0.06519624104060129],
        [-49.545442629146926, -14.341922194980746, -21.952587728481156],
        1.3879583605604529,
    )


C268, R268, F268 = (
    np.array([-22.97540158805661, 93.74801514799944]) * MM_TO_M,
    26.048787162433932 * MM_TO_M,
    33.14244247076442,
)


def test_another_branch_is_diagnosed_not_hidden():
    """finger-opt's closing path and MuJoCo's can end on different stable equilibria.  In this
    design (benchmarks/verify_designs.py, design 268) the finger snaps at about 21.3 N (distal
    and middle joints to their upper stops); finger-opt's answer at 33.1 N is where a
    quasi-statically rising tension leaves it (the same as with a hundred times finer
    continuation, below), MuJoCo's dynamic finger, closing with the tension ramped, settles
    after the snap on another stable equilibrium of finger-opt's own model (Δq 76.6°).  The
    state is proven an equilibrium of finger-opt's model: the rows still disagree (exit 1),
    with the diagnosis."""
    d, c, R, f = _design_268(), C268, R268, F268
    v = verify_design(d, c, R, f)
    assert not v.agrees
    bad = v.disagreeing()
    assert bad[0].quantity == "posture" and bad[0].error > 10
    assert all(r.diagnosis.endswith("another branch") for r in bad)
    q_mj = np.radians(bad[0].mujoco)
    chk = check_posture(d, c, R, f, q_mj)
    assert chk.is_equilibrium and chk.residual < 1e-6
    assert chk.force_on_object == pytest.approx(np.array(v.rows[1].mujoco), rel=0.01)
    # finger-opt's own answer passes the same check; a posture 1° off passes neither
    assert check_posture(d, c, R, f, np.radians(bad[0].finger_opt)).residual < 1e-9
    assert not check_posture(d, c, R, f, q_mj + np.radians([1.0, 0, 0])).is_equilibrium


def _fine(d, objs, f):
    from finger_opt.statics.equilibrium import SolverOptions, solve_equilibria

    return solve_equilibria(d, objs, f, options=SolverOptions(continuation_steps=400))


def test_design_268_at_33_N_is_the_quasi_static_answer():
    """The answer at 33.1 N equals that of a hundred times finer continuation (400 levels: the
    tension rising all but continuously), which keeps the post-snap branch from 21.5 N up."""
    from finger_opt.statics.equilibrium import solve_equilibria

    d = _design_268()
    f = np.array([22.0, 27.0, F268, 36.0])
    objs = np.tile([C268[0], C268[1], R268], (f.size, 1))
    fine = _fine(d, objs, f)
    assert fine.converged.all()
    np.testing.assert_allclose(np.degrees(fine.q), np.tile([41.33, 71.05, 106.49], (f.size, 1)), atol=0.01)
    plain = solve_equilibria(d, objs[2:3], f[2:3])
    np.testing.assert_allclose(plain.q[0], fine.q[2], atol=1e-9)


@pytest.mark.xfail(
    strict=True,
    reason="known: the 4-level continuation carries the snap at 21.3 N to "
    "another basin at 24.5-32.5 N and from 38 N (README, verify)",
)
def test_design_268_every_tension_is_the_quasi_static_answer():
    """Between 24.5 and 32.5 N (and from 38 N) the default continuation's level from below the
    snap lands on another branch than the quasi-static one; a jump test with bisection in
    tension fixed it only at some tensions and tripled a field's cost (not adopted)."""
    from finger_opt.statics.equilibrium import solve_equilibria

    d = _design_268()
    f = np.array([25.0, 30.0, 38.0])
    objs = np.tile([C268[0], C268[1], R268], (f.size, 1))
    np.testing.assert_allclose(solve_equilibria(d, objs, f).q, _fine(d, objs, f).q, atol=1e-6)


def test_hand_field_sample(capsys):
    hp = load_hand_problem(ROOT / "problems" / "aukes2014_spacing_33.yaml")
    v = verify_field(hp, points=6, seed=1)
    assert v.agrees, [(r.case, r.quantity, r.error) for r in v.disagreeing()]
    assert len({r.case for r in v.rows}) == 6
    hand = [r for r in v.rows if r.quantity == "hand force on the object"]
    assert len(hand) == 6 and max(r.error for r in hand) < 0.05
    assert main(["verify", str(ROOT / "problems" / "aukes2014_spacing_33.yaml"), "--points", "2", "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["kind"] == "field" and len({r["case"] for r in data["rows"]}) == 2


@pytest.mark.parametrize(
    "argv, needle",
    [
        (["verify", str(PINCH), "--pullout"], "--pullout: needs a hand problem file"),
        (["verify", str(PULLOUT), "--angles-deg", "30"], "--angles-deg: goes with --pullout"),
        (["verify", str(PULLOUT), "--points", "0"], "--points: must be >= 1"),
        (["verify", str(PULLOUT), "--pullout", "--lock-joints", "4"], "--lock-joints[0]: must be a whole joint"),
    ],
)
def test_user_mistakes_exit_2_on_one_line(argv, needle, capsys):
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert needle in err and err.count("\n") == 1


def test_a_frictionless_pullout_free_and_locked():
    """μ = 0 at one angle, free and locked: the quick pullout check of the default run."""
    hp = load_hand_problem(PULLOUT)
    fm = FrictionModel.uniform(hp.hand, 0.0)
    v = verify_pullout(hp, np.radians([30.0]), friction=fm, progress=False)
    assert v.agrees, [(r.case, r.finger_opt, r.mujoco) for r in v.disagreeing()]
    forces = [r for r in v.rows if r.quantity == "pullout force"]
    assert [r.finger_opt[0] for r in forces] == pytest.approx([0.9625, 1.2875], abs=0.011)


@pytest.mark.slow
def test_pullout_file_free_and_locked_within_3_percent(capsys):
    """The issue's check: aukes2014_pullout_44mm.yaml (μ = 0.5, the tube turning freely),
    free and with joint 2 locked, at 0/30/60°."""
    assert main(["verify", str(PULLOUT), "--pullout", "--angles-deg", "0,30,60", "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    forces = [r for r in data["rows"] if r["quantity"] == "pullout force"]
    assert len(forces) == 6
    for r in forces:
        assert abs(r["mujoco"][0] - r["finger_opt"][0]) <= 0.03 * r["finger_opt"][0], r
    assert [r["finger_opt"][0] for r in forces] == pytest.approx(
        [1.800, 1.450, 1.5125, 2.5125, 2.100, 2.050], abs=0.011
    )


@pytest.mark.slow
def test_a_tube_held_from_turning_agrees(tmp_path, capsys):
    """The bundled file with the tube held from turning, free and with joint 2 locked, at 60°: finger-opt's
    fixed-rotation pullout agrees with MuJoCo's (it did not while the first predictor step released the
    held rotation, which made the locked pull end in a snap)."""
    fixed = tmp_path / "fixed.yaml"
    text = PULLOUT.read_text()
    assert text.count("object_rotation: free") == 1
    fixed.write_text(text.replace("object_rotation: free", "object_rotation: fixed"))
    assert main(["verify", str(fixed), "--pullout", "--angles-deg", "60", "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    forces = [r for r in data["rows"] if r["quantity"] == "pullout force"]
    assert len(forces) == 2 and all(r["agrees"] for r in data["rows"]), data["rows"]


@pytest.mark.slow
def test_a_tube_that_cannot_turn_is_not_the_file():
    """The old export's object only slid: against finger-opt's freely turning tube it holds
    20 % more at 30°.  With the rotation the file asks for it agrees; and a tube held from
    turning (object_rotation: fixed) agrees with finger-opt's fixed-rotation analysis."""
    hp = load_hand_problem(PULLOUT)
    ang = np.radians(30.0)
    free = frictional_pullout(
        hp.hand, hp.object_radius, hp.tendon, hp.object_center, [ang], friction=hp.friction, tolerance=hp.force_tol
    ).force[0]
    fixed_fm = FrictionModel(hp.friction.mu, hp.friction.palm_mu, "fixed")
    fixed = frictional_pullout(
        hp.hand, hp.object_radius, hp.tendon, hp.object_center, [ang], friction=fixed_fm, tolerance=hp.force_tol
    ).force[0]
    turning = pull(pullout_simulation(hp, hp.friction), ang, hp.force_tol, hp.max_force).pullout
    sliding = pull(pullout_simulation(hp, fixed_fm), ang, hp.force_tol, hp.max_force).pullout
    assert turning == pytest.approx(free, rel=0.03)
    assert sliding > 1.15 * free
    assert sliding == pytest.approx(fixed, rel=0.03)


def test_brakes_that_slip_release_in_the_simulation():
    """A lock above its brake_limit_Nm lets go in the pull simulation, as in finger-opt's."""
    hp = load_hand_problem(PULLOUT)
    fingers = tuple(f.with_(brake_limit=np.array([1.0, 0.002, 1.0])) for f in hp.hand.fingers)
    hp2 = type(hp)(**{**hp.__dict__, "hand": type(hp.hand)(fingers, hp.hand.locked)})
    fm = FrictionModel.uniform(hp2.hand, 0.0)
    sim = pullout_simulation(hp2, fm, (2,))
    res = pull(sim, 0.0, hp2.force_tol, hp2.max_force)
    assert res.releases and all(r["limit_Nm"] == 0.002 for r in res.releases)
    ref = frictional_pullout(
        hp2.hand,
        hp2.object_radius,
        hp2.tendon,
        hp2.object_center,
        [0.0],
        friction=fm,
        lock_joints=(2,),
        tolerance=hp2.force_tol,
    )
    assert ref.paths[0].releases
    assert res.pullout == pytest.approx(ref.force[0], rel=0.03)


def test_verify_needs_only_the_sim_extra(monkeypatch, capsys):
    import sys

    monkeypatch.setitem(sys.modules, "mujoco", None)  # import mujoco -> ImportError
    for argv in (["verify", str(PINCH)], ["export-mjcf", str(PINCH), "-o", "x.xml"]):
        assert main(argv) == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and "pip install 'finger-opt[sim]'" in err


def test_json_is_the_table():
    v = verify_finger(load_problem(PINCH))
    d = verify_to_dict(v)
    assert json.loads(json.dumps(d)) == d
    assert set(d) == {"problem", "kind", "agrees", "mujoco_version", "rows", "soft", "tolerances", "settings", "notes"}
    assert d["tolerances"]["posture_deg"] == Tolerances().posture_deg
    assert d["settings"]["ramp"] == SettleSettings().ramp


# ---- property test ----------------------------------------------------------------------------------
designs = st.fixed_dictionaries(
    {
        "n": st.sampled_from([2, 3, 4]),
        "flexion": st.sampled_from(["ccw", "cw"]),
        "link": st.floats(25, 60),
        "ratio": st.floats(0.6, 1.0),
        "pad": st.floats(5, 12),
        "lower1": st.floats(-10, 20),
        "lower": st.floats(-20, 10),
        "span": st.floats(60, 120),
        "r1": st.floats(6, 14),
        "beta": st.floats(0.4, 1.0),
        "k": st.floats(0.03, 0.1),
        "pre": st.lists(st.floats(-70, -10), min_size=4, max_size=4),
        "base": st.floats(0, 40),
        "R": st.floats(10, 35),
        "cx": st.floats(-40, 30),
        "cy": st.floats(5, 90),
        "f": st.floats(5, 40),
    }
)


def drawn_design(p) -> tuple[FingerDesign, float]:
    """The design of a draw of ``designs`` and its flexion's sign (+1 ``ccw``, −1 ``cw``)."""
    n, s = p["n"], 1.0 if p["flexion"] == "ccw" else -1.0
    lower = np.r_[p["lower1"], np.full(n - 1, p["lower"])]
    d = design(
        [p["link"] * p["ratio"] ** i for i in range(n)],
        p["pad"],
        np.c_[lower, lower + p["span"]],
        [p["r1"] * p["beta"] ** i for i in range(n)],
        p["k"],
        p["pre"][:n],
        s * p["base"],
        p["flexion"],
    )
    return d, s


@settings(
    max_examples=max(4, settings.default.max_examples // 5),
    deadline=None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much],
)
@given(p=designs)
def test_property_random_designs_with_joints_at_stops(p):
    """Random designs with a joint at a stop: within 0.1° and 2 % — or, where the two closing
    processes end on different branches, MuJoCo's state proven an equilibrium of finger-opt's
    model (never a disagreement of the physics).  20 examples by default, 100 with
    ``--hypothesis-profile explore``."""
    d, s = drawn_design(p)
    c, R = np.array([s * p["cx"], p["R"] + p["cy"]]) * MM_TO_M, p["R"] * MM_TO_M
    b = solve_equilibria(d, np.r_[c, R][None], p["f"])
    assume(b.valid[0] and b.converged[0] and b.active[0].any() and (b.bound[0] != 0).any())
    v = verify_design(d, c, R, p["f"])
    for r in v.disagreeing():
        assert r.diagnosis.endswith("another branch"), (r.quantity, r.finger_opt, r.mujoco, r.note)
    if v.agrees:
        assert v.rows[0].error <= 0.1
        assert v.rows[1].error <= 0.02 * np.linalg.norm(v.rows[1].finger_opt) + 1e-3
