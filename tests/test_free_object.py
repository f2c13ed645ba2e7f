"""A free shaped object turns (eq. 33 on its pose, :mod:`finger_opt.analyses.free_object`): the radius
of gyration, the palm's candidates, the palm's reaction, a box that cannot roll where a circle never
turns, the acquisition with the orientation free against held, and the settled box grasp."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from conftest import ROOT, sri_design

from finger_opt.analyses.acquisition import acquisition_region
from finger_opt.analyses.field import force_field, hand_forces
from finger_opt.analyses.free_object import (
    PoseVelocity,
    _palm_projection,
    gyration_radius,
    integrate_pose,
    palm_support,
)
from finger_opt.analyses.friction import settled_grasp_of
from finger_opt.analyses.friction_settle import settle_shape
from finger_opt.analyses.settle import settle_pose, settled_grasp
from finger_opt.cli import main
from finger_opt.config.hand import hand_problem_from_text, load_hand_problem
from finger_opt.errors import ConfigError
from finger_opt.model.design import FingerDesign, design_vector
from finger_opt.model.finger_object import ObjectPoses, palm_clearance, palm_height
from finger_opt.model.hand import Hand
from finger_opt.model.phalanx import build_kinematics
from finger_opt.model.shape import box, circle, rounded_polygon

P44 = ROOT / "problems" / "aukes2014_pullout_44mm.yaml"


# ---- the rotational mobility and the palm ---------------------------------------------------------
def test_radius_of_gyration_of_boxes_and_circles():
    """A sharp box's ``√((w² + h²)/12)``; a circle's ``R/√2`` (moved off centre: the parallel axis);
    a rounded box's in closed form (its corner arcs as chords: within 1e-6); a sharp triangle's from
    its vertices."""
    assert math.isclose(gyration_radius(box([0.06, 0.04])), math.sqrt((0.06**2 + 0.04**2) / 12), rel_tol=1e-12)
    assert math.isclose(gyration_radius(circle(0.02)), 0.02 / math.sqrt(2), rel_tol=1e-12)
    w, h, r = 0.05, 0.03, 0.006
    a, b = w / 2 - r, h / 2 - r  # the core's half sizes
    # the W × H rectangle less its four r × r corner squares plus the four quarter discs
    A = w * h - 4 * r * r + math.pi * r * r
    J = w * h * (w * w + h * h) / 12
    J -= 4 * r * r * (r * r / 6 + (a + r / 2) ** 2 + (b + r / 2) ** 2)
    q, d = math.pi * r * r / 4, 4 * r / (3 * math.pi)  # a quarter disc's area, its centroid's offset
    J += 4 * (math.pi * r**4 / 8 - q * 2 * d * d + q * ((a + d) ** 2 + (b + d) ** 2))
    assert math.isclose(gyration_radius(box([w, h], r)), math.sqrt(J / A), rel_tol=1e-6)
    tri = rounded_polygon([[-0.01, -0.01], [0.02, -0.01], [0.0, 0.02]], 0.0)
    # a sharp triangle about the origin: J/A = (Σ|v|² + |Σv|²)/12 ... from the vertices' second moments
    v = tri.vertices
    j_over_a = (np.sum(v**2) + np.sum(v.sum(axis=0) ** 2)) / 12
    assert math.isclose(gyration_radius(tri), math.sqrt(j_over_a), rel_tol=1e-12)


def test_palm_support_is_the_resting_height_and_each_vertex_its_lever():
    """At random angles the height is ``palm_height`` of the turned shape, its lowest vertex touches
    (the solver's own ``palm_clearance`` ≥ 0 and at most a rounding above 0), and ``arm`` is
    ``∂g_i/∂θ``, the vertex's lever about the centre, by central differences."""
    rng = np.random.default_rng(3)
    b = box([0.05, 0.03], 0.002)
    th = rng.uniform(-np.pi, np.pi, 40)
    height, lift, arm = palm_support(b, th)
    for k, t in enumerate(th):
        placed = b.placed([0.0, 0.0], t)
        assert abs(height[k] - palm_height(placed)) <= 1e-15
        from finger_opt.model.finger_object import layout_of, object_vector

        row = object_vector(b.placed([0.01, height[k]], t))[None]
        clear = palm_clearance(row, layout_of(3, b))[0]
        assert 0.0 <= clear <= 1e-16
        assert lift[k].min() == 0.0
    e = 1e-7
    low = lambda a: np.sin(a)[:, None] * b.vertices[:, 0] + np.cos(a)[:, None] * b.vertices[:, 1]  # noqa: E731
    np.testing.assert_allclose(arm, (low(th + e) - low(th - e)) / (2 * e), atol=1e-9)


def test_the_palm_takes_what_pushes_into_it_and_no_more():
    """On one corner the palm's reaction leaves the motion tangent to the corner's constraint
    (``nᵀv' = 0``, ``v' − v`` along ``n`` and into the object); on a flat face pushed down only the
    sliding is left; a motion away from the palm is untouched."""
    v = np.array([0.3, -1.0, 0.4])
    a = -0.8
    w = _palm_projection(v, np.array([a]))
    n = np.array([0.0, 1.0, a])
    assert abs(n @ w) <= 1e-15
    lam = (w - v) / n[np.argmax(np.abs(n))] * 1.0
    np.testing.assert_allclose(w - v, lam[1] * n, atol=1e-15)
    assert lam[1] > 0
    flat = _palm_projection(v, np.array([-0.9, 0.9]))
    np.testing.assert_allclose(flat, [0.3, 0.0, 0.0], atol=1e-15)
    up = np.array([0.1, 0.5, 0.0])
    assert _palm_projection(up, np.array([-0.9, 0.9])) is up


# ---- a box cannot roll ----------------------------------------------------------------------------
def _one_fingertip():
    """A two-link finger (distal joint locked straight) whose fingertip presses a 30 mm box on the
    palm 8 mm right of its centre, from above (engineer F's case)."""
    rho, w, a = 0.005, 0.03, 0.008
    th = np.radians(200)
    tip = np.array([a, w + rho])
    base = tip - 0.08 * np.array([np.cos(th), np.sin(th)])
    d = FingerDesign(
        links=[0.04, 0.04],
        pad_radius=rho,
        joint_limits=np.radians([[150, 250], [-10, 10]]),
        pulley_radii=[0.01, 0.005],
        stiffness=[0.05, 0.05],
        preload=np.radians([150, 0]),
        base=base,
    )
    return Hand((d,), (np.array([np.nan, 0.0]),)), d, w


def test_a_box_pressed_by_one_fingertip_turns_until_its_face_rests_on_the_palm_where_a_circle_never_turns():
    """A sharp box put on the palm on one corner, tilted 12°, its only other contact the fingertip:
    it turns under the fingertip's moment about its centre and comes to rest with its bottom face
    flat on the palm.  There the balance is solved independently of the solver: the fingertip's
    push from the finger's own joint balance (``τ₁ = r₁T − k₁(q₁ − p₁)`` over the lever to the base),
    vertical on the flat top face; the palm's two corner reactions from the vertical force and
    the moment about the centre, both ≥ 0.  A circle in the same place feels no moment and settles
    as it does today, bit for bit."""
    hand, d, w = _one_fingertip()
    T = 10.0
    obj = box([w, w], 0.0, [0.0, 0.0], np.radians(12))
    start = [0.0, palm_support(obj, [obj.angle])[0][0]]
    z, outcome = settle_pose(hand, obj, T, start)
    assert outcome == "rest"
    assert abs(z[2]) <= 1e-12 and abs(z[1] - w / 2) <= 1e-12  # the face flat on the palm
    f = PoseVelocity(hand, obj, T)(z[None])[0]
    g = settled_grasp(hand, obj.placed(start, obj.angle), T, start)
    assert g.held and g.outcome == "rest" and g.angle == z[2]
    q = g.postures[0]
    joints = np.asarray(build_kinematics(d.n)["joint_positions"](q, design_vector(d))).T
    tip = joints[-1]
    assert abs(tip[1] - (w + d.pad_radius)) <= 1e-9  # the fingertip's cap on the top face
    tau = d.pulley_radii[0] * T - d.stiffness[0] * (q[0] - d.preload[0])
    N = tau / (d.base[0] - tip[0])  # the push, vertical: its moment about the base is τ₁
    np.testing.assert_allclose(f, [0.0, -N, -(tip[0] - z[0]) * N], rtol=1e-8, atol=1e-10)
    corners = obj.placed(z[:2], z[2]).world_vertices()
    bottom = corners[np.argsort(corners[:, 1])[:2]]
    assert np.all(np.abs(bottom[:, 1]) <= 1e-12)
    P = np.linalg.solve([[1.0, 1.0], bottom[:, 0] - z[0]], [N, -f[2]])  # Σ palm = −f_y, their moment = −m
    assert np.all(P > 0.05 * N)  # both corners carry the box: it rests, it does not tip
    assert abs(f[2]) > 1e-3  # the fingertip's moment is real: the palm's couple balances it
    # the circle: the same push, no moment, the settle of today
    ring = circle(w / 2, [0.0, w / 2])
    hf = hand_forces(hand, [[0.0, w / 2]], ring, T)
    assert hf.ok[0] and (hf.moment is None or hf.moment[0] == 0.0)
    a = settled_grasp(hand, ring, T, [0.0, w / 2])
    b = settled_grasp(hand, w / 2, T, [0.0, w / 2])
    assert a.angle == 0.0 and np.array_equal(a.position, b.position) and a.outcome == b.outcome
    assert all(np.array_equal(x, y) for x, y in zip(a.postures, b.postures))


def test_a_face_comes_flat_instead_of_rocking_across_it():
    """A step that would turn a face past flat on the palm, or carry a corner into it, stops where
    it touches: with a constant push that turns the box (moment) and presses it down, it lifts its
    corner, lands on the other, and ends on its face exactly, never inside the palm."""
    b = box([0.04, 0.02], 0.0)

    def push(z):
        return np.tile([0.0, -1.0, -0.01], (len(z), 1))

    tr = integrate_pose(push, [[0.0, 0.0, np.radians(7)]], b, (-1, 1, 1), 1e-3)
    assert tr.outcome[0] == "rest" and abs(tr.end_angle[0]) <= 1e-15 and abs(tr.end[0, 1] - 0.01) <= 1e-15
    turns = np.diff(tr.path_angles[0])
    assert np.count_nonzero(np.diff(np.sign(turns[turns != 0]))) <= 1  # it settles, it does not rock
    heights = palm_support(b, tr.path_angles[0])[0]
    assert np.all(tr.paths[0][:, 1] >= heights - 1e-15)  # never into the palm


# ---- acquisition, settle --------------------------------------------------------------------------
@pytest.fixture(scope="module")
def box_field():
    d = sri_design()
    hand = Hand((d, d.mirrored()), (np.full(3, np.nan), np.full(3, np.nan)))
    b = box([0.05, 0.03], 0.002, [0.0, 0.0], np.radians(25))
    ff = force_field(hand, np.linspace(-0.05, 0.05, 6), np.linspace(0.0, 0.12, 6), b, 25.0, progress=False)
    return hand, b, ff


def test_acquisition_with_the_orientation_free_turns_the_box_and_differs_from_held(box_field):
    """The same field and goal: held keeps the angle (and says so), free turns the box (and says
    so), every end on or above the palm at its own angle, and where they end differs."""
    hand, b, ff = box_field
    held = acquisition_region(hand, ff, 0.005, 0.001, np.zeros(2))
    free = acquisition_region(hand, ff, 0.005, 0.001, np.zeros(2), orientation="free")
    assert held.orientation_held and not held.orientation_free and held.trajectories.end_angle is None
    assert free.orientation_free and not free.orientation_held
    tr = free.trajectories
    turn = np.degrees(np.abs(tr.end_angle - b.angle))
    assert turn.max() > 5.0
    assert np.all(tr.end[:, 1] >= palm_support(b, tr.end_angle)[0] - 1e-12)
    assert not np.allclose(tr.end, held.trajectories.end, atol=1e-4)
    for i, p in enumerate(tr.paths):  # the angle is kept along every path
        assert len(tr.path_angles[i]) == len(p)
    with pytest.raises(ValueError, match="orientation"):
        acquisition_region(hand, ff, 0.005, 0.001, np.zeros(2), orientation="spinning")


def test_a_circle_ignores_the_orientation():
    """On a circle ``orientation='free'`` is today's acquisition, bit for bit."""
    d = sri_design()
    hand = Hand((d, d.mirrored()), (np.full(3, np.nan), np.full(3, np.nan)))
    ff = force_field(hand, np.linspace(-0.05, 0.05, 6), np.linspace(0.0, 0.12, 6), 0.03, 25.0, progress=False)
    a = acquisition_region(hand, ff, 0.005, 0.001, np.zeros(2))
    b = acquisition_region(hand, ff, 0.005, 0.001, np.zeros(2), orientation="free")
    assert a.area == b.area and np.array_equal(a.trajectories.end, b.trajectories.end)
    assert b.trajectories.end_angle is None and not b.orientation_held and not b.orientation_free


def test_the_settled_box_grasp_is_a_proved_equilibrium_and_agrees_with_the_minimising_movements():
    """The 44 mm problem's hand settles a 40 mm box put on the palm: a converged (proved) equilibrium
    of every finger at the settled pose, the object's wrench balanced exactly (polished by Newton
    where eq. 33 came to rest) by the palm's reactions at the corners resting on it, each ≥ 0, nothing
    left to slide along the palm; where engineer F's minimising movements of the frictional model
    (:func:`settle_shape`) settle it, to 1e-9.  A box put turned 20° above it rolls back towards its
    face (held, proved finger equilibria) and rests on its corner at 3°, where the hand's solve
    fails a little further on: eq. 33's rest there is not a balance (Newton finds the corner
    balance beside it unstable), which the settle reports by leaving the pose unpolished."""
    hp = load_hand_problem(P44)
    flat = box([0.04, 0.04], 0.0, [0.0, 0.02])
    turned = box([0.04, 0.04], 0.0, [0.0, 0.03], np.radians(20))
    for obj in (flat, turned):
        g = settled_grasp_of(hp.hand, obj, hp.tendon, obj.center)
        assert g.held and g.outcome == "rest"
        if obj is turned:  # it rolls back towards its face, then rests where a finger's solve fails
            # beyond (eq. 33's rest, not a polished balance)
            assert 0.0 < g.angle < obj.angle
            continue
        pose = np.r_[g.position, g.angle][None]
        hf = hand_forces(hp.hand, g.position[None], ObjectPoses(obj, pose), hp.tendon)
        assert hf.ok[0] and all(b.converged[0] for b in hf.batches)
        for b, q in zip(hf.batches, g.postures):
            np.testing.assert_array_equal(b.q[0], q)
        corners = obj.placed(g.position, g.angle).world_vertices()
        on = np.flatnonzero(corners[:, 1] <= 1e-9)
        f, m = hf.force[0], hf.moment[0]
        assert abs(f[0]) <= 1e-7  # the palm takes no sideways force
        if on.size:  # the palm's reactions at the corners on it balance the rest, pushing
            M = np.array([np.ones(on.size), corners[on, 0] - g.position[0]])
            P = np.linalg.lstsq(M, [-f[1], -m], rcond=None)[0]
            assert np.all(P >= -1e-9) and np.abs(M @ P + [f[1], m]).max() <= 1e-7
        else:
            assert np.abs(f).max() <= 1e-7 and abs(m) <= 1e-8
    ref = settle_shape(hp.hand, flat, hp.tendon)
    g = settled_grasp_of(hp.hand, flat, hp.tendon, flat.center)
    np.testing.assert_allclose(g.position, ref.position, atol=1e-9)
    assert abs(g.angle - ref.angle) <= 1e-9
    for a, b in zip(g.postures, ref.postures):
        np.testing.assert_allclose(a, b, atol=1e-9)


# ---- the command and the problem file -------------------------------------------------------------
def _box_hand_text(orientation="free", n=6):
    text = (ROOT / "problems" / "aukes2014_spacing_33.yaml").read_text()
    text = text.replace(
        "object:\n  radius_mm: 45\n",
        "object:\n  shape: box\n  size_mm: [50, 40]\n  corner_radius_mm: 2\n  angle_deg: 15\n",
    )
    text = text.replace("x_mm: [-60, 60, 41]", f"x_mm: [-60, 60, {n}]").replace(
        "y_mm: [0, 150, 41]", f"y_mm: [0, 150, {n}]"
    )
    text = text.replace("acquisition:\n", f"acquisition:\n  orientation: {orientation}\n")
    assert "shape: box" in text and f"orientation: {orientation}" in text
    return text


def test_acquisition_orientation_in_the_problem_file():
    assert hand_problem_from_text(_box_hand_text("free")).orientation == "free"
    assert hand_problem_from_text(_box_hand_text("held")).orientation == "held"
    with pytest.raises(ConfigError, match=r"acquisition\.orientation"):
        hand_problem_from_text(_box_hand_text("spinning"))


def test_field_command_on_a_box_with_the_orientation_free(tmp_path, capsys):
    """``finger-opt field`` with ``acquisition.orientation: free``: the text and the summary say the
    orientation was free and how far the box turned, ``acquisition.csv`` gives each path's end
    angle and turn, the acquisition plot is drawn."""
    path = tmp_path / "box_free.yaml"
    path.write_text(_box_hand_text("free"))
    out = tmp_path / "out"
    assert main(["field", str(path), "--out", str(out)]) == 0
    text = capsys.readouterr().out
    assert "orientation free" in text and "turned by up to" in text
    summary = json.loads((out / "summary.json").read_text())
    assert summary["orientation"] == "free" and not summary["orientation_held"]
    import csv

    rows = list(csv.DictReader((out / "acquisition.csv").open()))
    assert rows and {"end_angle_deg", "turn_deg", "outcome", "acquired"} <= set(rows[0])
    turns = [abs(float(r["turn_deg"])) for r in rows]
    assert math.isclose(max(turns), summary["max_turn_deg"], rel_tol=1e-9) and max(turns) > 1.0
    for r in rows:
        assert math.isclose(float(r["end_angle_deg"]) - 15.0, float(r["turn_deg"]), abs_tol=1e-9)
    assert (out / "acquisition.png").stat().st_size > 0


def test_a_push_away_from_the_palm_lifts_the_object_off_it():
    """On the palm a push out of it is not the palm's to take: the object leaves it a step at a time."""
    b = box([0.04, 0.02], 0.0)

    def up(z):
        return np.tile([0.0, 1.0, 0.0], (len(z), 1))

    tr = integrate_pose(up, [[0.0, 0.01, 0.0]], b, (-1, 1, 0.0105), 1e-4, max_steps=20)
    np.testing.assert_allclose(np.diff(tr.paths[0][:, 1]), 1e-4, rtol=1e-9)
    assert tr.outcome[0] == "left"


# ---- the frictionless pullout of a free box -------------------------------------------------------
@pytest.mark.slow
def test_frictionless_pullout_of_a_free_box_starts_balanced_and_turns_when_pulled_aside():
    """The 44 mm problem's hand on a flat 40 mm box: the pulls start from the settled box, whose
    wrench ``(f, m)`` the palm's reactions at its two bottom corners balance exactly and pushing
    (recomputed here from the exact hand force and moment); pulled straight out the symmetric box
    never turns, pulled at 30° it turns; both branches end at a positive load."""
    from finger_opt.analyses.pullout import pullout
    from finger_opt.analyses.pullout_free import PoseForces

    hp = load_hand_problem(P44)
    flat = box([0.04, 0.04], 0.0, [0.0, 0.02])
    r = pullout(hp.hand, flat, hp.tendon, flat.center, np.radians([0.0, 30.0]), max_force=5.0, tolerance=0.05)
    assert r.outcome == ["ended", "ended"] and np.all(r.force > 0.2)
    assert len(r.start) == 3 and r.start[2] == 0.0
    assert np.all(np.abs(r.paths[0][:, 3]) <= 1e-9)  # straight out: no turn
    assert np.abs(r.paths[1][1:, 3]).max() > np.radians(0.5)  # aside: it turns
    W, touch = PoseForces(hp.hand, flat, hp.tendon, None)(r.start[None])
    f, m = W[0, :2], W[0, 2]
    corners = flat.placed(r.start[:2], r.start[2]).world_vertices()
    on = np.flatnonzero(corners[:, 1] <= 1e-9)
    assert touch[0] and on.size == 2 and abs(f[0]) <= 1e-9
    lam = np.linalg.solve([np.ones(2), corners[on, 0] - r.start[0]], [-f[1], -m])
    assert np.all(lam > 0)


@pytest.mark.slow
def test_cli_frictionless_pullout_on_a_box(tmp_path, capsys):
    """``finger-opt pullout --frictionless`` on a box: the table with the box's turn, pullout.csv's
    ``turn_deg``, pullout.json's settled angle, the polar plot."""
    text = (
        P44.read_text()
        .replace(
            "object:\n  radius_mm: 22\n  center_mm: [0, 22]\n",
            "object:\n  shape: box\n  size_mm: [40, 40]\n  center_mm: [0, 20]\n",
        )
        .replace("lock_joints: [2]", "lock_joints: []")
    )
    assert "shape: box" in text
    prob = tmp_path / "box.yaml"
    prob.write_text(text)
    out = tmp_path / "out"
    assert main(["pullout", str(prob), "--frictionless", "--angles-deg", "30", "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    assert "free to turn" in printed and "turn free [deg]" in printed
    data = json.loads((out / "pullout.json").read_text())
    assert data["start_angle_deg"] == 0.0 and data["runs"][0]["pullout_N"][0] > 0
    assert abs(data["runs"][0]["turn_deg"][0]) > 0.5
    import pandas as pd

    table = pd.read_csv(out / "pullout.csv")
    assert "turn_deg" in table and (out / "pullout.png").stat().st_size > 0
