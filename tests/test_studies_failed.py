"""A solver that does not converge is a ``failed`` design, not an ``infeasible`` one (issue 16, item 8)."""

import copy
import dataclasses

import numpy as np
from conftest import ROOT

from finger_opt.config.yaml_io import load_yaml
from finger_opt.objectives import evaluate, resolve

PINCH = load_yaml(ROOT / "problems" / "aukes2014_pinch.yaml")
HAND = load_yaml(ROOT / "problems" / "aukes2014_hand_search.yaml")


def _not_converging(monkeypatch):
    """The real solver, with its answer marked not converged (as the solver reports one that is not)."""
    import finger_opt.analyses.brakes as B
    import finger_opt.analyses.equilibrium as A
    import finger_opt.statics.equilibrium as E

    real = E.solve_equilibrium

    def solve(*a, **kw):
        return dataclasses.replace(real(*a, **kw), converged=False, reason="polish did not converge")

    monkeypatch.setattr(E, "solve_equilibrium", solve)
    monkeypatch.setattr(B, "solve_equilibrium", solve)
    monkeypatch.setattr(A, "solve_equilibrium", solve)


def test_not_converged_is_failed(monkeypatch):
    _not_converging(monkeypatch)
    refs = [resolve("tip_force_N", "finger", "m"), resolve("tendon_travel_mm", "finger", "m")]
    res = evaluate(PINCH, "finger", refs)
    assert res.status == "failed"
    assert res.reason == "tip_force_N: no equilibrium: polish did not converge"
    assert res.values["tip_force_N"] is None and res.values["tendon_travel_mm"] > 0
    # the brake analysis locks at the same equilibrium: failed too, with its reason
    res = evaluate(PINCH, "finger", [resolve("brake_torque_total_Nm", "finger", "m")])
    assert res.status == "failed" and "not a converged equilibrium: polish did not converge" in res.reason


def test_hand_not_converged_is_failed(monkeypatch):
    import finger_opt.analyses.field as F
    import finger_opt.analyses.field_analysis as FA

    real = F.hand_forces

    def forces(*a, **kw):
        hf = real(*a, **kw)
        return dataclasses.replace(
            hf, ok=np.zeros_like(hf.ok), reason=["finger 1: polish did not converge"] * len(hf.ok)
        )

    monkeypatch.setattr(F, "hand_forces", forces)
    monkeypatch.setattr(FA, "hand_forces", forces)
    res = evaluate(HAND, "hand", [resolve("pull_in_N", "hand", "m")])
    assert res.status == "failed" and "finger 1: polish did not converge" in res.reason


def test_object_in_the_way_is_still_infeasible():
    """An object that overlaps the finger is the design's problem: infeasible, as before."""
    d = copy.deepcopy(PINCH)
    d["object"]["center_mm"] = [40, 20]
    res = evaluate(d, "finger", [resolve("tip_force_N", "finger", "m")])
    assert res.status == "infeasible" and "overlaps" in res.reason


def test_failed_designs_drawn_as_such(tmp_path, monkeypatch):
    """The table, the report's counts and the plots keep failed designs apart from infeasible ones."""
    from finger_opt.report.study import write_report
    from finger_opt.report.study_plots import STYLE
    from finger_opt.studies.decision import design_class
    from finger_opt.studies.spec import study_from_text
    from finger_opt.studies.sweep import run_sweep

    _not_converging(monkeypatch)
    text = f"""
name: failing
problem: {ROOT / "problems" / "aukes2014_pinch.yaml"}
parameters:
  - {{path: beta1, values: [-0.5, 0.7]}}
metrics: [tip_force_N, tendon_travel_mm]
objectives: {{tip_force_N: maximize, tendon_travel_mm: minimize}}
report: {{designs: false}}
"""
    out = run_sweep(study_from_text(text), tmp_path, progress=False, views=False)
    assert out.table["status"].tolist() == ["infeasible", "failed"]
    write_report(out.folder, designs=False)
    md = (tmp_path / "failing" / "report.md").read_text()
    assert "1 infeasible" in md and "1 failed" in md
    assert design_class(out.table, ["beta1"]).tolist() == ["infeasible", "failed"]
    # the plots have a legend entry of their own for failed designs
    assert STYLE["failed"]["label"] != STYLE["infeasible"]["label"]
