"""Frictional pullout on shaped objects: candidate pairs as contacts, arc-length slip, the moment.

The shaped model (:mod:`finger_opt.analyses.friction_shaped`) is checked against the circle's
model on a circle, and on boxes against balances recomputed here in numpy from the posture alone
(Kane's Jacobian for the fingers, the box's corners and faces for the object).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from finger_opt.analyses.friction import frictional_pullout, settled_grasp_of
from finger_opt.analyses.friction_path import FrictionalPull
from finger_opt.analyses.friction_shaped import shaped_friction_system
from finger_opt.analyses.friction_step import FrictionOptions
from finger_opt.analyses.settle import SettledGrasp, settled_grasp
from finger_opt.cli import main
from finger_opt.config.hand import load_hand_problem
from finger_opt.model.design import FingerDesign, design_vector
from finger_opt.model.friction import FrictionModel
from finger_opt.model.hand import Hand
from finger_opt.model.phalanx import build_kinematics
from finger_opt.model.shape import box, capsule, phalanx_profile
from finger_opt.statics.residual import joint_load_function
from finger_opt.units import DEG_TO_RAD

ROOT = Path(__file__).resolve().parents[1]
P44 = ROOT / "problems" / "aukes2014_pullout_44mm.yaml"
BOX = box([0.04, 0.04], 0.0, [0.0, 0.02])  # a sharp 40 mm box on the palm between the fingers


@pytest.fixture(scope="module")
def hp():
    return load_hand_problem(P44)


@pytest.fixture(scope="module")
def grasp(hp):
    """The box settled in the 44 mm problem's hand, by the shaped model at zero load."""
    g = settled_grasp_of(hp.hand, BOX, hp.tendon, BOX.center)
    assert g.held and g.outcome == "rest"
    return g


def _pull(hp, grasp, mu, rotation="free", angles=(30.0,)):
    fm = FrictionModel.uniform(hp.hand, mu, rotation=rotation)
    return frictional_pullout(
        hp.hand, BOX, hp.tendon, BOX.center, np.radians(angles), friction=fm, settled=grasp, progress=False
    )


@pytest.fixture(scope="module")
def free30(hp, grasp):
    return _pull(hp, grasp, 0.5)


# ---- circles: today's answers -------------------------------------------------------------------
def test_circle_pullout_pinned(hp):
    """The bundled 44 mm problem's frictional pullout as it was before shapes (μ = 0.5, free)."""
    r = frictional_pullout(
        hp.hand, hp.object_radius, hp.tendon, hp.object_center, np.radians([30.0, 0.0]), friction=0.5, progress=False
    )
    np.testing.assert_allclose(r.force, [1.45, 1.8], rtol=0, atol=1e-12)
    assert [len(p.steps) for p in r.paths] == [18, 22]
    z30 = [1.29803503, 0.70872324, 0.13520163, 1.67925095, 0.68988344, 0.13520163, 0.01434892, 0.05211164, -1.19518141]
    np.testing.assert_allclose(r.paths[0].steps[-1].z, z30, atol=5e-9)
    assert r.contact_phalanx.tolist() == [0, 1, 2, 3, 4, 5, -1]


