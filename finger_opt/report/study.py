"""The report of a sweep or search: what a designer reads to pick a design.

``write_report(folder)`` reads ``results/<name>/`` (the resolved study and the
results table) and writes ``report.md`` and a self-contained ``report.html``
(images inlined, the table sortable by clicking a header), with plots under
``plots/``: metrics over the parameters (lines for one parameter, heatmaps
for two, small multiples beyond), the Pareto front (2-D; a pair plot for three
or more objectives; dominated and infeasible designs drawn distinctly),
parameter importances for searches, and a drawing of each of the best few
designs (the hand and its force field, the finger at equilibrium, or the focus
map).  Everything drawn is computed first; the plot functions only draw.
"""

from __future__ import annotations

import base64
import html
import json
import math
from pathlib import Path

import numpy as np
import pandas as pd

from ..io import atomic_savefig, atomic_write_text
from ..studies.results import pareto_mask, read_meta, read_table
from ..studies.spec import Constraint

MAX_MD_ROWS = 200


def classify(df: pd.DataFrame, objectives, constraints) -> pd.Series:
    """Per row: 'pareto', 'dominated', 'violates' (a constraint) or the status ('infeasible', 'failed',
    'error')."""
    cls = pd.Series(np.where(df["status"] == "ok", "dominated", df["status"]), index=df.index, dtype=object)
    ok = (df["status"] == "ok").to_numpy().copy()
    for c in constraints:
        v = df[c.label].to_numpy(float)
        bad = ok & np.array([c.g(None if np.isnan(x) else x) > 0 for x in v])
        cls[bad] = "violates"
        ok &= ~bad
    labels = [o[0] for o in objectives]
    if labels and ok.any():
        vals = df.loc[ok, labels].to_numpy(float)
        mask = pareto_mask(vals, [o[1] for o in objectives])
        idx = df.index[ok]
        cls[idx[mask]] = "pareto"
    return cls


def best_rows(df: pd.DataFrame, cls: pd.Series, objectives, k: int) -> pd.DataFrame:
    """The ``k`` non-dominated designs, best first by the first objective."""
    front = df[cls == "pareto"]
    if front.empty or not objectives:
        return front.head(0)
    label, direction = objectives[0]
    return front.sort_values(label, ascending=direction == "minimize").head(k)


# ---- plots ------------------------------------------------------------------------------------------
def _plt():
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    return plt


_STYLE = {"pareto": dict(c="tab:red", marker="o", s=28, label="non-dominated", zorder=3),
          "dominated": dict(c="0.55", marker="o", s=14, label="dominated", zorder=2),
          "violates": dict(c="tab:purple", marker="s", s=14, label="violates a constraint", zorder=2),
          "infeasible": dict(c="k", marker="x", s=18, label="infeasible", zorder=1),
          "failed": dict(c="tab:brown", marker="+", s=22, label="failed (did not converge)", zorder=1),
          "error": dict(c="tab:orange", marker="x", s=18, label="error", zorder=1)}


