"""The closing path: every accepted step is one the finger can follow, never through the object."""

import math

import numpy as np
import pytest
from conftest import DEG, MM, ROOT, design_strategy, random_design, sri_design
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from finger_opt.config.problem import load_problem
from finger_opt.model.design import FingerDesign, design_vector
from finger_opt.model.finger import finger_functions
from finger_opt.model.shape import Shape, box, capsule, gap, rounded_polygon
from finger_opt.statics.equilibrium import (
    SolverOptions,
    solve_equilibria,
    solve_equilibrium,
)

PINCH = ROOT / "problems" / "aukes2014_pinch.yaml"
TOL = 1e-9


def assert_path_clean(d: FingerDesign, obj, eq, locked=None):
    """Every step of ``eq.path`` keeps the guarantee of :mod:`finger_opt.statics.path`,
    checked with the model's own gap Function (CasADi's, not the solver's closed-form
    kernels) along each joint-space segment, sampled every 1e-3 rad (and 64 times at least).

    * The contact-free closing up to the first contact penetrates nowhere (1e-9 m).
    * Every step's straight segment: a phalanx within ``SNAP_DEPTH (R + ρ)`` of the object at
      an end cuts at most that deep, the others penetrate nowhere (1e-9 m).
    * Every step not flagged a snap has a followed path (through its followed samples, each
      clear of the object to 1e-9 m): a phalanx farther than ``FOLLOW_CUT (R + ρ)`` from the
      object at both ends of the step penetrates nowhere along it (1e-9 m); one nearer cuts at
      most ``FOLLOW_CUT (R + ρ)`` deeper than the step's deeper end.

    Returns the number of steps and of those flagged snaps.
    """
    from finger_opt.statics.path import FOLLOW_CUT, SNAP_DEPTH

    fns = finger_functions(d.n)
    dv = design_vector(d)
    if isinstance(obj, Shape):  # exact gaps of the shapes; ρ the object's and the thinnest phalanx's
        fns = _ExactGaps(d, obj)
    lk = np.full(d.n, np.nan) if locked is None else np.asarray(locked, float)
    fixed = ~np.isnan(lk)
    lo, hi = np.where(fixed, lk, d.lower), np.where(fixed, lk, d.upper)
    path = eq.path
    if len(path.tension) == 0:
        return 0, 0
    f = np.linspace(0.0, path.tension[0], 400)
    free = np.where(fixed, lk, np.clip(d.preload + f[:, None] * d.pulley_radii / d.stiffness, lo, hi))
    assert _gaps(fns, free, dv, obj).min() >= -TOL
    assert np.all(np.diff(path.tension) >= 0)
    np.testing.assert_array_equal(path.q[-1], eq.q)
    followed = path.followed
    assert not followed[0] and not followed[-1] and not path.snap[0]
    if followed.any():
        assert _gaps(fns, path.q[followed], dv, obj).min() >= -TOL
    rho = fns.rho if isinstance(obj, Shape) else obj[2] + d.pad_radius
    ends = np.flatnonzero(~followed)
    for a, b in zip(ends[:-1], ends[1:]):
        g_ends = _gaps(fns, path.q[[a, b]], dv, obj)
        near = g_ends.min(axis=0)
        g = _segment_gaps(fns, path.q[a], path.q[b], dv, obj)
        rule = near <= SNAP_DEPTH * rho
        assert np.all(g[:, ~rule] >= -TOL) and np.all(g[:, rule] >= -SNAP_DEPTH * rho)
        if path.snap[b]:
            assert b == a + 1  # a snap has no followed samples
            continue
        touching = near <= FOLLOW_CUT * rho
        allowed = FOLLOW_CUT * rho + np.maximum(-near, 0.0)
        for u, v in zip(path.q[a:b], path.q[a + 1 : b + 1]):
            g = _segment_gaps(fns, u, v, dv, obj)
            assert np.all(g[:, ~touching] >= -TOL), g[:, ~touching].min()
            assert np.all(g[:, touching] >= -allowed[touching]), (g[:, touching].min(axis=0), allowed)
    return len(ends) - 1, int(path.snap.sum())


