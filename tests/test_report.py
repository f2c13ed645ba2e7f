"""Deciding from a study and its report (issue 13): constrained fronts, recommendations, the report
as a person sees it (parsed, and in a real headless Chromium)."""

import base64
import html.parser
import json
import subprocess
import sys

import numpy as np
import pandas as pd
import pytest
from cdp import Browser, chromium_path
from conftest import ROOT
from hypothesis import given, settings
from hypothesis import strategies as st

from finger_opt.cli import main
from finger_opt.errors import ConfigError
from finger_opt.report.study import write_report
from finger_opt.report.study_plots import STYLE, staircase, style
from finger_opt.studies.decision import annotate, decide, design_class, knee_of, scaled
from finger_opt.studies.results import read_table
from finger_opt.studies.spec import Constraint, linear_grid, load_study, study_from_text
from finger_opt.studies.sweep import run_sweep

PINCH = ROOT / "problems" / "aukes2014_pinch.yaml"
SMALL = f"""
name: {{name}}
problem: {PINCH}
parameters:
  - {{{{path: beta1, values: [0.5, 0.7, 0.9]}}}}
  - {{{{path: tendon_N, start: 15, stop: 25, count: 3}}}}
metrics: [tip_force_N, brake_volume_mm3, tendon_travel_mm]
objectives: {{{{tip_force_N: maximize, brake_volume_mm3: minimize}}}}
constraints: [{{{{metric: brake_volume_mm3, max: {{vmax}}}}}}]
report:
  references:
    offgrid: {{{{beta1: 0.6, tendon_N: 18}}}}
    ongrid: {{{{beta1: 0.7, tendon_N: 25}}}}
"""


def small(name, vmax=6000, tmp=None):
    return study_from_text(SMALL.format(name=name, vmax=vmax))


@pytest.fixture(scope="module")
def small_report(tmp_path_factory):
    root = tmp_path_factory.mktemp("rep")
    s = small("small")
    out = run_sweep(s, root, progress=False)
    write_report(out.folder)
    return s, out


def _table(rows, cols=("a", "b")):
    df = pd.DataFrame(rows, columns=[*cols, "status"])
    df.insert(0, "index", range(len(df)))
    df["hash"] = [f"h{i}" for i in range(len(df))]
    return df


# ---- decision rules ---------------------------------------------------------------------------
def test_violation_is_normalised_and_infeasible_never_on_front():
    df = _table([[1.0, 5.0, "ok"], [3.0, 1.0, "ok"], [9.0, 9.0, "ok"], [np.nan, np.nan, "failed"]])
    cons = [Constraint("a", 2.0, "max"), Constraint("b", 0.0, "min")]
    t = annotate(df, [("a", "maximize"), ("b", "maximize")], cons, ["a", "b"])
    assert t["feasible"].tolist() == [True, False, False, False]
    # (3 − 2)/2 = 0.5; (9 − 2)/2 = 3.5; no values: infinite
    assert t["violation"].tolist()[:3] == [0.0, 0.5, 3.5] and np.isinf(t["violation"][3])
    assert t["pareto"].tolist() == [True, False, False, False]  # the violating design 2 dominates it, but violates
    assert design_class(t, ["a", "b"]).tolist() == ["pareto", "violates", "violates", "failed"]


def test_no_feasible_design_recommends_the_least_violating():
    df = _table([[3.0, 1.0, "ok"], [9.0, 9.0, "ok"], [2.5, 0.0, "ok"]])
    objs = [("a", "maximize"), ("b", "maximize")]
    t = annotate(df, objs, [Constraint("a", 2.0, "max")], ["a", "b"])
    d = decide(t, objs, [Constraint("a", 2.0, "max")], ["a", "b"], ["a", "b"])
    assert d.n_feasible == 0 and d.front == [] and d.knee is None
    assert [(r.role, r.index) for r in d.recommendations] == [
        ("least_violation:1", 2),
        ("least_violation:2", 0),
        ("least_violation:3", 1),
    ]


def test_duplicate_designs_are_one_front_row_with_a_count():
    df = _table([[1.0, 2.0, "ok"], [2.0, 1.0, "ok"], [1.0, 2.0, "ok"]])
    df.loc[2, "hash"] = "h0"  # a search proposing design 0 again
    t = annotate(df, [("a", "maximize"), ("b", "maximize")], [], ["a", "b"])
    assert t["pareto"].tolist() == [True, True, False]
    assert t["count"].tolist() == [2, 1, 2]
    assert design_class(t, ["a", "b"])[2] == "duplicate"