def plot_pareto(df, cls, objectives, path, title=""):
    """2 objectives: scatter with the front; 3+: pair plot; 1: the objective per design, sorted."""
    plt = _plt()
    labels = [o[0] for o in objectives]
    if len(labels) == 1:
        fig, ax = plt.subplots(figsize=(6.4, 3.6))
        v = df[labels[0]].to_numpy(float)
        order = np.argsort(-v if objectives[0][1] == "maximize" else v)
        for kind, st in _STYLE.items():
            m = (cls.to_numpy()[order] == kind) & np.isfinite(v[order])
            if m.any():
                ax.scatter(np.flatnonzero(m), v[order][m], **{k: x for k, x in st.items() if k != "label"},
                           label="best" if kind == "pareto" else st["label"])
        ax.set_xlabel("designs, best first")
        ax.set_ylabel(labels[0])
    elif len(labels) == 2:
        fig, ax = plt.subplots(figsize=(6.4, 5.0))
        x, y = df[labels[0]].to_numpy(float), df[labels[1]].to_numpy(float)
        for kind, st in _STYLE.items():
            m = (cls == kind).to_numpy() & np.isfinite(x) & np.isfinite(y)
            if m.any():
                ax.scatter(x[m], y[m], **st)
        m = (cls == "pareto").to_numpy()
        if m.sum() > 1:
            o = np.argsort(x[m])
            ax.plot(x[m][o], y[m][o], "-", color="tab:red", lw=1, alpha=0.6, drawstyle="steps-post"
                    if objectives[1][1] == "maximize" and objectives[0][1] == "minimize" else "default")
        nan = (cls.isin(["infeasible", "failed", "error"])).sum()
        ax.set_xlabel(f"{labels[0]} ({'↑' if objectives[0][1] == 'maximize' else '↓'} better)")
        ax.set_ylabel(f"{labels[1]} ({'↑' if objectives[1][1] == 'maximize' else '↓'} better)")
        if nan:
            ax.text(0.01, 0.01, f"{nan} designs without values not shown", transform=ax.transAxes,
                    fontsize=7, color="0.3")
        ax.legend(fontsize=7)
    else:
        k = len(labels)
        fig, axes = plt.subplots(k, k, figsize=(2.4 * k, 2.4 * k), squeeze=False)
        for i in range(k):
            for j in range(k):
                ax = axes[i, j]
                if i == j:
                    v = df[labels[i]].to_numpy(float)
                    ax.hist(v[np.isfinite(v)], bins=20, color="0.6")
                else:
                    x, y = df[labels[j]].to_numpy(float), df[labels[i]].to_numpy(float)
                    for kind, st in _STYLE.items():
                        m = (cls == kind).to_numpy() & np.isfinite(x) & np.isfinite(y)
                        if m.any():
                            ax.scatter(x[m], y[m], **{**st, "s": st["s"] / 2})
                if i == k - 1:
                    ax.set_xlabel(labels[j], fontsize=7)
                if j == 0:
                    ax.set_ylabel(labels[i], fontsize=7)
                ax.tick_params(labelsize=6)
        handles = [plt.Line2D([], [], ls="", marker=st["marker"], color=st["c"], label=st["label"])
                   for st in _STYLE.values()]
        fig.legend(handles=handles, loc="lower center", ncol=len(handles), fontsize=7)
    fig.suptitle(title or "objectives", fontsize=10)
    fig.tight_layout(rect=(0, 0.04 if len(labels) > 2 else 0, 1, 1))
    atomic_savefig(fig, path, dpi=130)
    plt.close(fig)