def _segment_gaps(fns, u, v, dv, obj):
    samples = int(max(64, np.ceil(np.abs(v - u).max() / 1e-3)))
    s = np.linspace(0.0, 1.0, samples + 1)
    return _gaps(fns, u[None] + s[:, None] * (v - u)[None], dv, obj)


def _gaps(fns, Q, dv, obj):
    """Gaps (M, n) at postures Q (M, n), from the model's own CasADi Function (or, on a shape, the
    exact gap of :func:`~finger_opt.model.shape.gap`)."""
    if isinstance(fns, _ExactGaps):
        return fns(Q)
    return np.asarray(fns.phalanx_gaps.map(Q.shape[0])(Q.T, dv, obj)[0]).T


class _ExactGaps:
    """Each phalanx's exact gap to a shaped object at postures Q (M, n) [m]: its capsule placed by the
    kinematics, :func:`~finger_opt.model.shape.gap` (which also sees overlapping cores, as no pair
    does); ``rho`` = ``r_A + r_B`` of the path's allowances (the object's and the thinnest phalanx's
    radius)."""

    def __init__(self, d: FingerDesign, obj: Shape):
        self.d, self.obj, self.dv = d, obj, design_vector(d)
        self.joints = finger_functions(d.n).joint_positions
        self.rho = obj.radius + d.pad_radius

    def __call__(self, Q):
        d = self.d
        J = np.asarray(self.joints.map(Q.shape[0])(Q.T, self.dv)).reshape(2, -1, d.n + 1)  # (2, M, n + 1)
        theta = np.cumsum(Q, axis=1)
        out = np.empty(Q.shape)
        for j in range(d.n):
            body = capsule(d.links[j], d.pad_radius)
            for k in range(Q.shape[0]):
                angle = theta[k, j] if d.mirror > 0 else np.pi - theta[k, j]
                out[k, j] = gap(self.obj, body.placed(J[:, k, j], angle))
        return out


design_st = design_strategy(f=None, log_f=st.floats(math.log10(0.5), math.log10(5000.0)))


# 40 examples, or the profile's where it asks for more (`--hypothesis-profile explore`: 500; an
# explicit max_examples would override the profile's)
EXAMPLES = max(40, settings.default.max_examples) if settings.default.max_examples >= 500 else 40
SHAPED_EXAMPLES = max(40, settings.default.max_examples) if settings.default.max_examples >= 500 else 20


