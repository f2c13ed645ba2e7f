"""The end of a study run: decide, evaluate the reference designs, store what the report reads.

``finish_study`` turns the results table into what a designer decides from, and writes it
beside the table in ``results/<name>/``:

- ``results.csv`` / ``results.parquet`` with ``feasible``, ``violation``, ``pareto``, ``count``;
- ``recommended.csv``: one row per recommendation (:mod:`.decision`);
- ``decision.json``: the front, the knee and its rule, ranks, trade-offs against the knee, local
  sensitivities, where each reference design stands, the metrics constant over the study;
- ``references.json``: the reference designs' own evaluations (those not in the table), kept so
  that a rerun does not evaluate them again;
- ``designs/``: the drawings' data of every recommended design (:mod:`.views`);
- ``sensitivities.json`` (and, with tolerances, ``tolerances.json``): their exact sensitivities and
  tolerance analyses (:mod:`.robustness`).

The report (:mod:`finger_opt.report.study`) reads these and only draws.
"""

from __future__ import annotations

import json
import traceback
from dataclasses import dataclass
from pathlib import Path

import pandas as pd

from ..io import atomic_write_json, atomic_write_text
from . import parameters as P
from .decision import Decision, annotate, decide, recommended_frame, violations
from .results import write_tables
from .spec import Study, python_number

VIEWS_DIR = "designs"


@dataclass
class Finished:
    """What :func:`finish_study` wrote: the annotated table, the decision, the files."""

    table: pd.DataFrame
    decision: Decision
    written: list


def _row_values(row, params) -> dict:
    out = {}
    for p in params:
        v = row[p]
        if isinstance(v, str) and v[:1] in "[{":
            v = json.loads(v)
        out[p] = v.item() if hasattr(v, "item") else v
    return out


def reference_results(study: Study, folder: Path, table: pd.DataFrame, params, evaluations: dict | None = None) -> dict:
    """Each reference design's result: the table's row where it is one, else its own evaluation.

    ``evaluations`` (design hash → DesignEvaluation) receives the evaluations made here, so that the
    drawings reuse their parsed problems and analyses.
    """
    from .point import evaluate_point

    cache_path = folder / "references.json"
    try:
        cache = json.loads(cache_path.read_text()) if cache_path.is_file() else {}
    except (OSError, ValueError):
        cache = {}
    out, keep = {}, {}
    for name, values in study.references.items():
        h = P.config_hash(study.point_problem(values))
        hit = table[(table["hash"] == h) & (table["status"] == "ok")] if len(table) else table
        if len(hit):
            r = hit.iloc[0]
            vals = {**_row_values(r, params), **{m.label: _num(r[m.label]) for m in study.metrics}}
            out[name] = {
                "index": int(r["index"]),
                "values": vals,
                "status": "ok",
                "reason": "",
                "feasible": bool(r["feasible"]),
                "violation": float(r["violation"]),
                "key": h,
            }
            continue
        res = cache.get(h)
        if res is None:
            res, ev = evaluate_point(study.metric_payload(), values)
            if evaluations is not None and ev is not None:
                evaluations[h] = ev
        keep[h] = res
        one = pd.DataFrame(
            [
                {
                    **{m: (float("nan") if res["values"].get(m) is None else res["values"][m]) for m in res["values"]},
                    "status": res["status"],
                }
            ]
        )
        feasible, viol = violations(one, study.constraints)
        out[name] = {
            "index": None,
            "values": {**values, **res["values"]},
            "status": res["status"],
            "reason": res.get("reason", ""),
            "feasible": bool(feasible[0]),
            "violation": float(viol[0]),
            "key": h,
        }
    if keep or cache_path.is_file():
        atomic_write_json(cache_path, keep)
    return out


def _num(v):
    return None if v is None or (isinstance(v, float) and v != v) else float(v)


