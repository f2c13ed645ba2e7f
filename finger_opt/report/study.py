"""The report of a sweep or search: what a designer reads to pick a design, and why.

``write_report(folder)`` reads what the study stage stored in ``results/<name>/`` (the
annotated results table, ``decision.json``, ``recommended.csv``, the recommended designs'
views under ``designs/``, importances) and writes ``report.md`` and a self-contained
``report.html`` (images inlined, every table sortable by clicking a header), with the figures
under ``plots/``.  It computes nothing a designer decides from and solves no design: both
documents are rendered from one data model (:func:`report_model`) through Jinja2 templates
(``finger_opt/report/templates``).
"""

from __future__ import annotations

import base64
import json
from pathlib import Path

import pandas as pd

from ..io import atomic_write_text
from ..studies.decision import design_class
from ..studies.results import read_meta, read_table
from . import study_plots as SP
from .study_words import (
    CLASS_WORDS,
    design_cards,
    fmt,
    quantity,
    role_words,
    standing_text,
    table,
)
from .view_plots import plot_view

MAX_MD_ROWS = 200


def _clean(x):
    """The study block without empty fields (as a user would write it)."""
    if isinstance(x, dict):
        return {k: _clean(v) for k, v in x.items() if v not in (None, [], {}, "")}
    if isinstance(x, list):
        return [_clean(v) for v in x]
    return x


def report_model(folder: Path) -> dict:
    """Everything both documents show, read from the study's stored results (no computation of designs)."""
    import yaml

    folder = Path(folder)
    meta = read_meta(folder)
    cfg = yaml.safe_load((folder / "study.yaml").read_text())
    df = read_table(folder)
    dec = json.loads((folder / "decision.json").read_text())
    info = meta.get("metric_info", {})
    objectives = [tuple(o) for o in meta["objectives"]]
    params, metrics = list(meta["parameters"]), list(meta["metrics"])
    cls = design_class(df, params, dec.get("conditions")) if len(df) else pd.Series([], dtype=object)
    recs = dec["recommendations"]
    olabels = [o[0] for o in objectives]
    counts = [(CLASS_WORDS.get(c, c), n) for c, n in dec["counts"].items()]

    def bound(c) -> str:
        unit = info.get(c["metric"], {}).get("unit", "1")
        return f"{fmt(c['bound'])}{' ' + unit if unit != '1' else ''}"

    m = {
        "name": meta["name"],
        "type": meta["type"],
        "description": (cfg["study"].get("description") or "").strip(),
        "storage": meta.get("storage", ""),
        "n_designs": dec["n_designs"],
        "n_unique": dec["n_unique"],
        "counts": ", ".join(f"{n} {w}" for w, n in counts) or "none",
        "objectives": [f"{quantity(lab, info)} ({d})" for lab, d in objectives],
        "constraints": [
            f"{quantity(c['metric'], info, unit=False)} {'≤' if c['sense'] == 'max' else '≥'} {bound(c)}"
            for c in meta.get("constraints", [])
        ],
        "n_feasible": dec["n_feasible"],
        "no_feasible": dec["n_feasible"] == 0 and dec["n_designs"] > 0,
        "rules": {"knee": "", "violation": "", "conditions": "", **dec["rules"]},
        "knee": dec["knee"],
        "constant": [
            f"{quantity(k, info, unit=False)} is {fmt(v)} {info.get(k, {}).get('unit', '')} for every "
            "evaluated design (not drawn)".replace(" 1 for", " for")
            for k, v in dec["constant"].items()
        ],
    }
    secs = float(df["seconds"].sum()) if len(df) else 0.0
    m["seconds"] = f"{secs:.1f} s in total ({secs / max(len(df), 1):.3f} s per design)"
    m["front_size"] = len(dec["front"])

    # recommendations table and the reference designs' standing
    rcols = ["role", "index", *params, *olabels, "feasible", "violation"]
    rdf = pd.DataFrame(
        [
            {
                "role": role_words(r["role"], info),
                "index": r["index"] if r["index"] is not None else "off the grid",
                **{p: r["values"].get(p) for p in params},
                **{o: r["values"].get(o) for o in olabels},
                "feasible": r["feasible"],
                "violation": r["violation"],
            }
            for r in recs
        ],
        columns=rcols,
    )
    m["recommended"] = table(rdf, {o: quantity(o, info) for o in olabels}, params)
    m["references"] = [standing_text(r, params, info, objectives) for r in recs if r["role"].startswith("reference:")]

    # front table (duplicates counted)
    front = df[df["pareto"]] if len(df) else df
    if len(olabels) and len(front):
        front = front.sort_values(olabels[0], ascending=objectives[0][1] == "minimize")
    fcols = ["index", *params, *olabels] + (["count"] if len(front) and (front["count"] > 1).any() else [])
    m["front"] = table(front[fcols], {o: quantity(o, info) for o in olabels}, params)
    shown = df.copy()
    if len(df):
        shown.insert(1, "class", cls.values)
    drop = [c for c in ("hash", "worker") if c in shown.columns]
    m["all"] = table(
        shown.drop(columns=drop), {x: quantity(x, info) for x in metrics}, params, cls if len(df) else None
    )
    m["all_md"] = table(
        shown.drop(columns=drop).head(MAX_MD_ROWS),
        {x: quantity(x, info) for x in metrics},
        params,
        cls.head(MAX_MD_ROWS) if len(df) else None,
    )
    m["all_truncated"] = len(shown) > MAX_MD_ROWS
    m["study_yaml"] = yaml.safe_dump(_clean(cfg["study"]), sort_keys=False, allow_unicode=True).strip()
    m["base_yaml"] = yaml.safe_dump(cfg["base_problem"], sort_keys=False, allow_unicode=True).strip()
    imp = {}
    if (folder / "importances.json").is_file():
        imp = json.loads((folder / "importances.json").read_text())
    m["importances"] = [
        f"{quantity(o, info, unit=False)}: "
        + (
            ", ".join(f"{k} {x:.2f}" for k, x in sorted(v.items(), key=lambda kv: -kv[1]))
            if "error" not in v
            else f"not available ({v['error']})"
        )
        for o, v in imp.items()
    ]
    m["cards"] = design_cards(
        recs, params, [x for x in metrics if x not in dec["constant"]], objectives, info, meta["type"] == "sweep"
    )
    from . import robustness

    def named(label, unit=True):
        return quantity(label, info, unit)

    robustness.add_to_cards(folder, m["cards"], [x for x in metrics if x not in dec["constant"]], named)
    m["refinement"] = robustness.refinement(folder, params, objectives, named)
    m["_data"] = {
        "df": df,
        "cls": cls,
        "objectives": objectives,
        "info": info,
        "recs": recs,
        "params": params,
        "metrics": metrics,
        "decision": dec,
        "imp": imp,
        "meta": meta,
    }
    return m