@settings(max_examples=60, deadline=None)
@given(st.lists(st.tuples(st.floats(-5, 5), st.floats(-5, 5), st.floats(-1, 1)), min_size=1, max_size=25))
def test_front_is_the_constrained_nondominated_set(points):
    """Brute force: a design is on the front iff it is feasible and no feasible design dominates it."""
    df = _table([[a, b, "ok"] for a, b, _ in points])
    df["c"] = [c for *_, c in points]
    objs = [("a", "maximize"), ("b", "minimize")]
    t = annotate(df, objs, [Constraint("c", 0.0, "max")], ["a", "b"])
    feas = df["c"].to_numpy() <= 0
    for i in range(len(df)):
        dominated = any(
            feas[j] and df.a[j] >= df.a[i] and df.b[j] <= df.b[i] and (df.a[j] > df.a[i] or df.b[j] < df.b[i])
            for j in range(len(df))
        )
        assert t["pareto"][i] == (feas[i] and not dominated)


def test_knee_is_farthest_beyond_the_line_through_the_extremes():
    # a convex front in maximisation: the knee bulges towards (1, 1)
    x = np.array([0.0, 0.3, 0.55, 0.8, 1.0])
    y = np.array([1.0, 0.9, 0.75, 0.35, 0.0])
    u, _, _ = scaled(np.c_[x, y], ["maximize", "maximize"])
    k, shape = knee_of(u)
    assert shape == "line" and k == int(np.argmax(x + y))
    # 3 objectives: the plane through the three extremes
    P = np.array([[1, 0, 0], [0, 1, 0], [0, 0, 1], [0.5, 0.5, 0.5], [0.4, 0.4, 0.3]], float)
    k, shape = knee_of(scaled(P, ["maximize"] * 3)[0])
    assert (k, shape) == (3, "plane")
    # no design beyond the line (a concave front): the one nearest the ideal point
    u, _, _ = scaled(np.c_[[0, 0.4, 1.0], [1.0, 0.4, 0.0]], ["maximize", "maximize"])
    assert knee_of(u) == (1, "ideal point")


def test_staircase_never_crosses_a_gap():
    x = np.array([0.5, 3.0, 1.0, 2.9])
    y = np.array([6.5, 5.3, 6.4, 5.4])
    sx, sy = staircase(x, y, ["maximize", "maximize"])
    segs = list(zip(zip(sx[:-1], sy[:-1]), zip(sx[1:], sy[1:])))
    assert all(a[0] == b[0] or a[1] == b[1] for a, b in segs)  # only horizontal and vertical steps
    corners = set(zip(sx, sy)) - set(zip(x, y))
    # every corner is dominated by both neighbours' worse values: it never bulges beyond the front
    for cx, cy in corners:
        assert any(xi >= cx and yi >= cy for xi, yi in zip(x, y))
    for xi, yi in zip(x, y):
        assert (xi, yi) in set(zip(sx, sy))


def test_every_status_has_a_distinct_style():
    labels = {style(c)["label"] for c in STYLE}
    assert len(labels) == len(STYLE)
    assert style("failed")["label"].startswith("failed")
    new = style("timed out", 0)  # a status added later still gets its own marker
    assert new["label"] == "timed out" and new["c"] not in {s["c"] for s in STYLE.values()}


# ---- exact grid values ---------------------------------------------------------------------------
def test_grid_values_are_the_decimals_of_the_file(tmp_path):
    assert linear_grid(0.3, 1.2, 10).tolist() == [0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9, 1.0, 1.1, 1.2]
    assert linear_grid(0, 1, 4)[1] == 1 / 3
    s = load_study(ROOT / "sweeps" / "pulley_ratio.yaml")
    assert 0.4 in s.grids[0].tolist() and 0.39999999999999997 not in s.grids[0].tolist()


