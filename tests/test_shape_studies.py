"""Studies on shaped objects and profiled phalanges: the object's shape parameters and profile
vertices swept by path, the derived flat distal pad, sweeps and reports on a box end to end, and the
analyses that still need a circle or capsules refusing in one line."""

from __future__ import annotations

import copy
import json

import numpy as np
import pytest
from conftest import ROOT

from finger_opt.cli import main
from finger_opt.config.problem import problem_from_text
from finger_opt.config.yaml_io import load_yaml
from finger_opt.errors import ConfigError
from finger_opt.model.finger_object import boundary
from finger_opt.objectives import evaluate, resolve
from finger_opt.report.study import write_report
from finger_opt.studies import parameters as P
from finger_opt.studies.spec import study_from_text
from finger_opt.studies.sweep import run_sweep
from finger_opt.studies.views import load_view


def dump_yaml(data: dict) -> str:
    import yaml

    return yaml.safe_dump(data, sort_keys=False)


PINCH = load_yaml(ROOT / "problems" / "aukes2014_pinch.yaml")
HAND = load_yaml(ROOT / "problems" / "aukes2014_spacing_33.yaml")
BOX = {"shape": "box", "size_mm": [40, 40], "corner_radius_mm": 2, "center_mm": [5, 90], "angle_deg": 20}


def box_pinch() -> dict:
    d = copy.deepcopy(PINCH)
    d["object"] = dict(BOX)
    return d


def test_the_objects_shape_and_the_profiles_are_parameters_by_path():
    """``object.angle_deg``, ``object.size_mm[0]``, ``object.corner_radius_mm`` and a profile's vertex
    coordinate are numbers of the file a study can set; a list index the base lacks is refused."""
    base = box_pinch()
    assert P.check_direct_path("object.angle_deg", base, "finger", "w").base == 20.0
    assert P.check_direct_path("object.size_mm[0]", base, "finger", "w").base == 40.0
    assert P.check_direct_path("object.corner_radius_mm", base, "finger", "w").base == 2.0
    pad = P.apply(base, "finger", {"finger.distal_pad_flat_mm": 3.0})
    assert P.check_direct_path("finger.profiles[2].vertices_mm[1][0]", pad, "finger", "w").base == 28.0
    with pytest.raises(ConfigError, match="not set in the base problem"):
        P.check_direct_path("finger.profiles[2].vertices_mm[1][0]", base, "finger", "w")
    turned = P.apply(base, "finger", {"object.angle_deg": 35.0, "object.size_mm[0]": 50.0})
    obj = problem_from_text(dump_yaml(turned)).object
    assert obj.angle == pytest.approx(np.radians(35.0), abs=1e-15)
    np.testing.assert_allclose(np.ptp(obj.vertices, axis=0), [0.046, 0.036], atol=1e-15)  # core: size − 2r


