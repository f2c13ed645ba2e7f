"""One point of a study evaluated: its problem mapping from the parameters, its metrics, its result.

The same function runs inline in the coordinator and in every worker process
(:mod:`.worker`); the result mapping is what the store keeps.
"""

from __future__ import annotations

import time

from ..errors import ConfigError

_REFS: dict = {}  # (kind, metric labels) → resolved metrics, per process


def evaluate_point(payload: dict, values: dict):
    """Evaluate one design → ``(result mapping, its DesignEvaluation or None)``.

    ``payload`` is :meth:`Study.metric_payload`; ``values`` the point's parameters.  The evaluation
    (None where the parameters make no design) holds the parsed problem and every analysis the
    metrics computed, for a caller that needs more of the design (its drawing).
    """
    from ..objectives.evaluation import PointResult, evaluate, evaluation_for
    from ..objectives.registry import resolve
    from . import parameters as P

    key = (payload["kind"], tuple(payload["metrics"]))
    refs = _REFS.get(key)
    if refs is None:
        refs = _REFS[key] = [resolve(m, payload["kind"], "metrics") for m in payload["metrics"]]
    t0 = time.perf_counter()
    ev = None
    try:
        data = P.apply(payload["base"], payload["kind"], values, payload.get("base_travel") or None)
    except ConfigError as exc:
        res = PointResult(
            {r.label: None for r in refs}, "infeasible", f"invalid design: {exc}", time.perf_counter() - t0
        )
    else:
        ev = evaluation_for(data, payload["kind"], refs, source=f"{payload['name']} point")
        res = evaluate(data, payload["kind"], refs, evaluation=ev)
        res.extra["hash"] = P.config_hash(data)
    out = res.to_dict()
    out["hash"] = res.extra.get("hash", "")
    return out, ev


def evaluate_payload(payload: dict, values: dict) -> dict:
    """Evaluate one design (in a worker process or inline) → a result mapping (:func:`evaluate_point`)."""
    return evaluate_point(payload, values)[0]


def error_result(labels, exc: BaseException) -> dict:
    """The recorded result of a design whose evaluation raised (a bug or a dead worker process)."""
    return {
        "values": {m: None for m in labels},
        "status": "error",
        "reason": f"{type(exc).__name__}: {exc}",
        "seconds": 0.0,
        "hash": "",
    }
