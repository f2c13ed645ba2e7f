"""Kinematics, transmission and contact geometry against finite differences and hand values."""

import math

import numpy as np
import pytest
from conftest import sri_design
from hypothesis import given, settings
from hypothesis import strategies as st

from finger_opt.model.design import design_size, design_slices, design_vector
from finger_opt.model.finger import finger_functions, mapped
from finger_opt.statics.residual import statics_function
from finger_opt.units import DEG_TO_RAD


def fd_jac(f, x, h=1e-7):
    f0 = np.asarray(f(x), float).ravel()
    J = np.zeros((f0.size, x.size))
    for i in range(x.size):
        e = np.zeros_like(x)
        e[i] = h
        J[:, i] = (np.asarray(f(x + e), float).ravel() - np.asarray(f(x - e), float).ravel()) / (2 * h)
    return J


def test_design_vector_layout(sri):
    dv = design_vector(sri)
    s = design_slices(3)
    assert dv.size == design_size(3)
    np.testing.assert_allclose(dv[s["links"]], sri.links)
    np.testing.assert_allclose(dv[s["pulley_radii"]], sri.pulley_radii)
    assert dv[s["mirror"]] == 1.0 and dv[s["pad_radius"]] == sri.pad_radius


def test_joint_positions_by_hand(sri):
    fns = finger_functions(3)
    q = np.array([76, 32, 17]) * DEG_TO_RAD
    J = np.asarray(fns.joint_positions(q, design_vector(sri)))
    th = np.cumsum(q)
    exp = [np.array([33e-3, 0])]
    for L, t in zip(sri.links, th):
        exp.append(exp[-1] + L * np.array([math.cos(t), math.sin(t)]))
    np.testing.assert_allclose(J.T, np.array(exp), atol=1e-15)


def test_mirror_is_reflection(sri):
    fns = finger_functions(3)
    q = np.array([50, 20, 10]) * DEG_TO_RAD
    a = np.asarray(fns.joint_positions(q, design_vector(sri)))
    b = np.asarray(fns.joint_positions(q, design_vector(sri.mirrored())))
    np.testing.assert_allclose(b, a * np.array([[-1], [1]]), atol=1e-15)


@settings(max_examples=30, deadline=None)
@given(
    q=st.lists(st.floats(-1.0, 2.0), min_size=3, max_size=3),
    uv=st.lists(st.floats(-0.03, 0.06), min_size=6, max_size=6),
    flex=st.sampled_from(["ccw", "cw"]),
)
def test_contact_jacobian_matches_fd(q, uv, flex):
    d = sri_design(flexion=flex)
    fns = finger_functions(3)
    dv = design_vector(d)
    u, v = np.array(uv[:3]), np.array(uv[3:])
    qq = np.array(q)
    J = np.asarray(fns.contact_jacobian(qq, dv, u, v))
    Jfd = fd_jac(lambda x: np.asarray(fns.contact_points(x, dv, u, v)).T.ravel(), qq)
    np.testing.assert_allclose(J, Jfd, atol=1e-8)


def test_tendon_jacobian_matches_fd_and_eq18(sri):
    fns = finger_functions(3)
    dv = design_vector(sri)
    q = np.array([0.3, 0.5, 0.9])
    Jtr = np.asarray(fns.tendon_jacobian(q, dv)).ravel()
    np.testing.assert_allclose(Jtr, fd_jac(lambda x: fns.tendon_length(x, dv), q).ravel(), atol=1e-10)
    np.testing.assert_allclose(Jtr, sri.pulley_radii)
    L = float(fns.tendon_length(q, dv))
    assert L == pytest.approx(float(np.sum(sri.pulley_radii * (q - sri.lower))), abs=1e-15)


@settings(max_examples=40, deadline=None)
@given(
    q=st.lists(st.floats(0.0, 1.8), min_size=3, max_size=3),
    c=st.tuples(st.floats(-0.08, 0.12), st.floats(0.0, 0.15)),
    R=st.floats(0.005, 0.05),
)
def test_gap_jacobian_matches_fd(q, c, R):
    d = sri_design()
    fns = finger_functions(3)
    dv = design_vector(d)
    obj = np.array([c[0], c[1], R])
    qq = np.array(q)

    def gap(x):
        return np.asarray(fns.phalanx_gaps(x, dv, obj)[0]).ravel()

    # the gap is C1 away from the link axis; skip configurations on the axis
    t = np.asarray(fns.phalanx_gaps(qq, dv, obj)[1]).ravel()
    g = gap(qq)
    if np.any(g + R + d.pad_radius < 1e-4):
        return
    J = np.asarray(fns.gap_jacobian(qq, dv, obj))
    np.testing.assert_allclose(J, fd_jac(gap, qq, h=1e-8), atol=2e-6)
    # gap gradient = -u^T J_material at the closest point (Kane's partial velocities)
    geo = fns.phalanx_gaps(qq, dv, obj)
    nrm = np.asarray(geo[2])
    for i in range(3):
        uu = np.zeros(3)
        vv = np.zeros(3)
        uu[i] = t[i] * d.links[i]
        Jm = np.asarray(fns.contact_jacobian(qq, dv, uu, vv))[2 * i : 2 * i + 2]
        np.testing.assert_allclose(J[i], -nrm[:, i] @ Jm, atol=1e-12)


