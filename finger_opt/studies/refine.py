"""Gradient-based refinement of a study's design: a constrained local optimiser on exact gradients.

From a design of a finished sweep or search (its knee, or a row of its table) the refinement
improves one objective over the study's continuous parameters, within the study's bounds (a
grid's range, a search's ``low``/``high``), keeping every other objective at least as good as
the start's (ε-constraints) and meeting the study's constraints:

    maximise (or minimise) f₀(p)   s.t.   f_k(p) ≥ f_k(p_start) (maximised objectives; ≤ for minimised),
                                          the study's constraints,   lo ≤ p ≤ hi.

The optimiser is a trust-region SQP on the parameters scaled to [0, 1]
(:class:`~.refine_model.TrustRegionSQP`, its quadratic programs by CasADi's qrqp), with the exact
gradients of :mod:`.sensitivity` (each evaluation of a design gives every metric and its gradient
at once: one evaluation, its equilibrium solves counted).  Integer and categorical parameters and the
report's conditions stay at the start's values.  It stops, and says why, where a metric it uses
is not differentiable (two one-sided derivatives: a contact about to open, two fingers tied
along a parameter) or where an accepted step changes an equilibrium's active set (a contact, a
stop: the metric has a kink between the two designs).  The refined design is the best iterate
that meets every constraint.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np

from ..errors import ConfigError
from .refine_model import (
    CONSTRAINT_TOL,
    DesignPoints,
    Point,
    RefinementStop,
    TrustRegionSQP,
)
from .spec import Study, python_number


@dataclass
class Refinement:
    """One start design and where the refinement took it."""

    start_index: int
    objective: tuple
    parameters: list
    bounds: list
    fixed: dict
    constraints: list  # (label, sense, bound, kind: 'epsilon' | 'study')
    iterates: list = field(default_factory=list)  # accepted points, the start first
    evaluations: int = 0
    solves: int = 0
    stop: str = ""
    seconds: float = 0.0
    best: int = 0  # iterate index of the refined design

    def feasible(self, pt: Point) -> bool:
        """Every constraint met, to the refinement's tolerance (1e-10 of its bound: rounding)."""
        return pt.status == "ok" and violation(pt, self.constraints) <= CONSTRAINT_TOL * len(self.constraints)

    def to_json(self) -> dict:
        it = self.iterates
        return {
            "start": self.start_index,
            "objective": list(self.objective),
            "parameters": self.parameters,
            "bounds": self.bounds,
            "fixed": self.fixed,
            "constraints": [list(c) for c in self.constraints],
            "evaluations": self.evaluations,
            "solves": self.solves,
            "stop": self.stop,
            "seconds": self.seconds,
            "iterations": len(it) - 1,
            "start_design": {**it[0].values, **self.fixed, **it[0].metrics},
            "refined": {**it[self.best].values, **self.fixed, **it[self.best].metrics},
            "improvement": _gain(it[0], it[self.best], self.objective),
        }


def _gain(a: Point, b: Point, objective) -> float | None:
    x, y = a.metrics.get(objective[0]), b.metrics.get(objective[0])
    return None if x is None or y is None else float(y - x)


def violation(pt: Point, constraints) -> float:
    total = 0.0
    for label, sense, bound, _ in constraints:
        v = pt.metrics.get(label)
        if v is None:
            return math.inf
        g = (v - bound) if sense == "max" else (bound - v)
        total += max(0.0, g) / (abs(bound) if bound else 1.0)
    return total


def continuous_space(study: Study) -> tuple[list, list]:
    """The study's continuous parameters and their bounds ``[(lo, hi)]`` (conditions excluded)."""
    cond = set(study.report.conditions)
    params, bounds = [], []
    for p, g in zip(study.parameters, study.grids):
        if p.kind == "float" and p.path not in cond and len(g) > 1:
            params.append(p.path)
            bounds.append((float(np.min(g)), float(np.max(g))))
    for sp in study.search or []:
        if sp.kind == "float" and sp.path not in params and sp.path not in cond:
            params.append(sp.path)
            bounds.append((float(sp.low), float(sp.high)))
    return params, bounds


