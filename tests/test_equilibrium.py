"""Equilibrium solver: closed forms, the paper's worked example, properties over random designs."""

import math

import numpy as np
import pytest
from conftest import design_strategy, random_design, sri_design
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from finger_opt.model.design import FingerDesign, design_vector
from finger_opt.model.finger import finger_functions
from finger_opt.statics.equilibrium import SolverOptions, solve_equilibria, solve_equilibrium
from finger_opt.units import DEG_TO_RAD, MM_TO_M


def one_phalanx(**over):
    kw = dict(
        links=[0.06],
        pad_radius=0.01,
        joint_limits=[[0, 120 * DEG_TO_RAD]],
        pulley_radii=[0.01],
        stiffness=0.05,
        preload=[-30 * DEG_TO_RAD],
        base=[0.0, 0.0],
    )
    kw.update(over)
    return FingerDesign(**kw)


@pytest.mark.parametrize("flexion", ["ccw", "cw"])
def test_one_phalanx_against_circle_closed_form(flexion):
    """θ* fixed by the object; λ = (r f − k(θ* − p)) / u from the single joint's moment balance."""
    d = one_phalanx(flexion=flexion)
    m = d.mirror
    th, u, R, f = 40 * DEG_TO_RAD, 0.04, 0.015, 10.0
    c = u * np.array([m * math.cos(th), math.sin(th)]) + (R + d.pad_radius) * np.array(
        [-m * math.sin(th), math.cos(th)]
    )
    eq = solve_equilibrium(d, c, R, f)
    assert eq.converged, eq.reason
    assert eq.q[0] == pytest.approx(th, abs=1e-12)
    lam = (0.01 * f - 0.05 * (th + 30 * DEG_TO_RAD)) / u
    (ct,) = eq.contacts
    assert ct.phalanx == 1 and ct.region == "pad"
    assert ct.normal_force == pytest.approx(lam, rel=1e-10)
    assert ct.u == pytest.approx(u, abs=1e-12) and ct.v == pytest.approx(0.01, abs=1e-12)
    np.testing.assert_allclose(eq.force_on_object, lam * np.array([-m * math.sin(th), math.cos(th)]), atol=1e-12)
    assert eq.residual <= 1e-9


def test_no_contact_spring_tendon_balance_clipped(sri):
    eq = solve_equilibrium(sri, [0.0, 0.4], 0.02, 25.0)  # object far out of reach
    assert eq.converged and not eq.contacts
    q_free = np.clip(sri.preload + 25.0 * sri.pulley_radii / sri.stiffness, sri.lower, sri.upper)
    np.testing.assert_allclose(eq.q, q_free, atol=1e-14)
    assert eq.at_limit == ["upper", "upper", None]
    tau = 25.0 * sri.pulley_radii - sri.stiffness * (eq.q - sri.preload)
    np.testing.assert_allclose(eq.joint_limit_torque[:2], tau[:2], atol=1e-14)
    assert eq.joint_limit_torque[2] == 0.0
    assert np.all(eq.joint_limit_torque[:2] > 0)  # upper stops resist flexion


def test_zero_tension_is_open_posture(sri):
    eq = solve_equilibrium(sri, [0.0, 0.09], 0.02, 0.0)
    assert eq.converged and not eq.contacts
    np.testing.assert_allclose(eq.q, sri.open_posture)
    assert eq.at_limit == ["lower", "lower", "lower"]
    assert np.all(eq.joint_limit_torque <= 0)  # lower stops push in flexion


def test_worked_example_aukes2014(sri):
    """§4.4: 40 mm sphere at (0, 90) mm, 25 N.  Paper: q = 76/32/17°, u3 = 19 mm, F = (−1.66, −1.18) N.

    Our equilibrium of Table 3's parameters is q = 74.27/36.66/11.62°, u3 = 16.5 mm,
    F = (−1.570, −1.002) N: the same branch (a single pad contact on the distal phalanx).
    The published state is not an equilibrium of Table 3 (see
    test_published_posture_is_not_an_equilibrium_of_table3), so the regression values
    are ours; the published ones are checked to the branch and a few degrees.
    """
    eq = solve_equilibrium(sri, [0.0, 0.09], 0.02, 25.0)
    assert eq.converged, eq.reason
    np.testing.assert_allclose(np.degrees(eq.q), [74.2655, 36.6632, 11.6182], atol=1e-3)
    (ct,) = eq.contacts
    assert ct.phalanx == 3 and ct.region == "pad"
    assert ct.v == pytest.approx(0.010, abs=1e-12)
    assert ct.u == pytest.approx(16.5069e-3, abs=1e-6)
    np.testing.assert_allclose(eq.force_on_object, [-1.56993, -1.00196], atol=1e-5)
    np.testing.assert_allclose(np.degrees(eq.q), [76, 32, 17], atol=6)
    assert eq.residual <= 1e-9