@settings(max_examples=EXAMPLES, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(p=design_st)
def test_every_accepted_step_is_free_of_penetration(p):
    """Random designs, tensions from 0.5 N to 5 kN: along the recorded closing path of every
    converged answer (first contact, each accepted continuation posture, the exact answer)
    no phalanx clear of the object at the ends of a step penetrates it beyond 1e-9 m, none
    in contact passes through it, and the contact-free closing before it penetrates nowhere
    (see assert_path_clean)."""
    d, obj = random_design(p)
    eq = solve_equilibrium(d, obj[:2], obj[2], 10 ** p["log_f"], options=SolverOptions(record_path=True))
    assume(eq.valid)
    if not eq.converged:
        assert eq.reason and np.all(np.isnan(eq.q))
        return
    assert_path_clean(d, obj, eq)


PENTAGON = np.array([[-12, -6], [10, -9], [16, 3], [2, 13], [-11, 7]]) * 1e-3


@settings(max_examples=SHAPED_EXAMPLES, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    p=design_st,
    kind=st.sampled_from(["box", "rounded box", "pentagon"]),
    w=st.floats(10, 50),
    h=st.floats(10, 50),
    closure=st.floats(0.3, 1.0),
    joint=st.integers(1, 4),
    angle=st.floats(-np.pi, np.pi),
    flexion=st.sampled_from(["ccw", "cw"]),
)
def test_every_accepted_step_on_a_box_or_polygon_is_free_of_penetration(p, kind, w, h, closure, joint, angle, flexion):
    """As above on sharp and rounded boxes and a rounded pentagon at random poses, ccw and cw
    fingers, checked with each phalanx's exact gap (:func:`~finger_opt.model.shape.gap`, which
    also sees overlapping cores) and the allowances of ``r_A + r_B`` (design §3.4): the rule
    holds per pair in the solver, so per phalanx in the exact gap.  The object is centred on a
    joint (or the fingertip) of the finger closed by a random fraction of its range, so that the
    closing finger meets it."""
    d, _ = random_design(p)
    if flexion == "cw":
        d = d.mirrored()
    f = 10 ** p["log_f"]  # the free closing posture at a fraction of the tension: on the finger's way
    q = np.clip(d.preload + closure * f * d.pulley_radii / d.stiffness, d.lower, d.upper)
    c = np.asarray(finger_functions(d.n).joint_positions(q, design_vector(d)))[:, min(joint, d.n)]
    if kind == "pentagon":
        obj = rounded_polygon(PENTAGON * w / 25, 2e-3, c, angle)
    else:
        obj = box([w * MM, h * MM], 0.0 if kind == "box" else min(w, h) * 0.2 * MM, c, angle)
    eq = solve_equilibrium(d, obj, None, f, options=SolverOptions(record_path=True))
    assume(eq.valid)
    if not eq.converged:
        assert eq.reason and np.all(np.isnan(eq.q))
        return
    assert_path_clean(d, obj, eq)


def test_path_of_the_worked_example(sri):
    eq = solve_equilibrium(sri, [0.0, 0.09], 0.02, 25.0, options=SolverOptions(record_path=True))
    assert eq.converged
    steps, snaps = assert_path_clean(sri, np.array([0.0, 0.09, 0.02]), eq)
    assert steps >= 4 and snaps == 0  # the levels and the polish, each with a followed path
    # recording the path changes nothing
    plain = solve_equilibrium(sri, [0.0, 0.09], 0.02, 25.0)
    np.testing.assert_array_equal(plain.q, eq.q)


def _pinch(tendon):
    prob = load_problem(PINCH)
    opt = SolverOptions(record_path=True)
    return prob, solve_equilibrium(
        prob.design, prob.object_center, prob.object_radius, tendon, locked=prob.locked, options=opt
    )


@pytest.mark.parametrize("tendon", [25.0, 250.0, 2500.0, 4400.0, 4500.0, 25e3, 250e3, 2.5e6])
def test_pinch_at_tensions_rising_by_decades_stays_the_pinch(tendon):
    """The pinch of §4.4 is stable from 25 N up (its reduced Hessian's smallest eigenvalue
    grows with the tension) and its contact stays on the distal pad: raising the tension by
    decades must keep the pinch, or say it did not converge — never return the fully flexed
    finger that got there through the object (what the solver did at 4500 N)."""
    prob, eq = _pinch(tendon)
    if not eq.converged:
        assert eq.reason  # reported as not converged, with why: never the fully flexed finger
        return
    (ct,) = eq.contacts
    assert ct.phalanx == 3 and ct.region == "pad"
    assert 14e-3 < ct.u < 28e-3 and eq.min_reduced_eig > 0
    np.testing.assert_allclose(np.degrees(eq.q), [72, 37, 20], atol=9)
    # the contact force carries the tendon: about 0.136 N per N of tension from 250 N up
    assert ct.normal_force > 0.07 * tendon
    assert_path_clean(prob.design, np.r_[prob.object_center, prob.object_radius], eq)


@pytest.mark.parametrize("tendon", [45e3, 250e3])
def test_a_step_halving_cannot_clean_is_repeated_with_a_stiffer_penalty(tendon):
    """At 45 kN and 250 kN the schedule's step through 4.3–4.8 kN broke the path however often it
    was halved (the descent jumped through the object at the level's penalty stiffness): with the
    penalty stiffened, the finger follows the surface and the answer is the distal pinch."""
    prob, eq = _pinch(tendon)
    assert eq.converged, eq.reason
    (ct,) = eq.contacts
    assert ct.phalanx == 3 and ct.region == "pad"
    np.testing.assert_allclose(np.degrees(eq.q), [71.1, 36.3, 26.1], atol=0.5)
    assert_path_clean(prob.design, np.r_[prob.object_center, prob.object_radius], eq)


def test_pinch_4500_N_is_the_pinch():
    """The issue's case: 4400 N gives the distal pinch at q = 71.13/36.40/25.97°, 598.6 N;
    4500 N must continue it (it returned 120/100/100° with no contact, 29.9 mm through the
    object)."""
    _, a = _pinch(4400.0)
    _, b = _pinch(4500.0)
    assert a.converged and b.converged
    np.testing.assert_allclose(np.degrees(a.q), [71.1316, 36.3975, 25.9735], atol=1e-3)
    assert a.contacts[0].normal_force == pytest.approx(598.63, abs=0.01)
    np.testing.assert_allclose(b.q, a.q, atol=2e-3)
    assert [c.phalanx for c in b.contacts] == [3]
    assert b.contacts[0].u == pytest.approx(25.6e-3, abs=0.1e-3)


def test_a_broken_path_is_reported_not_converged(sri):
    """Where no refinement can make a step clean the point is not converged, and the reason
    says between which tensions and on which phalanx the path broke.  Forced here by a penalty
    capped far too soft (no stiffening rounds, 1 N/m): the penalised finger sinks through the
    object at once."""
    from finger_opt.statics import path

    opt = SolverOptions(kappa=1.0, path_refinements=2, kappa_rounds=0)
    old = path.KAPPA_MAX_FACTOR
    path.KAPPA_MAX_FACTOR = 1.0
    try:
        eq = solve_equilibrium(sri, [0.0, 0.09], 0.02, 25.0, options=opt)
    finally:
        path.KAPPA_MAX_FACTOR = old
    assert not eq.converged and np.all(np.isnan(eq.q))
    assert eq.reason.startswith("closing path broke between"), eq.reason
    assert "phalanx" in eq.reason and "N:" in eq.reason


# ---- the related cases of the issue ---------------------------------------------------------
def test_zero_width_range_is_a_locked_joint(sri):
    """joint_limits [30, 30] for joint 2 is joint 2 locked at 30°: the same answer bit for bit
    (it never converged: 'exact solve left the basin'), and over a batch of object positions the
    same answers to 1e-9."""
    lim = sri.joint_limits.copy()
    lim[1] = [30 * DEG, 30 * DEG]
    zw = sri_design(joint_limits=lim)
    a = solve_equilibrium(zw, [0.0, 0.09], 0.02, 25.0)
    b = solve_equilibrium(sri, [0.0, 0.09], 0.02, 25.0, locked=[np.nan, 30 * DEG, np.nan])
    assert a.converged, a.reason
    np.testing.assert_allclose(np.degrees(a.q), [77.5619, 30.0, 15.1231], atol=1e-3)
    for name in ("q", "force_on_object", "brake_torque", "joint_limit_torque", "locked"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name))
    rng = np.random.default_rng(5)
    objs = np.c_[rng.uniform(-0.05, 0.07, 60), rng.uniform(0.03, 0.14, 60), rng.uniform(0.01, 0.04, 60)]
    A = solve_equilibria(zw, objs, 25.0)
    B = solve_equilibria(sri, objs, 25.0, locked=[np.nan, 30 * DEG, np.nan])
    assert A.converged.sum() > 40
    np.testing.assert_array_equal(A.converged, B.converged)
    np.testing.assert_array_equal(A.bound, B.bound)
    for name in ("q", "lam", "hold"):  # the design vectors differ in joint 2's lower limit
        np.testing.assert_allclose(getattr(A, name), getattr(B, name), atol=1e-9)