def test_the_flat_distal_pad_keeps_the_capsules_thickness_and_t0_is_the_capsule():
    """``finger.distal_pad_flat_mm = t`` writes the distal profile as the rectangle core
    [[0, −t], [L, −t], [L, t], [0, t]] grown by ρ − t: the pad's faces stay at v = ±ρ, its ends move
    in by t.  t = 0 writes no profile at all (the mapping is the base's); t ≥ ρ, another profile in the
    base, and a direct profile parameter beside it are refused naming the key."""
    assert P.apply(PINCH, "finger", {"finger.distal_pad_flat_mm": 0.0}) == PINCH
    assert P.check_derived("finger.distal_pad_flat_mm", PINCH, "finger", "w", []).base == 0.0
    data = P.apply(PINCH, "finger", {"finger.distal_pad_flat_mm": 4.0})
    assert data["finger"]["profiles"] == [
        None,
        None,
        {"vertices_mm": [[0.0, -4.0], [28.0, -4.0], [28.0, 4.0], [0.0, 4.0]], "radius_mm": 6.0},
    ]
    assert P.check_derived("finger.distal_pad_flat_mm", data, "finger", "w", []).base == 4.0  # read back
    prof = problem_from_text(dump_yaml(data)).design.profiles[2]
    ring = boundary(prof.vertices, prof.radius, per_turn=720)
    np.testing.assert_allclose([ring[:, 1].min(), ring[:, 1].max()], [-0.010, 0.010], atol=1e-15)
    np.testing.assert_allclose([ring[:, 0].min(), ring[:, 0].max()], [-0.006, 0.034], atol=1e-15)
    back = P.apply(data, "finger", {"finger.distal_pad_flat_mm": 0.0})
    assert "profiles" not in back["finger"] and back == PINCH
    with pytest.raises(ConfigError, match=r"^finger\.distal_pad_flat_mm: must be >= 0 and < the pad radius 10"):
        P.apply(PINCH, "finger", {"finger.distal_pad_flat_mm": 10.0})
    other = copy.deepcopy(data)
    other["finger"]["profiles"][2]["vertices_mm"][1] = [27.0, -4.0]
    with pytest.raises(ConfigError, match="another outline than a flat pad"):
        P.check_derived("finger.distal_pad_flat_mm", other, "finger", "w", [])
    with pytest.raises(ConfigError, match="both set profiles"):
        P.check_derived("finger.distal_pad_flat_mm", data, "finger", "w", ["finger.profiles[2].radius_mm"])
    # a hand: every finger gets the pad
    hand = P.apply(HAND, "hand", {"finger.distal_pad_flat_mm": 2.5})
    assert hand["hand"]["finger"]["profiles"][2]["radius_mm"] == 7.5


def test_a_flat_pad_sweep_at_t0_gives_todays_answers(tmp_path):
    """A sweep of the flat pad on the pinch: its t = 0 row is the bundled problem's answers to the bit,
    its t = 4 mm row another design's (the flat touches the sphere elsewhere)."""
    text = f"""
name: pad
problem: {ROOT / "problems" / "aukes2014_pinch.yaml"}
parameters:
  - {{path: finger.distal_pad_flat_mm, values: [0, 4]}}
metrics: [tip_force_N, contact_force_N, brake_torque_total_Nm]
objectives: {{tip_force_N: maximize}}
report: {{designs: false}}
"""
    s = study_from_text(text)
    out = run_sweep(s, tmp_path, progress=False, views=False)
    ref = evaluate(PINCH, "finger", s.metrics)
    t0 = out.table[out.table["finger.distal_pad_flat_mm"] == 0].iloc[0]
    t4 = out.table[out.table["finger.distal_pad_flat_mm"] == 4].iloc[0]
    for m in s.metrics:
        assert t0[m.label] == ref.values[m.label]
    assert t4["status"] == "ok" and t4["contact_force_N"] != t0["contact_force_N"]
    pt = evaluate(s.point_problem({"finger.distal_pad_flat_mm": 4.0}), "finger", s.metrics)
    assert t4["contact_force_N"] == pytest.approx(pt.values["contact_force_N"], rel=1e-12)


