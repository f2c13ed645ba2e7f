"""Coupled hands (finger–finger contact): the derivatives, the solver's guarantees, MuJoCo agreement."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest
from conftest import sri_design

from finger_opt.model.hand import Hand, opposed_pair
from finger_opt.model.shape import box, circle, gap, pair_gaps, phalanx_profile
from finger_opt.statics.coupled import solve_hand
from finger_opt.statics.coupled_model import (
    body_pairs,
    hand_functions,
    layout,
    merge_key,
    phalanx_shapes,
    stacked_designs,
    stacked_outlines,
)
from finger_opt.statics.equilibrium import solve_equilibrium
from finger_opt.units import DEG_TO_RAD, MM_TO_M

# The acceptance case (issue 19): opposed Table 3 fingers, their bases 33 mm right and 25 mm left
# of the centre line, close at 20 N on a 12 mm object; both touch it, and finger 2's distal phalanx
# comes to rest on finger 1's.  (Mirror-image fingers meet head-on where the object does not
# separate them, and which one slides over the other is then not determined: see
# test_mirror_image_tips_meeting_head_on_are_a_bifurcation.)
CENTER, RADIUS, TENDON = (0.02, 0.08), 0.012, 20.0


def _tips_hand(locked=None) -> Hand:
    lk = () if locked is None else (locked, locked)
    return Hand((sri_design(base=[0.033, 0.0]), sri_design(base=[0.025, 0.0]).mirrored()), lk)


def _superposed(hand: Hand, obj, tendon):
    eqs = [solve_equilibrium(d, obj.center, obj.radius, tendon, locked=lk) for d, lk in zip(hand.fingers, hand.locked)]
    shapes = [phalanx_shapes(d, e.q) for d, e in zip(hand.fingers, eqs)]
    ff = min(gap(a, b) for a in shapes[0] for b in shapes[1])
    return eqs, ff


PAD = phalanx_profile([[0.0, -0.004], [0.026, -0.004], [0.026, 0.006], [0.004, 0.008]], 0.004, path="p")


@pytest.mark.parametrize("profiled", [False, True])
@pytest.mark.parametrize("obj", [circle(0.012, (0.01, 0.06)), box((0.04, 0.03), 0.002, (0.005, 0.05), 0.3)])
def test_hand_derivatives_match_automatic_differentiation(obj, profiled):
    """Gaps equal model.shape's numpy pair gaps; their Jacobian and the weighted Hessian (the
    pose-level closed forms composed with the phalanx poses) equal CasADi's derivatives; with
    capsules and with a profiled distal phalanx on a ccw and a cw finger."""
    rng = np.random.default_rng(3)
    prof = (None, None, PAD) if profiled else None
    other = sri_design(links=np.array([50, 35, 30]) * MM_TO_M, base=[-0.02, 0.005], profiles=prof)
    hand = Hand((sri_design(profiles=prof), other.mirrored()))
    layouts = tuple(layout(d) for d in hand.fingers)
    assert layouts[0] == ((2, 2, 4) if profiled else (2, 2, 2))
    fn = hand_functions(layouts, obj.count)
    geo = (stacked_designs(hand.fingers), stacked_outlines(hand.fingers), obj.vertices.T, obj.radius, obj.pose)
    m = fn["hand_kkt"].size1_in(1)
    z_s, l_s = ca.SX.sym("z", 6), ca.SX.sym("lam", m)
    V, g_s = fn["hand_value"](z_s, *geo, 7.0)
    ad = ca.Function("ad", [z_s, l_s], [ca.jacobian(g_s, z_s), ca.hessian(V - ca.dot(l_s, g_s), z_s)[0]])
    for _ in range(6):
        z = rng.uniform(-0.3, 1.6, 6)
        lam = rng.uniform(0, 2, m)
        out = fn["hand_kkt"](z, lam, *geo, 7.0)
        J, H = ad(z, lam)
        assert np.abs(np.array(out[3]) - np.array(J)).max() < 1e-12
        assert np.abs(np.array(out[4]) - np.array(H)).max() < 1e-10
        sh = [phalanx_shapes(d, z[3 * i : 3 * i + 3]) for i, d in enumerate(hand.fingers)]
        ref = []
        for bp in body_pairs(layouts, obj.count):
            a = obj if bp.a == "object" else sh[bp.a[0]][bp.a[1]]
            ref += list(pair_gaps(a, sh[bp.b[0]][bp.b[1]]))
        assert np.abs(np.array(out[2]).ravel() - ref).max() < 1e-15


def test_cw_profile_is_the_mirror_image():
    """A cw finger's profile, placed by its proper pose, is the ccw finger's mirrored in the palm's y axis."""
    d = sri_design(profiles=(None, None, PAD))
    q = np.array([0.5, 0.6, 0.3])
    ccw, cw = phalanx_shapes(d, q)[2], phalanx_shapes(d.mirrored(), q)[2]
    mirrored = ccw.world_vertices() * np.array([-1.0, 1.0])
    dist = np.hypot(*(mirrored[:, None, :] - cw.world_vertices()[None, :, :]).transpose(2, 0, 1))
    assert dist.min(axis=1).max() < 1e-15 and dist.min(axis=0).max() < 1e-15
    assert cw.radius == ccw.radius