def make_figures(model: dict, folder: Path, designs: bool = True, tick=lambda: None) -> list[dict]:
    """Draw the report's figures into ``plots/``; returns ``[{section, title, file, caption}]``.

    ``tick()`` is called after each figure (a progress bar).
    """
    d = model["_data"]
    df, cls, objectives, info, recs = d["df"], d["cls"], d["objectives"], d["info"], d["recs"]
    plots = folder / "plots"
    plots.mkdir(exist_ok=True)
    for old in plots.glob("*.png"):
        old.unlink()  # figures of a previous report (designs no longer recommended)
    figs = []

    def add(fig):
        figs.append(fig)
        tick()

    name = model["name"]
    legend = (
        "every design by its class (legend); front points labelled with their index; "
        "the knee, the extremes and the reference designs marked"
    )
    if len(df) and objectives:
        if len(objectives) <= 2:
            SP.plot_front(
                df,
                cls,
                objectives,
                info,
                recs,
                plots / "pareto.png",
                title=f"{name}: objectives",
                constraints=d["meta"].get("constraints", []),
            )
            add(
                {
                    "section": "front",
                    "title": "Objectives" + (" — the front" if len(objectives) == 2 else ""),
                    "file": "pareto.png",
                    "caption": legend
                    + (
                        "; the line is the front's attainment staircase (the boundary of what it dominates)"
                        if len(objectives) == 2
                        else ""
                    ),
                }
            )
        else:
            SP.plot_pairs(df, cls, objectives, info, recs, plots / "pareto.png", title=f"{name}: objectives, pairs")
            add(
                {
                    "section": "front",
                    "title": "Objectives in pairs",
                    "file": "pareto.png",
                    "caption": "every pair of objectives; the front in red (its distribution on the diagonal)",
                }
            )
            front = df[df["pareto"]]
            if len(front):
                SP.plot_parallel(
                    front,
                    objectives,
                    info,
                    d["decision"]["scale"],
                    recs,
                    plots / "parallel.png",
                    title=f"{name}: the front, parallel coordinates",
                )
                add(
                    {
                        "section": "front",
                        "title": "The front in parallel coordinates",
                        "file": "parallel.png",
                        "caption": "each front design is a line; each objective scaled over the front, "
                        "top = best (its worst and best values printed)",
                    }
                )
    drawn = [mm for mm in d["metrics"] if mm not in d["decision"]["constant"]]
    if len(df) and drawn:
        SP.plot_metrics(
            df,
            d["params"],
            drawn,
            info,
            plots / "metrics.png",
            grid=d["meta"]["type"] == "sweep",
            title=f"{name}: metrics over the parameters",
            recs=recs,
        )
        add(
            {
                "section": "metrics",
                "title": "Metrics over the parameters",
                "file": "metrics.png",
                "caption": "crosses: designs without a value; on heatmaps the front's designs ringed in red, "
                "the knee a star, the reference designs triangles",
            }
        )
    if d["imp"] and SP.plot_importances(
        d["imp"], info, plots / "importances.png", title=f"{name}: parameter importances"
    ):
        add(
            {
                "section": "importances",
                "title": "Parameter importances",
                "file": "importances.png",
                "caption": "Optuna's PED-ANOVA importance per objective: how much each parameter matters "
                "for reaching its best values",
            }
        )
    from . import robustness

    for f in robustness.draw(model, folder, plots, tick):
        add(f)
    if designs:
        from ..studies.views import load_view

        vdir = folder / "designs"
        index = json.loads((vdir / "index.json").read_text()) if (vdir / "index.json").is_file() else {}
        for c in model["cards"]:
            entry = index.get(c["key"])
            if entry is None:
                c["drawing_note"] = "not drawn: no drawing data was stored (report.designs: false)"
                continue
            if "error" in entry or "file" not in entry:
                c["drawing_note"] = f"could not be drawn: {entry.get('error', 'no data')}"
                continue
            view = load_view(vdir / entry["file"])
            plot_view(view, plots / f"{c['key']}.png", title=f"{c['title']}\n{c['params']}")
            c["drawing"] = {"file": f"{c['key']}.png", "caption": view.caption}
            tick()
    return figs


