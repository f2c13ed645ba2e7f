"""Views of design sensitivities: the table (metrics × parameters, units in the headers) and tornado plots.

Everything here draws a :class:`~finger_opt.studies.sensitivity.Sensitivity` computed before; it
solves nothing.
"""

from __future__ import annotations

import csv
import io
from pathlib import Path

import numpy as np

from ..io import atomic_savefig, atomic_write_json, atomic_write_text
from ..studies.sensitivity import output_quantity, parameter_quantity

MINUS = "−"
WIDTH = 118  # characters per block of columns of the text table


def num(v, digits: int = 4, sign: bool = False) -> str:
    """A number to ``digits`` significant digits, Unicode minus ('—' for none)."""
    if v is None or not np.isfinite(v):
        return "—"
    text = f"{v:+.{digits}g}" if sign else f"{v:.{digits}g}"
    return text.replace("-", MINUS)


def per_unit(metric_unit: str, param_unit: str) -> str:
    """``N/mm``, ``deg/N``, ``N`` (a ratio parameter); ``1`` units vanish."""
    m = "" if metric_unit in ("", "1") else metric_unit
    if param_unit in ("", "1"):
        return m or "1"
    p = f"({param_unit})" if "/" in param_unit else param_unit
    return f"{m or '1'}/{p}"


# A derivative whose change over the parameter's own size is below this fraction of the metric is
# rounding (the linear solve leaves ~1e-17 where a quantity does not matter): shown as 0.
ZERO_RTOL = 1e-12


def cell(sens, metric: str, j: int) -> str:
    p, q = sens.plus.get(metric), sens.minus.get(metric)
    if p is None:
        return ""
    d = sens.derivative(metric)[j]
    if np.isfinite(d):
        size = max(abs(sens.parameter_values[j]), 1.0) if sens.parameter_values else 1.0
        if abs(d) * size <= ZERO_RTOL * max(abs(sens.values[metric] or 0.0), 1.0):
            return "0"
        return num(d, sign=True)
    if not (np.isfinite(p[j]) and np.isfinite(q[j])):
        return "—"
    return f"{num(p[j], 3, True)}/{num(q[j], 3, True)}*"


def sensitivity_table(sens, title: str = "") -> str:
    """The table a person reads: one row per metric, the parameters in blocks of columns."""
    out = [title] if title else []
    rows = [f"{m} [{sens.units.get(m, '')}]" if sens.units.get(m, "1") not in ("", "1") else m for m in sens.metrics]
    vals = [num(sens.values[m]) for m in sens.metrics]
    w0 = max([len(r) for r in rows] + [len("metric")]) + 2
    w1 = max([len(v) for v in vals] + [len("value")]) + 2
    units = [("per " + u if u not in ("", "1") else "per unit") for u in sens.parameter_units]
    widths = [
        max(len(p), len(u), *(len(cell(sens, m, j)) for m in sens.metrics)) + 2
        for j, (p, u) in enumerate(zip(sens.parameters, units))
    ]
    j = 0
    while j < len(sens.parameters) or (j == 0 and not sens.parameters):
        k, used = j, w0 + w1
        while k < len(sens.parameters) and (k == j or used + widths[k] <= WIDTH):
            used += widths[k]
            k += 1
        cols = range(j, k)
        out.append("")
        out.append("metric".ljust(w0) + "value".rjust(w1) + "".join(sens.parameters[c].rjust(widths[c]) for c in cols))
        out.append("".ljust(w0) + "".rjust(w1) + "".join(units[c].rjust(widths[c]) for c in cols))
        for r, v, m in zip(rows, vals, sens.metrics):
            out.append(r.ljust(w0) + v.rjust(w1) + "".join(cell(sens, m, c).rjust(widths[c]) for c in cols))
        if k == j:
            break
        j = k
    out.append("")
    out.append(
        "each cell: ∂ metric / ∂ parameter in the metric's unit per the parameter's, e.g. "
        + (
            f"∂ {sens.metrics[0]} / ∂ {sens.parameters[0]} in "
            f"{per_unit(sens.units.get(sens.metrics[0], ''), sens.parameter_units[0])}"
            if sens.metrics and sens.parameters
            else "N/mm"
        )
    )
    if any("*" in cell(sens, m, c) for m in sens.metrics for c in range(len(sens.parameters))):
        out.append("a/b*: not differentiable there: the right / left derivatives (a kink of the metric)")
    for m in sens.metrics:
        if sens.notes.get(m):
            out.append(
                f"{m}: at a kink ({sens.notes[m]}), yet differentiable in every parameter here"
                if sens.smooth[m]
                else f"{m}: not smooth here — {sens.notes[m]}"
            )
    return "\n".join(out)