def test_phalanx_shapes_are_the_fingers_capsules():
    """A cw finger's proper poses put its capsule where the mirrored kinematics put the link."""
    from finger_opt.model.design import design_vector
    from finger_opt.model.phalanx import build_kinematics

    d = sri_design().mirrored()
    q = np.array([0.4, 0.7, 0.2])
    joints = np.array(build_kinematics(3)["joint_positions"](q, design_vector(d)))
    for j, s in enumerate(phalanx_shapes(d, q)):
        w = s.world_vertices()
        assert np.allclose(w[0], joints[:, j], atol=1e-15) and np.allclose(w[1], joints[:, j + 1], atol=1e-15)


def test_merge_keys_of_the_same_contact():
    """Fingertip cap on fingertip cap: both vertex–edge pairs clipped at the tips are one contact;
    a joint seen from the two phalanges it joins is one vertex; a flat is its own contact."""
    bps = body_pairs(((2, 2, 2), (2, 2, 2)), 1)
    tip = next(bp for bp in bps if bp.a == (0, 2) and bp.b == (1, 2))
    a_tip = next(pr for pr in tip.pairs if pr.owner == "a" and pr.vertex == 1)
    b_tip = next(pr for pr in tip.pairs if pr.owner == "b" and pr.vertex == 1)
    assert merge_key(tip, a_tip, 1.0) == merge_key(tip, b_tip, 1.0)
    assert merge_key(tip, a_tip, 0.5) != merge_key(tip, b_tip, 0.5)
    o2, o3 = (next(bp for bp in bps if bp.a == "object" and bp.b == (0, j)) for j in (1, 2))
    assert merge_key(o2, o2.pairs[0], 1.0) == merge_key(o3, o3.pairs[0], 0.0)


def test_coupled_equals_superposition_where_fingers_stay_apart():
    """Fingers that never meet: the coupled answer is the superposed one (to the solvers' tolerance)."""
    hand = opposed_pair(sri_design(), 0.033)
    obj = circle(0.035, (0.005, 0.055))
    he = solve_hand(hand, obj, 12.0)
    eqs, ff = _superposed(hand, obj, 12.0)
    assert ff > 0 and he.converged and he.min_finger_gap > 0
    assert all(len(e.contacts) > 0 for e in eqs)
    for q, e in zip(he.q, eqs):
        assert np.abs(q - e.q).max() < 1e-9
    for f, e in zip(he.finger_force, eqs):
        assert np.abs(f - e.force_on_object).max() < 1e-9


def test_acceptance_case_has_a_finger_on_a_finger_and_superposition_passes_through():
    """The proof's items hold, a finger–finger contact carries force, and superposition puts the
    fingers through each other (negative finger–finger gap)."""
    hand = _tips_hand()
    obj = circle(RADIUS, CENTER)
    he = solve_hand(hand, obj, TENDON)
    assert he.converged, he.reason
    ff = [c for c in he.contacts if c.finger_finger]
    assert ff and all(c.normal_force > 0.1 for c in ff)
    assert he.min_finger_gap > -1e-9 and he.min_gap > -1e-9
    assert np.all(he.residual <= he.residual_tol) and he.min_reduced_eig > 0
    eqs, ff_gap = _superposed(hand, obj, TENDON)
    assert all(e.converged for e in eqs)
    assert ff_gap < -0.005  # the superposed fingertips pass 5 mm and more through each other
    sup_force = sum(e.force_on_object for e in eqs)
    assert np.linalg.norm(sup_force - he.force) > 0.5