def _data_uri(path: Path) -> str:
    return "data:image/png;base64," + base64.b64encode(path.read_bytes()).decode()


def _env():
    import jinja2

    env = jinja2.Environment(
        loader=jinja2.PackageLoader("finger_opt.report", "templates"),
        autoescape=jinja2.select_autoescape(enabled_extensions=("html.j2",), default_for_string=False),
        trim_blocks=True,
        lstrip_blocks=True,
        keep_trailing_newline=True,
        undefined=jinja2.StrictUndefined,
    )
    env.filters["md"] = lambda s: str(s).replace("|", "\\|").replace("\n", " ")
    return env


def write_report(folder: str | Path, designs: bool | None = None, progress: bool | None = None) -> list[Path]:
    """Write ``report.md``, ``report.html`` and ``plots/`` for the study in ``folder``.

    ``designs=False`` leaves the recommended designs' drawings out (default: the study's
    ``report.designs``); ``progress``: a progress bar with ETA (default: on a terminal).
    """
    from tqdm import tqdm

    folder = Path(folder)
    model = report_model(folder)
    import yaml

    cfg = yaml.safe_load((folder / "study.yaml").read_text())
    draw = (cfg["study"].get("report") or {}).get("designs", True) if designs is None else designs
    from .robustness import figure_count

    bar = tqdm(
        total=4 + len(model["cards"]) + figure_count(model, folder),
        desc=f"report {model['name']}",
        unit="figure",
        dynamic_ncols=True,
        disable=None if progress is None else not progress,
    )
    try:
        figs = make_figures(model, folder, designs=draw, tick=lambda: bar.update(1))
    finally:
        bar.close()
    env = _env()
    md = env.get_template("report.md.j2").render(m=model, figs=figs)
    atomic_write_text(folder / "report.md", md)
    uris = {f["file"]: _data_uri(folder / "plots" / f["file"]) for f in figs}
    for c in model["cards"]:
        if c.get("drawing"):
            uris[c["drawing"]["file"]] = _data_uri(folder / "plots" / c["drawing"]["file"])
        for h in c.get("histograms", []):
            uris[h["file"]] = _data_uri(folder / "plots" / h["file"])
    html = env.get_template("report.html.j2").render(m=model, figs=figs, uri=uris)
    atomic_write_text(folder / "report.html", html)
    return [folder / "report.md", folder / "report.html"]


def study_summary_text(folder: str | Path, parameter_paths, objectives) -> str:
    """What ``finger-opt sweep`` / ``search`` print at the end: the counts and the recommended
    designs (``decision.json``, ``recommended.csv``)."""
    folder = Path(folder)
    dec = json.loads((folder / "decision.json").read_text())
    lines = [
        f"{dec['n_designs']} designs: "
        + ", ".join(f"{v} {CLASS_WORDS.get(k, k)}" for k, v in dec["counts"].items())
        + f" ({dec['n_feasible']} feasible)"
    ]
    if dec["n_feasible"] == 0 and dec["n_designs"]:
        lines.append("no design meets the constraints: the recommendations are the least-violating designs")
    rec = pd.read_csv(folder / "recommended.csv", dtype={"index": "Int64"})
    if len(rec):
        cols = [
            "role",
            "index",
            *[c for c in rec.columns if c in parameter_paths],
            *[o for o, _ in objectives],
            "feasible",
        ]
        lines.append("recommended designs (recommended.csv; the rules are in the report):")
        lines.append(rec[cols].to_string(index=False, float_format=lambda v: f"{v:.5g}", na_rep="-"))
    return "\n".join(lines)
