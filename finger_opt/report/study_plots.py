"""The figures of a study report (matplotlib; they draw what the study stage computed).

- :func:`plot_front` — two objectives: every design by its class (front, dominated, violating a
  constraint, each status without values), the front as its attainment staircase, every front
  point labelled with its index, the knee, the extremes and the reference designs marked.
  One objective: the designs sorted.  Three or more: :func:`plot_pairs` and :func:`plot_parallel`.
- :func:`plot_metrics` — each (non-constant) metric over the parameters.
- :func:`plot_importances` — a search's parameter importances.
- :func:`plot_view` — one recommended design's drawing from its stored view.
"""

from __future__ import annotations

import math

import numpy as np
import pandas as pd

from ..io import atomic_savefig
from ..studies.sensitivity import parameter_quantity, parameter_unit

DPI = 110
# Designs by class; a status not listed here (a new one) gets a colour of its own from _EXTRA.
STYLE = {
    "pareto": dict(c="tab:red", marker="o", s=30, zorder=4, label="front: feasible, non-dominated"),
    "dominated": dict(c="0.55", marker="o", s=14, zorder=3, label="feasible but dominated"),
    "violates": dict(c="tab:purple", marker="s", s=14, zorder=2, label="violates a constraint"),
    "other condition": dict(c="0.8", marker="o", s=10, zorder=1, label="feasible, at another condition"),
    "infeasible": dict(c="k", marker="x", s=20, zorder=1, label="infeasible"),
    "failed": dict(c="tab:orange", marker="x", s=20, zorder=1, label="failed (no convergence)"),
    "error": dict(c="tab:brown", marker="x", s=20, zorder=1, label="error"),
}
_EXTRA = ("tab:olive", "tab:cyan", "tab:pink", "tab:blue")
SKIP = ("duplicate",)  # a repeat of an earlier row's design: drawn once, as that row


def save_png(fig, path) -> None:
    """Write a figure of the study report (PNG at the report's resolution), atomically."""
    # fast PNG compression: the figures are inlined in report.html, where a few more kB cost
    # less than the compression time (a report must take less time than the study it reports)
    atomic_savefig(fig, path, dpi=DPI, pil_kwargs={"compress_level": 1})


def style(cls: str, k: int = 0) -> dict:
    """Marker style of a design class (any status, also one added later, gets one)."""
    return STYLE.get(cls, dict(c=_EXTRA[k % len(_EXTRA)], marker="x", s=20, zorder=1, label=cls))


def axis_label(label: str, info: dict) -> str:
    """``pull-in force [N] ↑``: the quantity in words, its unit, which way is better."""
    i = info.get(label, {})
    unit = i.get("unit", "")
    arrow = {"maximize": " ↑", "minimize": " ↓"}.get(i.get("direction", ""), "")
    return f"{i.get('quantity', label)}{f' [{unit}]' if unit and unit != '1' else ''}{arrow}"


def parameter_label(path: str) -> str:
    """``pulley ratio β1``, ``base spacing [mm]``: a study parameter in words, with its unit."""
    unit = parameter_unit(path)
    return f"{parameter_quantity(path)}{f' [{unit}]' if unit != '1' else ''}"


