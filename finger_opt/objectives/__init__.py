"""Objectives: named metrics of a design, computed by the analyses (see :mod:`.registry`)."""

from . import metrics  # registers the built-in metrics
from .evaluation import DesignEvaluation, PointResult, evaluate
from .registry import REGISTRY, Infeasible, Metric, MetricRef, NotConverged, describe, metric, resolve

__all__ = [
    "metrics",
    "DesignEvaluation",
    "PointResult",
    "evaluate",
    "REGISTRY",
    "Infeasible",
    "Metric",
    "MetricRef",
    "NotConverged",
    "describe",
    "metric",
    "resolve",
]
