"""The registry of named metrics: what a sweep or search can measure of a design.

A metric is one small function ``fn(ev, arg) -> float`` of a
:class:`~finger_opt.objectives.evaluation.DesignEvaluation` (which computes
and caches the analyses a metric needs), plus its registry entry: name, unit,
direction, the problem kinds it applies to and a one-line description.
Metrics that take an argument are written with it in brackets, e.g.
``pullout_N[30]`` (pull direction, degrees) or ``brake_torque_Nm[2]`` (joint).

A metric that cannot be computed for a design raises :class:`Infeasible`
with the reason; the study records it and goes on.

Adding a metric::

    @metric("tip_force_N", unit="N", direction="maximize", kinds=("hand",), quantity="fingertip force",
            doc="normal force of the distal phalanges at the pull-in position")

``quantity`` is the metric's name in words, as axes and tables show it
(``fingertip force [N] ↑``); for a metric with an argument it may hold
``{arg}`` (``"pullout force at {arg}°"``).
    def tip_force(ev, arg):
        return float(min(ev.tip_forces))
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from typing import Callable

from ..config.kinds import KINDS
from ..errors import ConfigError

DIRECTIONS = ("maximize", "minimize")
_NAME = re.compile(r"([a-z][A-Za-z0-9_]*)(?:\[([^\]]+)\])?$")


class Infeasible(Exception):
    """The metric has no value for this design; ``str(exc)`` says why."""


class NotConverged(Infeasible):
    """The metric's analysis did not converge: a numerical failure, recorded as status ``failed``.

    Unlike :class:`Infeasible` (the design cannot do it: the object overlaps the finger, no
    brake fits), it says nothing about the design: its value is unknown.
    """


@dataclass(frozen=True)
class Metric:
    """A registry entry.

    Attributes
    ----------
    name : str
        Column name; the unit is its suffix (``_N``, ``_mm2``, ``_Nm``).
    unit : str
    direction : {'maximize', 'minimize'}
        Which way is better (objectives may override it).
    kinds : tuple of str
        Problem kinds it is defined for.
    fn : callable
        ``fn(ev, arg) -> float`` of a :class:`~.evaluation.DesignEvaluation`.
    doc : str
    arg : str or None
        What the bracketed argument means (None: takes none).
    arg_type : type
        ``float`` or ``int``.
    quantity : str
        The name in words (``"pull-in force"``), for axis labels and tables; may hold ``{arg}``.
    """

    name: str
    unit: str
    direction: str
    kinds: tuple
    fn: Callable
    doc: str
    arg: str | None = None
    arg_type: type = float
    quantity: str = ""


REGISTRY: dict[str, Metric] = {}


def metric(
    name: str,
    *,
    unit: str,
    direction: str,
    kinds: tuple,
    doc: str,
    quantity: str,
    arg: str | None = None,
    arg_type: type = float,
):
    """Decorator registering ``fn`` as the metric ``name`` (``quantity``: its name in words)."""
    if not quantity.strip():
        raise ValueError("quantity must name the metric in words (axis labels show it)")
    if direction not in DIRECTIONS:
        raise ValueError(f"direction must be one of {DIRECTIONS}")
    if not set(kinds) <= set(KINDS):
        raise ValueError(f"kinds must be among {tuple(KINDS)}")

    def register(fn):
        if name in REGISTRY:
            raise ValueError(f"metric {name!r} registered twice")
        REGISTRY[name] = Metric(name, unit, direction, tuple(kinds), fn, doc, arg, arg_type, quantity)
        return fn

    return register


@dataclass(frozen=True)
class MetricRef:
    """A metric as a study names it: registry entry plus its argument."""

    label: str
    metric: Metric
    arg: float | int | None

    @property
    def direction(self) -> str:
        return self.metric.direction

    def __call__(self, ev) -> float:
        return float(self.metric.fn(ev, self.arg))

    @property
    def quantity(self) -> str:
        """The metric in words, its argument filled in (``pullout force at 30°``)."""
        arg = "" if self.arg is None else f"{self.arg:g}"
        return self.metric.quantity.format(arg=arg)

    def info(self) -> dict:
        """What a report shows of the metric: ``{quantity, unit, direction}`` (stored with a study)."""
        return {"quantity": self.quantity, "unit": self.metric.unit, "direction": self.direction}


def resolve(label: str, kind: str, where: str) -> MetricRef:
    """The metric a study names as ``label`` (e.g. ``pullout_N[30]``) for a ``kind`` problem.

    Raises
    ------
    ConfigError
        At ``where``: unknown name, missing or bad argument, wrong problem kind.
    """
    m = _NAME.match(label) if isinstance(label, str) else None
    if m is None:
        raise ConfigError(where, f"must be a metric name such as 'pull_in_N' or 'pullout_N[30]', got {label!r}")
    name, raw = m.group(1), m.group(2)
    if name not in REGISTRY:
        close = sorted(k for k in REGISTRY if k.split("_")[0] == name.split("_")[0])
        raise ConfigError(
            where,
            f"unknown metric {name!r} (known: {', '.join(sorted(REGISTRY))})"
            if not close
            else f"unknown metric {name!r} (did you mean {', '.join(close)}?)",
        )
    entry = REGISTRY[name]
    if kind not in entry.kinds:
        raise ConfigError(
            where, f"metric {name!r} needs a {' or '.join(entry.kinds)} problem, the base problem is a {kind} problem"
        )
    arg = None
    if entry.arg is not None:
        if raw is None:
            raise ConfigError(where, f"metric {name!r} takes an argument: {name}[{entry.arg}]")
        try:
            arg = entry.arg_type(raw)
            if entry.arg_type is int and str(arg) != raw.strip():
                raise ValueError
        except ValueError:
            raise ConfigError(
                where,
                f"{label!r}: the argument ({entry.arg}) must be "
                f"{'a whole number' if entry.arg_type is int else 'a number'}",
            ) from None
    elif raw is not None:
        raise ConfigError(where, f"metric {name!r} takes no argument")
    return MetricRef(label, entry, arg)


def describe() -> list[dict]:
    """Every registered metric as a row (for ``finger-opt metrics`` and the docs)."""
    return [
        {
            "name": m.name + (f"[{m.arg}]" if m.arg else ""),
            "quantity": m.quantity,
            "unit": m.unit,
            "direction": m.direction,
            "problems": ",".join(m.kinds),
            "description": m.doc,
        }
        for m in REGISTRY.values()
    ]
