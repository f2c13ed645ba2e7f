"""How a recommended design's metrics change one grid step away, and the metrics no design changes."""

from __future__ import annotations

import numpy as np
import pandas as pd


def sensitivity(df: pd.DataFrame, index: int, grids: dict, metrics) -> dict:
    """How each metric changes to the nearest grid neighbours of design ``index`` in each parameter.

    Returns ``{param: {'down'|'up': {index, value, step, status, delta: {metric: Δ or None}}}}``
    (a side absent at the grid's edge).  Only for a grid (a sweep).
    """
    rows = df.set_index("index", drop=False)
    if index not in rows.index:
        return {}
    me = rows.loc[index]
    out = {}
    for p, vals in grids.items():
        vals = list(vals)
        try:
            k = vals.index(me[p])
        except ValueError:
            continue
        sides = {}
        for side, j in (("down", k - 1), ("up", k + 1)):
            if not 0 <= j < len(vals):
                continue
            mask = np.ones(len(df), bool)
            for q in grids:
                mask &= (df[q] == (vals[j] if q == p else me[q])).to_numpy()
            hit = df[mask]
            if hit.empty:
                continue
            r = hit.iloc[0]
            ok = r["status"] == "ok" and me["status"] == "ok"
            step = vals[j] - me[p]
            step = float(f"{step:.12g}") if isinstance(step, float) else plain(step)  # 0.1, not 0.09999999999999998
            sides[side] = {
                "index": int(r["index"]),
                "value": plain(vals[j]),
                "step": step,
                "status": str(r["status"]),
                "delta": {m: (float(r[m]) - float(me[m])) if ok else None for m in metrics},
            }
        out[p] = sides
    return out


def plain(v):
    """A numpy scalar as the Python value it holds; anything else as it is."""
    return v.item() if isinstance(v, np.generic) else v


def constant_metrics(df: pd.DataFrame, metrics, rtol: float = 1e-9) -> dict:
    """Metrics with one value over every evaluated design (within ``rtol``): ``{label: value}``."""
    ok = df[df["status"] == "ok"]
    out = {}
    if len(ok) < 2:
        return out
    for m in metrics:
        v = ok[m].to_numpy(float)
        v = v[np.isfinite(v)]
        if len(v) == len(ok) and np.ptp(v) <= rtol * max(1.0, float(np.max(np.abs(v)))):
            out[m] = float(np.median(v))
    return out
