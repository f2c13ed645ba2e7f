"""Deciding from a study: feasibility, constrained domination, the front and the recommended designs.

Everything a report shows a designer to choose a design is computed here, from the results
table alone, and stored beside it (:mod:`.finish`); the report only draws it.

Rules
-----
Feasibility
    A design is *feasible* when it was evaluated (status ``ok``) and meets every constraint.
    Its *violation* is ``Σ_i max(0, g_i) / s_i`` with ``g_i`` the constraint's excess in the
    metric's unit (``value − max`` or ``min − value``) and ``s_i = |bound_i|``, or 1 where the
    bound is 0 (so ``pull_in_N ≥ 0`` is violated by so many newtons); it is infinite where a
    constraint's metric has no value.
Constrained domination (Deb's rule, as Optuna's and pymoo's constrained samplers use it)
    A feasible design beats every violating one; of two violating designs the one with less
    violation is better; of two feasible designs, Pareto dominance decides.  So the *front*
    (``pareto``) holds only feasible designs, and where none is feasible the least-violating
    designs are shown instead.
Duplicates
    Rows holding the same design (the same problem hash, e.g. a search proposing a design again)
    count once: the first row stands for them, with their ``count``.
Knee
    Each objective is scaled to [0, 1] over the front (1 = best).  The knee is the front design
    farthest beyond the line (plane, hyperplane) through the objectives' extremes (the front
    design best in each objective); where the extremes do not span one, or no design lies
    beyond it, the design nearest the ideal point (1, …, 1).
Recommendations
    ``knee``, ``best:<objective>`` (the front design best in it; ties broken by the other
    objectives in order), for three or more objectives up to ``spread`` front designs chosen
    farthest from those already recommended (in the scaled objectives), and
    ``reference:<name>`` for each reference design.  Without a feasible design:
    ``least_violation:<k>`` for the three designs with the least violation.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field

import numpy as np
import pandas as pd

from .neighbours import constant_metrics, plain, sensitivity
from .results import pareto_mask

KNEE_RULE = (
    "knee: the front design farthest beyond the {shape} through the objectives' extremes "
    "(the front designs best in each objective), after scaling each objective to [0, 1] over "
    "the front (1 = best); where no design lies beyond it, the design nearest the ideal point"
)
VIOLATION_RULE = (
    "violation = Σ max(0, excess) / |bound| over the constraints (divided by 1 where the "
    "bound is 0: then in the constraint's unit); a design that violates a constraint is "
    "never on the front, and of two violating designs the one with less violation is better"
)
DECISION_COLUMNS = ("feasible", "violation", "pareto", "count")
N_LEAST_VIOLATING = 3


def _sign(direction: str) -> float:
    """+1 where larger is better."""
    return 1.0 if direction == "maximize" else -1.0


def violations(df: pd.DataFrame, constraints) -> tuple[np.ndarray, np.ndarray]:
    """``(feasible (M,) bool, violation (M,) float ≥ 0)`` of each row (see the module's rules)."""
    ok = (df["status"] == "ok").to_numpy()
    viol = np.zeros(len(df))
    for c in constraints:
        v = df[c.label].to_numpy(float)
        g = np.array([c.g(None if np.isnan(x) else float(x)) for x in v])
        scale = abs(c.bound) if c.bound != 0 else 1.0
        viol += np.maximum(g, 0.0) / scale
    return ok & (viol == 0.0), viol


def design_keys(df: pd.DataFrame, params) -> list[str]:
    """One key per row naming its design: the problem hash, else the parameter values."""
    keys = []
    for _, r in df.iterrows():
        h = r.get("hash", "")
        keys.append(
            h
            if isinstance(h, str) and h
            else json.dumps([r[p] if not isinstance(r[p], np.generic) else r[p].item() for p in params], default=str)
        )
    return keys


def annotate(df: pd.DataFrame, objectives, constraints, params, conditions: dict | None = None) -> pd.DataFrame:
    """The table with ``feasible``, ``violation``, ``pareto`` and ``count`` (before ``status``).

    ``conditions`` (parameter → value): the front is taken among the designs at those values only.
    """
    out = df.drop(columns=[c for c in DECISION_COLUMNS if c in df.columns]).copy()
    feasible, viol = violations(out, constraints)
    keys = design_keys(out, params)
    count = pd.Series(keys).map(pd.Series(keys).value_counts()).to_numpy()
    first = ~pd.Series(keys).duplicated().to_numpy()  # the table is sorted by index: first = earliest
    pareto = np.zeros(len(out), bool)
    at = np.ones(len(out), bool)
    for p, v in (conditions or {}).items():
        at &= out[p].to_numpy(float) == float(v)
    cand = np.flatnonzero(feasible & first & at)
    labels = [o[0] for o in objectives]
    if labels and len(cand):
        pareto[cand[pareto_mask(out.loc[out.index[cand], labels].to_numpy(float), [o[1] for o in objectives])]] = True
    pos = out.columns.get_loc("status") if "status" in out.columns else len(out.columns)
    for k, (name, col) in enumerate(
        (("feasible", feasible), ("violation", viol), ("pareto", pareto), ("count", count.astype(int)))
    ):
        out.insert(pos + k, name, col)
    return out


def design_class(df: pd.DataFrame, params, conditions: dict | None = None) -> pd.Series:
    """Per row: 'pareto', 'dominated' (feasible), 'violates' (a constraint), 'duplicate' (a row
    repeating an earlier one's design), 'other condition' (feasible, but not at the ``conditions``
    the front is taken at) or the status of a design without values ('infeasible', 'failed',
    'error', …)."""
    at = np.ones(len(df), bool)
    for p, v in (conditions or {}).items():
        at &= df[p].to_numpy(float) == float(v)
    cls = np.where(
        df["status"] != "ok",
        df["status"].astype(str),
        np.where(
            df["pareto"], "pareto", np.where(~df["feasible"], "violates", np.where(at, "dominated", "other condition"))
        ),
    )
    first = ~pd.Series(design_keys(df, params)).duplicated().to_numpy()
    cls = np.where((df["status"] == "ok") & ~first, "duplicate", cls)
    return pd.Series(cls, index=df.index, dtype=object)


def scaled(values: np.ndarray, directions, lo=None, hi=None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Objectives scaled to [0, 1], 1 = best: ``(U (M, K), worst (K,), best (K,))`` over ``values``.

    A constant objective scales to 1 everywhere.
    """
    s = np.array([_sign(d) for d in directions])
    v = np.asarray(values, float) * s
    worst = v.min(axis=0) if lo is None else lo
    best = v.max(axis=0) if hi is None else hi
    span = np.where(best > worst, best - worst, 1.0)
    u = np.where(best > worst, (v - worst) / span, 1.0)
    return u, worst * s, best * s


def knee_of(u: np.ndarray) -> tuple[int, str]:
    """Row of the knee of a front ``u`` (M, K) scaled to [0, 1], and which shape it was measured from."""
    m, k = u.shape
    if m == 1:
        return 0, "only design"
    varying = [j for j in range(k) if np.ptp(u[:, j]) > 0]
    if not varying:
        return 0, "all equal"
    uu = u[:, varying]
    kk = len(varying)
    extremes = [_best_in(uu, j) for j in range(kk)]
    shape = {1: "point", 2: "line", 3: "plane"}.get(kk, "hyperplane")
    if kk == 1:
        return extremes[0], "point"
    E = uu[extremes]
    if len(set(extremes)) == kk and np.linalg.matrix_rank(E) == kk:
        n = np.linalg.solve(E, np.ones(kk))
        d = (uu @ n - 1.0) / np.linalg.norm(n)
        if d.max() > 1e-12:
            return int(np.argmax(d)), shape
    return int(np.argmin(np.linalg.norm(1.0 - uu, axis=1))), "ideal point"


def _best_in(u: np.ndarray, j: int) -> int:
    """Row best in column j, ties broken by the other columns in order."""
    order = np.lexsort(tuple(-u[:, c] for c in reversed([j] + [c for c in range(u.shape[1]) if c != j])))
    return int(order[0])


def spread_of(u: np.ndarray, chosen: list[int], n: int) -> list[int]:
    """Up to ``n`` rows of ``u`` farthest (greedily) from the ``chosen`` ones."""
    picked = list(dict.fromkeys(chosen))
    out = []
    for _ in range(n):
        d = np.min(np.linalg.norm(u[:, None, :] - u[picked][None, :, :], axis=2), axis=1)
        i = int(np.argmax(d))
        if d[i] <= 1e-9:
            break
        picked.append(i)
        out.append(i)
    return out


def ranks(df: pd.DataFrame, objectives, values: dict, params, conditions: dict | None = None) -> dict:
    """Rank (1 = best) of ``values`` among the feasible designs (at the ``conditions``) per objective:
    ``{label: [rank, of]}``."""
    pool = df[df["feasible"]]
    for p, v in (conditions or {}).items():
        pool = pool[pool[p].to_numpy(float) == float(v)]
    pool = pool[~pd.Series(design_keys(pool, params), index=pool.index).duplicated()] if len(pool) else pool
    out = {}
    for label, direction in objectives:
        v = values.get(label)
        col = pool[label].to_numpy(float) * _sign(direction)
        if v is None or not np.isfinite(v):
            out[label] = [None, int(len(pool))]
            continue
        out[label] = [int(np.sum(col > v * _sign(direction) + 1e-12 * max(1.0, abs(v))) + 1), int(len(pool))]
    return out


def dominates(a: dict, b: dict, objectives) -> bool:
    """Pareto dominance of value mappings (``a`` at least as good everywhere, better somewhere)."""
    better = False
    for label, direction in objectives:
        x, y = _sign(direction) * a[label], _sign(direction) * b[label]
        if x < y:
            return False
        better |= x > y
    return better


def standing(
    values: dict, feasible: bool, violation: float, status: str, front: pd.DataFrame, objectives, on_grid_index
) -> dict:
    """Where a (reference) design stands against the front.

    Returns ``{on_front, dominated_by: [{index, improvement: {label: Δ}}], best_dominator, why}``;
    ``best_dominator`` is the dominating front design whose smallest scaled improvement is largest.
    """
    if status != "ok":
        return {"on_front": False, "dominated_by": [], "best_dominator": None, "why": f"it has no values ({status})"}
    if not feasible:
        return {
            "on_front": False,
            "dominated_by": [],
            "best_dominator": None,
            "why": f"it violates the constraints (violation {violation:.4g}), so every feasible design beats it",
        }
    labels = [o[0] for o in objectives]
    doms = []
    for _, r in front.iterrows():
        rv = {lab: float(r[lab]) for lab in labels}
        if int(r["index"]) != on_grid_index and dominates(rv, values, objectives):
            doms.append({"index": int(r["index"]), "improvement": {lab: rv[lab] - values[lab] for lab in labels}})
    best = None
    if doms:
        span = {lab: max(float(np.ptp(front[lab].to_numpy(float))), 1e-12) for lab in labels}
        best = max(
            doms, key=lambda d: min(_sign(dict(objectives)[lab]) * d["improvement"][lab] / span[lab] for lab in labels)
        )["index"]
    return {
        "on_front": not doms,
        "dominated_by": doms,
        "best_dominator": best,
        "why": "no feasible design dominates it"
        if not doms
        else f"dominated by {len(doms)} front design{'s' if len(doms) > 1 else ''}",
    }


@dataclass
class Recommendation:
    """One row of ``recommended.csv``: a role and the design that fills it.

    ``index`` is the design's row of the results table (None for a reference off the grid);
    ``values`` its parameters and metrics; ``ranks``/``trade`` per objective (against the knee);
    ``sensitivity`` from :func:`sensitivity`; ``standing`` from :func:`standing` (references).
    """

    role: str
    index: int | None
    values: dict
    status: str = "ok"
    feasible: bool = True
    violation: float = 0.0
    ranks: dict = field(default_factory=dict)
    trade: dict = field(default_factory=dict)
    sensitivity: dict = field(default_factory=dict)
    standing: dict | None = None
    key: str = ""


@dataclass
class Decision:
    """What a study's report shows, computed from its table (stored as ``decision.json``)."""

    n_designs: int
    n_unique: int
    counts: dict
    n_feasible: int
    front: list
    knee: int | None
    knee_shape: str
    recommendations: list
    constant: dict
    scale: dict
    rules: dict
    conditions: dict = field(default_factory=dict)

    def to_json(self) -> dict:
        d = dict(self.__dict__)
        d["recommendations"] = [dict(r.__dict__) for r in self.recommendations]
        return _jsonable(d)


def _jsonable(x):
    if isinstance(x, dict):
        return {str(k): _jsonable(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_jsonable(v) for v in x]
    if isinstance(x, np.generic):
        x = x.item()
    if isinstance(x, float) and not math.isfinite(x):
        return None if math.isnan(x) else ("inf" if x > 0 else "-inf")
    return x


def decide(
    df: pd.DataFrame,
    objectives,
    constraints,
    params,
    metrics,
    grids: dict | None = None,
    references: dict | None = None,
    spread: int = 3,
    conditions: dict | None = None,
) -> Decision:
    """The front, the knee and the recommended designs of an annotated table (:func:`annotate`).

    Parameters
    ----------
    df : DataFrame
        The annotated results table.
    objectives : list of (label, direction)
    constraints : list of Constraint
    params, metrics : list of str
    grids : dict, optional
        Parameter → grid values (a sweep): enables local sensitivities.
    references : dict, optional
        Name → ``{"index": row or None, "values": {...}, "status", "feasible", "violation", "key"}``.
    spread : int
        Well-spread front designs to add for three or more objectives.
    conditions : dict, optional
        Parameter → value the front was taken at (:func:`annotate`).
    """
    labels = [o[0] for o in objectives]
    dirs = [o[1] for o in objectives]
    cls = design_class(df, params, conditions) if len(df) else pd.Series([], dtype=object)
    front = df[df["pareto"]] if len(df) else df
    u = None
    scale = {}
    knee, shape = None, "none"
    recs: list[Recommendation] = []

    def rec(role, row, **kw):
        vals = {c: plain(row[c]) for c in [*params, *metrics]}
        return Recommendation(
            role,
            int(row["index"]),
            vals,
            str(row["status"]),
            bool(row["feasible"]),
            float(row["violation"]),
            key=design_keys(pd.DataFrame([row]), params)[0],
            **kw,
        )

    if len(front) and labels:
        u, worst, best = scaled(front[labels].to_numpy(float), dirs)
        scale = {lab: [float(worst[j]), float(best[j])] for j, lab in enumerate(labels)}
        if len(labels) > 1:
            ki, shape = knee_of(u)
            knee = int(front.iloc[ki]["index"])
            recs.append(rec("knee", front.iloc[ki]))
        extremes = []
        for j, lab in enumerate(labels):
            bi = _best_in(u, j)
            extremes.append(bi)
            recs.append(rec(f"best:{lab}", front.iloc[bi]))
        if len(labels) >= 3 and spread > 0:
            chosen = [ki, *extremes]
            for n, i in enumerate(spread_of(u, chosen, spread), 1):
                recs.append(rec(f"spread:{n}", front.iloc[i]))
    elif len(df):
        pool = df[df["status"] == "ok"]
        for p, v in (conditions or {}).items():
            pool = pool[pool[p].to_numpy(float) == float(v)]
        pool = pool[~pd.Series(design_keys(pool, params), index=pool.index).duplicated()]
        for n, (_, r) in enumerate(pool.sort_values(["violation", "index"]).head(N_LEAST_VIOLATING).iterrows(), 1):
            recs.append(rec(f"least_violation:{n}", r))

    for name, ref in (references or {}).items():
        r = Recommendation(
            f"reference:{name}",
            ref.get("index"),
            dict(ref["values"]),
            ref["status"],
            bool(ref["feasible"]),
            float(ref["violation"]),
            key=ref.get("key", ""),
        )
        if labels:
            r.standing = standing(ref["values"], r.feasible, r.violation, r.status, front, objectives, ref.get("index"))
        recs.append(r)

    knee_vals = next((r.values for r in recs if r.role == "knee"), None)
    for r in recs:
        if r.status == "ok" and labels:
            r.ranks = ranks(df, objectives, r.values, params, conditions)
            if knee_vals is not None:
                r.trade = {lab: float(r.values[lab]) - float(knee_vals[lab]) for lab in labels}
        if grids and r.index is not None:
            r.sensitivity = sensitivity(df, r.index, grids, metrics)

    uniq = int((~pd.Series(design_keys(df, params)).duplicated()).sum()) if len(df) else 0
    nshape = {2: "line", 3: "plane"}.get(len(labels), "hyperplane")
    return Decision(
        n_designs=int(len(df)),
        n_unique=uniq,
        counts={str(k): int(v) for k, v in cls.value_counts().items()},
        n_feasible=int(((df["feasible"]) & ~pd.Series(design_keys(df, params), index=df.index).duplicated()).sum())
        if len(df)
        else 0,
        front=[int(i) for i in front["index"]] if len(front) else [],
        knee=knee,
        knee_shape=shape,
        recommendations=recs,
        constant=constant_metrics(df, metrics),
        scale=scale,
        rules={
            "knee": KNEE_RULE.format(shape=nshape) if len(labels) > 1 else "",
            "violation": VIOLATION_RULE if constraints else "",
            "conditions": (
                "the front and the recommendations are taken at "
                + ", ".join(f"{p} = {v:g}" for p, v in conditions.items())
                + " (conditions, not choices); "
                "the tables and the metrics plot cover every condition"
            )
            if conditions
            else "",
        },
        conditions=dict(conditions or {}),
    )


def recommended_frame(decision: Decision, params, metrics) -> pd.DataFrame:
    """``recommended.csv``: role, index, the parameters, every metric, status, feasible, violation."""
    rows = []
    for r in decision.recommendations:
        row = {"role": r.role, "index": r.index}
        for c in [*params, *metrics]:
            v = r.values.get(c)
            row[c] = json.dumps(v) if isinstance(v, (list, dict)) else v
        row.update(status=r.status, feasible=r.feasible, violation=r.violation)
        rows.append(row)
    df = pd.DataFrame(rows, columns=["role", "index", *params, *metrics, "status", "feasible", "violation"])
    df["index"] = df["index"].astype("Int64")
    return df