def test_published_posture_is_not_an_equilibrium_of_table3(sri):
    """Eq. 25 at the paper's q = 76/32/17° with its force on the object (−1.66, −1.18) N at u3 = 19 mm."""
    from finger_opt.statics.residual import statics_function

    S = statics_function(3)
    q = np.array([76, 32, 17]) * DEG_TO_RAD
    fn = math.hypot(1.66, 1.18)
    u = np.array([0, 0, 0.019])
    v = np.array([0, 0, 0.010])
    phi = np.full(3, math.pi / 2)
    f = np.array([0, 0, 0, 0, fn, 0])
    res = np.asarray(S(q, design_vector(sri), u, v, phi, f, 25.0, np.zeros(3), np.zeros(3))).ravel()
    # 0.020, 0.008, 0.014 N·m: far above anything rounding of q (±0.5°) or F can explain
    np.testing.assert_allclose(res, [0.0196, 0.0083, 0.0141], atol=1e-3)
    # No single normal force balances all three joints: per joint it would take
    b = 25.0 * sri.pulley_radii - sri.stiffness * (q - sri.preload)
    fns = finger_functions(3)
    J = np.asarray(fns.contact_jacobian(q, design_vector(sri), u, v))[4:6]
    a = J.T @ np.array([-math.sin(q.sum()), math.cos(q.sum())])
    np.testing.assert_allclose(b / a, [1.82, 1.90, 1.31], atol=0.01)
    # The constant terms of eqs. 30-32 (0.19, 0.12, 0.03 N·m) are r f_t − K(q − q_p) at the
    # published posture for f_t = 26.4 N, not 25 N (0.172, 0.109, 0.025 N·m).
    np.testing.assert_allclose(
        26.4 * sri.pulley_radii - sri.stiffness * (q - sri.preload), [0.19, 0.12, 0.03], atol=0.005
    )
    assert abs(b[0] - 0.19) > 0.015


def test_locked_joint_brake_torque(sri):
    locked = np.array([np.nan, 30 * DEG_TO_RAD, np.nan])
    eq = solve_equilibrium(sri, [0.0, 0.09], 0.02, 25.0, locked=locked)
    assert eq.converged, eq.reason
    assert eq.q[1] == 30 * DEG_TO_RAD
    assert eq.locked.tolist() == [False, True, False]
    assert eq.brake_torque[0] == 0 and eq.brake_torque[2] == 0 and eq.brake_torque[1] != 0
    assert eq.residual <= 1e-9
    # brake torque equals what eq. 25 leaves at joint 2
    fns = finger_functions(3)
    dv = design_vector(sri)
    tau_c = sum(
        np.asarray(fns.contact_jacobian(eq.q, dv, np.full(3, c.u), np.full(3, c.v)))[
            2 * (c.phalanx - 1) : 2 * c.phalanx
        ].T
        @ c.force_on_object
        for c in eq.contacts
    )
    expect = 25.0 * sri.pulley_radii[1] - sri.stiffness * (eq.q[1] - sri.preload[1]) - np.atleast_1d(tau_c)[1]
    assert eq.brake_torque[1] == pytest.approx(expect, abs=1e-12)


def test_brake_holds_flag():
    d = sri_design(brake_limit=np.array([0.3, 0.001, 0.08]))
    eq = solve_equilibrium(d, [0.0, 0.09], 0.02, 25.0, locked=[np.nan, 30 * DEG_TO_RAD, np.nan])
    assert eq.brake_holds is not None and eq.brake_holds.tolist() == [True, False, True]


def test_multiple_contacts_wrap():
    """A large object close to the palm is wrapped by several phalanges at once."""
    d = sri_design()
    eq = solve_equilibrium(d, [0.0, 0.07], 0.045, 25.0)
    assert eq.converged, eq.reason
    assert len(eq.contacts) >= 2
    assert eq.residual <= 1e-9


