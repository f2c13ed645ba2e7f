"""Compiled solver kernels: same answers as CasADi's virtual machine, sound building blocks."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from finger_opt import codegen
from finger_opt.model.design import design_vector
from finger_opt.statics import kernels
from finger_opt.statics.equilibrium import solve_equilibria, solve_equilibrium

MM = 1e-3


def test_compiled_matches_virtual_machine(tmp_path, monkeypatch):
    monkeypatch.setenv("FINGER_OPT_CACHE", str(tmp_path))
    x = ca.SX.sym("x", 3)
    fn = ca.Function("probe_fn", [x], [ca.vertcat(ca.sin(x[0]) * x[1], ca.fmax(x[2], 0) ** 2)])
    fast = codegen.compiled(fn)
    if not codegen.compile_enabled():
        pytest.skip("no C compiler here")
    assert fast.class_name() == "External"
    assert list(tmp_path.glob("probe_fn_*.so"))
    for z in np.random.default_rng(0).normal(size=(20, 3)):
        np.testing.assert_allclose(np.asarray(fast(z)), np.asarray(fn(z)), rtol=1e-14, atol=1e-15)
    # a second request is served from the cache
    assert codegen.compiled(fn) is fast


def test_batched_loop_equals_compiled_function(tmp_path, monkeypatch):
    """The ctypes batch loop runs the same compiled code: bit-identical rows, sparse outputs
    densified, threads splitting the batch change nothing."""
    monkeypatch.setenv("FINGER_OPT_CACHE", str(tmp_path))
    x = ca.SX.sym("x", 3)
    # a structurally zero entry makes the output sparse
    fn = ca.Function("probe_batch", [x], [ca.vertcat(ca.sin(x[0]) * x[1], 0, ca.fmax(x[2], 0) ** 2)])
    b = codegen.batched(fn)
    if not codegen.compile_enabled():
        assert b is None
        pytest.skip("no C compiler here")
    fast = codegen.compiled(fn)
    z = np.random.default_rng(1).normal(size=(1000, 3))
    ref = np.asarray(fast.map(z.shape[0])(z.T)).T
    np.testing.assert_array_equal(b(z), ref)
    b._row_seconds = 1.0  # pretend the rows are dear: the batch is split over threads
    np.testing.assert_array_equal(b(z, threads=3), ref)
    assert b(z[:0]).shape == (0, 3)
    assert codegen.batched(fn) is b


def test_compile_disabled_returns_function_unchanged(monkeypatch):
    monkeypatch.setenv("FINGER_OPT_COMPILE", "0")
    x = ca.SX.sym("x")
    fn = ca.Function("probe_off", [x], [2 * x])
    assert codegen.compiled(fn) is fn
    assert codegen.batched(fn) is None


def test_descent_kernel_compiled_equals_vm(sri, monkeypatch):
    """The compiled descent block and its VM evaluation agree to rounding."""
    packed = kernels.descent_block(3, 2, 12)
    monkeypatch.setenv("FINGER_OPT_COMPILE", "0")
    vm = kernels.descent_block.__wrapped__(3, 2, 12).fn
    z = np.r_[
        sri.open_posture + 0.4,
        sri.lower,
        sri.upper,
        np.zeros(3),
        0.0,
        design_vector(sri),
        0.0,
        0.09,
        0.02,
        25.0,
        3e4,
        1e-9,
        0.1,
    ]
    np.testing.assert_allclose(np.asarray(packed.fn(z)), np.asarray(vm(z)), rtol=1e-10, atol=1e-12)


@settings(max_examples=60, deadline=None)
@given(st.integers(min_value=1, max_value=5), st.integers(min_value=0, max_value=2**31 - 1))
def test_ldl_pivot_test_is_positive_definiteness(n, seed):
    """Sylvester's criterion by LDLᵀ pivots accepts exactly the positive-definite matrices."""
    rng = np.random.default_rng(seed)
    B = rng.normal(size=(n, n))
    H = B @ B.T + rng.uniform(-2.0, 2.0) * np.eye(n)
    Hs = ca.SX.sym("H", n, n)
    ok = ca.Function("pd", [Hs], [kernels.ldl_pivots_ok(Hs, n, ca.SX(0.0))])
    lam_min = np.linalg.eigvalsh(H)[0]
    if abs(lam_min) < 1e-9:
        return
    assert bool(float(ok(H))) == (lam_min > 0)


def test_packed_shapes_for_one_phalanx():
    """With one phalanx, scalars, vectors and matrices are all 1×1: the names decide."""
    k = kernels.kkt_kernel(1)
    z = np.zeros((k.fn.size1_in(0), 4))
    out = k.split(np.asarray(k.fn.map(4)(z)))
    gV, gap, dgap, hL, t = out
    assert gV.shape == (4, 1) and gap.shape == (4, 1) and dgap.shape == (4, 1, 1) and hL.shape == (4, 1, 1)


