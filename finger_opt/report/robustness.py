"""What a study report shows of its designs' robustness and refinement (reads the stored results, draws).

- each recommended design's card: its exact sensitivities (``sensitivities.json``) and, with the
  study's tolerances, its tolerance analysis (``tolerances.json``, the samples in
  ``designs/<key>.tolerance.npz``) with one histogram per metric;
- a refinement section (``refine.json``, from ``finger-opt refine``): each refined design beside
  the one it started from, and for two objectives the front before and after.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from .sensitivity import cell as _derivative_cell
from .sensitivity import num, per_unit, slug
from .tolerance import HEADERS, tolerance_rows


def _read(path: Path) -> dict:
    try:
        return json.loads(path.read_text()) if path.is_file() else {}
    except (OSError, ValueError):
        return {}


class _Stored:
    """A stored sensitivity table as :func:`~.sensitivity.cell` reads it."""

    def __init__(self, d: dict):
        self.parameters = d["parameters"]
        self.values = d["values"]
        self.plus = {
            m: np.array([np.nan if v[0] is None else v[0] for v in d["one_sided"][m].values()]) for m in d["one_sided"]
        }
        self.minus = {
            m: np.array([np.nan if v[1] is None else v[1] for v in d["one_sided"][m].values()]) for m in d["one_sided"]
        }
        self.parameter_values = [d["parameter_values"][p] or 0.0 for p in self.parameters]

    def derivative(self, metric):
        p, q = self.plus[metric], self.minus[metric]
        same = np.abs(p - q) <= 1e-7 * np.maximum(np.abs(p), np.abs(q)) + 1e-300
        return np.where(same & np.isfinite(p), 0.5 * (p + q), np.nan)


def _cells(texts):
    return [{"text": t, "sort": ""} for t in texts]


def sensitivity_card(d: dict, metrics: list, quantity) -> tuple[dict | None, list]:
    """The card's table (metrics × parameters) and its notes, from one ``sensitivities.json`` entry."""
    if "error" in d:
        return None, [f"no sensitivities: {d['error']}"]
    if not d.get("parameters"):
        return None, ["the study has no parameter to differentiate in"]
    s = _Stored(d)
    rows = []
    for m in metrics:
        if m not in d["metrics"]:
            continue
        unit = d["units"].get(m, "")
        texts = [quantity(m)]
        for j, p in enumerate(s.parameters):
            if m not in s.plus:
                texts.append("not smooth")
            else:
                c = _derivative_cell(s, m, j)
                texts.append(f"{c} {per_unit(unit, d['parameter_units'][p])}".strip() if c not in ("", "—") else c)
        rows.append({"cells": _cells(texts), "cls": ""})
    notes = [f"{quantity(m, False)}: {d['notes'][m]}" for m in metrics if d["notes"].get(m)]
    if any("*" in c["text"] for r in rows for c in r["cells"]):
        notes.insert(0, "a/b*: on a kink there: the right / left derivatives")
    return {"columns": ["metric", *[f"∂/∂ {p}" for p in s.parameters]], "rows": rows}, notes


def tolerance_card(t: dict, quantity) -> tuple[dict | None, list]:
    """The card's tolerance table and its lines (constraints, notes), from one ``tolerances.json`` entry."""
    if "error" in t:
        return None, [f"no tolerance analysis: {t['error']}"]
    rows = tolerance_rows(t["metrics"])
    for r, m in zip(rows, t["metrics"]):
        unit = f" [{m['unit']}]" if m["unit"] not in ("", "1") else ""
        r[0] = quantity(m["label"], False) + unit
    lines = [
        f"{t['samples']} samples, {t['distribution']} over ± (seed {t['seed']}), each finger made "
        "separately: "
        + ", ".join(f"{x['coordinate']} {x['given']}" for x in t["tolerances"][:6])
        + (" …" if len(t["tolerances"]) > 6 else "")
    ]
    for c in t["constraints"]:
        rel = "≥" if c["sense"] == "min" else "≤"
        lines.append(
            f"{quantity(c['metric'], False)} {rel} {c['bound']:g}: met by {100 * c['probability']:.1f} % "
            f"of the samples (± {100 * c['stderr']:.1f} %)"
        )
    lines += [f"{quantity(m['label'], False)}: {m['note']}" for m in t["metrics"] if m.get("note")]
    if t.get("field_metrics"):
        lines.append(
            "the " + ", ".join(quantity(m, False) for m in t["field_metrics"]) + " needs a force field per sample: "
            "`finger-opt tolerance STUDY --from INDEX` gives them"
        )
    return {"columns": HEADERS, "rows": [{"cells": _cells(r), "cls": ""} for r in rows]}, lines