def _isolated():
    return FingerDesign(
        links=np.array([44.17, 30.03]) * MM,
        pad_radius=4.55 * MM,
        joint_limits=np.array([[-17.2, 96], [-15.1, 97.9]]) * DEG,
        pulley_radii=np.array([3.06, 10.19]) * MM,
        stiffness=np.array([0.1213, 0.1763]),
        preload=np.array([-45.1, -35.4]) * DEG,
        base=[-38.7 * MM, 0],
        flexion="cw",
    )


def test_isolated_failure_at_59_2_N_converges():
    """A 2-phalanx design that failed at 59.2 N ('left the basin') but not at 59.0 or 59.5 N.
    The descent had stalled with joint 2 3.6e-6 rad below its upper stop, which it pressed on:
    free in the Newton model, clipped in every trial step while joint 1 moved as if it were
    not — no step descended.  With the ε-binding set every tension around it converges on
    the same branch (outboard-end contact of phalanx 2, joint 2 on its stop)."""
    d = _isolated()
    f = np.linspace(58.5, 60.0, 31)
    assert 59.2 in np.round(f, 6)
    b = solve_equilibria(d, np.tile([-40.22 * MM, 47.39 * MM, 36.1 * MM], (f.size, 1)), f)
    assert b.converged.all(), [r for r in b.reason if r]
    np.testing.assert_allclose(np.degrees(b.q), np.tile([2.2456, 97.9], (f.size, 1)), atol=1e-3)
    assert (b.active == [False, True]).all() and (b.t[:, 1] >= 1.0).all()
    assert np.all(np.diff(b.lam[:, 1]) > 0) and 1.75 < b.lam[0, 1] < b.lam[-1, 1] < 1.90


