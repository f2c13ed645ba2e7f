"""Frictional quasi-static pullout (finger_opt.analyses.friction)."""

from __future__ import annotations

import itertools
import json
from pathlib import Path

import numpy as np
import pytest
from badconfig import assert_config_error

from finger_opt.analyses.friction import frictional_pullout
from finger_opt.analyses.pullout import pullout
from finger_opt.cli import main
from finger_opt.config.hand import hand_problem_from_text, load_hand_problem
from finger_opt.model.design import FingerDesign, design_vector
from finger_opt.model.finger import finger_functions
from finger_opt.model.friction import FrictionModel
from finger_opt.model.hand import Hand
from finger_opt.objectives.scalars import frictional_pullout_metric
from finger_opt.statics.residual import statics_function
from finger_opt.units import DEG_TO_RAD

ROOT = Path(__file__).resolve().parents[1]
P44 = ROOT / "problems" / "aukes2014_pullout_44mm.yaml"


@pytest.fixture(scope="module")
def hp():
    return load_hand_problem(P44)


@pytest.fixture(scope="module")
def run30(hp):
    """μ = 0.5, joints free, pulled at 30°: a path with stick, slip and separation."""
    return frictional_pullout(
        hp.hand, hp.object_radius, hp.tendon, hp.object_center, [30 * DEG_TO_RAD], friction=0.5, progress=False
    )


def _independent_check(r, step, angle):
    """Equilibrium of every finger (eq. 25, Kane's Jacobian) and of the object, recomputed here."""
    R = r.radius
    z = step.z
    obj = np.r_[z[-3:-1], R]
    off, worst = 0, 0.0
    force = step.load * np.array([np.sin(angle), np.cos(angle)])
    for d in r.hand.fingers:
        n = d.n
        q = z[off : off + n]
        gap, _, normal, _, u, v, phi = (
            np.asarray(a) for a in finger_functions(n).phalanx_gaps(q, design_vector(d), obj)
        )
        lam, ft = step.normal[off : off + n], step.tangential[off : off + n]
        fc = np.zeros(2 * n)
        fc[0::2], fc[1::2] = lam, d.mirror * ft
        hold = step.hold[off : off + n]
        res = np.asarray(
            statics_function(n)(q, design_vector(d), u.ravel(), v.ravel(), phi.ravel(), fc, r.tendon, hold, np.zeros(n))
        ).ravel()
        free = step.bound[off : off + n] == 0
        worst = max(worst, float(np.max(np.abs(res))))
        assert np.all(hold[free] == 0)
        nrm = normal.reshape(2, n)
        tan = np.stack([nrm[1], -nrm[0]])
        force = force + nrm @ lam + tan @ ft
        assert np.all(gap.ravel() >= -1e-10)
        off += n
    force = force + np.array([step.tangential[-1], step.normal[-1]])  # palm: normal +y, tangent +x
    worst = max(worst, float(np.max(np.abs(force))))
    if r.friction.rotation == "free":
        worst = max(worst, abs(R * float(np.sum(step.tangential))))
    return worst


def test_steps_satisfy_equilibrium_and_cones(hp, run30):
    r = run30
    p = r.paths[0]
    assert len(p.steps) > 10 and r.force[0] > 0.5
    mu = r.friction.contact_mu()
    states = set()
    for st in p.steps:
        assert st.residual <= 1e-9
        assert _independent_check(r, st, p.angle) <= 1e-9
        assert np.all(np.abs(st.tangential) <= mu * st.normal + 1e-9)  # Coulomb cones
        assert np.all(st.normal >= -1e-9)
        assert np.all(st.normal[st.gap > 1e-9] == 0)  # complementarity
        states |= set(st.state.tolist())
    assert states == {0, 1, 2}, "the path should show separated, stuck and slipping contacts"


def test_stick_slip_consistent_with_relative_motion(run30):
    mu = run30.friction.contact_mu()
    for st in run30.paths[0].steps[1:]:
        stick, slip, sep = st.state == 1, st.state == 2, st.state == 0
        assert np.all(np.abs(st.slip[stick]) <= 1e-9)
        assert np.all(np.abs(st.slip[slip]) > 1e-9)
        # a slipping contact is on its cone and the friction force opposes the slip
        np.testing.assert_allclose(np.abs(st.tangential[slip]), mu[slip] * st.normal[slip], atol=1e-9)
        assert np.all(st.tangential[slip] * st.slip[slip] < 0)
        assert np.all(st.normal[sep] == 0) and np.all(st.tangential[sep] == 0)