def add_to_cards(folder: Path, cards: list, metrics: list, quantity) -> None:
    """Attach ``gradient``/``gradient_notes`` and ``tolerance``/``tolerance_lines`` to the cards."""
    sens, tols = _read(folder / "sensitivities.json"), _read(folder / "tolerances.json")
    for c in cards:
        c["gradient"], c["gradient_notes"] = (
            sensitivity_card(sens[c["key"]], metrics, quantity) if c["key"] in sens else (None, [])
        )
        c["tolerance"], c["tolerance_lines"] = (
            tolerance_card(tols[c["key"]], quantity) if c["key"] in tols else (None, [])
        )
        c["histograms"] = []
        c["refined"] = ""
    for r in _read(folder / "refine.json").get("refinements", []):
        for c in cards:
            if c["key"] == f"design_{r['start']}":
                a, b = r["start_design"], r["refined"]
                obj = r["objective"][0]
                moved = ", ".join(f"{p} {num(a[p], 6)} → {num(b[p], 6)}" for p in r["parameters"])
                c["refined"] = (
                    f"Refined (finger-opt refine, {r['evaluations']} evaluations): {moved}; "
                    f"{quantity(obj)} {num(a[obj])} → {num(b[obj])}; {r['stop']}."
                )


def refinement(folder: Path, params: list, objectives: list, quantity) -> dict | None:
    """The refinement section: one row per refined design (start → refined), and the lines of why each stopped."""
    ref = _read(folder / "refine.json").get("refinements")
    if not ref:
        return None
    labels = list(dict.fromkeys([o for o, _ in objectives] + [c[0] for c in ref[0]["constraints"]]))
    rows = []
    for r in ref:
        a, b = r["start_design"], r["refined"]
        rows.append(
            {
                "cells": _cells(
                    [
                        str(r["start"]),
                        *[f"{num(a.get(p), 6)} → {num(b.get(p), 6)}" for p in params],
                        *[f"{num(a.get(m))} → {num(b.get(m))}" for m in labels],
                        str(r["evaluations"]),
                        str(r["solves"]),
                    ]
                ),
                "cls": "",
            }
        )
    obj = ref[0]["objective"]
    lines = [
        f"design {r['start']}: {r['iterations']} iterations, {r['evaluations']} evaluations "
        f"({r['solves']} equilibrium solves); {r['stop']}"
        for r in ref
    ]
    cons = ", ".join(
        f"{quantity(c[0], False)} {'≥' if c[1] == 'min' else '≤'} {c[2]:.6g}"
        + (" (the start's)" if c[3] == "epsilon" else "")
        for c in ref[0]["constraints"]
    )
    return {
        "table": {
            "columns": ["start", *params, *[quantity(m) for m in labels], "evaluations", "equilibrium solves"],
            "rows": rows,
        },
        "lines": lines,
        "goal": f"{obj[1]} {quantity(obj[0], False)}" + (f" subject to {cons}" if cons else ""),
        "data": ref,
    }