def test_pair_model_on_a_circle_is_the_circle_model(hp):
    """The candidate-pair model (one pair per phalanx, slip from arc lengths, the moment from the
    pairs' φ-dependence) pulls a circle along the circle model's path."""
    g = settled_grasp(hp.hand, hp.object_radius, hp.tendon, hp.object_center)
    fm = FrictionModel.uniform(hp.hand, 0.5)
    paths = []
    for pairs in (False, True):
        s = FrictionalPull(hp.hand, hp.object_radius, hp.tendon, fm, FrictionOptions(), pairs=pairs)
        locked, lockval = np.zeros(s.Nz, bool), np.zeros(s.Nz)
        st0 = s.start(g.position, g.postures, locked, lockval)
        paths.append(s.pull(st0, 30 * DEG_TO_RAD, locked, lockval, 100.0, 0.1, 0.01))
        assert (s.shape is not None) == pairs
    a, b = paths
    assert a.pullout == b.pullout and len(a.steps) == len(b.steps)
    for sa, sb in zip(a.steps, b.steps):
        np.testing.assert_allclose(sb.z[:-1], sa.z[:-1], atol=1e-8)
        assert abs(sb.z[-1] - sa.z[-1]) <= 1e-6  # a circle's turn is set by round-off where nothing slips
        # stuck contacts wedge the grasp (forces not unique): the two least-squares solves pick
        # forces within 1e-6 N of each other
        np.testing.assert_allclose(sb.normal, sa.normal, atol=1e-5)
        assert (sb.state == sa.state).all()
        closed = sa.state > 0
        np.testing.assert_allclose(sb.slip[closed], sa.slip[closed], atol=1e-8)


def test_held_rotation_stays_held(hp):
    """``object_rotation: fixed`` holds the object's angle along the whole pull (the first
    predictor step used to release it like a brake: the circle turned 1.6° at 30°)."""
    fm = FrictionModel.uniform(hp.hand, 0.5, rotation="fixed")
    r = frictional_pullout(
        hp.hand, hp.object_radius, hp.tendon, hp.object_center, [30 * DEG_TO_RAD], friction=fm, progress=False
    )
    assert r.force[0] > 1 and np.ptp(r.paths[0].rotations) <= 1e-12


# ---- independent geometry and balances in numpy -------------------------------------------------
def _phalanges(d, q):
    """Per phalanx: inboard joint, a_x, a_y (the finger's own, reflected for cw) [m]."""
    joints = np.asarray(build_kinematics(d.n)["joint_positions"](q, design_vector(d))).T
    th = np.cumsum(q)
    ax = np.c_[d.mirror * np.cos(th), np.sin(th)]
    ay = np.c_[-d.mirror * np.sin(th), np.cos(th)]
    return joints, ax, ay


def _closest(p, a, b):
    e = b - a
    t = np.clip((p - a) @ e / (e @ e), 0, 1)
    return a + t * e, t


def _contacts(hand, z, obj, tol=1e-9):
    """Closed contacts at the posture ``z``, recomputed in numpy: (finger, phalanx, point on the
    finger, unit normal into the object); the palm as finger −1."""
    placed = obj.placed(z[-3:-1], z[-1])
    verts = placed.world_vertices()
    k = len(verts)
    out, off = [], 0
    for f, d in enumerate(hand.fingers):
        q = z[off : off + d.n]
        joints, _, _ = _phalanges(d, q)
        for j in range(d.n):
            a, b = joints[j], joints[j + 1]
            cand = []  # (gap, point on the finger, unit normal from the finger into the object)
            for v in verts:  # an object corner against the link
                s, _ = _closest(v, a, b)
                w = v - s
                cand.append((np.linalg.norm(w), s, w / np.linalg.norm(w)))
            for p in (a, b):  # a link end against each object face
                for i in range(k):
                    s, _ = _closest(p, verts[i], verts[(i + 1) % k])
                    w = s - p
                    cand.append((np.linalg.norm(w), p, w / np.linalg.norm(w)))
            for dist, s, nrm in cand:
                pt = s + d.pad_radius * nrm
                closed = dist - d.pad_radius - placed.radius <= tol
                same = [f == c[0] and np.linalg.norm(pt - c[2]) + np.linalg.norm(nrm - c[3]) < 1e-7 for c in out]
                if closed and not any(same):  # a corner in the crotch of a knuckle touches both pads
                    out.append((f, j, pt, nrm))
        off += d.n
    for v in verts:
        if v[1] - placed.radius <= tol:
            out.append((-1, -1, np.array([v[0], 0.0]), np.array([0.0, 1.0])))
    return out