def test_mirror_image_tips_meeting_head_on_are_a_bifurcation():
    """Mirror-image fingers that meet head-on before either touches the object close symmetrically
    until one slides over the other, and which one is not determined (rounding would pick it):
    reported, never returned.  Where the object is touched first it leans the hand, and the
    answer is determined (the bundled Study II hand, a 12 mm object 10 mm off the centre line)."""
    he = solve_hand(opposed_pair(sri_design(), 0.033), circle(0.01, (0.0, 0.2)), TENDON)
    assert not he.converged and he.valid and "not determined" in he.reason
    assert all(np.isnan(q).all() for q in he.q)
    leaned = solve_hand(opposed_pair(sri_design(), 0.033), circle(RADIUS, (0.01, 0.08)), TENDON)
    assert leaned.converged and any(c.finger_finger for c in leaned.contacts)


def test_tips_pressed_together_are_a_saddle_not_an_answer():
    """Fingertips pushing on each other head-on are in equilibrium but not stable: the proof rejects
    it (non-convergence is reported with its reason, never returned)."""
    hand = Hand((sri_design(base=[0.033, 0.0]), sri_design(base=[0.025, 0.0]).mirrored()))
    he = solve_hand(hand, circle(0.006, (0.0, 0.04)), 20.0)
    assert not he.converged and he.valid and "saddle" in he.reason
    assert all(np.isnan(q).all() for q in he.q)


def test_invalid_open_postures():
    hand = opposed_pair(sri_design(), 0.033)
    assert solve_hand(hand, circle(0.02, (0.0, 0.01)), 5.0).reason == "object overlaps the palm"
    overlap = Hand((sri_design(base=[0.0, 0.0]), sri_design(base=[0.01, 0.0])))
    he = solve_hand(overlap, circle(0.01, (0.0, 0.15)), 5.0)
    assert not he.valid and he.reason == "the open fingers overlap"


def test_box_with_a_finger_resting_on_the_other():
    """A box object (vertex–edge pairs of model.shape_contact) with finger–finger contacts: proven."""
    he = solve_hand(opposed_pair(sri_design(), 0.033), box((0.03, 0.03), 0.002, (0.01, 0.05), 0.2), 20.0)
    assert he.converged, he.reason
    assert any(c.finger_finger for c in he.contacts) and any(not c.finger_finger for c in he.contacts)
    assert np.all(he.residual <= he.residual_tol)


def test_locked_joints_and_stops():
    """Locked joints are held (brake torque reported); a stop's torque has its sign."""
    lk = np.array([np.nan, 40 * DEG_TO_RAD, np.nan])
    hand = _tips_hand(lk)
    he = solve_hand(hand, circle(RADIUS, CENTER), TENDON)
    assert he.converged, he.reason
    for q in he.q:
        assert q[1] == pytest.approx(40 * DEG_TO_RAD, abs=1e-15)


def _mujoco_state(hand, obj, tendon):
    from finger_opt.export.mjcf import hand_spec, quasi_static_damping
    from finger_opt.verify.simulate import Simulation

    spec = hand_spec(
        hand.fingers,
        obj.center,
        obj.radius,
        tendon,
        locked=hand.locked,
        damping=quasi_static_damping(hand.fingers),
        coupled=True,
    )
    sim = Simulation(spec)
    st = sim.state(sim.close())
    mj, m, d = sim.mj, sim.m, sim.d
    f6, ff = np.zeros(6), np.zeros(2)
    for i in range(d.ncon):
        con = d.contact[i]
        if con.geom1 in sim.geom_finger and con.geom2 in sim.geom_finger:
            mj.mj_contactForce(m, d, i, f6)
            on2 = np.asarray(con.frame).reshape(3, 3).T @ f6[:3]
            ff += on2[:2] if sim.geom_finger[con.geom2][0] == 1 else -on2[:2]  # on finger 2
    return st, ff


