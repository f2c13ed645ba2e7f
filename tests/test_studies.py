"""Sweeps, searches, metrics, parameters and reports (issue 6)."""

import copy

import numpy as np
import pandas as pd
import pytest
from conftest import ROOT
from hypothesis import given, settings
from hypothesis import strategies as st

from finger_opt.cli import main
from finger_opt.config.yaml_io import load_yaml
from finger_opt.errors import ConfigError
from finger_opt.objectives import evaluate, resolve
from finger_opt.objectives.evaluation import PointResult
from finger_opt.report.study import write_report
from finger_opt.studies import parameters as P
from finger_opt.studies.results import pareto_mask, read_table
from finger_opt.studies.search import run_search
from finger_opt.studies.spec import study_from_text
from finger_opt.studies.sweep import run_sweep

PINCH = load_yaml(ROOT / "problems" / "aukes2014_pinch.yaml")
HAND = load_yaml(ROOT / "problems" / "aukes2014_hand_search.yaml")
FOCUS = load_yaml(ROOT / "problems" / "zayas1992_robust_50deg.yaml")


def small_focus():
    d = copy.deepcopy(FOCUS)
    d["focus"]["map"] = {"half_width_radii": 0.3, "points": 41}
    d["focus"]["rotation_deg"] = {"start": 50, "stop": 0, "count": 3}
    return d


SWEEP = """
name: {name}
problem: {problem}
parameters:
  - {{path: beta1, values: [0.5, 0.7, 0.9]}}
  - {{path: tendon_N, values: [15, 25]}}
metrics: [tip_force_N, brake_volume_mm3, tendon_travel_mm]
objectives: {{tip_force_N: maximize, brake_volume_mm3: minimize}}
report: {{designs: false}}
"""


def sweep_study(name="s", **kw):
    return study_from_text(SWEEP.format(name=name, problem=ROOT / "problems" / "aukes2014_pinch.yaml"), **kw)


# ---- parameters -----------------------------------------------------------------------------------
def test_parse_path():
    assert P.parse_path("hand.finger.links_mm[2]") == ("hand", "finger", "links_mm", 2)
    assert P.parse_path("tendon_N") == ("tendon_N",)
    with pytest.raises(ValueError):
        P.parse_path("hand..finger")


@pytest.mark.parametrize(
    "path,needle",
    [
        ("hand.fingr.links_mm[0]", "no key 'fingr' at hand"),
        ("hand.finger.links_mm[3]", "index 3 is out of range"),
        ("hand.finger.links_mm", "is a list: name one item"),
        ("hand.finger.stiffness_Nm_per_rad[1]", "is a single value in the base problem"),
        ("object.radius_mm[0]", "is not a list"),
        ("name", "is not a number"),
    ],
)
def test_bad_direct_paths(path, needle):
    with pytest.raises(ConfigError) as e:
        P.check_direct_path(path, HAND, "hand", "parameters[0].path")
    assert e.value.path == "parameters[0].path" and needle in e.value.message


def test_direct_paths_ok():
    assert P.check_direct_path("hand.finger.links_mm[2]", HAND, "hand", "p").base == 28
    assert P.check_direct_path("hand.base_spacing_mm", HAND, "hand", "p").base == 33
    # a schema field the base file leaves at its default is a valid parameter
    assert P.check_direct_path("acquisition.goal_gap_mm", HAND, "hand", "p").base is None
    assert P.check_direct_path("field.x_mm[2]", HAND, "hand", "p").kind == "float"