# ---- study files -----------------------------------------------------------------------------------
@pytest.mark.parametrize(
    "ref, needle",
    [
        ("{beta1: 0.6}", "missing parameter 'tendon_N'"),
        ("{beta1: 0.6, tendon_N: 18, beta2: 1}", "report.references.r.beta2: not a parameter of this study"),
        ("{beta1: '0.6', tendon_N: 18}", "report.references.r.beta1: must be a finite number"),
        ("{beta1: -0.6, tendon_N: 18}", "report.references.r: not a design this study can take"),
    ],
)
def test_reference_designs_are_validated(ref, needle):
    text = SMALL.format(name="x", vmax=1).split("report:")[0] + f"report: {{references: {{r: {ref}}}}}\n"
    with pytest.raises(ConfigError, match=needle.replace("(", r"\(")):
        study_from_text(text)


def test_conditions_must_be_on_the_grid():
    base = SMALL.format(name="x", vmax=1).split("report:")[0]
    with pytest.raises(ConfigError, match=r"report.conditions.tendon_N: 17.0 is not on the grid"):
        study_from_text(base + "report: {conditions: {tendon_N: 17.0}}\n")
    with pytest.raises(ConfigError, match=r"report.conditions.gamma: not a grid parameter"):
        study_from_text(base + "report: {conditions: {gamma: 2}}\n")


def test_report_settings_do_not_invalidate_stored_results():
    a = study_from_text(SMALL.format(name="x", vmax=6000))
    b = study_from_text(SMALL.format(name="x", vmax=6000).replace("offgrid", "other"))
    assert a.config_hash() == b.config_hash()


# ---- a small sweep, end to end ------------------------------------------------------------------
def test_small_sweep_decision_files(small_report):
    s, out = small_report
    t = read_table(out.folder)
    assert {"feasible", "violation", "pareto", "count"} <= set(t.columns)
    assert (t.loc[t["pareto"], "brake_volume_mm3"] <= 6000).all()
    # a filter on a grid value finds its rows
    assert len(t[t["tendon_N"] == 20.0]) == 3
    rec = pd.read_csv(out.folder / "recommended.csv")
    roles = rec["role"].tolist()
    assert roles[:3] == ["knee", "best:tip_force_N", "best:brake_volume_mm3"]
    assert set(roles[3:]) == {"reference:offgrid", "reference:ongrid"}
    off = rec[rec["role"] == "reference:offgrid"].iloc[0]
    assert np.isnan(off["index"]) and off["beta1"] == 0.6 and off["tendon_N"] == 18
    # the off-grid reference was evaluated: its numbers are the design's own
    from finger_opt.objectives import evaluate

    ref = evaluate(s.point_problem({"beta1": 0.6, "tendon_N": 18.0}), s.kind, s.metrics)
    assert off["tip_force_N"] == pytest.approx(ref.values["tip_force_N"])
    on = rec[rec["role"] == "reference:ongrid"].iloc[0]
    assert on["index"] == int(t[(t["beta1"] == 0.7) & (t["tendon_N"] == 25)]["index"].iloc[0])
    dec = json.loads((out.folder / "decision.json").read_text())
    assert dec["constant"] == {"tendon_travel_mm": pytest.approx(t["tendon_travel_mm"].iloc[0])}
    knee = next(r for r in dec["recommendations"] if r["role"] == "knee")
    assert set(knee["sensitivity"]) == {"beta1", "tendon_N"}
    # a second finish reuses the stored evaluation of the off-grid reference
    cache = json.loads((out.folder / "references.json").read_text())
    assert len(cache) == 1


def test_report_says_where_references_stand(small_report):
    _, out = small_report
    md = (out.folder / "report.md").read_text()
    assert "Reference “offgrid” (beta1 = 0.6, tendon_N = 18; evaluated off the grid)" in md
    assert "Reference “ongrid”" in md
    assert "tendon travel is " in md and "for every evaluated design (not drawn)" in md
    assert "## Recommended designs, one by one" in md and "Local sensitivity" in md


class _HTML(html.parser.HTMLParser):
    def __init__(self):
        super().__init__()
        self.imgs, self.tables, self.text, self._stack = [], [], [], []

    def handle_starttag(self, tag, attrs):
        a = dict(attrs)
        if tag == "img":
            self.imgs.append(a.get("src", ""))
        if tag == "table":
            self.tables.append({"th": 0})
        if tag == "th" and self.tables:
            self.tables[-1]["th"] += 1
        self._stack.append(tag)

    def handle_endtag(self, tag):
        if self._stack:
            self._stack.pop()

    def handle_data(self, data):
        if not (self._stack and self._stack[-1] in ("script", "style")):
            self.text.append(data)