def test_subset_evaluation_does_not_change_answers(sri):
    """A batch where points finish at different times equals each point solved alone."""
    objs = np.array([[0.0, 0.09, 0.02], [0.2, 0.2, 0.02], [-0.01, 0.07, 0.015], [0.0, 0.11, 0.03]])
    batch = solve_equilibria(sri, objs, 25.0)
    for k, o in enumerate(objs):
        one = solve_equilibrium(sri, o[:2], o[2], 25.0)
        assert one.converged == bool(batch.converged[k])
        if one.converged:
            np.testing.assert_allclose(batch.q[k], one.q, atol=1e-12)


@settings(max_examples=40, deadline=None)
@given(st.integers(min_value=1, max_value=4), st.integers(min_value=0, max_value=2**31 - 1))
def test_first_contact_skipping_equals_every_sample(n, seed):
    """The scan that skips provably clear samples finds exactly the dense scan's first contact
    and bracket, on random designs, objects, tension ranges and locked joints."""
    from finger_opt.model.design import FingerDesign

    rng = np.random.default_rng(seed)
    m = 400
    rows = []
    for _ in range(m):
        d = FingerDesign(
            links=rng.uniform(10, 80, n) * MM,
            pad_radius=rng.uniform(2, 15) * MM,
            joint_limits=np.c_[rng.uniform(-30, 10, n), rng.uniform(40, 130, n)] * np.pi / 180,
            pulley_radii=rng.uniform(-3, 15, n) * MM,
            stiffness=rng.uniform(0.01, 0.3),
            preload=rng.uniform(-80, 20, n) * np.pi / 180,
            base=rng.uniform(-0.05, 0.05, 2),
            flexion=rng.choice(["ccw", "cw"]),
        )
        free = rng.random(n) > 0.2
        lq = np.where(free, 0.0, rng.uniform(0, 1, n))
        f0 = rng.uniform(0, 5)
        obj = [rng.uniform(-0.15, 0.15), rng.uniform(-0.02, 0.2), rng.uniform(0.003, 0.06)]
        rows.append(np.r_[f0, f0 + rng.uniform(0, 60), design_vector(d), obj, d.lower, d.upper, lq, free.astype(float)])
    z = np.array(rows)
    fast, dense = kernels.first_contact_kernel(n, 96, 5), kernels.first_contact_dense(n, 96, 5)
    if fast.batch is None:
        pytest.skip("no C compiler here")
    np.testing.assert_array_equal(fast.batch(z), dense.batch(z))


@pytest.mark.parametrize("n", [2, 4])
def test_descent_loop_equals_unrolled_block(n):
    """The loop (blocks of conditional iterations, semi-smooth passes skipped once the
    predicted contacts settle) takes the same steps as the fully unrolled SX block."""
    from finger_opt.model.design import FingerDesign

    d = FingerDesign(
        links=np.linspace(50, 25, n) * MM,
        pad_radius=9 * MM,
        joint_limits=np.array([[0, 120]] + [[-20, 100]] * (n - 1)) * np.pi / 180,
        pulley_radii=np.linspace(12, 4, n) * MM,
        stiffness=0.063,
        preload=np.full(n, -40) * np.pi / 180,
        base=[0.033, 0.0],
    )
    rng = np.random.default_rng(3)
    rows = []
    for _ in range(64):
        q = np.clip(d.open_posture + rng.uniform(0, 1.2, n), d.lower, d.upper)
        obj = [rng.uniform(-0.03, 0.06), rng.uniform(0.03, 0.12), rng.uniform(0.01, 0.03)]
        rows.append(
            np.r_[q, d.lower, d.upper, np.zeros(n), 0.0, design_vector(d), obj, rng.uniform(2, 40), 3e4, 1e-9, 0.1]
        )
    z = np.array(rows)
    loop, block = kernels.descent_loop(n, 8, 12), kernels.descent_block(n, 8, 12)
    a = np.asarray(mapped_eval(loop, z))
    b = np.asarray(mapped_eval(block, z))
    np.testing.assert_allclose(a, b, rtol=0, atol=1e-12)