def plot_metrics(df, params, metrics, path, grid: bool, title=""):
    """Each metric over the parameters: lines (1), heatmaps (2 on a grid), small multiples (else)."""
    plt = _plt()
    num = [p for p in params if pd.api.types.is_numeric_dtype(df[p])]
    M = len(metrics)
    if grid and len(num) == 1 and len(params) == 1:
        fig, axes = plt.subplots(M, 1, figsize=(6.0, 2.4 * M), squeeze=False, sharex=True)
        p = num[0]
        d = df.sort_values(p)
        for i, m in enumerate(metrics):
            ax = axes[i, 0]
            ax.plot(d[p], d[m], "o-", ms=3)
            bad = d[d["status"] != "ok"]
            if len(bad):
                ax.plot(bad[p], np.zeros(len(bad)) if bad[m].isna().all() else bad[m], "x", color="k",
                        label="no value")
                ax.legend(fontsize=7)
            ax.set_ylabel(m, fontsize=8)
            ax.grid(alpha=0.3)
        axes[-1, 0].set_xlabel(p)
    elif grid and len(num) == 2 and len(params) == 2:
        cols = min(M, 3)
        rows = math.ceil(M / cols)
        fig, axes = plt.subplots(rows, cols, figsize=(4.4 * cols, 3.8 * rows), squeeze=False)
        px, py = num[1], num[0]
        xs, ys = np.sort(df[px].unique()), np.sort(df[py].unique())
        for i, m in enumerate(metrics):
            ax = axes[i // cols, i % cols]
            Z = df.pivot_table(index=py, columns=px, values=m, aggfunc="first").reindex(index=ys, columns=xs)
            im = ax.pcolormesh(_edges(xs), _edges(ys), Z.to_numpy(float), shading="flat", cmap="viridis")
            fig.colorbar(im, ax=ax, shrink=0.85)
            bad = df[df["status"] != "ok"]
            ax.plot(bad[px], bad[py], "x", color="w", ms=5)
            ax.set_xlabel(px, fontsize=8)
            ax.set_ylabel(py, fontsize=8)
            ax.set_title(m, fontsize=9)
        for j in range(M, rows * cols):
            axes[j // cols, j % cols].axis("off")
    else:
        P = max(len(num), 1)
        fig, axes = plt.subplots(M, P, figsize=(2.8 * P + 0.6, 2.3 * M), squeeze=False)
        for i, m in enumerate(metrics):
            for j, p in enumerate(num):
                ax = axes[i, j]
                ok = df["status"] == "ok"
                ax.scatter(df.loc[ok, p], df.loc[ok, m], s=8, c="tab:blue", alpha=0.7)
                ax.scatter(df.loc[~ok, p], np.full((~ok).sum(), np.nanmin(df[m]) if df[m].notna().any() else 0),
                           s=10, c="k", marker="x")
                if i == M - 1:
                    ax.set_xlabel(p, fontsize=7)
                if j == 0:
                    ax.set_ylabel(m, fontsize=7)
                ax.tick_params(labelsize=6)
    fig.suptitle(title or "metrics over the parameters", fontsize=10)
    fig.tight_layout()
    atomic_savefig(fig, path, dpi=120)
    plt.close(fig)


def _edges(v):
    v = np.asarray(v, float)
    if len(v) == 1:
        return np.array([v[0] - 0.5, v[0] + 0.5])
    mid = (v[1:] + v[:-1]) / 2
    return np.r_[v[0] - (mid[0] - v[0]), mid, v[-1] + (v[-1] - mid[-1])]


def plot_importances(imp: dict, path, title=""):
    plt = _plt()
    objs = [k for k, v in imp.items() if "error" not in v]
    if not objs:
        return False
    fig, axes = plt.subplots(1, len(objs), figsize=(4.2 * len(objs), 3.0), squeeze=False)
    for ax, o in zip(axes[0], objs):
        items = sorted(imp[o].items(), key=lambda kv: kv[1])
        ax.barh([k for k, _ in items], [v for _, v in items], color="tab:blue")
        ax.set_title(o, fontsize=9)
        ax.set_xlabel("importance (PED-ANOVA)", fontsize=8)
        ax.tick_params(labelsize=7)
    fig.suptitle(title or "parameter importances", fontsize=10)
    fig.tight_layout()
    atomic_savefig(fig, path, dpi=120)
    plt.close(fig)
    return True


def draw_design(data: dict, kind: str, path: Path, title: str) -> str:
    """Compute and draw one design: hand + coarse force field, finger at equilibrium, or focus map."""
    if kind == "hand":
        from ..analyses.field import force_field
        from ..config.hand import parse_hand_problem
        from .field import plot_field

        hp = parse_hand_problem(data, title)
        # a window around the whole hand (the problem's field may be a small one near the palm)
        reach = max(float(np.abs(d.base[0])) + float(d.links.sum()) * 0.8 for d in hp.hand.fingers)
        R = hp.object_radius
        xs = np.linspace(-reach, reach, 25)
        ys = np.linspace(R, max(float(d.links.sum()) for d in hp.hand.fingers) + 1.5 * R, 25)
        ff = force_field(hp.hand, xs, ys, hp.object_radius, hp.tendon, progress=False)
        from ..analyses.field import hand_forces
        ref = hand_forces(hp.hand, hp.object_center[None], hp.object_radius, hp.tendon)
        qs = [b.q[0] if b.converged[0] else None for b in ref.batches]
        plot_field(ff, hp.hand, path, title=title, reference=(hp.object_center, qs))
        return "force field (25 × 25 grid around the hand) and the fingers at the pull-in position"
    if kind == "finger":
        from ..config.problem import parse_problem
        from ..statics.equilibrium import solve_equilibrium
        from .draw import plot_equilibrium

        pb = parse_problem(data, title)
        eq = solve_equilibrium(pb.design, pb.object_center, pb.object_radius, pb.tendon,
                               locked=None if np.isnan(pb.locked).all() else pb.locked)
        plot_equilibrium(eq, pb.design, pb.object_center, pb.object_radius, path, title=title)
        return "the finger at equilibrium with its contact forces"
    from ..analyses.focus import focus_map
    from ..config.focus import parse_focus_problem
    from .focus import plot_focus

    fp = parse_focus_problem(data, title)
    fm = focus_map(fp.grasp, fp.xs, fp.hand, fp.rotations)
    plot_focus(fm, path, title=title)
    return "the grasp-force-focus map"


# ---- tables ---------------------------------------------------------------------------------------
def _fmt(v) -> str:
    if isinstance(v, (float, np.floating)):
        if np.isnan(v):
            return ""
        return f"{v:.6g}"
    return str(v)


def _md_table(df: pd.DataFrame) -> str:
    cols = list(df.columns)
    lines = ["| " + " | ".join(cols) + " |", "|" + "|".join("---" for _ in cols) + "|"]
    for _, r in df.iterrows():
        lines.append("| " + " | ".join(_fmt(r[c]).replace("|", "/") for c in cols) + " |")
    return "\n".join(lines)


def _html_table(df: pd.DataFrame, tid: str) -> str:
    head = "".join(f"<th onclick=\"sortTable('{tid}',{i})\">{html.escape(str(c))}</th>"
                   for i, c in enumerate(df.columns))
    rows = []
    for _, r in df.iterrows():
        cells = []
        for c in df.columns:
            v = r[c]
            sv = "" if isinstance(v, float) and np.isnan(v) else (repr(float(v)) if isinstance(v, (int, float, np.number)) else "")
            cells.append(f"<td data-v=\"{sv}\">{html.escape(_fmt(v))}</td>")
        cls = f" class=\"{r['class']}\"" if "class" in df.columns else ""
        rows.append(f"<tr{cls}>" + "".join(cells) + "</tr>")
    return f"<table id=\"{tid}\"><thead><tr>{head}</tr></thead><tbody>{''.join(rows)}</tbody></table>"


_JS = """
function sortTable(id, col) {
  const t = document.getElementById(id), b = t.tBodies[0];
  const rows = Array.from(b.rows), asc = t.dataset.col == col && t.dataset.dir != 'asc';
  rows.sort((a, c) => {
    const x = a.cells[col], y = c.cells[col];
    const nx = parseFloat(x.dataset.v), ny = parseFloat(y.dataset.v);
    let r = (!isNaN(nx) && !isNaN(ny)) ? nx - ny : x.textContent.localeCompare(y.textContent);
    return asc ? r : -r;
  });
  rows.forEach(r => b.appendChild(r));
  t.dataset.col = col; t.dataset.dir = asc ? 'asc' : 'desc';
}
"""
_CSS = """
body{font-family:system-ui,sans-serif;max-width:1200px;margin:2em auto;padding:0 1em;color:#222}
table{border-collapse:collapse;font-size:12px;margin:1em 0}th,td{border:1px solid #ccc;padding:2px 6px;text-align:right}
th{background:#eee;cursor:pointer;position:sticky;top:0}tr.pareto{background:#fde2e2}
tr.infeasible,tr.failed,tr.error{color:#888}pre{background:#f6f6f6;padding:1em;overflow:auto;font-size:12px}
img{max-width:100%}.scroll{max-height:600px;overflow:auto}
"""


def write_report(folder: str | Path, designs: bool | None = None) -> list[Path]:
    """Write ``report.md``, ``report.html`` and ``plots/`` for the study in ``folder``."""
    import yaml

    folder = Path(folder)
    meta = read_meta(folder)
    cfg = yaml.safe_load((folder / "study.yaml").read_text())
    df = read_table(folder)
    objectives = [tuple(o) for o in meta["objectives"]]
    constraints = [Constraint(c["metric"], c["bound"], c["sense"]) for c in meta.get("constraints", [])]
    params = list(meta["parameters"])
    metrics = list(meta["metrics"])
    rep = cfg["study"].get("report", {}) or {}
    n_best = int(rep.get("best", 3))
    draw = rep.get("designs", True) if designs is None else designs
    plots = folder / "plots"
    plots.mkdir(exist_ok=True)
    written: list[Path] = []
    cls = classify(df, objectives, constraints) if len(df) else pd.Series([], dtype=object)
    name = meta["name"]

    figs = []     # (title, path, caption)
    if len(df):
        p = plots / "pareto.png"
        plot_pareto(df, cls, objectives, p, title=f"{name}: objectives")
        figs.append(("Objectives" + (" — Pareto front" if len(objectives) > 1 else ""), p,
                     "non-dominated designs in red, dominated grey, constraint violations purple, "
                     "infeasible designs as crosses"))
        p = plots / "metrics.png"
        plot_metrics(df, params, metrics, p, grid=meta["type"] == "sweep", title=f"{name}: metrics")
        figs.append(("Metrics over the parameters", p, "crosses: designs without a value"))
    imp = {}
    if meta["type"] == "search" and (folder / "importances.json").is_file():
        imp = json.loads((folder / "importances.json").read_text())
        p = plots / "importances.png"
        if imp and plot_importances(imp, p, title=f"{name}: parameter importances"):
            figs.append(("Parameter importances", p, "Optuna's PED-ANOVA importance per objective: how much "
                                                     "each parameter matters for reaching the best values"))
    best = best_rows(df, cls, objectives, n_best) if len(df) else df
    design_figs = []
    if draw and len(best):
        from ..studies import parameters as P
        base = cfg["base_problem"]
        kind = cfg["kind"]
        for _, r in best.iterrows():
            values = {}
            for pth in params:
                v = r[pth]
                if isinstance(v, str) and v[:1] in "[{":
                    v = json.loads(v)
                values[pth] = v.item() if hasattr(v, "item") else v
            data = P.apply(base, kind, values)
            p = plots / f"design_{int(r['index'])}.png"
            label = ", ".join(f"{k} = {_fmt(v)}" for k, v in values.items())
            try:
                what = draw_design(data, kind, p, f"design {int(r['index'])}: {label}")
                design_figs.append((f"Design {int(r['index'])}", p, f"{label} — {what}"))
            except Exception as exc:   # noqa: BLE001 — a drawing failure must not lose the report
                design_figs.append((f"Design {int(r['index'])}", None, f"could not be drawn: {exc}"))

    shown = df.copy()
    if len(df):
        shown.insert(1, "class", cls.values)
    cols_front = ["index", *params, *[o[0] for o in objectives]]
    front = shown[shown["class"] == "pareto"][cols_front] if len(df) else df
    if len(objectives) and len(front):
        front = front.sort_values(objectives[0][0], ascending=objectives[0][1] == "minimize")
    counts = cls.value_counts().to_dict() if len(df) else {}
    seconds = float(df["seconds"].sum()) if len(df) else 0.0

    # ---- markdown -------------------------------------------------------------------------------
    md = [f"# {name}: {meta['type']} report", ""]
    if cfg["study"].get("description"):
        md += [cfg["study"]["description"].strip(), ""]
    md += [f"- designs evaluated: **{len(df)}** ({', '.join(f'{v} {k}' for k, v in counts.items()) or 'none'})",
           "- objectives: " + ", ".join(f"{o[0]} ({o[1]})" for o in objectives),
           "- constraints: " + (", ".join(f"{c.label} {'≤' if c.sense == 'max' else '≥'} {c.bound:g}"
                                             for c in constraints) or "none"),
           f"- evaluation time: {seconds:.1f} s in total ({seconds / max(len(df), 1):.3f} s per design)",
           f"- storage: `{meta.get('storage', '')}`", ""]
    md += ["## Non-dominated designs", "", _md_table(front) if len(front) else "_none_", ""]
    for title, p, cap in figs:
        md += [f"## {title}", "", f"![{title}](plots/{p.name})", "", f"_{cap}_", ""]
    if imp:
        md += ["### Importances", ""]
        for o, v in imp.items():
            md.append(f"- {o}: " + (", ".join(f"{k} {x:.2f}" for k, x in sorted(v.items(), key=lambda kv: -kv[1]))
                                    if "error" not in v else f"not available ({v['error']})"))
        md.append("")
    if design_figs:
        md += ["## Best designs", ""]
        for title, p, cap in design_figs:
            md += [f"### {title}", "", f"_{cap}_", ""] + ([f"![{title}](plots/{p.name})", ""] if p else [])
    md += ["## All designs", ""]
    if len(shown) > MAX_MD_ROWS:
        md += [f"_First {MAX_MD_ROWS} of {len(shown)} rows; all of them are in results.csv and report.html._", ""]
    md += [_md_table(shown.head(MAX_MD_ROWS)) if len(shown) else "_none_", ""]
    md += ["## Study", "", "```yaml", yaml.safe_dump(cfg["study"], sort_keys=False).strip(), "```", "",
           "<details><summary>Base problem</summary>", "", "```yaml",
           yaml.safe_dump(cfg["base_problem"], sort_keys=False).strip(), "```", "", "</details>", ""]
    atomic_write_text(folder / "report.md", "\n".join(md))
    written.append(folder / "report.md")

    # ---- html ------------------------------------------------------------------------------------
    def img(p):
        return f"<img src=\"data:image/png;base64,{base64.b64encode(p.read_bytes()).decode()}\">"

    h = [f"<!doctype html><html><head><meta charset=\"utf-8\"><title>{html.escape(name)}</title>"
         f"<style>{_CSS}</style><script>{_JS}</script></head><body>",
         f"<h1>{html.escape(name)}: {meta['type']} report</h1>"]
    if cfg["study"].get("description"):
        h.append(f"<p>{html.escape(cfg['study']['description'])}</p>")
    h.append("<ul>" + "".join(f"<li>{html.escape(x[2:])}</li>" for x in md[2:8] if x.startswith("- ")) + "</ul>")
    h += ["<h2>Non-dominated designs</h2>", _html_table(front, "front") if len(front) else "<p>none</p>"]
    for title, p, cap in figs:
        h += [f"<h2>{html.escape(title)}</h2>", img(p), f"<p><em>{html.escape(cap)}</em></p>"]
    if design_figs:
        h.append("<h2>Best designs</h2>")
        for title, p, cap in design_figs:
            h += [f"<h3>{html.escape(title)}</h3>", f"<p><em>{html.escape(cap)}</em></p>"] + ([img(p)] if p else [])
    h += ["<h2>All designs</h2><p>Click a column header to sort.</p>",
          f"<div class=\"scroll\">{_html_table(shown, 'all') if len(shown) else 'none'}</div>",
          "<h2>Study</h2><pre>" + html.escape(yaml.safe_dump(cfg["study"], sort_keys=False)) + "</pre>",
          "<details><summary>Base problem</summary><pre>"
          + html.escape(yaml.safe_dump(cfg["base_problem"], sort_keys=False)) + "</pre></details>",
          "</body></html>"]
    atomic_write_text(folder / "report.html", "\n".join(h))
    written.append(folder / "report.html")
    return written