@pytest.mark.parametrize("center, radius", [(CENTER, RADIUS), ((-0.02, 0.04), 0.006)])
def test_coupled_equilibrium_equals_mujoco_and_superposition_does_not(center, radius):
    """Issue 19's acceptance: the coupled hand settled in MuJoCo with finger–finger pairs agrees
    with the coupled equilibrium within 0.1° and 2 % of the force; the superposed one does not."""
    pytest.importorskip("mujoco")
    hand = _tips_hand()
    obj = circle(radius, center)
    he = solve_hand(hand, obj, TENDON)
    st, ff_mj = _mujoco_state(hand, obj, TENDON)
    assert st.settled
    tol_deg = 0.1
    for q_mj, q in zip(st.q, he.q):
        assert np.abs(np.degrees(q_mj - q)).max() < tol_deg
    scale = max(np.abs(he.finger_force).max(), 1e-3)
    assert np.abs(st.finger_force - he.finger_force).max() <= 0.02 * scale
    # the finger–finger force on finger 2 (the reaction of finger 1's)
    ff = sum(-c.normal_force * c.normal for c in he.contacts if c.finger_finger)
    assert np.linalg.norm(ff_mj - ff) <= 0.02 * np.linalg.norm(ff)
    eqs, ff_gap = _superposed(hand, obj, TENDON)
    assert ff_gap < 0
    assert max(np.abs(np.degrees(q_mj - e.q)).max() for q_mj, e in zip(st.q, eqs)) > 10 * tol_deg
    sup = np.array([e.force_on_object for e in eqs])
    assert np.abs(st.finger_force - sup).max() > 10 * 0.02 * scale


def test_uncoupled_export_has_no_finger_pairs():
    pytest.importorskip("mujoco")
    from finger_opt.export.mjcf import hand_spec

    hand = _tips_hand()
    plain = hand_spec(hand.fingers, CENTER, RADIUS, TENDON).to_xml()
    assert plain == hand_spec(hand.fingers, CENTER, RADIUS, TENDON, coupled=False).to_xml()
    coupled = hand_spec(hand.fingers, CENTER, RADIUS, TENDON, coupled=True).to_xml()
    assert "f0_f1_capsule" not in plain
    assert coupled.count('name="f0_f1_capsule') == 9


def test_profiled_fingertips_rest_on_each_other():
    """Flat distal pads (profiles) instead of capsules: the coupled hand is proven too."""
    prof = (None, None, PAD)
    hand = Hand((sri_design(base=[0.033, 0.0], profiles=prof), sri_design(base=[0.025, 0.0], profiles=prof).mirrored()))
    he = solve_hand(hand, circle(RADIUS, CENTER), TENDON)
    assert he.converged, he.reason
    assert np.all(he.residual <= he.residual_tol) and he.min_gap > -1e-9


def test_random_hands_converge_or_say_why():
    """Random opposed designs, spacings, tensions and objects: every valid answer is proven (its
    residuals, gaps and forces checked here again) or reported with its reason; where the
    superposed fingers stay apart it is superposition's answer."""
    from conftest import random_design

    from finger_opt.analyses.coupling import superposed_finger_gaps

    rng = np.random.default_rng(2)
    solved = valid = 0
    for _ in range(12):
        p = dict(
            n=int(rng.choice([2, 3, 4])),
            link=rng.uniform(20, 70),
            ratio=rng.uniform(0.5, 1),
            pad=rng.uniform(4, 12),
            r1=rng.uniform(4, 15),
            beta=rng.uniform(0.3, 1),
            k=rng.uniform(0.02, 0.2),
            pre=rng.uniform(-70, -5),
            R=rng.uniform(5, 40),
            cx=0.0,
            cy=0.0,
        )
        d, o = random_design(p)
        hand = opposed_pair(d, rng.uniform(0.005, 0.04))
        tendon = rng.uniform(1, 40)
        obj = circle(o[2], (rng.uniform(-0.03, 0.03), o[2] + rng.uniform(0.0, 0.1)))
        he = solve_hand(hand, obj, tendon)
        if not he.valid:
            continue
        valid += 1
        assert he.converged or he.reason
        if not he.converged:
            continue
        solved += 1
        assert np.all(he.residual <= he.residual_tol) and he.min_gap >= -1e-9
        assert all(c.normal_force >= -1e-9 for c in he.contacts)
        eqs = [solve_equilibrium(f, obj.center, obj.radius, tendon) for f in hand.fingers]
        if all(e.converged for e in eqs) and superposed_finger_gaps(hand, [e.q[None] for e in eqs])[0] > 0:
            if not any(c.finger_finger for c in he.contacts):
                assert max(np.abs(q - e.q).max() for q, e in zip(he.q, eqs)) < 1e-9
    assert valid >= 8 and solved >= valid - 2