@pytest.mark.parametrize("shape", ["circle", "box"])
def test_descent_trace_is_the_one_iteration_loop_to_the_bit(sri, shape):
    """The followed paths' descent trace (every iterate in one call) gives, to the bit, the iterates
    and done flags of calling the one-iteration loop again and again on its own output."""
    from finger_opt.model.finger_object import encode_objects
    from finger_opt.model.shape import box, circle

    n = sri.n
    rng = np.random.default_rng(7)
    centres = np.c_[rng.uniform(-0.02, 0.06, 24), rng.uniform(0.04, 0.11, 24)]
    objs = [circle(0.02, c) if shape == "circle" else box([0.04, 0.03], 0.0, c, rng.uniform(-1, 1)) for c in centres]
    key, obj_rows = encode_objects(objs, n, [None])
    q0 = np.clip(sri.open_posture + rng.uniform(0, 1.2, (24, n)), sri.lower, sri.upper)
    tail = np.r_[design_vector(sri)]
    params = [np.r_[sri.lower, sri.upper, np.zeros(n)], tail]
    z = np.array([np.r_[q, params[0], 0.0, params[1], o, 25.0, 3e4, 1e-9, 0.1] for q, o in zip(q0, obj_rows)])
    steps = 12
    trace, one = kernels.descent_trace(key, steps, 12), kernels.descent_loop(key, 1, 12)
    y = np.asarray(mapped_eval(trace, z))
    x = z.copy()
    moved = 0
    for k in range(steps):
        out = np.asarray(mapped_eval(one, x))
        np.testing.assert_array_equal(y[:, k * (n + 1) : (k + 1) * (n + 1)], out[:, : n + 1])
        moved += int((out[:, :n] != x[:, :n]).any(axis=1).sum())
        x[:, :n], x[:, 4 * n] = out[:, :n], out[:, n]
    assert moved > 24  # the points really descend (several iterations each)


def mapped_eval(packed, z):
    if packed.batch is not None:
        return packed.batch(z)
    return np.asarray(packed.fn.map(z.shape[0])(z.T)).T


def test_polish_loop_equals_repeated_blocks(sri):
    """One polish_loop call gives the iterates, convergence and block counts of calling
    polish_block until each point converges (at most ``calls`` times)."""
    n, block, calls = 3, 2, 4
    rng = np.random.default_rng(5)
    objs = np.c_[rng.uniform(-0.02, 0.05, 48), rng.uniform(0.05, 0.12, 48), np.full(48, 0.02)]
    batch = solve_equilibria(sri, objs, 25.0)
    ok = batch.converged
    m = int(ok.sum())
    # start from perturbed equilibria, some far enough that Newton needs several blocks or fails
    scale = np.where(rng.random(m) < 0.5, 1e-3, 0.2)[:, None]
    q = batch.q[ok] + rng.normal(size=(m, n)) * scale
    lam = batch.lam[ok] * (1 + rng.normal(scale=0.1, size=(m, n)))
    z = np.c_[
        q,
        lam,
        batch.active[ok],
        batch.bound[ok] != 0,
        np.where(batch.bound[ok] == 1, sri.upper, sri.lower),
        np.tile(design_vector(sri), (m, 1)),
        objs[ok],
        np.full(m, 25.0),
    ].astype(float)
    loop, blk = kernels.polish_loop(n, block, calls), kernels.polish_block(n, block)
    y = mapped_eval(loop, z)
    qx, lx = q.copy(), lam.copy()
    done, blocks = np.zeros(m, bool), np.full(m, calls)
    for c in range(calls):
        zz = z.copy()
        zz[:, :n], zz[:, n : 2 * n] = qx, lx
        out = mapped_eval(blk, zz)
        todo = ~done
        qx[todo], lx[todo] = out[todo, :n], out[todo, n : 2 * n]
        conv = out[:, 2 * n] > 0.5
        blocks[todo & conv] = c + 1
        done |= conv
    assert len(set(blocks[done])) > 1  # the cases differ in how long they take
    np.testing.assert_allclose(y[:, : 2 * n], np.c_[qx, lx], rtol=0, atol=1e-13)
    assert np.array_equal(y[:, 2 * n] > 0.5, done)
    assert np.array_equal(y[:, 2 * n + 1].astype(int), blocks)


def test_descent_near_a_stop_does_not_stall():
    """A 4-phalanx case (from the random-design property space) where the Newton model with the
    contact penalty's curvature used to stall at the proximal joint's upper stop on the last
    tension level (the joint a hair below the stop, free in the model: every trial step clipped
    there, none descending), to be rescued by following the path again with the conservative
    model.  With the ε-binding set the descent holds that joint on its stop and converges at
    once, in fewer iterations than the conservative model, to the answer a ten times finer
    continuation finds."""
    from finger_opt.model.design import FingerDesign
    from finger_opt.statics.equilibrium import SolverOptions

    d = FingerDesign(
        links=np.array([0.06289471482216918, 0.055379402000303, 0.04876209669735473, 0.0429354956615307]),
        pad_radius=0.006257291005725944,
        joint_limits=np.array([[0, 120]] + [[-20, 100]] * 3) * np.pi / 180,
        pulley_radii=np.array([0.00696322336131214, 0.00464430068257088, 0.00309763563667499, 0.0020660476557016]),
        stiffness=0.07094024575990228,
        preload=np.full(4, -0.12059086607033641),
        base=[0.033, 0.0],
    )
    centre, radius, f = [-0.057414777772750655, 0.03067567829912419], 0.007393818143753998, 27.853255363945884
    eq = solve_equilibrium(d, centre, radius, f)  # contact_curvature: the default
    conservative = solve_equilibrium(d, centre, radius, f, options=SolverOptions(contact_curvature=False))
    assert eq.iterations <= conservative.iterations  # no stall, no second pass
    fine = solve_equilibrium(
        d, centre, radius, f, options=SolverOptions(continuation_steps=40, trust_radius=0.02, max_newton=200)
    )
    assert eq.converged and fine.converged
    np.testing.assert_allclose(eq.q, fine.q, atol=1e-9)


