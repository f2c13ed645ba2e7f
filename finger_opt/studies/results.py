"""Result tables of a study and the Pareto filter.

A study's folder ``results/<name>/`` holds ``study.yaml`` (the resolved study,
base problem inline), ``study.json`` (what kind of study, where its storage
is), ``results.csv`` and ``results.parquet`` (one row per design: index,
parameters, metrics, status, reason, seconds, config hash), plots and the
report.  Tables are written atomically, so an interrupted run leaves the
previous complete table.
"""

from __future__ import annotations

import io
import json
from pathlib import Path

import numpy as np
import pandas as pd

from ..io import atomic_write_bytes, atomic_write_json, atomic_write_text

BASE_COLUMNS = ("index", "status", "reason", "seconds", "hash")


def results_frame(rows: list[dict], param_paths: list[str], metric_labels: list[str]) -> pd.DataFrame:
    """The table from stored rows (``idx``, ``params``, ``result``, optional ``trial``/``worker``)."""
    recs = []
    for r in rows:
        res = r["result"]
        rec = {"index": int(r["idx"])}
        for p in param_paths:
            rec[p] = r["params"].get(p)
        for m in metric_labels:
            v = res["values"].get(m)
            rec[m] = np.nan if v is None else float(v)
        rec.update(
            status=res["status"],
            reason=res.get("reason", ""),
            seconds=float(res.get("seconds", 0.0)),
            hash=res.get("hash", r.get("hash", "")),
        )
        if "worker" in r:
            rec["worker"] = r.get("worker") or ""
        recs.append(rec)
    cols = ["index", *param_paths, *metric_labels, "status", "reason", "seconds", "hash"]
    if any("worker" in r for r in recs):
        cols.append("worker")
    df = pd.DataFrame(recs, columns=cols)
    return df.sort_values("index").reset_index(drop=True)


def write_tables(df: pd.DataFrame, folder: Path) -> list[Path]:
    """``results.csv`` and ``results.parquet`` (atomically)."""
    folder = Path(folder)
    # Parameters such as categorical choices may hold lists: store them as JSON text in Parquet.
    pq = df.copy()
    for c in pq.columns:
        if pq[c].dtype == object and c not in ("status", "reason", "hash", "worker"):
            kinds = {type(v) for v in pq[c] if v is not None}
            if len(kinds) > 1 or kinds & {list, dict, tuple}:
                # a column Arrow cannot type (numbers beside lists): every value as JSON text
                pq[c] = pq[c].map(lambda v: v if isinstance(v, str) or v is None else json.dumps(v))
    buf = io.BytesIO()
    pq.to_parquet(buf, index=False)
    atomic_write_bytes(folder / "results.parquet", buf.getvalue())
    atomic_write_text(folder / "results.csv", df.to_csv(index=False))
    return [folder / "results.csv", folder / "results.parquet"]


def read_table(folder: Path) -> pd.DataFrame:
    folder = Path(folder)
    if (folder / "results.parquet").is_file():
        return pd.read_parquet(folder / "results.parquet")
    return pd.read_csv(folder / "results.csv", keep_default_na=True)


def pareto_mask(values: np.ndarray, directions) -> np.ndarray:
    """Non-dominated rows of ``values`` (M, K) for ``directions`` ('maximize'/'minimize' per column).

    Rows with a NaN are never non-dominated.  A row is dominated when another
    is at least as good in every objective and better in one; equal rows are
    all kept.
    """
    v = np.asarray(values, float)
    if v.ndim != 2:
        raise ValueError("values must be (M, K)")
    sign = np.array([-1.0 if d == "maximize" else 1.0 for d in directions])
    c = v * sign  # minimise every column
    ok = ~np.isnan(c).any(axis=1)
    mask = np.zeros(len(c), bool)
    idx = np.flatnonzero(ok)
    cc = c[idx]
    keep = np.ones(len(idx), bool)
    for k in range(0, len(idx), 512):  # blocks keep memory at 512·M·K
        blk = cc[k : k + 512]
        le = (cc[None, :, :] <= blk[:, None, :]).all(axis=2)
        lt = (cc[None, :, :] < blk[:, None, :]).any(axis=2)
        keep[k : k + 512] = ~(le & lt).any(axis=1)
    mask[idx] = keep
    return mask


def write_meta(folder: Path, meta: dict) -> None:
    atomic_write_json(Path(folder) / "study.json", meta)


def read_meta(folder: Path) -> dict:
    return json.loads((Path(folder) / "study.json").read_text())