def test_pulley_ratios_keep_tendon_travel():
    f = HAND["hand"]["finger"]
    s0 = P.tendon_travel_mm(f)
    out = P.apply(HAND, "hand", {"beta1": 0.5, "beta2": 0.9})
    g = out["hand"]["finger"]
    r = g["pulley_radii_mm"]
    assert r[1] / r[0] == pytest.approx(0.5) and r[2] / r[1] == pytest.approx(0.9)
    assert P.tendon_travel_mm(g) == pytest.approx(s0, rel=1e-12)
    assert HAND["hand"]["finger"]["pulley_radii_mm"] == [12, 8.4, 3.5]  # base untouched
    # the paper's design: beta = 0.7, 0.42 are Table 3's radii (to its rounding)
    b = P.derived_values(f)["beta"]
    assert b[0] == pytest.approx(0.7) and b[1] == pytest.approx(0.42, abs=0.005)
    # explicit travel, no ratio: every radius scales alike
    g2 = P.apply(HAND, "hand", {"tendon_travel_mm": 2 * s0})["hand"]["finger"]
    assert np.allclose(g2["pulley_radii_mm"], [24, 16.8, 7.0])


def test_phalanx_ratio_and_length():
    g = P.apply(HAND, "hand", {"phalanx_ratio": 0.5})["hand"]["finger"]
    L = g["links_mm"]
    assert sum(L) == pytest.approx(125) and L[1] / L[0] == pytest.approx(0.5) and L[2] / L[1] == pytest.approx(0.5)
    g = P.apply(HAND, "hand", {"finger_length_mm": 250})["hand"]["finger"]
    assert np.allclose(g["links_mm"], [114, 80, 56])
    g = P.apply(HAND, "hand", {"finger_length_mm": 100, "phalanx_ratio": 1.0})["hand"]["finger"]
    assert np.allclose(g["links_mm"], [100 / 3] * 3)


def test_derived_and_direct_compose_and_conflict():
    # direct joint limits change eq. 36's weights; beta1 is then taken at the new travel's shape
    out = P.apply(HAND, "hand", {"hand.finger.joint_limits_deg[0][1]": 90, "beta1": 0.6})
    g = out["hand"]["finger"]
    assert g["joint_limits_deg"][0] == [0, 90]
    assert P.tendon_travel_mm(g) == pytest.approx(P.tendon_travel_mm(HAND["hand"]["finger"]))
    with pytest.raises(ConfigError, match="conflicts with the direct parameter"):
        P.check_derived("beta1", HAND, "hand", "parameters[1].path", ["hand.finger.pulley_radii_mm[0]"])
    with pytest.raises(ConfigError, match="beta1..beta2"):
        P.check_derived("beta3", HAND, "hand", "p", [])
    with pytest.raises(ConfigError, match="needs a finger design"):
        P.check_derived("beta1", FOCUS, "focus", "p", [])


# ---- metrics (their contract and golden values: test_metrics.py) ------------------------------------
def test_metric_infeasible_is_data():
    d = copy.deepcopy(PINCH)
    d["finger"]["links_mm"][1] = -3
    res = evaluate(d, "finger", [resolve("tip_force_N", "finger", "m")])
    assert res.status == "infeasible" and "finger.links_mm[1]: must be > 0" in res.reason
    assert res.values == {"tip_force_N": None}
    refs = [resolve("brake_torque_Nm[7]", "finger", "m")]
    res = evaluate(PINCH, "finger", refs)
    assert res.status == "infeasible" and "joint 7 does not exist" in res.reason


@pytest.mark.parametrize(
    "label,kind,needle",
    [
        ("pull_in", "hand", "unknown metric 'pull_in'"),
        ("pull_in_N", "finger", "needs a hand problem"),
        ("pullout_N", "hand", "takes an argument"),
        ("pullout_N[x]", "hand", "must be a number"),
        ("brake_torque_Nm[1.5]", "finger", "whole number"),
        ("tip_force_N[2]", "finger", "takes no argument"),
    ],
)
def test_metric_names_rejected(label, kind, needle):
    with pytest.raises(ConfigError) as e:
        resolve(label, kind, "metrics[0]")
    assert e.value.path == "metrics[0]" and needle in e.value.message