def test_html_is_self_contained_and_clean(small_report):
    _, out = small_report
    page = (out.folder / "report.html").read_text()
    p = _HTML()
    p.feed(page)
    assert len(p.imgs) >= 3
    for src in p.imgs:
        assert src.startswith("data:image/png;base64,")
        assert base64.b64decode(src.split(",", 1)[1])[:8] == b"\x89PNG\r\n\x1a\n"
    assert p.tables and all(t["th"] > 0 for t in p.tables)
    text = "".join(p.text)
    for stray in ("**", "](", "\\xA7", "\\u00a7", ": null", "_{", "{{", "{%"):
        assert stray not in text, stray
    assert "storage: sqlite:///" in text
    assert "Recommended designs" in text


def test_studies_do_not_import_the_report():
    code = (
        "import sys, finger_opt.studies.sweep, finger_opt.studies.search, finger_opt.studies.finish;"
        "bad = [m for m in sys.modules if m.startswith('finger_opt.report')]; print(bad); sys.exit(bool(bad))"
    )
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert r.returncode == 0, r.stdout + r.stderr


def test_report_command_decides_again(small_report, tmp_path):
    import shutil

    _, out = small_report
    folder = tmp_path / "copy"
    shutil.copytree(out.folder, folder)
    (folder / "decision.json").unlink()
    assert main(["report", str(folder), "--no-designs"]) == 0
    assert (folder / "decision.json").is_file() and (folder / "report.html").is_file()


def test_no_feasible_design_is_said(tmp_path):
    out = run_sweep(small("none", vmax=1), tmp_path, progress=False, views=False)
    write_report(out.folder, designs=False)
    md = (out.folder / "report.md").read_text()
    assert "No design meets the constraints" in md
    rec = pd.read_csv(out.folder / "recommended.csv")
    assert rec["role"].str.startswith("least_violation").sum() == 3


# ---- the report in a real browser ---------------------------------------------------------------
@pytest.mark.skipif(
    chromium_path() is None, reason="Chromium is not installed (Debian: apt-get install chromium; .ci/run installs it)"
)
def test_report_in_headless_chromium(small_report):
    _, out = small_report
    with Browser() as b:
        b.open((out.folder / "report.html").resolve().as_uri())
        n_img, loaded = b.evaluate(
            "[document.images.length, Array.from(document.images).every(i => i.complete && i.naturalWidth > 0)]"
        )
        assert n_img >= 3 and loaded
        col = b.evaluate(
            "Array.from(document.querySelectorAll('#all th')).findIndex("
            "th => th.textContent.startsWith('fingertip force'))"
        )
        assert col > 0
        values = (
            "Array.from(document.querySelectorAll('#all tbody tr')).map("
            f"r => parseFloat(r.cells[{col}].dataset.v)).filter(v => !isNaN(v))"
        )
        before = b.evaluate(values)
        for expect in (sorted(before), sorted(before, reverse=True)):
            b.evaluate(f"document.querySelectorAll('#all th')[{col}].scrollIntoView({{block: 'center'}})")
            r = b.evaluate(
                f"(() => {{const r = document.querySelectorAll('#all th')[{col}]"
                ".getBoundingClientRect(); return [r.x + r.width / 2, r.y + r.height / 2];})()"
            )
            b.click(*r)
            assert b.evaluate(values) == expect
        assert b.errors == []


# ---- bundled studies ------------------------------------------------------------------------------
def test_study_one_recommends_and_places_the_paper(tmp_path):
    """Done when (issue 13): knee, both extremes and the paper's (0.7, 0.42); every front design pulls in."""
    out = run_sweep(load_study(ROOT / "sweeps" / "pulley_ratio.yaml"), tmp_path, progress=False)
    rec = pd.read_csv(out.folder / "recommended.csv")
    assert rec["role"].tolist() == ["knee", "best:pull_in_N", "best:tip_force_N", "reference:paper"]
    paper = rec.iloc[3]
    assert (paper["beta1"], paper["beta2"]) == (0.7, 0.42)
    t = out.table
    assert (t.loc[t["pareto"], "pull_in_N"] >= 0).all() and t["pareto"].any()
    ok = t["status"] == "ok"
    assert (t.loc[ok, "max_pull_in_N"] >= t.loc[ok, "pull_in_N"] - 1e-12).all()
    assert len(t[t["beta1"] == 0.4]) == 10
    write_report(out.folder)
    md = (out.folder / "report.md").read_text()
    assert "Reference “paper” (beta1 = 0.7, beta2 = 0.42; design 42 of the grid)" in md
    assert (out.folder / "plots" / "design_42.png").is_file()
    page = (out.folder / "report.html").read_text()
    assert "§5.1" in page and "\\xA7" not in page and "null" not in page.split("<h2>Study</h2>")[1]