def test_contact_at_shared_joint():
    """Both capsules touch the object at their common joint: reported once, region 'joint'."""
    d = sri_design()
    fns = finger_functions(3)
    dv = design_vector(d)
    th1, q2 = 50 * DEG_TO_RAD, -20 * DEG_TO_RAD
    q = np.array([th1, q2, 0.0])
    J = np.asarray(fns.joint_positions(q, dv))
    ay1 = np.array([-math.sin(th1), math.cos(th1)])
    ay2 = np.array([-math.sin(th1 + q2), math.cos(th1 + q2)])
    bis = (ay1 + ay2) / np.linalg.norm(ay1 + ay2)
    R = 0.015
    c = J[:, 1] + (R + d.pad_radius) * bis
    g = fns.phalanx_gaps(q, dv, np.r_[c, R])
    assert np.asarray(g[1]).ravel()[:2].tolist() == [1.0, 0.0]
    eq = solve_equilibrium(d, c, R, 10.0, locked=[np.nan, q2, 0.0])
    assert eq.converged, eq.reason
    assert eq.q[0] == pytest.approx(th1, abs=1e-9)
    (ct,) = eq.contacts
    assert ct.phalanx == 1 and ct.region == "joint"
    assert eq.residual <= 1e-9


def test_object_overlaps_palm_or_open_finger(sri):
    eq = solve_equilibrium(sri, [0.0, 0.01], 0.02, 25.0)
    assert not eq.converged and not eq.valid and "palm" in eq.reason
    eq = solve_equilibrium(sri, [0.09, 0.025], 0.02, 25.0)
    assert not eq.converged and not eq.valid and "open finger" in eq.reason
    assert np.all(np.isnan(eq.q))


def test_non_convergence_is_reported_not_returned(sri):
    """Starved of iterations, the solver must say so instead of returning a posture."""
    opt = SolverOptions(max_newton=1, max_polish=1, continuation_steps=1)
    eq = solve_equilibrium(sri, [0.0, 0.07], 0.045, 25.0, options=opt)
    if not eq.converged:
        assert eq.reason and np.all(np.isnan(eq.q))
    else:  # if it did converge, it must have passed every check
        assert eq.residual <= 1e-9 and eq.min_gap >= -1e-9


def test_batch_equals_loop(sri):
    rng = np.random.default_rng(3)
    objs = np.column_stack([rng.uniform(-0.06, 0.06, 12), rng.uniform(0.03, 0.15, 12), np.full(12, 0.02)])
    batch = solve_equilibria(sri, objs, 25.0)
    for k in range(len(objs)):
        one = solve_equilibrium(sri, objs[k, :2], objs[k, 2], 25.0)
        b = batch.point_result(k)
        assert b.converged == one.converged
        if one.converged:
            np.testing.assert_allclose(b.q, one.q, atol=1e-9)
            np.testing.assert_allclose(b.force_on_object, one.force_on_object, atol=1e-9)


def test_mirrored_finger_mirrored_answer(sri):
    a = solve_equilibrium(sri, [0.01, 0.09], 0.02, 25.0)
    b = solve_equilibrium(sri.mirrored(), [-0.01, 0.09], 0.02, 25.0)
    assert a.converged and b.converged
    np.testing.assert_allclose(a.q, b.q, atol=1e-9)
    np.testing.assert_allclose(b.force_on_object, a.force_on_object * [-1, 1], atol=1e-9)


# ---- properties over random designs ---------------------------------------------------------
def _potential(d, q, f):
    return 0.5 * np.sum(d.stiffness * (q - d.preload) ** 2) - f * np.sum(d.pulley_radii * q)


def _assert_local_minimum(d, obj, f, eq, rng):
    """No feasible perturbation of the free joints lowers the potential (independent of the solver)."""
    fns = finger_functions(d.n)
    dv = design_vector(d)
    V0 = _potential(d, eq.q, f)
    free = ~eq.locked
    worse = 0
    for _ in range(200):
        dq = rng.normal(size=d.n) * 1e-4 * free
        q = np.clip(eq.q + dq, d.lower, d.upper)
        g = np.asarray(fns.phalanx_gaps(q, dv, obj)[0]).ravel()
        if np.min(g) < 0:
            continue
        if _potential(d, q, f) < V0 - 1e-12:
            worse += 1
    assert worse == 0