def finish_study(
    study: Study,
    folder: Path,
    table: pd.DataFrame,
    params: list[str],
    grids: dict | None = None,
    views: bool = True,
    progress=None,
) -> Finished:
    """Decide from ``table`` and write the tables, ``recommended.csv``, ``decision.json`` and views.

    Parameters
    ----------
    study : Study
    folder : Path
        The study's results folder.
    table : DataFrame
        The results table (:func:`~.results.results_frame`).
    params : list of str
        The parameter columns.
    grids : dict, optional
        Parameter → grid values, for a sweep's local sensitivities.
    views : bool
        Compute the drawings' data of the recommended designs (``report.designs`` may turn it off).
    """
    folder = Path(folder)
    metrics = [m.label for m in study.metrics]
    cond = dict(study.report.conditions)
    annotated = annotate(table, study.objectives, study.constraints, params, cond)
    evaluations: dict = {}
    refs = reference_results(study, folder, annotated, params, evaluations)
    decision = decide(
        annotated,
        study.objectives,
        study.constraints,
        params,
        metrics,
        grids,
        refs,
        spread=study.report.spread,
        conditions=cond,
    )
    written = write_tables(annotated, folder)
    rec = recommended_frame(decision, params, metrics)
    atomic_write_text(folder / "recommended.csv", rec.to_csv(index=False))
    reasons = {name: r["reason"] for name, r in refs.items() if r.get("reason")}
    payload = {**decision.to_json(), "reference_reasons": reasons}
    atomic_write_json(folder / "decision.json", payload)
    written += [folder / "recommended.csv", folder / "decision.json"]
    if views and study.report.designs:
        written.append(write_views(study, folder, decision, progress, evaluations))
    if views:
        from .robustness import write_robustness

        written += write_robustness(study, folder, decision, progress=progress)
    return Finished(annotated, decision, written)


def parameter_space(study: Study, search: bool) -> tuple[list, dict | None]:
    """The parameter columns of a sweep's (or search's) table, and the grid (None for a search)."""
    if search:
        return [p.path for p in study.search], None
    return (
        [p.path for p in study.parameters],
        {p.path: [python_number(v) for v in g] for p, g in zip(study.parameters, study.grids)},
    )


def finish_run(
    study: Study,
    folder: Path,
    table: pd.DataFrame,
    interrupted: bool = False,
    views: bool = True,
    progress=None,
    search: bool = False,
) -> tuple[pd.DataFrame, list]:
    """The end of a sweep's (or ``search``'s) run: ``(annotated table, files written)``.

    An interrupted run writes the annotated tables only (no reference evaluations, no views).
    """
    params, grids = parameter_space(study, search)
    if interrupted:
        table = annotate(table, study.objectives, study.constraints, params, dict(study.report.conditions))
        return table, write_tables(table, folder)
    done = finish_study(study, folder, table, params, grids=grids, views=views, progress=progress)
    return done.table, done.written


def view_key(rec) -> str:
    """File stem of a recommended design's view: its table index, or the reference's name."""
    return f"design_{rec.index}" if rec.index is not None else f"reference_{rec.role.split(':', 1)[1]}"


def write_views(study: Study, folder: Path, decision: Decision, progress=None, evaluations: dict | None = None) -> Path:
    """The drawings' data of every recommended design, ``designs/<key>.npz`` and ``designs/index.json``.

    A view already stored for the same design (its problem hash) is kept; one that cannot be
    computed is recorded with the reason (the report says so instead of drawing it).
    ``evaluations`` (design hash → DesignEvaluation) are designs this run already evaluated: their
    parsed problems and analyses are reused.
    """
    from ..objectives.evaluation import DesignEvaluation
    from .views import compute_view, save_view

    vdir = folder / VIEWS_DIR
    vdir.mkdir(exist_ok=True)
    ipath = vdir / "index.json"
    try:
        old = json.loads(ipath.read_text()) if ipath.is_file() else {}
    except (OSError, ValueError):
        old = {}
    index = {}
    todo = []
    for r in decision.recommendations:
        key = view_key(r)
        if key in index:
            continue
        params = {p: r.values[p] for p in study.parameter_paths if p in r.values}
        try:
            data = study.point_problem(params)
        except Exception as exc:  # noqa: BLE001 — a design the study cannot take has no drawing
            index[key] = {"hash": "", "error": str(exc)}
            continue
        h = P.config_hash(data)
        if old.get(key, {}).get("hash") == h and (vdir / f"{key}.npz").is_file() and "error" not in old[key]:
            index[key] = old[key]
            continue
        index[key] = {"hash": h}
        todo.append((key, data, h))
    bar = None
    if todo and progress is not False:
        from .runner import progress_bar

        bar = progress_bar(len(todo), 0, "drawing data", progress)
    for key, data, h in todo:
        try:
            ev = (evaluations or {}).get(h) or DesignEvaluation.of(data, study.kind, f"{study.name} {key}")
            view = compute_view(ev)
            save_view(view, vdir / f"{key}.npz")
            index[key]["file"] = f"{key}.npz"
        except Exception as exc:  # noqa: BLE001 — a drawing must not lose the study
            tb = traceback.extract_tb(exc.__traceback__)[-1]
            index[key]["error"] = f"{type(exc).__name__}: {exc} ({tb.filename.rsplit('/', 1)[-1]}:{tb.lineno})"
        if bar is not None:
            bar.update(1)
    if bar is not None:
        bar.close()
    for stale in vdir.glob("*.npz"):
        if stale.stem not in index:
            stale.unlink()
    atomic_write_json(ipath, index)
    return ipath