def test_acquisition_plot_marks_the_grasp_goal(monkeypatch, tmp_path):
    from finger_opt.api import acquisition_region, force_field, load_hand_problem
    from finger_opt.report import field as F

    hp = load_hand_problem(ROOT / "problems" / "aukes2014_spacing_33.yaml")
    ff = force_field(
        hp.hand, np.linspace(-0.03, 0.03, 7), np.linspace(0.045, 0.1, 7), hp.object_radius, hp.tendon, progress=False
    )
    seen = {}
    monkeypatch.setattr(
        F,
        "atomic_savefig",
        lambda fig, path, **kw: seen.setdefault(
            "labels", [t.get_text() for ax in fig.axes if ax.get_legend() for t in ax.get_legend().get_texts()]
        ),
    )
    F.plot_acquisition(acquisition_region(hp.hand, ff, goal="grasp"), hp.hand, tmp_path / "a.png")
    assert any("at rest in a grasp" in t for t in seen["labels"])
    assert not any("against the palm" in t for t in seen["labels"])


def test_search_front_has_no_duplicates_and_optuna_names_its_metrics(tmp_path):
    import optuna

    text = f"""
name: dup
problem: {PINCH}
metrics: [tip_force_N, brake_volume_mm3]
objectives: {{tip_force_N: maximize, brake_volume_mm3: minimize}}
constraints: [{{metric: brake_volume_mm3, max: 5000}}]
search:
  parameters:
    - {{path: beta1, choices: [0.5, 0.7]}}
    - {{path: tendon_N, low: 20, high: 21, step: 1}}
  sampler: random
  n_trials: 8
  seed: 2
report: {{designs: false}}
"""
    from finger_opt.studies.search import run_search

    out = run_search(study_from_text(text), tmp_path, progress=False)
    t = out.table
    assert t["hash"].nunique() <= 4 < len(t)  # 8 trials of at most 4 designs
    front = t[t["pareto"]]
    assert front["hash"].is_unique
    assert (front["count"] >= 1).all() and t.groupby("hash")["count"].first().sum() == len(t)
    ost = optuna.load_study(study_name="dup", storage=f"sqlite:///{out.folder / 'study.db'}")
    assert ost.metric_names == ["tip_force_N", "brake_volume_mm3"]
    df = ost.trials_dataframe()
    assert {"values_tip_force_N", "values_brake_volume_mm3"} <= set(df.columns)
    assert "system_attrs_constraints:brake_volume_mm3<=5000" in df.columns
    assert sorted(ost.user_attrs) == ["config_hash", "study_file"]  # the resolved study is in the folder
    feasible = [all(v <= 0 for v in tr.constraints.values()) for tr in ost.trials]
    assert len(feasible) == 8


def test_any_status_is_reported(small_report, tmp_path):
    """A status the study stage adds later (issue 16's 'failed') is counted, drawn and labelled."""
    import shutil

    from finger_opt.studies.folder import finish_folder
    from finger_opt.studies.results import write_tables

    _, out = small_report
    folder = tmp_path / "copy"
    shutil.copytree(out.folder, folder)
    t = read_table(folder)
    t.loc[1, "status"], t.loc[1, "reason"] = "failed", "no convergence"
    t.loc[2, "status"] = "timed out"
    write_tables(t, folder)
    done = finish_folder(folder, views=False)
    assert done.decision.counts["failed"] == 1 and done.decision.counts["timed out"] == 1
    assert not done.table.loc[1, "feasible"] and not done.table.loc[1, "pareto"]
    write_report(folder, designs=False)
    md = (folder / "report.md").read_text()
    assert "1 failed" in md and "1 timed out" in md


