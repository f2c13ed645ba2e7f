"""How robust the recommended designs are: their exact sensitivities and tolerance analyses.

Computed at the end of a study (:func:`~.finish.finish_study`) for every recommended design and
stored beside the results for the report, which only draws them:

- ``sensitivities.json``: per design (``design_<index>`` or ``reference_<name>``) the exact
  derivatives of every study metric in every study parameter (:mod:`.sensitivity`);
- ``tolerances.json`` and ``designs/<key>.tolerance.npz`` (with the study's ``tolerances:``
  block): the first-order worst case and the Monte Carlo statistics of the metrics, and the
  samples' values for the histograms (:mod:`.tolerance`).  Metrics that need a force field per
  sample (the largest pull-in force over the grid) are left to ``finger-opt tolerance``, which
  computes them; the report says so.

A design whose stored entry has the same problem hash (and the same tolerances) is not computed
again; one that fails is recorded with the reason.
"""

from __future__ import annotations

import io
import json
import traceback
from pathlib import Path

import numpy as np

from ..io import atomic_write_bytes, atomic_write_json
from . import parameters as P
from .montecarlo import FIELD_METRICS
from .spec import Study

SENSITIVITY_FILE = "sensitivities.json"
TOLERANCE_FILE = "tolerances.json"


def _key(rec) -> str:
    return f"design_{rec.index}" if rec.index is not None else f"reference_{rec.role.split(':', 1)[1]}"


def _read(path: Path) -> dict:
    try:
        return json.loads(path.read_text()) if path.is_file() else {}
    except (OSError, ValueError):
        return {}


def robust_parameters(study: Study, data: dict) -> list[str]:
    """The study parameters the metrics are differentiated in (the numeric design quantities)."""
    from .sensitivity import differentiable

    out = []
    for p in study.parameter_paths:
        kinds = {q.path: q.kind for q in study.parameters} | {q.path: q.kind for q in (study.search or [])}
        if kinds.get(p) in ("float", "int") and differentiable(p, data, study.kind):
            out.append(p)
    return out


def write_robustness(study: Study, folder: Path, decision, tolerance: bool = True, progress=None) -> list[Path]:
    """Sensitivities (and, with tolerances, tolerance analyses) of the recommended designs."""
    from .sensitivity import design_sensitivity
    from .tolerance import tolerance_analysis

    folder = Path(folder)
    vdir = folder / "designs"
    vdir.mkdir(exist_ok=True)
    s_old, t_old = _read(folder / SENSITIVITY_FILE), _read(folder / TOLERANCE_FILE)
    tol_hash = "" if study.tolerances is None else P.config_hash(study.tolerances.model_dump(mode="json"))
    sens, tols, todo = {}, {}, []
    for r in decision.recommendations:
        key = _key(r)
        if key in sens:
            continue
        try:
            data = study.point_problem({p: r.values[p] for p in study.parameter_paths if p in r.values})
        except Exception as exc:  # noqa: BLE001 — a design the study cannot take has no sensitivities
            sens[key] = {"hash": "", "error": str(exc)}
            continue
        h = P.config_hash(data)
        sens[key] = s_old[key] if s_old.get(key, {}).get("hash") == h else None
        if tolerance and study.tolerances is not None:
            old = t_old.get(key, {})
            fresh = (
                old.get("hash") == h
                and old.get("tolerances") == tol_hash
                and ("error" in old or (vdir / f"{key}.tolerance.npz").is_file())
            )
            tols[key] = old if fresh else None
        todo.append((key, data, h))
    work = [(k, d, h) for k, d, h in todo if sens[k] is None or (k in tols and tols[k] is None)]
    bar = None
    if work and progress is not False:
        from .runner import progress_bar

        bar = progress_bar(len(work), 0, "sensitivities" + (", tolerances" if tols else ""), progress)
    mc_metrics = [m for m in study.metrics if m.metric.name not in FIELD_METRICS]
    skipped = [m.label for m in study.metrics if m.metric.name in FIELD_METRICS]
    for key, data, h in work:
        if sens[key] is None:
            try:
                s = design_sensitivity(
                    data, study.kind, list(study.metrics), robust_parameters(study, data), posture=False
                )
                sens[key] = {"hash": h, **s.details()}
            except Exception as exc:  # noqa: BLE001 — recorded, the study goes on
                sens[key] = {"hash": h, "error": _why(exc)}
        if key in tols and tols[key] is None:
            try:
                ta = tolerance_analysis(
                    data, study.kind, mc_metrics, study.tolerances, study.constraints, name=key, progress=False
                )
                buf = io.BytesIO()
                np.savez(buf, **{f"v{i}": ta.values[m.label] for i, m in enumerate(mc_metrics)})
                atomic_write_bytes(vdir / f"{key}.tolerance.npz", buf.getvalue())
                tols[key] = {
                    "hash": h,
                    "tolerances": tol_hash,
                    "file": f"{key}.tolerance.npz",
                    "labels": [m.label for m in mc_metrics],
                    "field_metrics": skipped,
                    **ta.to_json(),
                }
            except Exception as exc:  # noqa: BLE001
                tols[key] = {"hash": h, "tolerances": tol_hash, "error": _why(exc)}
        if bar is not None:
            bar.update(1)
    if bar is not None:
        bar.close()
    written = [folder / SENSITIVITY_FILE]
    atomic_write_json(written[0], sens)
    if tols:
        atomic_write_json(folder / TOLERANCE_FILE, tols)
        written.append(folder / TOLERANCE_FILE)
    elif (folder / TOLERANCE_FILE).is_file():
        (folder / TOLERANCE_FILE).unlink()  # the study has no tolerances (any more)
    for stale in vdir.glob("*.tolerance.npz"):
        if stale.name.split(".")[0] not in tols:
            stale.unlink()
    return written


def load_samples(folder: Path, entry: dict) -> dict:
    """The Monte Carlo values of a stored tolerance analysis: metric label → (N,) array."""
    with np.load(Path(folder) / "designs" / entry["file"], allow_pickle=False) as z:
        return {label: z[f"v{i}"] for i, label in enumerate(entry["labels"])}


def _why(exc: Exception) -> str:
    tb = traceback.extract_tb(exc.__traceback__)[-1]
    return f"{type(exc).__name__}: {exc} ({tb.filename.rsplit('/', 1)[-1]}:{tb.lineno})"


__all__ = ["SENSITIVITY_FILE", "TOLERANCE_FILE", "load_samples", "robust_parameters", "write_robustness"]