def draw(model: dict, folder: Path, plots: Path, tick=lambda: None) -> list[dict]:
    """Histograms of the cards' tolerance analyses and the refinement figure; the figures added."""
    from ..studies.robustness import load_samples
    from .tolerance import plot_histogram

    d = model["_data"]
    tols = _read(folder / "tolerances.json")
    for c in model["cards"]:
        t = tols.get(c["key"])
        if not t or "error" in t or "file" not in t:
            continue
        values = load_samples(folder, t)
        for m in t["metrics"]:
            v = values.get(m["label"])
            if v is None or not np.isfinite(v).any():
                continue
            bounds = [x["bound"] for x in t["constraints"] if x["metric"] == m["label"]]
            name = f"{c['key']}_tolerance_{slug(m['label'])}.png"
            q = d["info"].get(m["label"], {}).get("quantity", m["label"])
            plot_histogram(
                {
                    "values": v[np.isfinite(v)],
                    "nominal": m["nominal"],
                    "low": m["low"],
                    "high": m["high"],
                    "unit": m["unit"],
                    "bounds": bounds,
                },
                plots / name,
                q,
                title=f"{c['title']}: {q} over {t['samples']} samples",
            )
            c["histograms"].append(
                {"file": name, "caption": f"{q}: the samples, the design (black), the first-order worst case (dashed)"}
            )
            tick()
    figs = []
    ref = model.get("refinement")
    if ref and len(d["objectives"]) >= 2 and len(d["df"]):
        plot_refinement(
            d["df"],
            d["cls"],
            d["objectives"],
            d["info"],
            ref["data"],
            plots / "refinement.png",
            title=f"{model['name']}: the front before and after refinement",
        )
        figs.append(
            {
                "section": "refinement",
                "title": "The front before and after refinement",
                "file": "refinement.png",
                "caption": "grey: every feasible design; red: the front; green: the refined designs, each "
                "with an arrow from the design it started from; the dashed staircase is the "
                "front of the designs and the refined ones together",
            }
        )
        tick()
    return figs


def figure_count(model: dict, folder: Path) -> int:
    """How many figures :func:`draw` will draw (for the report's progress bar)."""
    tols = _read(Path(folder) / "tolerances.json")
    n = sum(
        len(t.get("metrics", []))
        for k, t in tols.items()
        if "error" not in t and any(c["key"] == k for c in model["cards"])
    )
    return n + (1 if model.get("refinement") else 0)


def plot_refinement(df, cls, objectives, info, refinements: list, path, title: str = "") -> None:
    """The first two objectives: feasible designs, the front, the refined designs with arrows from their
    starts, and the staircase of the front of both together."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from .study_plots import axis_label, staircase

    (a, da), (b, db) = objectives[0], objectives[1]
    x, y = df[a].to_numpy(float), df[b].to_numpy(float)
    feas = cls.isin(["pareto", "dominated"]).to_numpy() & np.isfinite(x) & np.isfinite(y)
    front = (cls == "pareto").to_numpy() & feas
    fig, ax = plt.subplots(figsize=(7.0, 5.2))
    ax.scatter(x[feas & ~front], y[feas & ~front], s=14, c="0.7", label="feasible designs")
    ax.scatter(x[front], y[front], s=30, c="tab:red", zorder=3, label="the front (before)")
    if front.any():
        sx, sy = staircase(x[front], y[front], [da, db])
        ax.plot(sx, sy, "-", color="tab:red", lw=1, alpha=0.7)
    px, py = [], []
    for r in refinements:
        s0, s1 = r["start_design"], r["refined"]
        if None in (s0.get(a), s0.get(b), s1.get(a), s1.get(b)):
            continue
        ax.annotate("", (s1[a], s1[b]), (s0[a], s0[b]), arrowprops={"arrowstyle": "->", "color": "tab:green"})
        px.append(s1[a])
        py.append(s1[b])
    ax.scatter(px, py, s=46, marker="P", c="tab:green", zorder=4, label="refined designs (after)")
    allx, ally = np.r_[x[front], px], np.r_[y[front], py]
    if allx.size:
        from ..studies.results import pareto_mask

        keep = pareto_mask(np.c_[allx, ally], [da, db])
        sx, sy = staircase(allx[keep], ally[keep], [da, db])
        ax.plot(sx, sy, "--", color="tab:green", lw=1, label="the front after refinement")
    ax.set_xlabel(axis_label(a, info))
    ax.set_ylabel(axis_label(b, info))
    ax.grid(alpha=0.25)
    ax.legend(fontsize=7, loc="best")
    ax.set_title(title, fontsize=9)
    fig.tight_layout()
    from ..io import atomic_savefig

    atomic_savefig(fig, path, dpi=130)
    plt.close(fig)


__all__ = [
    "add_to_cards",
    "draw",
    "figure_count",
    "plot_refinement",
    "refinement",
    "sensitivity_card",
    "tolerance_card",
]