# ---- study files ---------------------------------------------------------------------------------
BAD = [
    (
        "  - {path: beta1, values: [0.5, 0.7, 0.9]}",
        "  - {path: hand.fingr.x, values: [1]}",
        "parameters[0].path",
        "unknown parameter path",
    ),
    (
        "  - {path: beta1, values: [0.5, 0.7, 0.9]}",
        "  - {path: beta1, values: []}",
        "parameters[0].values",
        "empty grid",
    ),
    (
        "  - {path: beta1, values: [0.5, 0.7, 0.9]}",
        "  - {path: beta1, start: 1, stop: 2}",
        "parameters[0].count",
        "required key is missing",
    ),
    ("metrics: [tip_force_N,", "metrics: [tip_force,", "metrics[0]", "unknown metric"),
    ("{tip_force_N: maximize,", "{tip_force_N: maximise,", "objectives.tip_force_N", "must be one of"),
    ("report:", "reprot:", "reprot", "unknown key"),
    ("name: bad", "name: a/b", "name", "String should match"),
]


@pytest.mark.parametrize("old,new,path,needle", BAD)
def test_bad_study_files(tmp_path, old, new, path, needle):
    text = SWEEP.format(name="bad", problem=ROOT / "problems" / "aukes2014_pinch.yaml").replace(old, new)
    assert new in text
    with pytest.raises(ConfigError) as e:
        study_from_text(text)
    assert e.value.path == path and needle in e.value.message