def test_mu0_equals_frictionless_method(hp):
    ang = [0.0]
    ref = pullout(hp.hand, hp.object_radius, hp.tendon, hp.object_center, ang, tolerance=0.005)
    inc = frictional_pullout(
        hp.hand, hp.object_radius, hp.tendon, hp.object_center, ang, friction=0.0, tolerance=0.005, progress=False
    )
    assert ref.force[0] > 0.5
    assert abs(inc.force[0] - ref.force[0]) <= 0.01
    np.testing.assert_allclose(inc.start, ref.start)
    # the last frictionless equilibrium lies on the reference's path (same branch)
    last = inc.paths[0].positions[-1]
    assert np.min(np.linalg.norm(ref.paths[0][:, 1:] - last, axis=1)) < 2e-3


def _one_finger(mu, rho=0.002, rotation="free"):
    """A two-phalanx finger hanging over the object, joint 2 locked straight, pad facing down."""
    d = FingerDesign(
        links=[0.04, 0.06],
        pad_radius=rho,
        joint_limits=np.radians([[150, 200], [-10, 10]]),
        pulley_radii=[0.01, 0.005],
        stiffness=[0.05, 0.05],
        preload=np.radians([150, 0]),
        base=[0.08, 0.04 + rho],
    )
    hand = Hand((d,), (np.array([np.nan, 0.0]),))
    return hand, FrictionModel((np.full(2, mu),), mu, rotation)


@pytest.mark.parametrize("mu, rotation", [(0.3, "free"), (0.6, "free"), (0.5, "fixed")])
def test_one_locked_finger_holds_until_mu_times_normal(mu, rotation):
    """Object (R = 20 mm) on the palm, pressed down by the flat distal pad of a finger whose
    middle joint is locked; pulled along the palm (−x).  Vertical balance: both normals equal
    the pad force N; joint 1: τ₁ = a N + ρ f_pad.  Rotation free: palm and pad friction are
    equal (moments), so it slides when s/2 = μ N; rotation fixed: the stuck grasp is wedged
    (forces not unique) and holds while f_palm, f_pad ≤ μ N.  Both: s = 2 μ τ₁ / (a + μ ρ)."""
    R, f, rho, xc = 0.02, 10.0, 0.002, 0.01
    hand, fm = _one_finger(mu, rho, rotation)
    d = hand.fingers[0]
    tau1 = d.pulley_radii[0] * f - d.stiffness[0] * (np.pi - d.preload[0])
    a = d.base[0] - xc
    expected = 2 * mu * tau1 / (a + mu * rho)
    r = frictional_pullout(
        hand, R, f, [xc, R], [-90 * DEG_TO_RAD], friction=fm, increment=0.05, tolerance=0.0005, progress=False
    )
    p = r.paths[0]
    assert abs(r.force[0] - expected) <= 0.001, (r.force[0], expected)
    held = p.steps[-1]
    np.testing.assert_allclose(held.z[-3:-1], [xc, R], atol=1e-9)  # stuck: it has not moved
    N = held.normal
    np.testing.assert_allclose(N[1], N[2], rtol=1e-9)  # pad normal = palm normal
    assert np.all(np.abs(held.tangential) <= mu * N + 1e-9)
    assert held.load >= 2 * mu * N[1] - 0.002  # friction near its limit
    assert "no equilibrium" in p.reason


def test_more_friction_never_lowers_pullout(hp):
    ang = np.radians([0.0, 30.0])
    for lock in ((), (2,)):
        forces = [
            frictional_pullout(
                hp.hand,
                hp.object_radius,
                hp.tendon,
                hp.object_center,
                ang,
                friction=m,
                lock_joints=lock,
                progress=False,
            ).force
            for m in (0.0, 0.25, 0.5)
        ]
        for lo, hi in itertools.pairwise(forces):
            assert np.all(hi >= lo - 0.01), (lock, forces)
        assert np.all(forces[-1] > forces[0] + 0.1)


def test_brake_slip_releases_joint(hp):
    d = hp.hand.fingers[0]
    weak = [dd.with_(brake_limit=np.array([1.0, 0.01, 1.0])) for dd in hp.hand.fingers]
    hand = Hand(tuple(weak), hp.hand.locked)
    r = frictional_pullout(
        hand, hp.object_radius, hp.tendon, hp.object_center, [0.0], friction=0.5, lock_joints=[2], progress=False
    )
    p = r.paths[0]
    assert p.releases, "the 0.01 N·m brakes must slip"
    for ev in p.releases:
        assert ev["joint"] == 2 and abs(ev["torque_Nm"]) > ev["limit_Nm"]
        j = r.hand.fingers[0].n * (ev["finger"] - 1) + 1
        for st in p.steps:
            if st.load < ev["load_N"]:
                assert st.bound[j] == 2 and abs(st.hold[j]) <= 0.01 + 1e-9
            else:
                assert st.bound[j] != 2  # free (or at a stop) for the rest of the path
    assert d.brake_limit is None