def refine(study: Study, table, start: int, objective: str | None = None, max_iter: int = 30) -> Refinement:
    """Refine design ``start`` (a row index of the study's results ``table``).

    Parameters
    ----------
    study : Study
    table : DataFrame
        The study's results (``results.parquet``).
    start : int
        The start design's index.
    objective : str, optional
        The objective to improve (default: the study's first); the others become ε-constraints.
    max_iter : int
        Iterations (accepted or rejected steps).
    """
    t0 = time.perf_counter()
    labels = [o[0] for o in study.objectives]
    obj = objective or labels[0]
    if obj not in labels:
        raise ConfigError("--objective", f"must be one of the study's objectives ({', '.join(labels)}), got {obj!r}")
    direction = dict(study.objectives)[obj]
    params, bounds = continuous_space(study)
    if not params:
        raise ConfigError("parameters", "the study has no continuous parameter to refine")
    rows = table[table["index"] == start]
    if rows.empty:
        raise ConfigError("--from", f"design {start} is not in the study's results")
    row = rows.iloc[0]
    fixed = {p: python_number(row[p]) for p in study.parameter_paths if p not in params}
    x0 = np.array([float(row[p]) for p in params])
    cons = [(lab, "min" if d == "maximize" else "max", None, "epsilon") for lab, d in study.objectives if lab != obj]
    cons += [(c.label, c.sense, c.bound, "study") for c in study.constraints]
    designs = DesignPoints(study, params, fixed, list(dict.fromkeys([obj] + [c[0] for c in cons])))
    p0 = designs(x0)
    if p0.status != "ok":
        raise ConfigError("--from", f"design {start} has no value to start from ({p0.reason})")
    cons = [(lab, sense, p0.metrics[lab] if bound is None else bound, kind) for lab, sense, bound, kind in cons]
    out = Refinement(start, (obj, direction), params, [list(b) for b in bounds], fixed, cons, [p0])
    lo, hi = np.array([b[0] for b in bounds]), np.array([b[1] for b in bounds])
    problem = TrustRegionSQP(designs, lo, hi, obj, 1.0 if direction == "maximize" else -1.0, cons, p0)
    try:
        out.stop = problem.solve((x0 - lo) / problem.span, max_iter, out.iterates)
    except RefinementStop as exc:
        out.stop = f"stopped: {exc}"
    for pt in out.iterates:
        designs.complete(pt)
    out.evaluations = len(designs.cache)
    out.solves = designs.solves
    feas = [k for k, pt in enumerate(out.iterates) if out.feasible(pt)]
    if feas:
        out.best = max(feas, key=lambda k: problem.sign * out.iterates[k].metrics[obj])
    out.seconds = time.perf_counter() - t0
    return out


def study_results(study: Study, folder) -> tuple:
    """``(table, decision)`` of a finished study's results folder (checked to be this study's)."""
    import json
    from pathlib import Path

    from .results import read_meta, read_table

    folder = Path(folder)
    if not (folder / "decision.json").is_file():
        raise ConfigError(
            "STUDY",
            f"no finished results of {study.name!r} in {folder}: run finger-opt sweep (or search) on the study first",
        )
    meta = read_meta(folder)
    if meta.get("config_hash") not in (None, study.config_hash()):
        raise ConfigError(
            "STUDY",
            f"the results in {folder} are of another version of {study.name!r}: rerun the sweep (or search) first",
        )
    return read_table(folder), json.loads((folder / "decision.json").read_text())


def study_design(study: Study, folder, which: str) -> tuple[int, dict]:
    """``(index, {parameter: value})`` of the study's knee (``which='knee'``) or of one row (an index)."""
    table, dec = study_results(study, folder)
    if which == "knee":
        if dec.get("knee") is None:
            raise ConfigError("--from", "the study has no knee (fewer than two objectives, or no front)")
        idx = int(dec["knee"])
    else:
        try:
            idx = int(which)
        except ValueError:
            raise ConfigError("--from", f"must be 'knee' or a design index, got {which!r}") from None
    rows = table[table["index"] == idx]
    if rows.empty:
        raise ConfigError("--from", f"design {idx} is not in the study's results ({len(table)} designs)")
    return idx, {p: python_number(rows.iloc[0][p]) for p in study.parameter_paths}


def write_refinements(folder, study: Study, refinements: list) -> list:
    """``refine.csv`` (every iterate of every refinement) and ``refine.json`` (their summaries)."""
    import csv
    import io
    from pathlib import Path

    from ..io import atomic_write_json, atomic_write_text

    folder = Path(folder)
    metrics = [m.label for m in study.metrics]
    buf = io.StringIO()
    w = csv.writer(buf)
    params = refinements[0].parameters if refinements else []
    fixed = list(refinements[0].fixed) if refinements else []
    w.writerow(["start", "iteration", *params, *fixed, *metrics, "feasible", "violation", "refined"])
    for r in refinements:
        for k, pt in enumerate(r.iterates):
            w.writerow(
                [
                    r.start_index,
                    k,
                    *[repr(pt.values[p]) for p in params],
                    *r.fixed.values(),
                    *["" if pt.metrics.get(m) is None else repr(pt.metrics[m]) for m in metrics],
                    r.feasible(pt),
                    repr(violation(pt, r.constraints)),
                    k == r.best,
                ]
            )
    atomic_write_text(folder / "refine.csv", buf.getvalue())
    atomic_write_json(folder / "refine.json", {"refinements": [_clean(r.to_json()) for r in refinements]})
    return [folder / "refine.csv", folder / "refine.json"]


def _clean(x):
    if isinstance(x, dict):
        return {k: _clean(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_clean(v) for v in x]
    if isinstance(x, float) and not math.isfinite(x):
        return None
    if isinstance(x, np.generic):
        return x.item()
    return x


def refine_front(
    study: Study, table, front: list[int], objective: str | None = None, max_iter: int = 30
) -> list[Refinement]:
    """:func:`refine` from every design of the front in turn."""
    return [refine(study, table, i, objective, max_iter) for i in front]


__all__ = [
    "Refinement",
    "continuous_space",
    "refine",
    "refine_front",
    "study_design",
    "study_results",
    "violation",
    "write_refinements",
]