def test_gap_by_hand_pad_and_end(sri):
    fns = finger_functions(3)
    dv = design_vector(sri)
    q = np.zeros(3)  # finger straight along +x from (33, 0) mm, pad facing +y
    obj = np.array([0.05, 0.04, 0.01])  # above the proximal pad
    g = np.asarray(fns.phalanx_gaps(q, dv, obj)[0]).ravel()
    assert g[0] == pytest.approx(0.04 - 0.01 - 0.01, abs=1e-15)
    obj = np.array([0.033 + 0.125 + 0.03, 0.0, 0.01])  # beyond the fingertip
    g = np.asarray(fns.phalanx_gaps(q, dv, obj)[0]).ravel()
    assert g[2] == pytest.approx(0.03 - 0.02, abs=1e-15)


def test_statics_residual_by_hand(sri):
    """One pad contact on the distal phalanx: residual = Jᵀ R f + K(q-p) - r f_t."""
    S = statics_function(3)
    fns = finger_functions(3)
    dv = design_vector(sri)
    q = np.array([76, 32, 17]) * DEG_TO_RAD
    u = np.array([0, 0, 0.019])
    v = np.array([0, 0, 0.010])
    phi = np.full(3, math.pi / 2)
    f = np.array([0, 0, 0, 0, 2.0, 0.3])  # normal 2 N, tangential 0.3 N on phalanx 3
    res = np.asarray(S(q, dv, u, v, phi, f, 25.0, np.zeros(3), np.zeros(3))).ravel()
    J = np.asarray(fns.contact_jacobian(q, dv, u, v))[4:6]
    th = q.sum()
    n_ = np.array([-math.sin(th), math.cos(th)])
    t_ = np.array([math.cos(th), math.sin(th)])
    exp = J.T @ (2.0 * n_ + 0.3 * t_) + sri.stiffness * (q - sri.preload) - sri.pulley_radii * 25.0
    np.testing.assert_allclose(res, exp, atol=1e-14)
    R = np.asarray(fns.contact_rotation(q, dv, phi))
    np.testing.assert_allclose(R[4:6, 4], n_, atol=1e-15)
    np.testing.assert_allclose(R[4:6, 5], t_, atol=1e-15)


def test_map_equals_loop(sri):
    """Batch evaluation through Function.map equals a Python loop."""
    fns = finger_functions(3)
    rng = np.random.default_rng(0)
    N = 37
    Q = rng.uniform(0, 1.5, (3, N))
    dv = design_vector(sri)
    obj = np.array([0.0, 0.09, 0.02])
    batch = mapped(fns.phalanx_gaps, N)(Q, np.tile(dv[:, None], (1, N)), np.tile(obj[:, None], (1, N)))
    for k in range(N):
        one = fns.phalanx_gaps(Q[:, k], dv, obj)
        for b, o in zip(batch, one):
            b = np.asarray(b)
            o = np.asarray(o)
            cols = o.shape[1]
            np.testing.assert_allclose(b[:, k * cols : (k + 1) * cols], o, atol=0, rtol=0)


def test_functions_are_named(sri):
    fns = finger_functions(3)
    assert fns.contact_jacobian.name() == "contact_jacobian"
    assert fns.contact_jacobian.name_in() == ["q", "design", "u", "v"]
    S = statics_function(3)
    assert S.name() == "statics" and S.name_out() == ["residual"]
    assert S.name_in()[:2] == ["q", "design"]


@settings(max_examples=60, deadline=None)
@given(n=st.integers(1, 5), seed=st.integers(0, 2**31 - 1))
def test_closed_form_gap_derivatives_match_automatic_differentiation(n, seed):
    """``gap_derivatives`` (the solver's closed-form gaps, Jacobian and weighted Hessian)
    equal CasADi's automatic derivatives of the model's ``phalanx_gaps``, on random
    designs of both flexions, postures, objects on the pad and on the end caps, and weights."""
    import casadi as ca

    from finger_opt.model.contact import OBJECT_SIZE, gap_derivatives, phalanx_gaps
    from finger_opt.model.design import FingerDesign

    q = ca.SX.sym("q", n)
    d = ca.SX.sym("d", design_size(n))
    o = ca.SX.sym("o", OBJECT_SIZE)
    w = ca.SX.sym("w", n)
    g = phalanx_gaps(q, d, o, n)
    ref = ca.Function(
        "ref", [q, d, o, w], [g["gap"], g["t"], ca.jacobian(g["gap"], q), ca.hessian(ca.dot(w, g["gap"]), q)[0]]
    )
    cf = gap_derivatives(q, d, o, n, w)
    new = ca.Function("new", [q, d, o, w], [cf["gap"], cf["t"], cf["dgap"], cf["hess"]])
    rng = np.random.default_rng(seed)
    for _ in range(20):
        fd = FingerDesign(
            links=rng.uniform(0.01, 0.07, n),
            pad_radius=rng.uniform(0.003, 0.012),
            joint_limits=np.array([[0, 2.0]] * n),
            pulley_radii=np.full(n, 0.01),
            stiffness=0.06,
            preload=np.zeros(n),
            base=[rng.uniform(-0.04, 0.04), 0.0],
            flexion=str(rng.choice(["ccw", "cw"])),
        )
        args = (
            rng.uniform(-0.3, 1.8, n),
            design_vector(fd),
            [rng.uniform(-0.1, 0.1), rng.uniform(0, 0.15), rng.uniform(0.005, 0.04)],
            rng.normal(size=n),
        )
        for a, b in zip(ref(*args), new(*args)):
            a, b = np.asarray(a), np.asarray(b)
            np.testing.assert_allclose(b, a, rtol=1e-9, atol=1e-12 * (1 + np.abs(a).max()))