def test_metric_entry_point(hp):
    v = frictional_pullout_metric(hp, angles_deg=[30.0], mu=0.5, lock_joints=[])
    ref = frictional_pullout(
        hp.hand, hp.object_radius, hp.tendon, hp.object_center, [30 * DEG_TO_RAD], friction=0.5, progress=False
    )
    assert v == pytest.approx(ref.force[0]) and v > 0.5
    # nothing to hold: an object far above the open hand is not grasped -> 0 N, not an error
    far = hand_problem_from_text(BASE.replace("  center_mm: [0, 22]", "  center_mm: [0, 300]"))
    assert frictional_pullout_metric(far, angles_deg=[0.0], mu=0.5) == 0.0


def test_44mm_object_is_not_reached_at_10N(hp):
    """Why the problem file uses 15 N: at the paper's 10 N the fingers never touch the 22 mm
    radius object on the centre line; at 12.5 N they do."""
    from finger_opt.analyses.field import hand_forces

    ys = np.linspace(hp.object_radius, 0.15, 30)
    pts = np.c_[np.zeros_like(ys), ys]
    at10 = hand_forces(hp.hand, pts, hp.object_radius, 10.0)
    assert at10.ok.all() and (at10.contacts == 0).all()
    at125 = hand_forces(hp.hand, pts[:1], hp.object_radius, 12.5)
    assert (at125.contacts[:, 0] > 0).all() and at125.force[0, 1] < 0


# ---- configuration ------------------------------------------------------------------------------
BASE = P44.read_text()


@pytest.mark.parametrize(
    "old, new, path",
    [
        ("  mu: 0.5 ", "  mu: -0.5 ", "friction.mu"),
        ("  mu: 0.5 ", "  mu: [0.5, 0.5] ", "friction.mu"),
        ("  mu: 0.5 ", "  mu: [0.5, -1, 0.5] ", "friction.mu[1]"),
        ("  palm_mu: 0.5", "  palm_mu: -2", "friction.palm_mu"),
        ("  object_rotation: free", "  object_rotation: spinning", "friction.object_rotation"),
        ("  palm_mu: 0.5", "  palm_mu: 0.5\n  muu: 1", "friction.muu"),
        ("  increment_N: 0.1", "  increment_N: 0", "pullout.increment_N"),
    ],
)
def test_bad_friction_config(old, new, path):
    assert old in BASE
    assert_config_error(hand_problem_from_text, BASE.replace(old, new, 1), path)


def test_per_phalanx_friction():
    hpx = hand_problem_from_text(BASE.replace("  mu: 0.5 ", "  mu: [0.2, 0.4, 0.8] ", 1))
    np.testing.assert_array_equal(hpx.friction.mu[1], [0.2, 0.4, 0.8])
    assert hpx.friction.palm_mu == 0.5


def test_cli_friction(tmp_path, capsys):
    text = BASE.replace("  x_mm: [-60, 60, 25]", "  x_mm: [-50, 50, 6]").replace(
        "  y_mm: [22, 110, 23]", "  y_mm: [25, 100, 6]"
    )
    prob = tmp_path / "p.yaml"
    prob.write_text(text)
    out = tmp_path / "out"
    assert (
        main(["pullout", str(prob), "--friction", "0.5", "--angles-deg", "0,30", "--locked", "2", "--out", str(out)])
        == 0
    )
    names = sorted(x.name for x in out.iterdir())
    assert names == ["pullout.csv", "pullout.json", "pullout_polar.png", "trajectories.csv", "trajectories.png"]
    data = json.loads((out / "pullout.json").read_text())
    assert len(data["runs"]) == 4 and data["runs"][2]["palm_mu"] == 0.5
    assert all(len(run["pullout_N"]) == 2 for run in data["runs"])
    import pandas as pd

    tr = pd.read_csv(out / "trajectories.csv")
    assert set(tr["f1p1_state"]) <= {"separated", "stick", "slip"} and (tr["residual"] <= 1e-9).all()
    capsys.readouterr()
    assert main(["pullout", str(prob), "--friction", "0.5", "--angles-deg", "30", "--json"]) == 0
    js = json.loads(capsys.readouterr().out)
    assert [run["label"] for run in js["runs"]] == [
        "μ=0, joints free",
        "μ=0, joint 2 locked",
        "μ=0.5, joints free",
        "μ=0.5, joint 2 locked",
    ]
    assert js["runs"][2]["pullout_N"][0] > js["runs"][0]["pullout_N"][0] > 0
    assert main(["pullout", str(prob), "--friction", "-1"]) == 2
    assert "--friction" in capsys.readouterr().err