def test_stiff_springs_residual_tolerance_scales_with_the_torques(sri):
    """k = 1e9 N·m/rad: the springs hold the finger on its lower stops with 7e8 N·m; rounding
    leaves 4.8e-8 N·m of eq. 25, which an absolute 1e-9 N·m tolerance rejected.  The tolerance
    is 1e-12 of the largest torque involved (at least 1e-9 N·m), and the answer says which."""
    d = sri_design(stiffness=1e9)
    eq = solve_equilibrium(d, [0.0, 0.09], 0.02, 25.0)
    assert eq.converged, eq.reason
    np.testing.assert_allclose(eq.q, d.open_posture)
    scale = np.max(np.abs(d.stiffness * (d.open_posture - d.preload)))
    assert eq.residual_tol == pytest.approx(1e-12 * scale)
    assert 1e-9 < eq.residual <= eq.residual_tol
    # an ordinary finger keeps the absolute tolerance
    assert solve_equilibrium(sri, [0.0, 0.09], 0.02, 25.0).residual_tol == 1e-9


def test_cli_json_states_the_residual_tolerance(tmp_path, capsys):
    import json

    from finger_opt.cli import main

    p = tmp_path / "stiff.yaml"
    p.write_text(PINCH.read_text().replace("stiffness_Nm_per_rad: 0.063", "stiffness_Nm_per_rad: 1000000000"))
    assert main(["equilibrium", str(p), "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["converged"] and out["residual_Nm"] <= out["residual_tol_Nm"]
    assert out["residual_tol_Nm"] == pytest.approx(
        1e-12 * 1e9 * math.radians(40), rel=1e-9
    )  # spring at a stop 40° from rest


def test_a_snap_is_followed_by_the_descents_own_path():
    """A contact slipping off the fingertip (the benchmark's 3-phalanx Table 3 finger, object
    r 20 mm at (−60, 67.5) mm, 25 N): the straight segment of the step cuts the distal phalanx
    18 mm into the object, which the straight-segment rule allows but cannot tell from cutting
    through it.  Its followed path is the descent's own iterates, pushed out of the object:
    every sample clear to 1e-9 m, every chord within 5 % of R + ρ."""
    d = sri_design()  # the benchmark's Table 3 finger
    obj = np.array([-0.060, 0.0675, 0.020])
    eq = solve_equilibrium(d, obj[:2], obj[2], 25.0, options=SolverOptions(record_path=True))
    assert eq.converged
    _, snaps = assert_path_clean(d, obj, eq)
    assert snaps == 0 and eq.path.followed.sum() >= 8
    # the step with the followed samples: its straight segment cuts deep, a contact is released
    fns, dv = finger_functions(3), design_vector(d)
    k = np.flatnonzero(eq.path.followed)
    a, b = eq.path.q[k[0] - 1], eq.path.q[k[-1] + 1]
    g = _segment_gaps(fns, a, b, dv, obj)
    assert g[:, 2].min() < -10e-3
    ends = _gaps(fns, np.array([a, b]), dv, obj)
    assert ends[0, 2] < 1e-3 and ends[1, 2] > 20e-3
    # recording the path changes nothing
    np.testing.assert_array_equal(solve_equilibrium(d, obj[:2], obj[2], 25.0).q, eq.q)
