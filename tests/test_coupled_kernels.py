"""The coupled solver's packed kernels: the same numbers as the hand's Functions, the batched segment
check the same answer as sample by sample, and the Study II answers pinned."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from finger_opt.config.hand import load_hand_problem
from finger_opt.model.shape import box
from finger_opt.statics import coupled
from finger_opt.statics.coupled import _segment_clear, solve_hand
from finger_opt.statics.coupled_model import hand_functions, stacked_designs, stacked_outlines
from finger_opt.statics.coupled_system import HandSystem
from finger_opt.statics.options import SolverOptions
from finger_opt.statics.path import SNAP_DEPTH

ROOT = Path(__file__).resolve().parents[1]
SPACING_33 = ROOT / "problems" / "aukes2014_spacing_33.yaml"


@pytest.fixture(scope="module")
def study2():
    return load_hand_problem(SPACING_33)


def _systems(p):
    yield HandSystem(p.hand, p.object.placed(np.array([0.01, 0.11]), 0.0), p.tendon, SolverOptions())
    sharp = box((0.03, 0.02), 0.0).placed(np.array([-0.005, 0.12]), 0.4)
    yield HandSystem(p.hand, sharp, p.tendon, SolverOptions())


def test_packed_kernels_equal_the_hand_functions_bit_for_bit(study2):
    """Stacked rows (compiled hand_value, and hand_kkt in the virtual machine) give exactly the
    hand Functions' numbers, one row and a batch of rows alike."""
    rng = np.random.default_rng(7)
    for sys in _systems(study2):
        fn = hand_functions(sys.layouts, sys.obj.count)
        Z = rng.uniform(sys.lo, sys.hi, (5, sys.lo.size))
        V, G = sys.values(Z, 7.5)
        parts = _parts(sys)
        for i, z in enumerate(Z):
            Vr, gr = fn["hand_value"](z, *parts, 7.5)
            assert float(Vr) == V[i] and np.array_equal(np.asarray(gr).ravel(), G[i])
            v1, g1 = sys.value(z, 7.5)
            assert v1 == V[i] and np.array_equal(g1, G[i])
            lam = rng.uniform(0.0, 3.0, sys.m)
            ref = fn["hand_kkt"](z, lam, *parts, 7.5)
            got = sys.kkt(z, lam, 7.5)
            for name, r in zip(("V", "grad_V", "gap", "dgap", "hess_L", "t", "normal", "point_a", "point_b"), ref):
                r = np.asarray(r)
                g = np.asarray(got[name])
                assert np.array_equal(r.reshape(g.shape), g), name


def _parts(sys):
    return (
        stacked_designs(sys.hand.fingers),
        stacked_outlines(sys.hand.fingers),
        sys.obj.vertices.T,
        sys.obj.radius,
        sys.obj.pose,
    )


def _segment_clear_one_by_one(sys, za, zb):
    """The check as it was written first: one sample at a time, stopping at the first failure."""
    dz = zb - za
    cut = SNAP_DEPTH * sys.radii
    spacing = cut / 8
    samples = int(np.ceil(np.max(sys.body_motion(dz) / spacing))) + 1
    worst = np.inf
    for i, s in enumerate(np.linspace(0.0, 1.0, samples + 1)):
        g = sys.body_gaps(za + s * dz) if i == 0 else sys.pair_body_gaps(za + s * dz)
        worst = min(worst, float(g.min()))
        if np.any(g < -cut + spacing / 2):
            return False, worst
    return True, worst


@pytest.mark.parametrize("block", [1, 3, 64])
def test_batched_segment_check_is_the_sample_by_sample_one(study2, monkeypatch, block):
    """Random segments, clean and through the object or the other finger: the blocked check gives
    the same verdict and the same deepest gap as one sample at a time, whatever the block size."""
    monkeypatch.setattr(coupled, "SAMPLE_BLOCK", block)
    rng = np.random.default_rng(11)
    verdicts = set()
    for sys in _systems(study2):
        z_open = sys.free_posture(0.0)
        for _ in range(12):
            zb = rng.uniform(sys.lo, sys.hi)
            za = z_open + rng.uniform(0.0, 0.3) * (zb - z_open)
            got, ref = _segment_clear(sys, za, zb), _segment_clear_one_by_one(sys, za, zb)
            assert got == ref
            verdicts.add(got[0])
            if got[0]:  # zb ended a clean segment: the next one starts without the exact gap
                assert zb.tobytes() in sys.apart
                zc = zb + rng.uniform(-0.3, 0.3, zb.size)
                got, ref = _segment_clear(sys, zb, zc), _segment_clear_one_by_one(sys, zb, zc)
                # the first sample's gap is the compiled pairs' instead of numpy's: equal to rounding
                assert got[0] == ref[0] and got[1] == pytest.approx(ref[1], rel=0, abs=1e-15)
    assert verdicts == {True, False}


