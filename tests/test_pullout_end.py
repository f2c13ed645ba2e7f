"""The frictionless pullout force's derivatives where its branch ends smoothly (analyses.fold).

Each derivative is checked against central differences of the branch's end located afresh for the
changed design (from the nominal pull's last equilibrium): a contact losing its force (Study II's
33 mm hand at 30°) and the object lifting off the palm (the 60 mm hand at 45°); the fold's formula
on a force field whose fold is known in closed form.
"""

from __future__ import annotations

import copy

import numpy as np
import pytest
import yaml
from conftest import ROOT

from finger_opt.analyses.fold import BranchEnd, HandState, end_derivatives, locate_branch_end
from finger_opt.objectives.evaluation import DesignEvaluation
from finger_opt.objectives.gradients import GradientContext, metric_gradient
from finger_opt.objectives.registry import resolve
from finger_opt.studies import parameters as P
from finger_opt.studies.sensitivity import directions

PARAMS = [
    "hand.finger.links_mm[1]",
    "hand.finger.pulley_radii_mm[0]",
    "tendon_N",
    "hand.base_spacing_mm",
    "hand.finger.preload_deg[2]",
]


@pytest.mark.parametrize(
    "problem, angle, kind", [("aukes2014_spacing_33.yaml", 30.0, "event"), ("aukes2014_spacing_60.yaml", 45.0, "palm")]
)
def test_pullout_derivative_against_the_end_located_again(problem, angle, kind):
    data = yaml.safe_load((ROOT / "problems" / problem).read_text())
    data["pullout"]["angles_deg"] = [angle]
    ev = DesignEvaluation.of(data, "hand")
    ctx = GradientContext(ev, directions(data, "hand", PARAMS))
    g = metric_gradient(resolve(f"pullout_N[{angle:g}]", "hand", "t"), ctx)
    assert g.differentiable().all(), g.kinks
    run = ev.pullout_run
    start = run.paths[0][-1][1:]
    end = locate_branch_end(run.hand, ev.problem.object_radius, ev.problem.tendon, start, np.radians(angle))
    assert end.ok and end.kind == kind
    assert run.force[0] <= end.s <= run.force[0] + ev.problem.force_tol  # the bisection's bracket
    for j, p in enumerate(PARAMS):
        v0 = float(P.get_path(data, P.parse_path(p)))
        h = 1e-4 * max(abs(v0), 1.0)
        s = []
        for sign in (1, -1):
            d = copy.deepcopy(data)
            P.set_path(d, P.parse_path(p), v0 + sign * h)
            pr = DesignEvaluation.of(d, "hand").problem
            e = locate_branch_end(pr.hand, pr.object_radius, pr.tendon, start, np.radians(angle))
            assert e.ok and e.kind == kind
            s.append(e.s)
        assert (s[0] - s[1]) / (2 * h) == pytest.approx(g.plus[0, j], rel=1e-6, abs=1e-9), p


def test_fold_formula_on_a_known_fold():
    """F(x) = (−k x, −(A − B (y − y0)²)): pulled along +y, s = A − B (y − y0)² peaks at y0 (J singular
    there); ds*/dA = 1, ds*/dB = 0, ds*/dy0 = 0 (by the formula, with the fold's left null vector)."""
    k, A, B, y0 = 50.0, 3.0, 200.0, 0.05
    J = np.array([[-k, 0.0], [0.0, 0.0]])  # ∂F/∂x at the fold (y = y0)
    st = HandState(np.array([0.0, y0]), np.array([0.0, -A]), J, [], [], True)
    end = BranchEnd(True, "", "fold", st.x, A, st, w=np.linalg.svd(J)[0][:, -1])
    dF = np.array([[0.0, 0.0, 0.0], [-1.0, 0.0, -2 * B * 0.0]])  # ∂F/∂(A, B, y0) at y = y0
    ds = end_derivatives(None, end, 0.0, dF, [], np.zeros(3))[0]
    assert ds == pytest.approx([1.0, 0.0, 0.0])