def sensitivity_csv(sens) -> str:
    """One row per (metric, parameter): value, derivative, the one-sided ones, units."""
    buf = io.StringIO()
    w = csv.writer(buf)
    w.writerow(["metric", "parameter", "value", "derivative", "right_derivative", "left_derivative", "unit"])
    for m in sens.metrics:
        d = sens.derivative(m)
        for j, p in enumerate(sens.parameters):
            plus = "" if sens.plus.get(m) is None else repr(float(sens.plus[m][j]))
            minus = "" if sens.minus.get(m) is None else repr(float(sens.minus[m][j]))
            w.writerow(
                [
                    m,
                    p,
                    "" if sens.values[m] is None else repr(float(sens.values[m])),
                    "" if not np.isfinite(d[j]) else repr(float(d[j])),
                    plus,
                    minus,
                    per_unit(sens.units.get(m, ""), sens.parameter_units[j]),
                ]
            )
    return buf.getvalue()


def tornado_data(sens, metric: str, widths: dict | None = None) -> dict | None:
    """Bars of one metric: per parameter the change for −/+ its tolerance (``widths``: parameter →
    ± in its unit), or for −/+1 % of its value without tolerances; sorted by size, largest first."""
    p, q = sens.plus.get(metric), sens.minus.get(metric)
    if p is None:
        return None
    bars, omitted = [], []
    for j, name in enumerate(sens.parameters):
        base = sens.parameter_values[j] if getattr(sens, "parameter_values", None) else None
        if widths is not None:
            if name not in widths:
                continue
            unit = sens.parameter_units[j] if sens.parameter_units[j] != "1" else ""
            step, label = widths[name], f"{parameter_quantity(name)} ±{widths[name]:g} {unit}".strip()
        else:
            if base is None or base == 0:
                omitted.append(parameter_quantity(name))  # no 1 % of zero: said under the plot
                continue
            step, label = 0.01 * abs(base), f"{parameter_quantity(name)} ±1 %"
        up, down = p[j] * step, -q[j] * step
        if not (np.isfinite(up) and np.isfinite(down)):
            continue
        bars.append((label, down, up))
    bars.sort(key=lambda b: -max(abs(b[1]), abs(b[2])))
    return {
        "metric": metric,
        "value": sens.values[metric],
        "unit": sens.units.get(metric, ""),
        "bars": bars,
        "scaled": "tolerance" if widths is not None else "1 %",
        "omitted": omitted,
    }


def plot_tornado(data: dict, path, quantity: str, title: str = "", top: int = 15) -> None:
    """Draw :func:`tornado_data`: the metric's change at each parameter's −/+ step."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    bars = data["bars"][:top]
    fig, ax = plt.subplots(figsize=(7.0, 0.38 * max(len(bars), 3) + 1.3))
    ys = np.arange(len(bars))[::-1]
    step = "its tolerance" if data["scaled"] == "tolerance" else "1 % of its value"
    for k, (y, (_label, down, up)) in enumerate(zip(ys, bars)):
        ax.barh(y, down, color="#4477aa", height=0.6, label=f"parameter − {step}" if k == 0 else None)
        ax.barh(y, up, color="#cc6677", height=0.6, label=f"parameter + {step}" if k == 0 else None)
    ax.set_yticks(ys, [b[0] for b in bars], fontsize=8)
    ax.axvline(0, color="0.3", lw=0.8)
    unit = data["unit"] if data["unit"] not in ("", "1") else ""
    ax.set_xlabel(f"change in {quantity}" + (f" [{unit}]" if unit else "") + " (first order)")
    ax.set_title(title or quantity, fontsize=9)
    if bars:
        ax.legend(fontsize=7, loc="best")
    if data.get("omitted"):
        fig.text(
            0.01,
            0.005,
            "not drawn (value 0: no 1 % step; give it a tolerance): " + ", ".join(data["omitted"]),
            fontsize=7,
            va="bottom",
        )
    fig.tight_layout(rect=(0, 0.04 if data.get("omitted") else 0, 1, 1))
    atomic_savefig(fig, path, dpi=130)
    plt.close(fig)


def write_sensitivity_outputs(sens, out_dir, name: str, quantities: dict, widths: dict | None = None) -> list[Path]:
    """``sensitivity.json`` (everything), ``sensitivity.csv`` and ``tornado_<metric>.png`` per metric."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    written = [out / "sensitivity.json", out / "sensitivity.csv"]
    atomic_write_json(written[0], sens.details())
    atomic_write_text(written[1], sensitivity_csv(sens))
    for m in sens.metrics:
        data = tornado_data(sens, m, widths)
        if data is None or not data["bars"]:
            continue
        path = out / f"tornado_{slug(m)}.png"
        q = quantities.get(m) or output_quantity(m)
        plot_tornado(data, path, q, title=f"{name}: {q}")
        written.append(path)
    return written


def slug(label: str) -> str:
    return "".join(ch if ch.isalnum() or ch in "_-" else "_" for ch in label).strip("_")


__all__ = [
    "cell",
    "num",
    "per_unit",
    "plot_tornado",
    "sensitivity_csv",
    "sensitivity_table",
    "slug",
    "tornado_data",
    "write_sensitivity_outputs",
]