# (grid index x, grid index y) of a 15 × 15 grid over the file's field → the coupled answer of the
# solver before its kernels were packed (main at 6bee87c), both fingers' joints [rad]
PINNED = {
    (0, 9): [
        [2.0498614660400825, 1.2105600715639817, 0.3191634125987319],
        [0.43822284884227075, 0.613578410980976, 0.14950881323813903],
    ],
    (10, 12): [
        [0.6092961441998115, 0.9822824258030367, 0.2046894808773601],
        [1.9502697343564241, 1.2545743955445119, 0.37017829561198673],
    ],
    (3, 14): [
        [1.8475945142912609, 1.7453292519943295, 1.2736919301106437],
        [1.4165696107833523, 1.2985430215825338, 0.3370832390747309],
    ],
}


@pytest.mark.parametrize("index", sorted(PINNED))
def test_study2_coupled_answers_are_pinned(study2, index):
    """Three Study II points where superposed fingers cross: the packed solver's answer is the one
    the solver gave before (bit for bit on the development machine; 1e-12 rad allows another libm)."""
    p = study2
    x = np.linspace(p.xs[0], p.xs[-1], 15)[index[0]]
    y = np.linspace(p.ys[0], p.ys[-1], 15)[index[1]]
    he = solve_hand(p.hand, p.object.placed(np.array([x, y]), 0.0), p.tendon)
    assert he.converged, he.reason
    for q, ref in zip(he.q, PINNED[index]):
        np.testing.assert_allclose(q, ref, rtol=0, atol=1e-12)


def test_coupled_spacing_sweep_solves_every_design_as_one_hand():
    """sweeps/base_spacing_coupled.yaml is base_spacing.yaml's sweep with every design coupled (the
    superposed sweep's are auto); at its smallest spacing the coupled field answers where the
    superposed fingers cross, differently from superposition."""
    from finger_opt.analyses.coupling import superposed_finger_gaps
    from finger_opt.analyses.field import hand_forces
    from finger_opt.analyses.field_analysis import field_coupling
    from finger_opt.config.kinds import KINDS
    from finger_opt.studies.spec import load_study

    def problems(name):
        s = load_study(ROOT / "sweeps" / f"{name}.yaml")
        return s, [KINDS[s.kind].parse(s.point_problem(v), s.source) for _, v in s.points()]

    cs, coupled = problems("base_spacing_coupled")
    ss, superposed = problems("base_spacing")
    assert cs.grids[0].tolist() == ss.grids[0].tolist() and len(coupled) == 12
    assert all(field_coupling(p) for p in coupled) and not any(field_coupling(p) for p in superposed)
    p = coupled[0]
    assert p.hand.fingers[0].base[0] == pytest.approx(0.020)  # the sweep's smallest spacing
    X, Y = np.meshgrid(np.linspace(-0.06, 0.06, 5), np.linspace(0.09, 0.15, 3))
    pts = np.c_[X.ravel(), Y.ravel()]
    h = hand_forces(p.hand, pts, p.object_radius, p.tendon, coupled=field_coupling(p))
    sup = hand_forces(p.hand, pts, p.object_radius, p.tendon, coupled=False)
    q = [np.where(b.converged[:, None], b.q, np.nan) for b in sup.batches]
    with np.errstate(invalid="ignore"):
        crossing = sup.ok & h.ok & (superposed_finger_gaps(p.hand, q) < 0)
    assert crossing.any() and h.coupled[crossing].all()
    assert np.abs(h.force[crossing] - sup.force[crossing]).max() > 1e-3
