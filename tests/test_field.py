"""Hands, force fields, acquisition regions, pull-in and pullout."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from badconfig import assert_config_error
from conftest import sri_design

from finger_opt.analyses.acquisition import acquisition_region, integrate, pull_in
from finger_opt.analyses.field import force_field, hand_forces
from finger_opt.analyses.pullout import pullout
from finger_opt.cli import main
from finger_opt.config.hand import hand_problem_from_text, load_hand_problem
from finger_opt.model.hand import Hand, opposed_pair
from finger_opt.statics.equilibrium import solve_equilibrium

ROOT = Path(__file__).resolve().parents[1]
SPACING33 = ROOT / "problems" / "aukes2014_spacing_33.yaml"
MM = 1e-3


@pytest.fixture(scope="module")
def hp33():
    return load_hand_problem(SPACING33)


@pytest.fixture(scope="module")
def coarse_field(hp33):
    xs = np.linspace(-0.06, 0.06, 13)
    ys = np.linspace(0.04, 0.15, 12)
    return force_field(hp33.hand, xs, ys, hp33.object_radius, hp33.tendon, progress=False)


def test_field_points_equal_single_solves(hp33, coarse_field):
    ff = coarse_field
    rng = np.random.default_rng(3)
    pts = ff.forces.points
    for k in rng.choice(len(pts), 12, replace=False):
        total = np.zeros(2)
        okk = True
        for fi, (d, lk) in enumerate(zip(hp33.hand.fingers, hp33.hand.locked)):
            eq = solve_equilibrium(d, pts[k], ff.radius, ff.tendon, locked=lk)
            okk &= eq.converged
            b = ff.forces.batches[fi]
            assert b.converged[k] == eq.converged and b.valid[k] == eq.valid
            if eq.converged:
                np.testing.assert_allclose(b.q[k], eq.q, atol=1e-10)
                total += eq.force_on_object
        if okk:
            np.testing.assert_allclose(ff.forces.force[k], total, atol=1e-10)


def test_superposition_is_the_sum_of_fingers(coarse_field):
    h = coarse_field.forces
    np.testing.assert_allclose(h.force, h.finger_force.sum(axis=0), atol=1e-15)
    assert h.finger_force.shape[0] == 2


def test_mirrored_finger_gives_mirrored_field(hp33):
    d = hp33.hand.fingers[0]
    xs = np.linspace(-0.05, 0.05, 7)
    ys = np.linspace(0.05, 0.13, 5)
    a = force_field(Hand((d,)), xs, ys, 0.03, 25.0, progress=False)
    b = force_field(Hand((d.mirrored(),)), -xs[::-1], ys, 0.03, 25.0, progress=False)
    Fa, Fb = a.force, b.force[:, ::-1]
    np.testing.assert_allclose(Fa[..., 0], -Fb[..., 0], atol=1e-9)
    np.testing.assert_allclose(Fa[..., 1], Fb[..., 1], atol=1e-9)
    np.testing.assert_array_equal(a.valid, b.valid[:, ::-1])


def test_symmetric_hand_symmetric_field_and_acquisition(hp33, coarse_field):
    ff = coarse_field
    F = ff.force
    ok = ff.ok & ff.ok[:, ::-1]
    np.testing.assert_allclose(np.where(ok, F[..., 0], 0), np.where(ok, -F[:, ::-1, 0], 0), atol=1e-9)
    acq = acquisition_region(hp33.hand, ff, goal="grasp")
    assert acq.acquired.any()
    np.testing.assert_array_equal(acq.acquired, acq.acquired[:, ::-1])


def test_invalid_positions_reported(hp33):
    hf = hand_forces(hp33.hand, np.array([[0.0, 0.02], [0.04, 0.046], [0.0, 0.08]]), 0.045, 25.0)
    assert not hf.valid[0] and "palm" in hf.reason[0]
    assert not hf.valid[1] and "open finger" in hf.reason[1]
    assert hf.valid[2]
    df = force_field(hp33.hand, [0.0, 0.04], [0.02, 0.046], 0.045, 25.0, progress=False).frame()
    assert set(df.status) <= {"ok", "invalid", "failed"} and (df.status == "invalid").any()
    assert {"x_mm", "y_mm", "valid", "fx_N", "fy_N", "finger1_fx_N", "finger2_fy_N"} <= set(df.columns)


def test_integrate_rests_at_a_linear_spring_and_slides_on_the_palm():
    # f = -k (x - x*): a path from anywhere ends at x*; the palm stops the y motion
    xs = np.array([0.01, 0.03])

    def vel(p):
        return -50.0 * (p - xs)

    tr = integrate(vel, np.array([[-0.02, 0.06], [0.05, 0.02]]), 0.0, (-1, 1, 0, 1), 5e-4)
    assert list(tr.outcome) == ["rest", "rest"]
    np.testing.assert_allclose(tr.end, [xs, xs], atol=2e-4)
    palm = integrate(
        lambda p: np.tile([1.0, -1.0], (len(p), 1)) * (p[:, :1] < 0.02),
        np.array([[0.0, 0.01]]),
        0.01,
        (-1, 1, 0.01, 1),
        5e-4,
    )
    assert abs(palm.end[0, 1] - 0.01) < 1e-12 and palm.end[0, 0] >= 0.02


def test_acquisition_area_and_hull(hp33, coarse_field):
    acq = acquisition_region(hp33.hand, coarse_field, goal="grasp")
    dx = np.diff(coarse_field.xs)[0]
    dy = np.diff(coarse_field.ys)[0]
    assert acq.grid_area == pytest.approx(acq.acquired.sum() * dx * dy)
    assert acq.area == pytest.approx(acq.grid_area)  # no refinement
    refined = acquisition_region(hp33.hand, coarse_field, goal="grasp", refine=1)
    assert abs(refined.area - acq.area) <= 0.5 * acq.area
    palm = acquisition_region(hp33.hand, coarse_field, goal="palm")
    assert palm.area <= acq.area


def test_palm_row_solved_with_the_field_equals_its_own_batch(hp33, coarse_field):
    """The field's palm row (object on the palm at every x) is the separate solve, and the acquisition
    is the same whether it takes the row from the field or solves it itself."""
    import dataclasses

    R = hp33.object_radius
    own = hand_forces(hp33.hand, np.c_[coarse_field.xs, np.full(coarse_field.xs.size, R)], R, hp33.tendon)
    palm = coarse_field.palm
    np.testing.assert_array_equal(palm.ok, own.ok)
    np.testing.assert_allclose(palm.force, own.force, rtol=0, atol=1e-12)
    assert coarse_field.forces.points.shape[0] == coarse_field.xs.size * coarse_field.ys.size
    bare = dataclasses.replace(coarse_field, palm=None)
    for goal in ("palm", "grasp"):
        a = acquisition_region(hp33.hand, coarse_field, goal=goal)
        b = acquisition_region(hp33.hand, bare, goal=goal)
        np.testing.assert_array_equal(a.acquired, b.acquired)


def test_pull_in(hp33, coarse_field):
    pin = pull_in(hp33.hand, coarse_field)
    assert np.allclose(pin.position, [0, hp33.object_radius])
    h = coarse_field.forces
    assert pin.max_force == pytest.approx(np.max(-h.force[h.ok, 1]))


@pytest.mark.slow
def test_pullout_bisection_agrees_with_incremental(hp33):
    kw = dict(max_force=20.0)
    a = pullout(hp33.hand, 0.045, 25.0, [0.0, 0.06], [0.0], tolerance=0.005, **kw)
    b = pullout(hp33.hand, 0.045, 25.0, [0.0, 0.06], [0.0], method="incremental", increment=0.02, **kw)
    assert a.force[0] > 0.5
    assert abs(a.force[0] - b.force[0]) <= 0.02 * a.force[0]
    assert "branch ended" in a.reason[0]


# ---- problem files ----------------------------------------------------------------------------
BASE = SPACING33.read_text()


@pytest.mark.parametrize(
    "old, new, path",
    [
        ("  base_spacing_mm: 33", "  base_spacing_mm: -3", "hand.base_spacing_mm"),
        ("  base_spacing_mm: 33", "  base_spacing_mm: 33\n  fingers: [{base_mm: [1, 0]}]", "hand.base_spacing_mm"),
        ("  base_spacing_mm: 33", "", "hand"),
        ("    links_mm: [57, 40, 28]", "    links_mm: [57, -40, 28]", "hand.finger.links_mm[1]"),
        ("  x_mm: [-60, 60, 41]", "  x_mm: [60, -60, 41]", "field.x_mm[1]"),
        ("  x_mm: [-60, 60, 41]", "  x_mm: [-60, 60, 1.5]", "field.x_mm[2]"),
        ("  radius_mm: 45", "  radius_mm: 45\n  center_mm: [0, 10]", "object.center_mm[1]"),
        ("  goal_gap_mm: 1", "  goal_gap_mm: 1\n  goal: everywhere", "acquisition.goal"),
        ("  angles_deg: [0, 15, 30, 45, 60]", "  angles_deg: [0]\n  lock_joints: [4]", "pullout.lock_joints[0]"),
        ("  base_spacing_mm: 33", "  base_spacing_mm: 33\n  locked_deg: [null, 130, null]", "hand.locked_deg[1]"),
        ("field:", "feld:", "feld"),
    ],
)
def test_bad_hand_files(old, new, path):
    assert old in BASE
    assert_config_error(hand_problem_from_text, BASE.replace(old, new, 1), path + ":")


def test_hand_forms_agree():
    alt = BASE.replace(
        "  base_spacing_mm: 33",
        "  fingers:\n    - {base_mm: [33, 0], flexion: ccw}\n    - {base_mm: [-33, 0], flexion: cw}",
    )
    a, b = hand_problem_from_text(BASE), hand_problem_from_text(alt)
    from finger_opt.model.design import design_vector

    for f, g in zip(a.hand.fingers, b.hand.fingers):
        np.testing.assert_array_equal(design_vector(f), design_vector(g))
    ref = opposed_pair(a.hand.fingers[0], 0.033)
    assert np.allclose(ref.fingers[1].base, [-0.033, 0]) and ref.fingers[1].flexion == "cw"


# ---- command line -----------------------------------------------------------------------------
def test_cli_field(tmp_path, capsys):
    text = BASE.replace("  x_mm: [-60, 60, 41]", "  x_mm: [-60, 60, 9]").replace(
        "  y_mm: [0, 150, 41]", "  y_mm: [40, 150, 9]"
    )
    p = tmp_path / "hand.yaml"
    p.write_text(text)
    out = tmp_path / "out"
    assert main(["field", str(p), "--out", str(out), "--goal", "grasp"]) == 0
    names = sorted(x.name for x in out.iterdir())
    assert names == ["acquisition.png", "field.csv", "field.png", "summary.json"]
    s = json.loads((out / "summary.json").read_text())
    for key in (
        "acquisition_area_mm2",
        "convex_hull_area_mm2",
        "pull_in_N",
        "max_pull_in_N",
        "n_points",
        "n_valid",
        "solve_seconds",
    ):
        assert key in s
    assert s["n_points"] == 81
    assert main(["field", str(p), "--out", str(tmp_path / "o2"), "--no-plots"]) == 0
    assert sorted(x.name for x in (tmp_path / "o2").iterdir()) == ["field.csv", "summary.json"]


def test_cli_bad_args(tmp_path, capsys):
    assert main(["pullout", str(SPACING33), "--angles-deg", "0,x"]) == 2
    assert "--angles-deg[1]" in capsys.readouterr().err
    assert main(["pullout", str(SPACING33), "--lock-joints", "7"]) == 2
    assert main(["field", str(ROOT / "problems" / "aukes2014_pinch.yaml"), "--out", str(tmp_path)]) == 2
    assert "hand" in capsys.readouterr().err


def test_overdetermined_locked_finger_converges(hp33):
    """Three contacts on a finger with its middle joint locked: the posture is fixed by the
    contacts, the forces are not unique; the solver still returns a proved equilibrium."""
    x0 = np.array([0.0, 0.0525])
    free = hand_forces(hp33.hand, x0[None], 0.045, 25.0)
    lk = [np.array([np.nan, b.q[0][1], np.nan]) for b in free.batches]
    d = hp33.hand.fingers[0]
    eq = solve_equilibrium(d, x0, 0.045, 25.0, locked=lk[0])
    assert eq.converged, eq.reason
    assert len(eq.contacts) == 3 and eq.residual <= 1e-9 and eq.min_gap >= -1e-9
    assert all(c.normal_force >= 0 for c in eq.contacts)
    np.testing.assert_allclose(eq.q, free.batches[0].q[0], atol=1e-9)


def test_locked_pullout_is_the_wedge_capacity(hp33):
    from finger_opt.analyses.pullout import holding_capacity

    r = pullout(hp33.hand, 0.045, 25.0, [0.0, 0.06], np.radians([0.0, 30.0]), lock_joints=[2], max_force=50.0)
    assert all("wedged" in why for why in r.reason)
    assert r.force[0] > 1.0
    cap = holding_capacity(r.hand, 0.045, 25.0, r.start, np.radians([0.0, 30.0]), 50.0)
    np.testing.assert_allclose(r.force, cap)


from hypothesis import HealthCheck, given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402


@settings(max_examples=15, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    link=st.floats(30, 70),
    ratio=st.floats(0.5, 1.0),
    spacing=st.floats(15, 60),
    R=st.floats(10, 50),
    f=st.floats(2, 40),
    pre=st.floats(-60, -10),
)
def test_field_properties_random_hands(link, ratio, spacing, R, f, pre):
    """Random opposed pairs: the field is mirror-symmetric, every ok point is a proved
    equilibrium of both fingers, and forces vanish where no finger touches."""
    from finger_opt.model.design import FingerDesign

    d = FingerDesign(
        links=np.array([link, link * ratio, link * ratio**2]) * MM,
        pad_radius=8 * MM,
        joint_limits=np.radians([[0, 120], [-20, 100], [0, 100]]),
        pulley_radii=np.array([12, 8.4, 3.5]) * MM,
        stiffness=0.063,
        preload=np.radians([pre, pre, pre]),
    )
    hand = opposed_pair(d, spacing * MM)
    xs = np.linspace(-0.05, 0.05, 5)
    ys = np.linspace(R * MM, R * MM + 0.1, 4)
    ff = force_field(hand, xs, ys, R * MM, f, progress=False)
    h = ff.forces
    ok = ff.ok & ff.ok[:, ::-1]
    F = ff.force
    np.testing.assert_allclose(np.where(ok, F[..., 0] + F[:, ::-1, 0], 0), 0, atol=1e-8)
    np.testing.assert_allclose(np.where(ok, F[..., 1] - F[:, ::-1, 1], 0), 0, atol=1e-8)
    for b in h.batches:
        conv = b.converged
        assert np.all(b.residual[conv] <= 1e-9) and np.all(b.min_gap[conv] >= -1e-9)
        assert np.all(b.lam[conv] >= 0)
    none = h.ok & (h.contacts.sum(axis=0) == 0)
    assert np.all(h.force[none] == 0)


def test_integrate_keeps_only_the_drawn_paths_and_the_same_answers(hp33, coarse_field):
    """Keeping the whole path of a few trajectories only (those drawn) changes no position:
    ends, outcomes and the kept paths equal those of keeping every path."""
    from finger_opt.analyses.acquisition import FieldVelocity, drawn

    ff = coarse_field
    fv = FieldVelocity(ff, hp33.hand)
    starts = np.c_[ff.forces.points[ff.forces.ok, 0], np.maximum(ff.forces.points[ff.forces.ok, 1], ff.radius)]
    bounds = (ff.xs[0], ff.xs[-1], ff.radius, ff.ys[-1])
    step = 0.25 * min(np.diff(ff.xs).min(), np.diff(ff.ys).min())
    every = integrate(fv, starts, ff.radius, bounds, step)
    pick = drawn(starts.shape[0], limit=7)
    some = integrate(fv, starts, ff.radius, bounds, step, keep_paths=pick)
    np.testing.assert_array_equal(some.end, every.end)
    np.testing.assert_array_equal(some.outcome, every.outcome)
    for j in range(starts.shape[0]):
        if j in pick:
            np.testing.assert_array_equal(some.paths[j], every.paths[j])
        else:
            np.testing.assert_array_equal(some.paths[j], [every.paths[j][0], every.end[j]])


@pytest.mark.parametrize(
    "name, goal, refine",
    [
        ("aukes2014_spacing_33", "palm", 0),
        ("aukes2014_spacing_33", "grasp", 1),
        ("aukes2014_spacing_60", "palm", 1),
        ("aukes2014_spacing_60", "grasp", 0),
        ("aukes2014_study1", "palm", 0),
        ("aukes2014_pullout_44mm", "grasp", 0),
        ("aukes2014_spacing_33", "grasp", 2),  # one refined cell differed before the slower-trajectory allowance
    ],
)
def test_basin_equals_the_integration_cell_by_cell(name, goal, refine):
    """The basin with shared outcomes (compiled) acquires exactly the cells that integrating
    every trajectory to its end acquires, on the bundled hand problems (both goals, with and
    without boundary refinement)."""
    from finger_opt.analyses.basin import basin_trajectories
    from finger_opt.codegen import compile_enabled

    if not compile_enabled():
        pytest.skip("no C compiler: the basin falls back to the integration")
    hp = load_hand_problem(ROOT / "problems" / f"{name}.yaml")
    ff = force_field(hp.hand, hp.xs, hp.ys, hp.object_radius, hp.tendon, progress=False)
    kw = dict(goal=goal, refine=refine)
    a = acquisition_region(hp.hand, ff, hp.goal_half_width, hp.goal_gap, hp.external_force, **kw)
    b = acquisition_region(hp.hand, ff, hp.goal_half_width, hp.goal_gap, hp.external_force, method="integrate", **kw)
    assert basin_trajectories is not None
    np.testing.assert_array_equal(a.acquired, b.acquired)
    np.testing.assert_array_equal(a.cells, b.cells)
    assert a.area == b.area and a.hull_area == b.hull_area
    # the drawn trajectories are whole paths from their start
    from finger_opt.analyses.acquisition import drawn

    for j in drawn(len(a.trajectories.paths))[:50]:
        p = a.trajectories.paths[j]
        np.testing.assert_array_equal(p[0], a.trajectories.starts[j])


def test_basin_on_the_benchmark_finger():
    """One Table 3 finger, object r 20 mm, 25 N (the benchmark's hand) on a 41² grid: the
    same acquired cells and area as the integration, for both goals."""
    d = sri_design()  # the benchmark's Table 3 finger
    hand = Hand((d,))
    ff = force_field(hand, np.linspace(-0.06, 0.06, 41), np.linspace(0.025, 0.15, 41), 0.02, 25.0, progress=False)
    for goal in ("palm", "grasp"):
        a = acquisition_region(hand, ff, goal=goal)
        b = acquisition_region(hand, ff, goal=goal, method="integrate")
        np.testing.assert_array_equal(a.acquired, b.acquired)
        assert a.area == b.area


@pytest.mark.slow
def test_basin_on_the_benchmark_101_grid():
    """The command benchmark's 101² grid (one Table 3 finger, r 20 mm, 25 N): the same acquired
    cells as the integration for both goals — also the start at (−39.6, 80) mm that leaves the grid
    beside the corner rest point at (−59.2, 20) mm, which the neighbourhood rule took from its
    neighbours before cells beyond the workspace's edge counted as left.  The 691 trajectories
    that run out of steps crawling along the palm are followed to their fate once and shared: a
    twentieth of the steps the integration takes (it was a quarter)."""
    import sys

    from finger_opt.analyses.acquisition import FieldVelocity
    from finger_opt.analyses.basin import basin_trajectories
    from finger_opt.codegen import compile_enabled

    if not compile_enabled():
        pytest.skip("no C compiler: the basin falls back to the integration")
    sys.path.insert(0, str(ROOT / "benchmarks"))
    from bench_field import COMMAND_HAND

    hp = hand_problem_from_text(COMMAND_HAND)
    ff = force_field(hp.hand, hp.xs, hp.ys, hp.object_radius, hp.tendon, progress=False)
    for goal in ("palm", "grasp"):
        a = acquisition_region(hp.hand, ff, goal=goal)
        b = acquisition_region(hp.hand, ff, goal=goal, method="integrate")
        np.testing.assert_array_equal(a.acquired, b.acquired)
        assert a.area == b.area and a.hull_area == b.hull_area
        assert (b.trajectories.outcome == "max_steps").sum() == 691
    # the palm goal of the command: every trajectory's own steps, past its budget included
    fv = FieldVelocity(ff, hp.hand)
    pts = ff.forces.points[ff.forces.ok]
    step = 0.25 * min(np.diff(ff.xs).min(), np.diff(ff.ys).min())
    scale = float(np.nanmax(np.linalg.norm(fv.values, axis=-1)))
    tr = basin_trajectories(
        fv,
        np.c_[pts[:, 0], np.maximum(pts[:, 1], ff.radius)],
        ff.radius,
        (ff.xs[0], ff.xs[-1], ff.radius, ff.ys[-1]),
        step,
        (0.0, 0.0),
        4000,
        scale,
        (),
        "palm",
        5e-3,
        1e-3,
    )
    assert tr.steps.sum() < 1_000_000  # the integration: 12.9 million


def test_field_csv_is_the_frame_as_csv(hp33):
    """field.csv is written without pandas, byte for byte as ``frame().to_csv()``."""
    from finger_opt.report.field import field_csv

    ff = force_field(hp33.hand, np.linspace(-0.06, 0.06, 7), np.linspace(0.0, 0.15, 6), 0.045, 25.0, progress=False)
    assert (ff.frame().status != "ok").any() and any("," in r or " " in r for r in ff.forces.reason)
    assert field_csv(ff) == ff.frame().to_csv(index=False)