def test_bad_study_file_cli_exit_2(tmp_path, capsys):
    f = tmp_path / "s.yaml"
    f.write_text(
        SWEEP.replace("tip_force_N,", "tip_force,").format(name="x", problem=ROOT / "problems" / "aukes2014_pinch.yaml")
    )
    assert main(["sweep", str(f), "--results-dir", str(tmp_path / "r")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("finger-opt: metrics[0]: unknown metric")
    assert not (tmp_path / "r").exists()


def test_grid_and_points():
    s = sweep_study()
    assert s.n_points == 6
    pts = list(s.points())
    assert pts[1] == (1, {"beta1": 0.5, "tendon_N": 25})
    s2 = study_from_text(
        SWEEP.replace("values: [15, 25]", "start: 10, stop: 1000, count: 3, scale: log").format(
            name="g", problem=ROOT / "problems" / "aukes2014_pinch.yaml"
        )
    )
    assert np.allclose(s2.grids[1], [10, 100, 1000])


# ---- sweeps ---------------------------------------------------------------------------------------
def _values(df):
    return df.drop(columns=["seconds", "worker"], errors="ignore").reset_index(drop=True)


def test_sweep_equals_point_by_point(tmp_path):
    s = sweep_study("eq")
    out = run_sweep(s, tmp_path, progress=False, views=False)
    assert out.counts["done"] == 6 and len(out.table) == 6
    for _, row in out.table.iterrows():
        values = {p.path: row[p.path] for p in s.parameters}
        ref = evaluate(s.point_problem(values), s.kind, s.metrics)
        for m in s.metrics:
            assert row[m.label] == pytest.approx(ref.values[m.label], rel=1e-9, abs=1e-12)
        assert row["status"] == ref.status and row["hash"] == P.config_hash(s.point_problem(values))
    disk = read_table(tmp_path / "eq")
    pd.testing.assert_frame_equal(_values(disk), _values(out.table), check_dtype=False)
    assert (tmp_path / "eq" / "results.csv").is_file() and (tmp_path / "eq" / "study.yaml").is_file()


def test_sweep_resume_gives_same_table(tmp_path):
    s = sweep_study("res")
    first = run_sweep(s, tmp_path / "a", progress=False, views=False, max_points=2)
    assert first.counts["done"] == 2 and first.counts["pending"] == 4
    second = run_sweep(s, tmp_path / "a", progress=False, views=False)
    assert second.evaluated == 4
    full = run_sweep(s, tmp_path / "b", progress=False, views=False)
    pd.testing.assert_frame_equal(_values(second.table), _values(full.table))
    third = run_sweep(s, tmp_path / "a", progress=False, views=False)
    assert third.evaluated == 0


def test_changed_sweep_refused_then_restart(tmp_path):
    run_sweep(sweep_study("chg"), tmp_path, progress=False, views=False, max_points=1)
    other = study_from_text(
        SWEEP.replace("[15, 25]", "[15, 30]").format(name="chg", problem=ROOT / "problems" / "aukes2014_pinch.yaml")
    )
    with pytest.raises(ConfigError, match="different sweep named 'chg'"):
        run_sweep(other, tmp_path, progress=False, views=False)
    out = run_sweep(other, tmp_path, progress=False, views=False, restart=True)
    assert out.counts["done"] == 6 and 30 in out.table["tendon_N"].tolist()


def test_infeasible_points_recorded(tmp_path):
    text = SWEEP.format(name="inf", problem=ROOT / "problems" / "aukes2014_pinch.yaml").replace(
        "[0.5, 0.7, 0.9]", "[-0.5, 0.7]"
    )
    out = run_sweep(study_from_text(text), tmp_path, progress=False, views=False)
    bad = out.table[out.table["beta1"] < 0]
    assert len(bad) == 2 and (bad["status"] == "infeasible").all()
    assert bad["reason"].str.contains("beta1: must be > 0").all()
    assert (out.table[out.table["beta1"] > 0]["status"] == "ok").all()


def test_sweep_workers_equal_inline(tmp_path):
    s = sweep_study("wk")
    one = run_sweep(s, tmp_path / "1", progress=False, views=False)
    two = run_sweep(s, tmp_path / "2", workers=2, progress=False, views=False)
    pd.testing.assert_frame_equal(_values(one.table), _values(two.table))


def test_local_store_refuses_second_coordinator(tmp_path):
    from finger_opt.studies.runner import LocalLock

    with LocalLock(tmp_path / "lk"):
        with pytest.raises(ConfigError, match="another run is using"):
            with LocalLock(tmp_path / "lk"):
                pass


# ---- Pareto ---------------------------------------------------------------------------------------
def _brute(v, dirs):
    s = np.array([-1 if d == "maximize" else 1 for d in dirs])
    c = v * s
    out = []
    for i in range(len(c)):
        if np.isnan(c[i]).any():
            out.append(False)
            continue
        dom = False
        for j in range(len(c)):
            if j != i and not np.isnan(c[j]).any() and np.all(c[j] <= c[i]) and np.any(c[j] < c[i]):
                dom = True
                break
        out.append(not dom)
    return np.array(out)


@settings(max_examples=60, deadline=None)
@given(st.integers(1, 40), st.integers(1, 4), st.data())
def test_pareto_equals_brute_force(m, k, data):
    vals = np.array(
        data.draw(
            st.lists(
                st.lists(st.sampled_from([0.0, 1.0, 2.0, 3.0, np.nan]), min_size=k, max_size=k), min_size=m, max_size=m
            )
        )
    )
    dirs = data.draw(st.lists(st.sampled_from(["maximize", "minimize"]), min_size=k, max_size=k))
    assert np.array_equal(pareto_mask(vals, dirs), _brute(vals, dirs))


# ---- searches ------------------------------------------------------------------------------------
SEARCH = """
name: {name}
problem: {problem}
metrics: [tip_force_N, brake_volume_mm3]
objectives: {{tip_force_N: maximize, brake_volume_mm3: minimize}}
constraints: [{{metric: brake_volume_mm3, max: 5000}}]
search:
  parameters:
    - {{path: beta1, low: 0.4, high: 1.1}}
    - {{path: tendon_N, low: 10, high: 30, step: 1}}
    - {{path: brakes.max_layers, type: int, low: 8, high: 16}}
  sampler: {sampler}
  population_size: 4
  n_trials: 8
  seed: 3
report: {{designs: false}}
"""


def search_study(name, sampler="nsga2"):
    return study_from_text(
        SEARCH.format(name=name, sampler=sampler, problem=ROOT / "problems" / "aukes2014_pinch.yaml")
    )


def test_search_runs_resumes_and_respects_constraints(tmp_path):
    s = search_study("srch")
    out = run_search(s, tmp_path, n_trials=5, progress=False)
    assert len(out.table) == 5
    more = run_search(s, tmp_path, progress=False)
    assert more.evaluated == 3 and len(more.table) == 8
    t = more.table
    front = t[t["pareto"]]
    assert (front["brake_volume_mm3"] <= 5000).all()
    assert ((t["status"] == "ok") & ~t["feasible"]).eq((t["status"] == "ok") & (t["brake_volume_mm3"] > 5000)).all()
    assert (more.table["brakes.max_layers"] == more.table["brakes.max_layers"].round()).all()
    # every recorded design is what its parameters give
    row = more.table.iloc[0]
    values = {p.path: (int(row[p.path]) if p.kind == "int" else float(row[p.path])) for p in s.search}
    ref = evaluate(s.point_problem(values), s.kind, s.metrics)
    assert row["tip_force_N"] == pytest.approx(ref.values["tip_force_N"])
    write_report(tmp_path / "srch")
    rep = (tmp_path / "srch" / "report.html").read_text()
    assert "<table" in rep and 'src="http' not in rep and "data:image/png;base64" in rep
    assert (tmp_path / "srch" / "importances.json").is_file()


def test_search_needs_search_block(tmp_path):
    with pytest.raises(ConfigError, match="no search: block"):
        run_search(sweep_study("nos"), tmp_path, progress=False)


def test_report_files(tmp_path):
    s = sweep_study("rep")
    run_sweep(s, tmp_path, progress=False)
    write_report(tmp_path / "rep")
    md = (tmp_path / "rep" / "report.md").read_text()
    assert "## The front" in md and "plots/pareto.png" in md
    assert (tmp_path / "rep" / "plots" / "metrics.png").stat().st_size > 1000
    assert main(["report", str(tmp_path / "rep"), "--no-designs"]) == 0


def test_point_result_roundtrip():
    r = PointResult({"a": 1.0, "b": None}, "infeasible", "b: why", 0.5)
    assert PointResult.from_dict(r.to_dict()) == r


def test_local_sigkill_then_rerun_finishes(tmp_path):
    """The embedded store: a killed run's points are taken up again by the next run (it holds the lock)."""
    import os
    import signal
    import subprocess
    import sys
    import time

    f = tmp_path / "k.yaml"
    f.write_text(
        SWEEP.format(name="kill", problem=ROOT / "problems" / "aukes2014_pinch.yaml").replace(
            "values: [15, 25]", "start: 10, stop: 40, count: 40"
        )
    )
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    cmd = [sys.executable, "-m", "finger_opt", "sweep", str(f), "--results-dir", str(tmp_path), "--no-report"]
    p = subprocess.Popen(cmd, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    db = tmp_path / "kill" / "study.db"
    import sqlite3

    deadline = time.time() + 120
    while time.time() < deadline:
        time.sleep(0.05)
        if db.exists():
            try:
                n = (
                    sqlite3.connect(db)
                    .execute("select count(*) from finger_opt_points where status='done'")
                    .fetchone()[0]
                )
            except sqlite3.Error:
                continue
            if n >= 3:
                break
    p.send_signal(signal.SIGKILL)
    p.wait()
    q = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=300)
    assert q.returncode == 0, q.stderr
    rows = sqlite3.connect(db).execute("select status, count(*) from finger_opt_points group by status").fetchall()
    assert rows == [("done", 120)]
    df = read_table(tmp_path / "kill")
    assert len(df) == 120 and df["index"].is_unique


def test_categorical_search_parameter(tmp_path):
    text = SEARCH.format(name="cat", sampler="random", problem=ROOT / "problems" / "aukes2014_pinch.yaml")
    text = text.replace(
        "    - {path: brakes.max_layers, type: int, low: 8, high: 16}",
        "    - {path: finger.flexion, choices: [ccw, cw]}\n"
        "    - {path: finger.stiffness_Nm_per_rad, choices: [0.05, [0.063, 0.063, 0.04]]}",
    )
    s = study_from_text(text)
    assert [p.kind for p in s.search] == ["float", "float", "categorical", "categorical"]
    out = run_search(s, tmp_path, n_trials=6, progress=False, views=False)
    assert set(out.table["finger.flexion"]) <= {"ccw", "cw"}
    assert out.table["status"].isin(["ok", "infeasible"]).all(), out.table["reason"].tolist()
    assert (out.table["status"] == "ok").sum() >= 3
    with pytest.raises(ConfigError, match="no key 'flexon'"):
        study_from_text(text.replace("finger.flexion", "finger.flexon"))


@pytest.mark.parametrize(
    "args,needle",
    [
        (["--workers", "0"], "--workers: must be >= 1"),
        (["--storage", "mysql://x"], "--storage: must be a postgresql://"),
        (
            ["--storage", "postgresql://nobody@127.0.0.1:1/x"],
            "--storage: cannot open postgresql://nobody@127.0.0.1:1/x",
        ),
        (["--stale-after", "0"], "--stale-after: must be > 0"),
    ],
)
def test_bad_run_arguments_exit_2(tmp_path, capsys, args, needle):
    f = tmp_path / "s.yaml"
    f.write_text(SWEEP.format(name="args", problem=ROOT / "problems" / "aukes2014_pinch.yaml"))
    assert main(["sweep", str(f), "--results-dir", str(tmp_path / "r"), *args]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and needle in err[0]
    assert not (tmp_path / "r" / "args" / "results.csv").exists()


@settings(max_examples=80, deadline=None)
@given(
    st.lists(st.floats(0.1, 3.0), min_size=2, max_size=2),
    st.floats(20.0, 120.0),
    st.lists(st.floats(10.0, 150.0), min_size=3, max_size=3),
    st.floats(0.3, 1.5),
    st.floats(60.0, 300.0),
)
def test_derived_parameters_property(betas, travel, ranges, alpha, length):
    """Random designs: the derived parameters hold exactly what they promise, together."""
    d = copy.deepcopy(HAND)
    d["hand"]["finger"]["joint_limits_deg"] = [[0, ranges[0]], [-10, ranges[1] - 10], [0, ranges[2]]]
    vals = {
        "beta1": betas[0],
        "beta2": betas[1],
        "tendon_travel_mm": travel,
        "phalanx_ratio": alpha,
        "finger_length_mm": length,
    }
    f = P.apply(d, "hand", vals)["hand"]["finger"]
    r, L = f["pulley_radii_mm"], f["links_mm"]
    assert r[1] / r[0] == pytest.approx(betas[0]) and r[2] / r[1] == pytest.approx(betas[1])
    assert P.tendon_travel_mm(f) == pytest.approx(travel, rel=1e-12)
    assert sum(L) == pytest.approx(length) and L[1] / L[0] == pytest.approx(alpha)
    assert all(x > 0 for x in r + L)


def test_search_with_two_workers(tmp_path):
    s = search_study("srch2", sampler="random")
    out = run_search(s, tmp_path, n_trials=4, workers=2, progress=False, views=False)
    assert len(out.table) == 4 and out.table["index"].is_unique


def test_focus_sweep(tmp_path):
    text = f"""
name: focus_mu
problem: {ROOT / "problems" / "zayas1992_robust_50deg.yaml"}
parameters:
  - {{path: focus.friction, values: [0.4, 0.59, 0.8]}}
metrics: [stable_area_mm2, net_sas_area_mm2, robust_max_moment_Nm]
report: {{designs: false}}
"""
    s = study_from_text(text, problem_data=small_focus())
    out = run_sweep(s, tmp_path, progress=False)
    t = out.table
    assert (t["status"] == "ok").all(), t["reason"].tolist()
    # more friction never shrinks the stable region (the friction cones only widen)
    assert np.all(np.diff(t["stable_area_mm2"].to_numpy()) >= 0)
    write_report(tmp_path / "focus_mu")
    assert (tmp_path / "focus_mu" / "report.html").is_file()