def pyplot():
    """matplotlib's pyplot on the Agg backend (imported on first use: 0.3 s)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _classes(cls: pd.Series) -> list[str]:
    known = [c for c in STYLE if (cls == c).any()]
    return known + sorted(set(cls) - set(STYLE) - set(SKIP))


def staircase(x: np.ndarray, y: np.ndarray, directions) -> tuple[np.ndarray, np.ndarray]:
    """The attainment staircase through front points (x, y): the boundary of what they dominate.

    Between two neighbours it steps along the worse of the two in each objective, never across
    the gap between them.
    """
    sx = 1.0 if directions[0] == "minimize" else -1.0
    sy = 1.0 if directions[1] == "minimize" else -1.0
    a, b = x * sx, y * sy  # both minimised
    o = np.lexsort((b, a))
    a, b = a[o], b[o]
    px, py = [a[0]], [b[0]]
    for i in range(1, len(a)):
        px += [a[i], a[i]]
        py += [py[-1], b[i]]
    return np.array(px) * sx, np.array(py) * sy


def _marks(ax, values_of, recs, names: bool = True):
    """Knee (star), extremes (diamonds) and references (triangles), with their names where
    ``names`` (not on an overview whose scale would put a name beside another design)."""
    done = set()
    for r in recs:
        role = r["role"]
        v = values_of(r)
        if v is None:
            continue
        x, y = v
        if role == "knee":
            ax.scatter([x], [y], marker="*", s=260, facecolor="gold", edgecolor="k", zorder=6, label="knee")
        elif role.startswith("best:"):
            lab = "extreme (best in one objective)" if "ext" not in done else None
            done.add("ext")
            ax.scatter([x], [y], marker="D", s=90, facecolor="none", edgecolor="tab:blue", lw=1.6, zorder=6, label=lab)
        elif role.startswith("reference:"):
            name = role.split(":", 1)[1]
            lab = "reference design" if "ref" not in done else None
            done.add("ref")
            ax.scatter([x], [y], marker="^", s=110, facecolor="none", edgecolor="k", lw=1.6, zorder=7, label=lab)
            if names:
                ax.annotate(
                    name, (x, y), textcoords="offset points", xytext=(6, -13), fontsize=8, weight="bold", zorder=8
                )


def plot_front(df, cls, objectives, info, recs, path, title="", constraints=()):
    """Two objectives (the front), or one (the designs sorted); see the module docstring.

    Where the designs that violate a constraint spread far beyond the feasible ones, a second
    panel shows the feasible designs close up (the overview keeps every design in view).
    """
    plt = pyplot()
    labels = [o[0] for o in objectives]
    if len(labels) == 1:
        fig, ax = plt.subplots(figsize=(7.0, 3.8))
        _one_objective(ax, df, cls, objectives, info, recs)
        axes = [ax]
    else:
        x, y = df[labels[0]].to_numpy(float), df[labels[1]].to_numpy(float)
        fin = np.isfinite(x) & np.isfinite(y)
        feas = (cls.isin(["pareto", "dominated"])).to_numpy() & fin
        zoom = None
        if feas.sum() >= 2 and fin.sum() > feas.sum():
            lo, hi = np.array([x[feas].min(), y[feas].min()]), np.array([x[feas].max(), y[feas].max()])
            span_all = np.array([np.ptp(x[fin]), np.ptp(y[fin])])
            if np.any(span_all > 3 * np.maximum(hi - lo, 1e-12)):
                pad = 0.12 * np.maximum(hi - lo, 1e-9 + 0.02 * span_all)
                zoom = (lo - pad, hi + pad)
        if zoom is None:
            fig, ax = plt.subplots(figsize=(7.0, 5.4))
            axes = [ax]
        else:
            fig, axes = plt.subplots(1, 2, figsize=(12.5, 5.4))
        for n, ax in enumerate(axes):
            _two_objectives(
                ax, df, cls, objectives, info, recs, index_labels=(n == len(axes) - 1), constraints=constraints
            )
        if zoom is not None:
            axes[1].set_xlim(zoom[0][0], zoom[1][0])
            axes[1].set_ylim(zoom[0][1], zoom[1][1])
            axes[0].set_title("every design", fontsize=9)
            axes[1].set_title("the feasible designs, close up", fontsize=9)
            axes[0].legend_.remove()
    fig.suptitle(title, fontsize=10)
    # fixed margins (tight_layout measures every label: a good part of a report's time)
    fig.subplots_adjust(left=0.07 if len(axes) == 2 else 0.11, right=0.98, bottom=0.11, top=0.9, wspace=0.15)
    save_png(fig, path)
    plt.close(fig)


def _hidden_note(ax, hidden):
    if hidden:
        ax.text(
            0.01,
            0.01,
            "not drawn (no value): " + ", ".join(f"{n} {c}" for c, n in hidden),
            transform=ax.transAxes,
            fontsize=7,
            color="0.3",
        )


def _one_objective(ax, df, cls, objectives, info, recs):
    label = objectives[0][0]
    v = df[label].to_numpy(float)
    order = np.argsort(-v if objectives[0][1] == "maximize" else v, kind="stable")
    pos = {int(df["index"].iloc[j]): k for k, j in enumerate(order)}
    hidden = []
    for k, c in enumerate(_classes(cls)):
        m = cls.to_numpy()[order] == c
        if (m & np.isfinite(v[order])).any():
            ax.scatter(np.flatnonzero(m & np.isfinite(v[order])), v[order][m & np.isfinite(v[order])], **style(c, k))
        if (m & ~np.isfinite(v[order])).any():
            hidden.append((c, int((m & ~np.isfinite(v[order])).sum())))
    _marks(ax, lambda r: None if r.get("index") not in pos else (pos[r["index"]], r["values"][label]), recs)
    ax.set_xlabel("designs, best first")
    ax.set_ylabel(axis_label(label, info))
    _hidden_note(ax, hidden)
    ax.grid(alpha=0.25)
    ax.legend(fontsize=7, loc="best", framealpha=0.85)


def _two_objectives(ax, df, cls, objectives, info, recs, index_labels=True, constraints=()):
    labels = [o[0] for o in objectives]
    for c in constraints:  # a bound on an objective axis: the line a feasible design stays on
        if c["metric"] in labels:
            sense = "≤" if c["sense"] == "max" else "≥"
            unit = info.get(c["metric"], {}).get("unit", "")
            line = ax.axvline if c["metric"] == labels[0] else ax.axhline
            line(
                c["bound"],
                color="tab:purple",
                ls="--",
                lw=1,
                zorder=1,
                label=f"constraint: {info.get(c['metric'], {}).get('quantity', c['metric'])} {sense} "
                f"{c['bound']:g}{' ' + unit if unit and unit != '1' else ''}",
            )
    x, y = df[labels[0]].to_numpy(float), df[labels[1]].to_numpy(float)
    fin = np.isfinite(x) & np.isfinite(y)
    hidden = []
    for k, c in enumerate(_classes(cls)):
        m = (cls == c).to_numpy()
        if (m & fin).any():
            ax.scatter(x[m & fin], y[m & fin], **style(c, k))
        if (m & ~fin).any():
            hidden.append((c, int((m & ~fin).sum())))
    f = (cls == "pareto").to_numpy() & fin
    if f.sum() >= 1:
        sx, sy = staircase(x[f], y[f], [o[1] for o in objectives])
        ax.plot(sx, sy, "-", color="tab:red", lw=1, alpha=0.7, zorder=3, label="attainment staircase of the front")
        if index_labels:
            for xi, yi, idx in zip(x[f], y[f], df["index"].to_numpy()[f]):
                ax.annotate(
                    str(int(idx)),
                    (xi, yi),
                    textcoords="offset points",
                    xytext=(5, 5),
                    fontsize=7,
                    color="tab:red",
                    zorder=8,
                )

    def xy(r):
        vx, vy = r["values"].get(labels[0]), r["values"].get(labels[1])
        return None if vx is None or vy is None else (vx, vy)

    _marks(ax, xy, recs, names=index_labels)
    ax.set_xlabel(axis_label(labels[0], info))
    ax.set_ylabel(axis_label(labels[1], info))
    _hidden_note(ax, hidden)
    ax.grid(alpha=0.25)
    ax.legend(fontsize=7, loc="best", framealpha=0.85)


def plot_pairs(df, cls, objectives, info, recs, path, title=""):
    """Three or more objectives: every pair, the front in red, knee and references marked."""
    plt = pyplot()
    labels = [o[0] for o in objectives]
    k = len(labels)
    fig, axes = plt.subplots(k, k, figsize=(2.7 * k, 2.7 * k), squeeze=False)
    classes = _classes(cls)
    for i in range(k):
        for j in range(k):
            ax = axes[i, j]
            if i == j:
                v = df.loc[(cls == "pareto").to_numpy(), labels[i]].to_numpy(float)
                ax.hist(v[np.isfinite(v)], bins=12, color="tab:red", alpha=0.6)
                ax.set_title(axis_label(labels[i], info), fontsize=7)
            else:
                x, y = df[labels[j]].to_numpy(float), df[labels[i]].to_numpy(float)
                fin = np.isfinite(x) & np.isfinite(y)
                for n, c in enumerate(classes):
                    m = (cls == c).to_numpy() & fin
                    if m.any():
                        st = style(c, n)
                        ax.scatter(x[m], y[m], **{**st, "s": st["s"] / 2})
                f = (cls == "pareto").to_numpy() & fin
                for xi, yi, idx in zip(x[f], y[f], df["index"].to_numpy()[f]):
                    ax.annotate(
                        str(int(idx)), (xi, yi), textcoords="offset points", xytext=(3, 3), fontsize=5, color="tab:red"
                    )
                for r in recs:
                    vx, vy = r["values"].get(labels[j]), r["values"].get(labels[i])
                    if vx is None or vy is None:
                        continue
                    if r["role"] == "knee":
                        ax.scatter([vx], [vy], marker="*", s=120, facecolor="gold", edgecolor="k", zorder=6)
                    elif r["role"].startswith("reference:"):
                        ax.scatter([vx], [vy], marker="^", s=60, facecolor="none", edgecolor="k", zorder=7)
            if i == k - 1:
                ax.set_xlabel(axis_label(labels[j], info), fontsize=7)
            if j == 0:
                ax.set_ylabel(axis_label(labels[i], info), fontsize=7)
            ax.tick_params(labelsize=6)
    handles = [
        plt.Line2D([], [], ls="", marker=style(c, n)["marker"], color=style(c, n)["c"], label=style(c, n)["label"])
        for n, c in enumerate(classes)
    ]
    handles += [
        plt.Line2D([], [], ls="", marker="*", markerfacecolor="gold", markeredgecolor="k", ms=10, label="knee"),
        plt.Line2D([], [], ls="", marker="^", markerfacecolor="none", markeredgecolor="k", label="reference"),
    ]
    fig.legend(handles=handles, loc="lower center", ncol=min(len(handles), 4), fontsize=7)
    fig.suptitle(title, fontsize=10)
    # fixed margins: tight_layout over k² axes costs seconds
    fig.subplots_adjust(left=0.1, right=0.98, bottom=0.14, top=0.92, wspace=0.3, hspace=0.35)
    save_png(fig, path)
    plt.close(fig)


def plot_parallel(front: pd.DataFrame, objectives, info, scale: dict, recs, path, title=""):
    """The front over its objectives, each scaled to [0, 1] over the front (top = best)."""
    plt = pyplot()
    labels = [o[0] for o in objectives]
    k = len(labels)
    fig, ax = plt.subplots(figsize=(1.9 * k + 2.4, 4.2))
    xs = np.arange(k)

    def u(values):
        out = []
        for lab, _ in objectives:
            lo, hi = scale[lab]  # worst, best
            out.append(1.0 if hi == lo else (values[lab] - lo) / (hi - lo))
        return np.array(out)

    for _, r in front.iterrows():
        ax.plot(xs, u(r), "-", color="tab:red", alpha=0.35, lw=1)
    roles = {}
    for r in recs:
        if r.get("status") == "ok" and all(r["values"].get(lab) is not None for lab in labels):
            roles.setdefault(r["role"].split(":")[0], []).append(r)
    for role, colour, lw in (
        ("knee", "goldenrod", 3),
        ("best", "tab:blue", 1.8),
        ("spread", "tab:green", 1.8),
        ("reference", "k", 2),
    ):
        for n, r in enumerate(roles.get(role, [])):
            ax.plot(
                xs,
                u(r["values"]),
                marker="o",
                color=colour,
                lw=lw,
                ms=4,
                zorder=5,
                ls="--" if role == "reference" else "-",
                label={
                    "knee": "knee",
                    "best": "best in one objective",
                    "spread": "spread design",
                    "reference": "reference",
                }[role]
                if n == 0
                else None,
            )
    for j, lab in enumerate(labels):
        lo, hi = scale[lab]
        ax.text(j, -0.06, f"{lo:.4g}", ha="center", va="top", fontsize=7)
        ax.text(j, 1.06, f"{hi:.4g}", ha="center", va="bottom", fontsize=7)
    ax.set_xticks(xs, [axis_label(lab, info) for lab in labels], fontsize=8)
    ax.set_yticks([0, 1], ["worst on the front", "best on the front"], fontsize=7)
    ax.set_ylim(-0.2, 1.2)
    ax.grid(axis="x", alpha=0.4)
    ax.legend(fontsize=7, loc="upper center", bbox_to_anchor=(0.5, -0.12), ncol=4)
    ax.set_title(title, fontsize=10)
    fig.tight_layout()
    save_png(fig, path)
    plt.close(fig)


def plot_metrics(df, params, metrics, info, path, grid: bool, title="", recs=()):
    """Each metric over the parameters: lines (1), heatmaps (2 on a grid), small multiples (else).

    On heatmaps the front's designs are ringed in red, the knee is a star, references triangles.
    """
    plt = pyplot()
    num = [p for p in params if pd.api.types.is_numeric_dtype(df[p])]
    M = len(metrics)
    ok = (df["status"] == "ok").to_numpy()
    if grid and len(num) == 1 and len(params) == 1:
        fig, axes = plt.subplots(M, 1, figsize=(6.4, 2.3 * M + 0.4), squeeze=False, sharex=True)
        p = num[0]
        d = df.sort_values(p)
        for i, m in enumerate(metrics):
            ax = axes[i, 0]
            ax.plot(d[p], d[m], "o-", ms=3)
            bad = d[d["status"] != "ok"]
            if len(bad):
                ax.plot(
                    bad[p],
                    np.full(len(bad), np.nanmin(d[m]) if d[m].notna().any() else 0.0),
                    "x",
                    color="k",
                    label="no value",
                )
                ax.legend(fontsize=7)
            ax.set_ylabel(axis_label(m, info), fontsize=8)
            ax.grid(alpha=0.3)
        axes[-1, 0].set_xlabel(parameter_label(p))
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
            bad = df[~ok]
            ax.plot(bad[px], bad[py], "x", color="w", ms=5)
            fr = df[df["pareto"]] if "pareto" in df.columns else df.head(0)
            ax.scatter(fr[px], fr[py], s=40, facecolor="none", edgecolor="tab:red", lw=1.3)
            for r in recs:
                v = r["values"]
                if r["role"] == "knee":
                    ax.scatter([v[px]], [v[py]], marker="*", s=120, facecolor="gold", edgecolor="k", zorder=5)
                elif r["role"].startswith("reference:") and v.get(px) is not None:
                    ax.scatter([v[px]], [v[py]], marker="^", s=60, facecolor="none", edgecolor="w", lw=1.5, zorder=5)
            ax.set_xlabel(parameter_label(px), fontsize=8)
            ax.set_ylabel(parameter_label(py), fontsize=8)
            ax.set_title(axis_label(m, info), fontsize=9)
        for j in range(M, rows * cols):
            axes[j // cols, j % cols].axis("off")
    else:
        P = max(len(num), 1)
        fig, axes = plt.subplots(M, P, figsize=(2.8 * P + 0.8, 2.3 * M), squeeze=False)
        for i, m in enumerate(metrics):
            for j, p in enumerate(num):
                ax = axes[i, j]
                ax.scatter(df.loc[ok, p], df.loc[ok, m], s=8, c="tab:blue", alpha=0.7)
                if i == M - 1:
                    ax.set_xlabel(parameter_label(p), fontsize=7)
                if j == 0:
                    ax.set_ylabel(axis_label(m, info), fontsize=7)
                ax.tick_params(labelsize=6)
        fig.suptitle(title, fontsize=10)
        fig.subplots_adjust(left=0.12, right=0.98, bottom=0.08, top=0.94, wspace=0.3, hspace=0.35)
        save_png(fig, path)
        plt.close(fig)
        return
    fig.suptitle(title, fontsize=10)
    if grid and len(num) == 2 and len(params) == 2:
        fig.subplots_adjust(left=0.05, right=0.99, bottom=0.13, top=0.86, wspace=0.25, hspace=0.4)
    else:
        fig.subplots_adjust(left=0.14, right=0.97, bottom=0.08, top=0.93, hspace=0.25)
    save_png(fig, path)
    plt.close(fig)


def _edges(v):
    v = np.asarray(v, float)
    if len(v) == 1:
        return np.array([v[0] - 0.5, v[0] + 0.5])
    mid = (v[1:] + v[:-1]) / 2
    return np.r_[v[0] - (mid[0] - v[0]), mid, v[-1] + (v[-1] - mid[-1])]


def plot_importances(imp: dict, info, path, title="") -> bool:
    plt = pyplot()
    objs = [k for k, v in imp.items() if "error" not in v]
    if not objs:
        return False
    fig, axes = plt.subplots(1, len(objs), figsize=(4.2 * len(objs), 3.0), squeeze=False)
    for ax, o in zip(axes[0], objs):
        items = sorted(imp[o].items(), key=lambda kv: kv[1])
        ax.barh([parameter_label(k) for k, _ in items], [v for _, v in items], color="tab:blue")
        ax.set_title(axis_label(o, info), fontsize=9)
        ax.set_xlabel("importance (PED-ANOVA)", fontsize=8)
        ax.tick_params(labelsize=7)
    fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    save_png(fig, path)
    plt.close(fig)
    return True
