"""Exact sensitivities of equilibria (statics.sensitivity, statics.onesided) against finite differences.

Every derivative is checked against central differences of re-solved equilibria: ≤ 1e-6
relative (to the largest derivative of the same output block, above the differences' rounding
noise) wherever the active set does not change within the step; at weak constraints the
one-sided derivatives against one-sided differences.
"""

from __future__ import annotations

import numpy as np
import pytest
from conftest import DEG, MM, design_strategy, random_design, sri_design
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from finger_opt.model.design import design_vector
from finger_opt.model.finger import finger_functions
from finger_opt.statics.equilibrium import solve_equilibrium
from finger_opt.statics.onesided import OneSided, maximum, minimum
from finger_opt.statics.sensitivity import equilibrium_sensitivity, output_slices, theta_slices, theta_vector

RTOL = 1e-6
BLOCKS = ("q", "lam", "tau", "force")


def _move(design, center, radius, tendon, what, h):
    """The problem with one quantity moved by h (SI)."""
    d, c, r, f = design, np.array(center, float), radius, tendon
    kind, i = what
    if kind in ("links", "pulley_radii", "stiffness", "preload"):
        a = getattr(d, kind).copy()
        a[i] += h
        d = d.with_(**{kind: a})
    elif kind == "pad":
        d = d.with_(pad_radius=d.pad_radius + h)
    elif kind == "base":
        d = d.with_(base=d.base + h * np.eye(2)[i])
    elif kind == "limit":
        jl = d.joint_limits.copy()
        jl[i // 2, i % 2] += h
        d = d.with_(joint_limits=jl)
    elif kind == "center":
        c = c + h * np.eye(2)[i]
    elif kind == "radius":
        r = r + h
    elif kind == "tendon":
        f = f + h
    return d, c, r, f


def _quantities(n):
    out = [(k, i) for k in ("links", "pulley_radii", "stiffness", "preload") for i in range(n)]
    out += [("pad", 0), ("base", 0), ("base", 1), ("center", 0), ("center", 1), ("radius", 0), ("tendon", 0)]
    return out + [("limit", i) for i in range(2 * n)]


def _step(what, design, tendon):
    kind, i = what
    scale = {
        "stiffness": float(design.stiffness[i] if kind == "stiffness" else 0),
        "preload": 1.0,
        "tendon": tendon,
    }.get(kind, 0.03)
    return 1e-6 * max(scale, 1e-2)


def _state(eq):
    return ([(c.phalanx, c.region) for c in eq.contacts], list(eq.at_limit))


def _outputs(eq, n):
    tau = eq.joint_limit_torque + eq.brake_torque
    lam = np.zeros(n)
    for c in eq.contacts:
        lam[c.phalanx - 1] = c.normal_force
    return {"q": eq.q, "lam": lam, "tau": tau, "force": eq.force_on_object}


def _check_central(design, center, radius, tendon, locked=None, quantities=None):
    """Every quantity: exact derivative against central differences.  Returns how many were compared."""
    eq = solve_equilibrium(design, center, radius, tendon, locked=locked)
    assert eq.converged, eq.reason
    n = design.n
    lk = np.full(n, np.nan) if locked is None else np.asarray(locked, float)
    S = equilibrium_sensitivity(design, eq, center, radius)
    assert S.smooth, S.reasons()
    sl = output_slices(n)
    base = _outputs(eq, n)
    compared = 0
    for what in quantities or _quantities(n):
        h = _step(what, design, tendon)
        up, down = _move(design, center, radius, tendon, what, h), _move(design, center, radius, tendon, what, -h)
        v = (theta_vector(*up, eq.at_limit, lk) - theta_vector(*down, eq.at_limit, lk)) / (2 * h)
        exact = S.directional(v[:, None])
        assert exact.differentiable().all()
        ep = solve_equilibrium(*up, locked=locked)
        em = solve_equilibrium(*down, locked=locked)
        if not (ep.converged and em.converged) or _state(ep) != _state(eq) or _state(em) != _state(eq):
            continue  # the step changes the active set: no derivative to compare
        op, om = _outputs(ep, n), _outputs(em, n)
        for b in BLOCKS:
            fd = (op[b] - om[b]) / (2 * h)
            ex = exact.plus[sl[b], 0]
            noise = 1e-15 * (np.abs(base[b]).max() + 1.0) / h
            scale = max(np.abs(ex).max(), noise)
            assert np.abs(fd - ex).max() <= RTOL * scale + 10 * noise, (what, b, fd, ex)
        compared += 1
    return compared


def test_pinch_every_quantity_against_central_differences():
    """§4.4 pinch (distal pad contact): q, λ, stop torques and the force on the object."""
    d = sri_design()
    assert _check_central(d, [0, 90 * MM], 20 * MM, 25.0) == len(_quantities(3))


def test_two_contacts_and_a_mirrored_finger():
    """Study I's 70 mm object at (0, 80) mm touches the proximal and distal pads; the cw finger
    (mirror image at −33 mm) has the mirrored derivatives."""
    d = sri_design()
    assert _check_central(d, [0, 80 * MM], 70 * MM, 50.0) >= len(_quantities(3)) - 2
    m = d.mirrored()
    assert _check_central(m, [0, 80 * MM], 70 * MM, 50.0) >= len(_quantities(3)) - 2


def test_locked_joint_and_a_stop():
    """A locked middle joint (its brake torque is an output) and the distal joint on its stop."""
    d = sri_design()
    eq = solve_equilibrium(d, [0, 90 * MM], 20 * MM, 25.0, locked=[np.nan, 30 * DEG, np.nan])
    assert eq.converged and eq.locked[1]
    n = _check_central(d, [0, 90 * MM], 20 * MM, 25.0, locked=[np.nan, 30 * DEG, np.nan])
    assert n >= len(_quantities(3)) - 2
    # the lock angle itself: θ's held angle of joint 2
    S = equilibrium_sensitivity(d, eq, [0, 90 * MM], 20 * MM)
    V = np.zeros((theta_slices(3)["held_q"].stop, 1))
    V[theta_slices(3)["held_q"].start + 1] = 1.0
    ex = S.directional(V)
    h = 1e-7
    ep = solve_equilibrium(d, [0, 90 * MM], 20 * MM, 25.0, locked=[np.nan, 30 * DEG + h, np.nan])
    em = solve_equilibrium(d, [0, 90 * MM], 20 * MM, 25.0, locked=[np.nan, 30 * DEG - h, np.nan])
    fd = (ep.brake_torque - em.brake_torque) / (2 * h)
    assert fd == pytest.approx(ex.plus[output_slices(3)["tau"], 0], rel=1e-6, abs=1e-9)


design_st = design_strategy(
    R=st.floats(5, 40),
    cx=st.floats(-40, 80),
    cy=st.floats(20, 130),  # within the fingers' reach mostly
)


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(p=design_st, seed=st.integers(0, 2**16))
def test_random_designs_random_directions(p, seed):
    """Random designs and objects: the derivative along random directions of every quantity
    at once against central differences (where the equilibrium is smooth and keeps its set)."""
    d, obj = random_design(p)
    eq = solve_equilibrium(d, obj[:2], obj[2], p["f"])
    assume(eq.converged)
    S = equilibrium_sensitivity(d, eq, obj[:2], obj[2])
    assume(S.smooth)
    n, rng = d.n, np.random.default_rng(seed)
    sl = output_slices(n)
    base = _outputs(eq, n)
    for _ in range(2):
        w = rng.normal(size=len(_quantities(n)))
        h = 1e-7

        def moved(sign, w=w, h=h):
            out = (d, obj[:2], obj[2], p["f"])
            for wi, what in zip(w, _quantities(n)):
                out = _move(*out, what, sign * h * wi * _step(what, d, p["f"]) / 1e-6)
            return out

        up, down = moved(1), moved(-1)
        v = (
            theta_vector(*up, eq.at_limit, np.full(n, np.nan)) - theta_vector(*down, eq.at_limit, np.full(n, np.nan))
        ) / (2 * h)
        ex = S.directional(v[:, None])
        ep, em = solve_equilibrium(*up), solve_equilibrium(*down)
        if not (ep.converged and em.converged) or _state(ep) != _state(eq) or _state(em) != _state(eq):
            continue
        op, om = _outputs(ep, n), _outputs(em, n)
        for b in BLOCKS:
            fd = (op[b] - om[b]) / (2 * h)
            e = ex.plus[sl[b], 0]
            noise = 1e-15 * (np.abs(base[b]).max() + 1.0) / h
            scale = max(np.abs(e).max(), noise)
            assert np.abs(fd - e).max() <= RTOL * scale + 10 * noise, (b, fd, e)


def test_joint_reaching_its_stop_has_one_sided_derivatives():
    """At the tension where joint 1 just reaches its upper stop (no contact), raising the tension
    keeps it there (dq₁/df = 0, its stop torque grows by r₁) and lowering it lets it go
    (dq₁/df = r₁/k₁): two one-sided derivatives, each equal to the one-sided difference."""
    d = sri_design()
    f = (d.upper[0] - d.preload[0]) * d.stiffness[0] / d.pulley_radii[0]
    c, R = np.array([0.3, 0.3]), 0.01
    eq = solve_equilibrium(d, c, R, f)
    S = equilibrium_sensitivity(d, eq, c, R)
    assert not S.smooth and "joint 1 at its upper stop" in " ".join(S.reasons())
    V = np.zeros((theta_slices(3)["held_q"].stop, 1))
    V[theta_slices(3)["tendon"]] = 1.0
    o = S.directional(V)
    sl = output_slices(3)
    h = 1e-6
    ep, em = solve_equilibrium(d, c, R, f + h), solve_equilibrium(d, c, R, f - h)
    assert o.plus[sl["q"], 0] == pytest.approx((ep.q - eq.q) / h, abs=1e-7)
    assert o.minus[sl["q"], 0] == pytest.approx((eq.q - em.q) / h, abs=1e-7)
    assert o.plus[sl["q"], 0][0] == 0.0 and o.minus[sl["q"], 0][0] == pytest.approx(d.pulley_radii[0] / d.stiffness[0])
    assert o.plus[sl["tau"], 0][0] == pytest.approx(d.pulley_radii[0])
    assert not o.differentiable()[sl["q"].start, 0]


def test_contact_without_force_has_one_sided_derivatives():
    """At the tension where the free-closing finger just touches the §4.4 sphere, raising the
    tension presses the distal pad (its force grows), lowering it opens the contact."""
    d = sri_design()
    c, R = np.array([0.0, 0.09]), 0.02
    obj = np.r_[c, R]
    gaps = finger_functions(3).phalanx_gaps

    def gap(f):
        q = np.clip(d.preload + f * d.pulley_radii / d.stiffness, d.lower, d.upper)
        return float(np.min(np.asarray(gaps(q, design_vector(d), obj)[0])))

    lo, hi = 0.0, 25.0
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if gap(mid) > 0 else (lo, mid)
    f = lo
    eq = solve_equilibrium(d, c, R, f)
    assert eq.converged
    S = equilibrium_sensitivity(d, eq, c, R)
    assert any(w.kind == "contact" for w in S.weak)
    V = np.zeros((theta_slices(3)["held_q"].stop, 1))
    V[theta_slices(3)["tendon"]] = 1.0
    o = S.directional(V)
    sl = output_slices(3)
    h = 1e-7
    ep, em = solve_equilibrium(d, c, R, f + h), solve_equilibrium(d, c, R, f - h)
    assert o.plus[sl["q"], 0] == pytest.approx((ep.q - eq.q) / h, rel=1e-5, abs=1e-8)
    assert o.minus[sl["q"], 0] == pytest.approx((eq.q - em.q) / h, rel=1e-5, abs=1e-8)
    lam = lambda e: sum(x.normal_force for x in e.contacts)  # noqa: E731
    assert o.plus[sl["lam"], 0][2] == pytest.approx((lam(ep) - lam(eq)) / h, rel=1e-5)
    assert o.minus[sl["lam"], 0][2] == 0.0


def test_onesided_rules_against_one_sided_differences():
    """|x|, max and min at a tie follow the rules of directional derivatives."""
    x = np.array([0.0, 1.0])
    a = OneSided.linear([0.0], [[1.0, -2.0]])
    b = OneSided.linear([0.0], [[3.0, 1.0]])
    # |a| at 0 along e1: D+ = |1|, D− = −|1|; along e2: D+ = 2, D− = −2
    ab = a.abs()
    assert ab.plus[0].tolist() == [1.0, 2.0] and ab.minus[0].tolist() == [-1.0, -2.0]
    assert ab.kinks
    mx = maximum([a, b])
    # f = max(t, 3t) along e1: right slope 3, left slope 1; along e2: max(−2t, t): right 1, left −2
    assert mx.plus[0].tolist() == [3.0, 1.0] and mx.minus[0].tolist() == [1.0, -2.0]
    mn = minimum([a, b])
    assert mn.plus[0].tolist() == [1.0, -2.0] and mn.minus[0].tolist() == [3.0, 1.0]
    # away from ties and zeros everything is linear
    c = OneSided.linear([2.0], [[1.0, 0.5]])
    assert (c * c).plus[0].tolist() == [4.0, 2.0]
    assert maximum([c, a]).differentiable().all() and not maximum([a, b]).differentiable()[0, 0]
    del x


def test_sensitivity_refuses_an_unconverged_equilibrium():
    d = sri_design()
    eq = solve_equilibrium(d, [0, 0.005], 0.02, 25.0)  # overlaps the palm
    assert not eq.converged
    with pytest.raises(ValueError, match="did not converge"):
        equilibrium_sensitivity(d, eq, [0, 0.005], 0.02)


def test_onesided_shapes_of_kinks():
    """The shape of the directional derivative: minima concave, maxima convex, |x| at zero convex,
    negation and negative factors swap them, a sum of both kinds is neither."""
    from finger_opt.statics.onesided import CONCAVE, CONVEX, LINEAR, MIXED, OneSided, maximum, minimum

    a = OneSided.linear(1.0, [[1.0, -2.0]])
    b = OneSided.linear(1.0, [[-1.0, 0.5]])
    lo, hi = minimum([a, b]), maximum([a, b])
    assert (int(lo.shape[0]), int(hi.shape[0])) == (CONCAVE, CONVEX)
    assert int((-lo).shape[0]) == CONVEX and int((lo * -2.0).shape[0]) == CONVEX
    assert int((lo + a).shape[0]) == CONCAVE and int((lo + hi).shape[0]) == MIXED
    assert int((a - b).abs().shape[0]) == CONVEX and int(a.shape[0]) == LINEAR
    assert int(minimum([a, a]).shape[0]) == LINEAR  # a tie of equal slopes does not bend


@settings(max_examples=200, deadline=None)
@given(
    g=st.lists(st.floats(-3, 3), min_size=6, max_size=6),
    w=st.lists(st.floats(0.01, 2), min_size=3, max_size=3),
    sense=st.sampled_from([-1, 1]),
)
def test_kinked_first_order_bounds_hold_over_the_box(g, w, sense):
    """At a tie of two smooth pieces the one-sided slopes bound the first-order model over the
    whole tolerance box (min: concave, max: convex), and equal the plain worst case where smooth."""
    from finger_opt.statics.onesided import maximum, minimum
    from finger_opt.studies.tolerance import _kinked_bounds

    g1, g2, widths = np.array(g[:3]), np.array(g[3:]), np.array(w)
    a, b = OneSided.linear(2.0, [g1]), OneSided.linear(2.0, [g2])
    f = (minimum if sense < 0 else maximum)([a, b])
    low, high, lo_c, hi_c = _kinked_bounds(f, widths)
    rng = np.random.default_rng(0)
    d = rng.uniform(-1, 1, (400, 3)) * widths
    d = np.vstack([d, np.array(np.meshgrid(*[[-1, 1]] * 3)).reshape(3, -1).T * widths])
    model = 2.0 + (np.minimum if sense < 0 else np.maximum)(d @ g1, d @ g2)
    tol = 1e-12 * (1 + np.abs(g).sum())
    assert model.min() >= low - tol and model.max() <= high + tol
    if np.allclose(g1, g2):
        reach = np.abs(g1) @ widths
        assert low == pytest.approx(2.0 - reach) and high == pytest.approx(2.0 + reach)