@pytest.mark.parametrize("penalised", [True, False])
def test_descent_does_not_stop_where_the_semismooth_passes_cycle(penalised):
    """A 4-phalanx finger wrapping a 20 mm object, phalanx 2 pressed in and phalanx 3 about
    to touch near their shared joint: from this iterate (reached on the benchmark grid at
    the last tension level) the semi-smooth passes end on a contact set that does not
    settle and their step climbs.  The descent must then take the first pass's step (which
    always descends) and converge, not stop after a few iterations with a gradient of
    0.05 N·m, as it did before."""
    from finger_opt.model.design import FingerDesign

    d = FingerDesign(
        links=np.array([48, 36, 26, 20]) * MM,
        pad_radius=10 * MM,
        joint_limits=np.array([[0, 120]] + [[-20, 100]] * 3) * np.pi / 180,
        pulley_radii=np.array([12, 8.4, 5, 3]) * MM,
        stiffness=0.063,
        preload=np.array([-40, -60, -50, -40]) * np.pi / 180,
        base=[0.033, 0.0],
    )
    q0 = np.array([1.4583371456331993, 0.8617430579030245, 0.6565088721819732, 0.21937239810975104])
    z = np.r_[q0, d.lower, d.upper, np.zeros(4), 0.0, design_vector(d), 0.0, 0.045, 0.02, 25.0, 3e4, 1e-9, 0.1][None]
    out = mapped_eval(kernels.descent_loop(4, 60, 12, penalised=penalised), z)[0]
    q, done, stuck, iterations = out[:4], out[4], out[5], out[6]
    assert done == 1 and stuck == 0 and iterations < 40
    # converged: the projected gradient of the penalised potential is at the tolerance, or
    # below 1e-6 N·m where rounding leaves no step that lowers the potential (not stuck)
    fs = kernels.solver_functions(4)
    _, gV, gap, A, _ = (np.asarray(v) for v in fs["penalty_data"](q, design_vector(d), [0, 0.045, 0.02], 25.0, 3e4))
    G = gV.ravel() + 3e4 * A.T @ np.minimum(gap.ravel(), 0)
    free = ~(((q <= d.lower + 1e-12) & (G > 0)) | ((q >= d.upper - 1e-12) & (G < 0)))
    assert np.max(np.abs(G[free])) <= 1e-6


def test_stored_kernels_load_without_building(tmp_path):
    """A second process with the same sources loads every kernel from its manifest — no
    symbolic graph, no generated source — and solves bit for bit the same; another key (here
    another numpy version string) is not read."""
    import json
    import os
    import subprocess
    import sys

    from finger_opt import codegen

    if not codegen.compile_enabled():
        pytest.skip("no C compiler here")
    code = """
import json, sys
import numpy as np
from finger_opt import codegen
from finger_opt.config.problem import load_problem
from finger_opt.statics.equilibrium import solve_equilibrium
if len(sys.argv) > 2:
    codegen.np.__version__ = sys.argv[2]
generated = []
orig = codegen._library
codegen._library = lambda fn: (generated.append(fn.name()), orig(fn))[1]
p = load_problem(sys.argv[1])
eq = solve_equilibrium(p.design, p.object_center, p.object_radius, p.tendon, locked=p.locked)
print(json.dumps({"q": eq.q.tolist(), "generated": len(generated), "converged": bool(eq.converged)}))
"""
    env = dict(os.environ, FINGER_OPT_CACHE=str(tmp_path))
    from conftest import ROOT

    pinch = str(ROOT / "problems" / "aukes2014_pinch.yaml")

    def run(*extra):
        r = subprocess.run(
            [sys.executable, "-c", code, pinch, *extra], env=env, capture_output=True, text=True, check=True
        )
        return json.loads(r.stdout.splitlines()[-1])

    first, second = run(), run()
    assert first["converged"] and first["generated"] >= 5
    assert second["generated"] == 0 and second["q"] == first["q"]
    assert len(list(tmp_path.glob("manifest_*.json"))) >= 5
    assert run("0.0-other")["generated"] == first["generated"]