@pytest.mark.slow
@pytest.mark.parametrize(
    "name, roles",
    [
        (
            "base_spacing",
            ["knee", "best:max_pull_in_N", "best:acquisition_area_mm2", "reference:paper", "reference:wide"],
        ),
        ("brake_sizing", ["knee", "best:brake_volume_mm3", "best:tip_force_N", "reference:paper"]),
        (
            "search_hand",
            [
                "knee",
                "best:max_pull_in_N",
                "best:acquisition_area_mm2",
                "best:brake_volume_mm3",
                "spread:1",
                "spread:2",
                "spread:3",
                "reference:paper",
            ],
        ),
    ],
)
def test_bundled_studies_recommend(readme_check, name, roles):
    """Done when (issue 13): every bundled study recommends, meets its constraints on the front, and
    holds no duplicate design on it; three objectives get a pair plot and parallel coordinates.

    The studies are the ones the README's figure check ran with the quoted commands
    (``finger-opt sweep/search sweeps/NAME.yaml``, report included).
    """
    s = load_study(ROOT / "sweeps" / f"{name}.yaml")
    folder = readme_check[2] / "results" / name
    rec = pd.read_csv(folder / "recommended.csv")
    assert rec["role"].tolist() == roles
    t = read_table(folder)
    front = t[t["pareto"]]
    assert len(front) and front["feasible"].all() and front["hash"].is_unique
    for c in s.constraints:
        assert all(c.g(v) <= 0 for v in front[c.label])
    md = (folder / "report.md").read_text()
    assert "Reference “paper”" in md
    if len(s.objectives) >= 3:
        assert (folder / "plots" / "parallel.png").is_file() and "parallel coordinates" in md


def test_views_round_trip_without_pickles(tmp_path):
    """The drawings' data are stored as plain arrays and read back equal (hand, finger, focus)."""
    from test_studies import small_focus

    from finger_opt.config.yaml_io import load_yaml
    from finger_opt.objectives.evaluation import DesignEvaluation
    from finger_opt.studies.views import compute_view, load_view, save_view

    cases = [
        (load_yaml(ROOT / "problems" / "aukes2014_study1.yaml"), "hand"),
        (load_yaml(PINCH), "finger"),
        (small_focus(), "focus"),
    ]
    for data, kind in cases:
        v = compute_view(DesignEvaluation.of(data, kind))
        save_view(v, tmp_path / f"{kind}.npz")
        w = load_view(tmp_path / f"{kind}.npz")
        assert type(w) is type(v) and w.kind == kind
        for f in v.__dataclass_fields__:
            a, b = getattr(v, f), getattr(w, f)
            if isinstance(a, np.ndarray):
                assert np.array_equal(a, b, equal_nan=True), f
            elif isinstance(a, list) and a and isinstance(a[0], np.ndarray):
                assert all((x is None and y is None) or np.array_equal(x, y) for x, y in zip(a, b)), f
            else:
                assert a == b, f
    with np.load(tmp_path / "hand.npz", allow_pickle=False) as z:
        assert "__meta__" in z.files


def test_study_plot_axes_name_parameters_in_words_with_units(tmp_path, monkeypatch):
    """The heatmaps and line plots of a sweep label each parameter axis with its quantity and unit."""
    import pandas as pd

    from finger_opt.report import study_plots as SP

    drawn = []
    monkeypatch.setattr(SP, "save_png", lambda fig, path: drawn.append(fig))
    info = {"pull_in_N": {"quantity": "pull-in force", "unit": "N", "direction": "maximize"}}
    grid = [(b1, b2) for b1 in (0.5, 0.7) for b2 in (0.3, 0.42)]
    df = pd.DataFrame(
        {
            "index": range(4),
            "beta1": [g[0] for g in grid],
            "beta2": [g[1] for g in grid],
            "pull_in_N": [1.0, 2.0, 3.0, 4.0],
            "status": "ok",
            "pareto": False,
        }
    )
    SP.plot_metrics(df, ["beta1", "beta2"], ["pull_in_N"], info, tmp_path / "h.png", grid=True)
    ax = drawn[-1].axes[0]
    assert (ax.get_xlabel(), ax.get_ylabel()) == ("pulley ratio β2", "pulley ratio β1")
    line = pd.DataFrame(
        {"index": range(3), "hand.base_spacing_mm": [20.0, 30.0, 40.0], "pull_in_N": [1.0, 2.0, 1.5], "status": "ok"}
    )
    SP.plot_metrics(line, ["hand.base_spacing_mm"], ["pull_in_N"], info, tmp_path / "l.png", grid=True)
    assert drawn[-1].axes[-1].get_xlabel() == "base spacing [mm]"
    assert drawn[-1].axes[0].get_ylabel() == "pull-in force [N] ↑"