def _frictionless_balance(hand, tendon, z, bound, obj, u):
    """Normal forces λ ≥ 0, stop torques and the load ``s`` along ``u`` that balance the posture
    ``z`` without friction: eq. 25 per finger from Kane's Jacobian, the object's force and moment.
    Returns ``(s, λ, contacts, residual)``."""
    cs = _contacts(hand, z, obj)
    nq = sum(d.n for d in hand.fingers)
    nb = np.flatnonzero(bound[:nq] != 0)
    A = np.zeros((nq + 3, len(cs) + nb.size + 1))
    rhs = np.zeros(nq + 3)
    c0 = z[-3:-1]
    off = 0
    for f, d in enumerate(hand.fingers):
        q, dv = z[off : off + d.n], design_vector(d)
        joints, ax, ay = _phalanges(d, q)
        fn = joint_load_function(d.n)
        zeros = np.zeros(d.n)
        rhs[off : off + d.n] = np.asarray(fn(q, dv, zeros, zeros, zeros, tendon)[0]).ravel()
        for m, (ff, j, pt, nrm) in enumerate(cs):
            if ff != f:
                continue
            u_, v_, phi = zeros.copy(), zeros.copy(), zeros.copy()
            u_[j], v_[j] = (pt - joints[j]) @ ax[j], (pt - joints[j]) @ ay[j]
            phi[j] = np.arctan2(nrm @ ay[j], nrm @ ax[j])
            A[off : off + d.n, m] = np.asarray(fn(q, dv, u_, v_, phi, tendon)[1])[:, 2 * j]
        off += d.n
    for m, (_, _, pt, nrm) in enumerate(cs):
        A[nq : nq + 2, m] = nrm
        arm = pt - c0
        A[nq + 2, m] = arm[0] * nrm[1] - arm[1] * nrm[0]
    for i, jq in enumerate(nb):
        A[jq, len(cs) + i] = -1.0  # the stop's holding torque −ν
    A[nq : nq + 2, -1] = u
    assert np.linalg.matrix_rank(A) == A.shape[1], "the balance should determine the load"
    x = np.linalg.lstsq(A, rhs, rcond=None)[0]
    return x[-1], x[: len(cs)], cs, float(np.max(np.abs(A @ x - rhs)))


