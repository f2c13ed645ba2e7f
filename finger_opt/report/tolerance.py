"""Views of a tolerance analysis: the table, one histogram per metric, the files (draws only)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..io import atomic_savefig, atomic_write_json, atomic_write_text
from .sensitivity import num, slug


def _range(a, b) -> str:
    return "—" if a is None or b is None else f"{num(a)} … {num(b)}"


def tolerance_rows(metrics: list[dict]) -> list[list[str]]:
    """Per metric (a :class:`~finger_opt.studies.tolerance.MetricTolerance` as a dict): metric [unit],
    nominal, first-order worst case, exact at its corners, MC mean ± std (first-order std), MC
    min … max (the first-order model's at the same samples), smooth over the box."""
    rows = []
    for m in metrics:
        unit = f" [{m['unit']}]" if m["unit"] not in ("", "1") else ""
        mc = m["mc"]
        spread = (
            "—"
            if not mc.get("n")
            else (
                f"{num(mc['mean'])} ± {num(mc['std'], 3)}" + (f" ({num(m['std'], 3)})" if m["std"] is not None else "")
            )
        )
        rows.append(
            [
                m["label"] + unit,
                num(m["nominal"]),
                _range(m["low"], m["high"]),
                _range(m["corner_low"], m["corner_high"]),
                spread,
                _range(mc.get("min"), mc.get("max")),
                _range(mc.get("linear_min"), mc.get("linear_max")),
                "yes" if m["smooth"] else "no",
            ]
        )
    return rows


HEADERS = [
    "metric",
    "nominal",
    "first-order worst case",
    "exact at its corners",
    "MC mean ± std (first order)",
    "MC min … max",
    "first order at the samples",
    "smooth over the box",
]


def tolerance_table(ta, title: str = "") -> str:
    """The text a person reads (see the module docstring of :mod:`finger_opt.studies.tolerance`)."""
    out = [title] if title else []
    out.append(
        f"{ta.samples} samples, {ta.distribution} over ±"
        + (f" (± = {ta.sigmas:g} σ)" if ta.distribution == "normal" else "")
        + f", seed {ta.seed}"
    )
    out.append("")
    out.append("tolerances:")
    w = max(len(c) for c in ta.coordinates) + 2 if ta.coordinates else 2
    for c, t in zip(ta.coordinates, ta.texts):
        out.append(f"  {c.ljust(w)}{t}")
    out.append("")
    rows = [HEADERS] + tolerance_rows([m.__dict__ for m in ta.metrics])
    widths = [max(len(r[k]) for r in rows) + 2 for k in range(len(HEADERS))]
    for i, r in enumerate(rows):
        out.append("".join(r[0].ljust(widths[0]) if k == 0 else r[k].rjust(widths[k]) for k in range(len(r))).rstrip())
        if i == 0:
            out.append("-" * sum(widths))
    if ta.constraints:
        out.append("")
        for c in ta.constraints:
            rel = "≥" if c["sense"] == "min" else "≤"
            extra = f", {c['no_value']} samples without a value" if c["no_value"] else ""
            out.append(
                f"constraint {c['metric']} {rel} {c['bound']:g}: met by {100 * c['probability']:.1f} % of "
                f"the samples (± {100 * c['stderr']:.1f} %{extra})"
            )
    notes = [(m.label, m.note) for m in ta.metrics if m.note]
    for label, note in notes:
        out.append(f"{label}: {note}")
    for label, counts in ta.reasons.items():
        for why, n in counts.items():
            out.append(f"{label}: {n} samples without a value: {why}")
    out.append("")
    out.append(
        f"first order {ta.seconds['first_order']:.2f} s; Monte Carlo {ta.seconds['monte_carlo']:.2f} s "
        f"({ta.solves} equilibrium solves in the batch solver)"
    )
    return "\n".join(out)


def histogram_data(ta, label: str) -> dict | None:
    """What one histogram shows: the samples' values and the lines to mark (nominal, first-order band)."""
    v = ta.values.get(label)
    if v is None:
        return None
    v = v[np.isfinite(v)]
    m = next(x for x in ta.metrics if x.label == label)
    if not v.size:
        return None
    bounds = [c["bound"] for c in ta.constraints if c["metric"] == label]
    return {"values": v, "nominal": m.nominal, "low": m.low, "high": m.high, "unit": m.unit, "bounds": bounds}


def plot_histogram(data: dict, path, quantity: str, title: str = "") -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6.4, 3.4))
    # one filled outline, not 40 bar patches: a report draws a dozen of these (4x faster)
    ax.hist(data["values"], bins=40, histtype="stepfilled", color="#88aacc", label="Monte Carlo samples")
    ax.axvline(data["nominal"], color="k", lw=1.2, label="design")
    if data["low"] is not None:
        ax.axvline(data["low"], color="#cc6677", ls="--", lw=1.2, label="first-order worst case")
        ax.axvline(data["high"], color="#cc6677", ls="--", lw=1.2)
    for b in data["bounds"]:
        ax.axvline(b, color="#aa3377", ls=":", lw=1.5, label="constraint")
    unit = data["unit"] if data["unit"] not in ("", "1") else ""
    ax.set_xlabel(quantity + (f" [{unit}]" if unit else ""))
    ax.set_ylabel("samples")
    ax.set_title(title, fontsize=9)
    ax.legend(fontsize=7)
    fig.subplots_adjust(left=0.1, right=0.98, bottom=0.15, top=0.91)  # fixed: tight_layout costs a draw
    atomic_savefig(fig, path, dpi=110, pil_kwargs={"compress_level": 1})
    plt.close(fig)


def write_tolerance_outputs(ta, out_dir, name: str, quantities: dict) -> list[Path]:
    """``tolerance.json``, ``tolerance_samples.csv`` (every sample) and ``histogram_<metric>.png``."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    written = [out / "tolerance.json", out / "tolerance_samples.csv"]
    atomic_write_json(written[0], ta.to_json())
    atomic_write_text(written[1], ta.frame().to_csv(index=False))
    for m in ta.metrics:
        data = histogram_data(ta, m.label)
        if data is None:
            continue
        path = out / f"histogram_{slug(m.label)}.png"
        plot_histogram(
            data, path, quantities.get(m.label, m.label), title=f"{name}: {quantities.get(m.label, m.label)}"
        )
        written.append(path)
    return written


__all__ = [
    "HEADERS",
    "histogram_data",
    "plot_histogram",
    "tolerance_rows",
    "tolerance_table",
    "write_tolerance_outputs",
]