def test_a_sweep_over_a_boxs_orientation_and_size_with_its_report(tmp_path, capsys):
    """A sweep over a box's angle and width on the pinch finger, with a flat pad: every row is the
    point's own evaluation, the orientation changes the answers, the report's design pictures hold
    the box's outline (not a circle), and the analyses that need a circle (exact derivatives, refine)
    refuse the box in one line at ``object.shape``."""
    problem = tmp_path / "box.yaml"
    problem.write_text(dump_yaml(box_pinch()))
    text = f"""
name: boxes
problem: {problem}
parameters:
  - {{path: object.angle_deg, values: [0, 30]}}
  - {{path: "object.size_mm[0]", values: [40, 50]}}
  - {{path: finger.distal_pad_flat_mm, values: [3]}}
metrics: [tip_force_N, contact_force_N, brake_torque_total_Nm]
objectives: {{contact_force_N: maximize, brake_torque_total_Nm: minimize}}
"""
    (tmp_path / "boxes.yaml").write_text(text)
    s = study_from_text(text)
    out = run_sweep(s, tmp_path, progress=False)
    assert out.counts["done"] == 4 and (out.table["status"] == "ok").all()
    for _, row in out.table.iterrows():
        values = {p.path: row[p.path] for p in s.parameters}
        ref = evaluate(s.point_problem(values), s.kind, s.metrics)
        for m in s.metrics:
            assert row[m.label] == pytest.approx(ref.values[m.label], rel=1e-9, abs=1e-12)
    by_angle = out.table.groupby("object.angle_deg")["contact_force_N"].first()
    assert abs(by_angle[0.0] - by_angle[30.0]) > 1e-3
    res = tmp_path / "boxes"
    write_report(res, progress=False)
    assert (res / "report.html").is_file() and list((res / "plots").glob("design_*.png"))
    index = json.loads((res / "designs" / "index.json").read_text())
    stored = [v for v in index.values() if "file" in v]
    assert stored, index
    view = load_view(res / "designs" / stored[0]["file"])
    assert view.outline_object_mm is not None and np.isnan(view.radius_mm)
    row = out.table[out.table["hash"] == stored[0]["hash"]].iloc[0]
    placed = problem_from_text(dump_yaml(s.point_problem({p.path: float(row[p.path]) for p in s.parameters}))).object
    np.testing.assert_allclose(
        view.outline_object_mm, boundary(placed.world_vertices(), placed.radius, per_turn=128) * 1e3, atol=1e-9
    )
    sens = json.loads((res / "sensitivities.json").read_text())
    assert all("object.shape" in v["error"] for v in sens.values())
    capsys.readouterr()
    assert main(["refine", str(tmp_path / "boxes.yaml"), "--results-dir", str(tmp_path)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("finger-opt: object.shape:"), err


@pytest.mark.parametrize(
    "command,edit,key",
    [
        (["sensitivity"], "box", "object.shape"),
        (["tolerance"], "box", "object.shape"),
        (["sensitivity"], "pad", "finger.profiles"),
        (["tolerance"], "pad", "finger.profiles"),
        (["sensitivity", "--params", "finger.distal_pad_flat_mm"], "none", "--params"),
    ],
)
def test_derivatives_refuse_a_box_and_a_profile_in_one_line(tmp_path, capsys, command, edit, key):
    """Exact derivatives are the capsule's against a circle: on a box or with a profiled phalanx the
    sensitivity and tolerance commands refuse in one line naming the key (exit 2), and the flat pad is
    no differentiable parameter."""
    data = {"box": box_pinch(), "pad": P.apply(PINCH, "finger", {"finger.distal_pad_flat_mm": 4.0})}.get(
        edit, copy.deepcopy(PINCH)
    )
    data["tolerances"] = {"samples": 20, "seed": 1, "quantities": {"finger.links_mm": 0.2}}
    path = tmp_path / "p.yaml"
    path.write_text(dump_yaml(data))
    assert main([command[0], str(path), *command[1:]]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and key in err[0], err


def test_brake_metrics_on_a_box_are_the_brake_analysis():
    """The brake metrics of a box problem are the per-contact brake analysis's (no circle needed)."""
    from finger_opt.analyses.brakes import brakes_for_problem

    data = box_pinch()
    refs = [resolve("brake_torque_Nm[1]", "finger", "m"), resolve("brake_torque_total_Nm", "finger", "m")]
    r = evaluate(data, "finger", refs)
    assert r.status == "ok"
    req = brakes_for_problem(problem_from_text(dump_yaml(data))).required
    assert r.values["brake_torque_Nm[1]"] == pytest.approx(req[0], rel=1e-12)
    assert r.values["brake_torque_total_Nm"] == pytest.approx(req.sum(), rel=1e-12)