design_st = design_strategy()


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(p=design_st, seed=st.integers(0, 2**16))
def test_properties_random_designs(p, seed):
    d, obj = random_design(p)
    n = d.n
    eq = solve_equilibrium(d, obj[:2], obj[2], p["f"])
    assume(eq.valid)
    if not eq.converged:
        # only where the closing path could not be proven clean (a snap the check cannot follow)
        assert eq.reason.startswith("closing path broke"), eq.reason
        return
    assert eq.residual <= 1e-9
    assert eq.min_gap >= -1e-9
    fns = finger_functions(n)
    g = np.asarray(fns.phalanx_gaps(eq.q, design_vector(d), obj)[0]).ravel()
    for c in eq.contacts:
        assert c.normal_force >= 0
        assert abs(g[c.phalanx - 1]) <= 1e-9  # complementarity: force only where touching
    assert np.all(eq.q >= d.lower - 1e-12) and np.all(eq.q <= d.upper + 1e-12)
    _assert_local_minimum(d, obj, p["f"], eq, np.random.default_rng(seed))


def test_small_finger_high_tension_stiffens_the_penalty():
    """A 20/10 mm finger with 4 mm pads at 40 N presses ~1 mm into the object at the
    default penalty stiffness — far more than the polish can be trusted to remove —
    so the solver raises κ before polishing and still finds the exact equilibrium."""
    d = FingerDesign(
        links=np.array([20, 10]) * MM_TO_M,
        pad_radius=4 * MM_TO_M,
        joint_limits=np.array([[0, 120], [-20, 100]]) * DEG_TO_RAD,
        pulley_radii=np.array([12, 12 * 0.30078125]) * MM_TO_M,
        stiffness=0.0234375,
        preload=np.full(2, -38) * DEG_TO_RAD,
        base=[0.033, 0],
    )
    eq = solve_equilibrium(d, [0, 44 * MM_TO_M], 24 * MM_TO_M, 40.0)
    assert eq.converged, eq.reason
    assert eq.residual <= 1e-9 and eq.min_gap >= -1e-9
    assert [c.phalanx for c in eq.contacts] == [2]
    # the contact force balances the tendon: ~0.48 N·m at the proximal joint over ~20 mm
    assert 15.0 < eq.contacts[0].normal_force < 35.0


def test_reduced_hessian_eigenvalue_against_an_explicit_null_space(sri):
    """The proof's smallest tangent-space eigenvalue (null space from the Gram matrix's
    eigenvectors) equals the one from scipy's SVD null space of the strongly active
    contact gradients and the held joints' unit rows, on equilibria with contacts, stops
    and a locked joint.  (Hessian and Jacobian from the model's KKT data: what is tested
    is the tangent-space construction.)"""
    from scipy.linalg import eigvalsh, null_space

    from finger_opt.statics.potential import solver_functions

    kkt = solver_functions(3)["kkt_data"]
    rng = np.random.default_rng(11)
    objs = np.c_[rng.uniform(-0.03, 0.06, 120), rng.uniform(0.02, 0.13, 120), rng.uniform(0.01, 0.04, 120)]
    checked = {"tangent": 0, "trivial": 0}
    for locked in (None, [np.nan, 30 * DEG_TO_RAD, np.nan]):
        b = solve_equilibria(sri, objs, 25.0, locked=locked)
        assert np.isnan(b.min_reduced_eig[~b.converged]).all()
        for k in np.flatnonzero(b.converged):
            out = kkt(b.q[k], b.lam[k], design_vector(sri), objs[k], 25.0)
            J, H = np.asarray(out[2]), np.asarray(out[3])
            strong = b.active[k] & (b.lam[k] > 1e-9)
            C = np.vstack([J[strong], np.eye(3)[b.bound[k] != 0]])
            Z = null_space(C) if C.shape[0] else np.eye(3)
            if Z.shape[1] == 0:
                assert np.isinf(b.min_reduced_eig[k])
                checked["trivial"] += 1
                continue
            expect = eigvalsh(Z.T @ H @ Z)[0]
            assert b.min_reduced_eig[k] == pytest.approx(expect, rel=1e-9, abs=1e-12)
            checked["tangent"] += 1
    assert checked["tangent"] > 100 and checked["trivial"] > 0, checked