@pytest.mark.parametrize("angle", [0.0, 30.0])
def test_mu0_box_is_the_frictionless_balance(hp, grasp, angle):
    """Without friction the last equilibrium of each pull is balanced, in a computation that shares
    nothing with the solver's, by the load the pull reached: that load is the frictionless limit."""
    r = _pull(hp, grasp, 0.0, angles=(angle,))
    p = r.paths[0]
    assert r.force[0] > 0.3 and "no equilibrium" in p.reason
    u = np.array([np.sin(angle * DEG_TO_RAD), np.cos(angle * DEG_TO_RAD)])
    for st in (p.steps[len(p.steps) // 2], p.steps[-1]):
        assert np.all(st.tangential == 0)
        s, lam, cs, res = _frictionless_balance(r.hand, r.tendon, st.z, st.bound, BOX, u)
        assert res <= 1e-9 and lam.min() >= -1e-9
        assert abs(s - st.load) <= 1e-7, (s, st.load)
        assert abs(lam.sum() - st.normal.sum()) <= 1e-7
    assert abs(p.steps[-1].load - r.force[0]) <= 1e-12


def test_fixed_and_free_box_differ(hp, grasp, free30):
    """Held at its angle the box resists differently than when it may turn."""
    fixed = _pull(hp, grasp, 0.5, rotation="fixed")
    np.testing.assert_allclose(fixed.paths[0].rotations, grasp.angle, rtol=0, atol=1e-12)
    turn = free30.paths[0].rotations - grasp.angle
    assert np.max(np.abs(turn)) > 1e-4
    assert abs(fixed.force[0] - free30.force[0]) > 0.1, (fixed.force, free30.force)


def _cap_on_face_slip(d, j, pr, frames, corners):
    """The slip of a link end's rounded cap on a box face between two postures, or None off the
    face's flat: the turn of the normal on the cap (times the pad radius, clockwise along t) minus
    the contact's travel along the face (counter-clockwise round the box).  ``frames``: the
    phalanges at both postures (:func:`_phalanges`), ``corners`` the box's corners."""
    s0, s1 = pr.edge
    end = j + pr.vertex  # the joint the cap is round
    along, turn = [], []
    for cw, (jt, ax, ay) in zip(corners, frames):
        e = cw[s1] - cw[s0]
        foot = cw[s0] + ((jt[end] - cw[s0]) @ e) / (e @ e) * e
        along.append((foot - cw[s0]) @ e / np.linalg.norm(e))
        nrm = (foot - jt[end]) / np.linalg.norm(foot - jt[end])
        turn.append(np.arctan2(nrm @ ay[j], nrm @ ax[j]))
    if not 0 < along[1] < np.linalg.norm(corners[1][s1] - corners[1][s0]):
        return None
    return -d.mirror * d.pad_radius * (turn[1] - turn[0]) - (along[1] - along[0])


def test_box_stick_and_slip_against_each_steps_slip(hp, free30):
    """Each contact's state agrees with its slip; the slip of a sharp corner on a pad is the
    corner's travel along the pad and on the palm its travel along the palm (a sharp corner has no
    arc: it pivots without sliding on the box), recomputed here from the two postures."""
    r = free30
    mu = np.full(r.contact_phalanx.size, 0.5)
    sys = shaped_friction_system(tuple(d.n for d in r.hand.fingers), BOX.count)
    pairs, cp = sys.pairs, sys.contact_phalanx
    states = set()
    checked = 0
    steps = r.paths[0].steps
    for prev, st in zip(steps, steps[1:]):
        stick, slip, sep = st.state == 1, st.state == 2, st.state == 0
        assert np.all(np.abs(st.slip[stick]) <= 1e-9) and np.all(np.abs(st.slip[slip]) > 1e-9)
        np.testing.assert_allclose(np.abs(st.tangential[slip]), mu[slip] * st.normal[slip], atol=1e-9)
        assert np.all(st.tangential[slip] * st.slip[slip] < 0)
        assert np.all(st.normal[sep] == 0) and np.all(st.tangential[sep] == 0)
        assert np.all(np.abs(st.tangential) <= mu * st.normal + 1e-9)
        states |= set(st.state.tolist())
        if st.load in r.paths[0].snaps:
            continue  # a snap's slip is measured from its last minimising movement, not from prev
        corners = [BOX.placed(x.z[-3:-1], x.z[-1]).world_vertices() for x in (prev, st)]
        for c in np.flatnonzero(st.state > 0):
            if cp[c] < 0:  # the palm under a corner: its travel along +x
                i = c - len(pairs)
                assert abs(st.slip[c] - (corners[1][i, 0] - corners[0][i, 0])) <= 1e-9
                checked += 1
                continue
            pr = pairs[c]
            off, f = 0, 0
            while off + r.hand.fingers[f].n <= cp[c]:
                off += r.hand.fingers[f].n
                f += 1
            d, j = r.hand.fingers[f], cp[c] - off
            frames = [_phalanges(d, x.z[off : off + d.n]) for x in (prev, st)]
            if pr.owner == "a":  # a box corner on the link's pad: its travel along the pad
                travel = [(cw[pr.vertex] - jt[j]) @ ax[j] for cw, (jt, ax, _) in zip(corners, frames)]
                if 0 < travel[1] < d.links[j]:  # t runs distally (ccw) or proximally (cw)
                    assert abs(st.slip[c] - d.mirror * (travel[1] - travel[0])) <= 1e-9
                    checked += 1
                continue
            expected = _cap_on_face_slip(d, j, pr, frames, corners)
            if expected is not None:
                assert abs(st.slip[c] - expected) <= 1e-9, (st.slip[c], expected)
    assert checked > 5
    assert {1, 2} <= states


@pytest.mark.slow
def test_profiles_as_capsules_are_the_capsules(hp, grasp, free30):
    """Phalanx profiles drawn as the capsules themselves (the link segment grown by the pad
    radius, the cw finger's reflected into its proper frame, the joints' shared vertices kept once)
    give the capsules' pull; a flat distal pad, a different outline, is pulled with every step
    passing the independent check."""
    prof = [tuple(capsule(L, d.pad_radius) for L in d.links) for d in hp.hand.fingers]
    hand = Hand(tuple(d.with_(profiles=p) for d, p in zip(hp.hand.fingers, prof)), hp.hand.locked)
    fm = FrictionModel.uniform(hp.hand, 0.5)
    r = frictional_pullout(
        hand, BOX, hp.tendon, BOX.center, [30 * DEG_TO_RAD], friction=fm, settled=grasp, progress=False
    )
    assert r.force[0] == free30.force[0] and len(r.paths[0].steps) == len(free30.paths[0].steps)
    for a, b in zip(r.paths[0].steps, free30.paths[0].steps):
        np.testing.assert_allclose(a.z, b.z, atol=1e-9)
    L, t = hp.hand.fingers[0].links[2], 0.004
    pad = phalanx_profile([[0, -t], [L, -t], [L, t], [0, t]], 0.006, path="finger.profiles[2]")
    hand = Hand(tuple(d.with_(profiles=(None, None, pad)) for d in hp.hand.fingers), hp.hand.locked)
    flat = frictional_pullout(hand, BOX, hp.tendon, BOX.center, [0.0], friction=fm, settled=grasp, progress=False)
    assert flat.force[0] > 0.5 and all(st.residual <= 1e-9 for st in flat.paths[0].steps)
    assert flat.force[0] != free30.force[0]


# ---- a box turns on one fingertip ---------------------------------------------------------------
def test_box_pressed_by_one_fingertip_tips_about_its_corner():
    """A sharp box on the palm (μ = 1) pressed by one fingertip right of its centre (μ = 0) and
    pulled out of the palm: the far palm corner unloads at s = N (1 − 2a/w), then the box turns
    about the near corner, which stays put (a sharp corner pivots without sliding).  The moment
    balance about the box's centre, with the fingertip's force normal to the turned top face and
    the palm's at the corner, solved here for the three forces, gives the solver's forces: a
    circle's forces all pass through its centre, a box's do not, so it turns."""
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
    hand = Hand((d,), (np.array([np.nan, 0.0]),))
    obj = box([w, w], 0.0, [0.0, w / 2])
    start = SettledGrasp(obj.center.copy(), [np.array([th, 0.0])], "rest", True, 0.0)
    fm = FrictionModel((np.zeros(2),), 1.0, "free")
    r = frictional_pullout(
        hand, obj, 10.0, obj.center, [0.0], friction=fm, settled=start, max_force=2.0, increment=0.05, progress=False
    )
    p = r.paths[0]
    tau = d.pulley_radii[0] * 10.0 - d.stiffness[0] * (th - d.preload[0])
    N0 = tau / (base[0] - a)  # the fingertip's push at zero load (vertical, lever to the base)
    np.testing.assert_allclose(p.steps[0].normal.sum() / 2, N0, rtol=1e-9)  # = the palm's
    tipped = [st for st in p.steps if abs(st.z[-1]) > 1e-6]
    assert tipped and min(st.load for st in tipped) >= N0 * (1 - 2 * a / w) - 1e-9
    assert np.degrees(max(abs(st.z[-1]) for st in tipped)) > 3
    palm = np.flatnonzero(r.contact_phalanx < 0)
    sys = shaped_friction_system((2,), 4)
    tipc = int(np.flatnonzero(p.steps[0].state[: len(sys.pairs)])[0])
    assert sys.pairs[tipc].owner == "b" and sys.pairs[tipc].vertex == 1  # the fingertip's cap
    slid = 0
    for prev, st in zip(p.steps, p.steps[1:]):
        if st.load in p.snaps:
            continue
        frames = [_phalanges(d, x.z[:2]) for x in (prev, st)]
        corners = [obj.placed(x.z[-3:-1], x.z[-1]).world_vertices() for x in (prev, st)]
        expected = _cap_on_face_slip(d, 1, sys.pairs[tipc], frames, corners)
        assert abs(st.slip[tipc] - expected) <= 1e-9
        slid += abs(expected) > 1e-5
    assert slid >= 3  # the fingertip slides on the turning face (μ = 0 there)
    for st in tipped:
        cw = obj.placed(st.z[-3:-1], st.z[-1]).world_vertices()
        np.testing.assert_allclose(cw[1], [w / 2, 0.0], atol=1e-9)  # the pivot: bottom right corner
        assert st.normal[palm[0]] == 0 and st.state[palm[1]] == 1  # lifted; stuck
        # the three forces, solved from the turned box alone
        joints, _, _ = _phalanges(d, st.z[:2])
        e = cw[3] - cw[2]
        n_in = np.array([-e[1], e[0]]) / np.linalg.norm(e)  # into the box through its top face
        foot = cw[2] + ((joints[2] - cw[2]) @ e) / (e @ e) * e
        c = st.z[-3:-1]
        cross = lambda u, v: u[0] * v[1] - u[1] * v[0]  # noqa: E731
        A = np.array(
            [[n_in[0], 1.0, 0.0], [n_in[1], 0.0, 1.0], [cross(foot - c, n_in), -(cw[1] - c)[1], (cw[1] - c)[0]]]
        )
        N, Ft, P = np.linalg.solve(A, [0.0, -st.load, 0.0])
        assert abs(N - st.normal[r.contact_phalanx >= 0].sum()) <= 1e-8
        assert abs(P - st.normal[palm[1]]) <= 1e-8 and abs(Ft - st.tangential[palm[1]]) <= 1e-8
        assert abs(cross(foot - c, n_in)) > 1e-4  # the fingertip's force does not pass the centre


# ---- finger-opt pullout on a box ----------------------------------------------------------------
@pytest.mark.slow
def test_cli_pullout_on_a_box(tmp_path, capsys):
    text = (
        P44.read_text()
        .replace(
            "object:\n  radius_mm: 22\n  center_mm: [0, 22]\n",
            "object:\n  shape: box\n  size_mm: [40, 40]\n  center_mm: [0, 20]\n",
        )
        .replace("lock_joints: [2]", "lock_joints: []")
    )
    assert "shape: box" in text and "lock_joints: []" in text
    prob = tmp_path / "box.yaml"
    prob.write_text(text)
    out = tmp_path / "out"
    assert main(["pullout", str(prob), "--angles-deg", "30", "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    assert "4-vertex outline" in printed and "turn from the settled grasp" in printed
    import json

    import pandas as pd

    data = json.loads((out / "pullout.json").read_text())
    assert data["object"]["shape"] == "rounded_polygon" and len(data["object"]["vertices_mm"]) == 4
    assert data["runs"][1]["pullout_N"][0] > data["runs"][0]["pullout_N"][0] > 0
    table = pd.read_csv(out / "pullout.csv")
    assert "rotation_deg" in table
    tr = pd.read_csv(out / "trajectories.csv")
    assert {"rotation_deg", "f1p3_contacts", "palm_contacts"} <= set(tr.columns) and (tr["residual"] <= 1e-9).all()
    assert (tr["palm_contacts"].iloc[0]) == 2  # the box's bottom face on the palm at both corners
    assert (out / "trajectories.png").stat().st_size > 0
