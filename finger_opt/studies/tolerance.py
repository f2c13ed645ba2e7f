"""Tolerance analysis of one design: the first-order worst case and a Monte Carlo distribution.

A problem's or study's ``tolerances:`` block (:mod:`finger_opt.config.tolerances`) gives a ± per
quantity.  Each number it names is a *tolerance coordinate*; a number of a hand's shared finger
design (``hand.finger.links_mm[0]``) is one coordinate per finger, because each finger is made
separately.  Two answers:

* **First order.**  The exact gradient of each metric in the coordinates (:mod:`.sensitivity`)
  gives the worst case over the tolerance box of the linearised metric, ``f ± Σ |∂f/∂x_j| t_j``,
  and its standard deviation under the distribution.  At a kink (the smallest of two tied
  fingers' forces) one slope per coordinate is no model, but where the directional derivative is
  concave (a minimum) or convex (a maximum) the one-sided slopes bound it over the box
  (:func:`_kinked_bounds`); a kink of neither kind gets no first-order answer.  The two corners of the box
  that attain the worst case are evaluated exactly as well, and the first-order model of every
  equilibrium involved says whether a contact, stop or joint limit would change within the box
  ("smooth over the box").
* **Monte Carlo.**  Deviations drawn uniformly over ± (or normally, ± = ``sigmas`` σ) with the
  block's seed, every sample solved in the batch solver (:mod:`.montecarlo`): mean, spread,
  extremes, the probability of meeting each constraint of a study, and every sample's values.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np

from ..config.tolerances import TolerancesSpec, plus_minus
from ..errors import ConfigError, format_path, parse_path
from ..objectives.evaluation import DesignEvaluation
from ..objectives.gradients import GradientContext, metric_gradient
from ..objectives.registry import Infeasible, MetricRef
from ..objectives.state import Directions
from ..statics.onesided import CONCAVE, CONVEX
from ..statics.sensitivity import output_slices
from .montecarlo import deviations, evaluate_states
from .sensitivity import differentiable, directions, parameter_unit, value_at


@dataclass(frozen=True)
class Tolerance:
    """One number's tolerance: its key path, ± in the key's unit, and the block's entry it came from."""

    path: str
    width: float
    percent: bool
    key: str


def resolve_tolerances(spec: TolerancesSpec, data: dict, kind: str, where: str = "tolerances") -> list[Tolerance]:
    """The tolerance of every number the block names (lists expanded), checked against ``data``.

    Raises
    ------
    ConfigError
        A quantity that is not a design quantity, or a number named twice.
    """
    out, seen = [], {}
    for key, value in spec.quantities.items():
        at = f"{where}.quantities.{key}"
        parts = parse_path(key)
        for sub, nominal in _items(parts, value_at(data, parts)):
            path = format_path(sub)
            if path in seen:
                raise ConfigError(at, f"{path} already has a tolerance (from {seen[path]})")
            seen[path] = key
            if not differentiable(path, data, kind):
                raise ConfigError(
                    at,
                    f"{path} is not a design quantity the analysis can vary (link lengths, "
                    "pad radius, pulley radii, stiffness, preloads, joint limits, base "
                    "positions, lock angles, tendon_N, the object, brakes.gamma and mu)",
                )
            width, pct = plus_minus(value, nominal, at)
            out.append(Tolerance(path, width, pct, key))
    return out


def _items(parts: tuple, value) -> list:
    if isinstance(value, list):
        return [x for i, v in enumerate(value) for x in _items(parts + (i,), v)]
    return [(parts, float(value))]


@dataclass
class Coordinates:
    """Independent tolerance coordinates: names, ± widths [the key's unit] and their state directions."""

    names: list
    widths: np.ndarray
    units: list
    dirs: Directions


def coordinates(data: dict, kind: str, tols: list[Tolerance]) -> Coordinates:
    """One coordinate per tolerance, split per finger for a hand's shared finger design."""
    D = directions(data, kind, [t.path for t in tols])
    fs = D.state.finger_slices()
    names, widths, units, cols = [], [], [], []
    for j, t in enumerate(tols):
        col = D.matrix[:, j]
        touched = [i for i, s in enumerate(fs) if np.any(col[s] != 0)]
        if kind == "hand" and t.path.startswith("hand.finger.") and len(touched) > 1:
            for i in touched:
                c = np.zeros_like(col)
                c[fs[i]] = col[fs[i]]
                names.append(f"{t.path} (finger {i + 1})")
                cols.append(c)
                widths.append(t.width)
                units.append(parameter_unit(t.path))
        else:
            names.append(t.path)
            cols.append(col)
            widths.append(t.width)
            units.append(parameter_unit(t.path))
    M = np.stack(cols, axis=1) if cols else np.zeros((D.matrix.shape[0], 0))
    return Coordinates(names, np.array(widths, float), units, Directions(D.state, M, names))


@dataclass
class MetricTolerance:
    """One metric's first-order worst case, its corners evaluated exactly, and its Monte Carlo statistics."""

    label: str
    unit: str
    nominal: float | None
    low: float | None = None  # first-order worst case over the box
    high: float | None = None
    std: float | None = None  # first-order standard deviation (differentiable metrics)
    corner_low: float | None = None  # the metric exactly at the corners that attain low / high
    corner_high: float | None = None
    smooth: bool = False  # differentiable at the design and no active-set change in the box
    note: str = ""
    slopes: dict = field(default_factory=dict)  # coordinate → [D+, D−]
    mc: dict = field(default_factory=dict)  # n, mean, std, min, max, p01, p99, no_value, linear_min/max
    linear_residual: float | None = None


@dataclass
class ToleranceAnalysis:
    """Everything the tolerance command prints and writes (see the module docstring)."""

    name: str
    coordinates: list
    widths: list
    units: list
    texts: list
    distribution: str
    sigmas: float
    samples: int
    seed: int
    metrics: list
    constraints: list
    deviations: np.ndarray
    values: dict
    seconds: dict
    solves: int
    reasons: dict

    def to_json(self) -> dict:
        def clean(x):
            if isinstance(x, dict):
                return {k: clean(v) for k, v in x.items()}
            if isinstance(x, (list, tuple)):
                return [clean(v) for v in x]
            if isinstance(x, (float, np.floating)):
                return None if not math.isfinite(float(x)) else float(x)
            if isinstance(x, np.integer):
                return int(x)
            return x

        return clean(
            {
                "name": self.name,
                "distribution": self.distribution,
                "sigmas": self.sigmas,
                "samples": self.samples,
                "seed": self.seed,
                "tolerances": [
                    {"coordinate": c, "plus_minus": w, "unit": u, "given": t}
                    for c, w, u, t in zip(self.coordinates, self.widths, self.units, self.texts)
                ],
                "metrics": [dict(m.__dict__) for m in self.metrics],
                "constraints": self.constraints,
                "seconds": self.seconds,
                "solves": self.solves,
                "no_value": {k: dict(v) for k, v in self.reasons.items() if v},
            }
        )

    def frame(self):
        """One row per sample: the deviations (file units) and every metric."""
        import pandas as pd

        df = pd.DataFrame(self.deviations, columns=[f"d {c}" for c in self.coordinates])
        for k, v in self.values.items():
            df[k] = v
        return df


def _first_order(g, widths, distribution: str, sigmas: float) -> tuple:
    """(low, high, std, low corner (k,), high corner (k,)) of the linearised (differentiable) metric."""
    grad = g.derivative()[0]
    reach = np.abs(grad) * widths
    sigma = widths / (math.sqrt(3.0) if distribution == "uniform" else sigmas)
    std = float(np.sqrt(np.sum((grad * sigma) ** 2)))
    side = np.where(grad >= 0, 1.0, -1.0)
    return float(g.scalar - reach.sum()), float(g.scalar + reach.sum()), std, -side * widths, side * widths


def _kinked_bounds(g, widths) -> tuple:
    """(low, high, low corner, high corner) bounding the first-order model of a metric at a kink.

    The directional derivative ``h`` at a kink of a minimum is concave and positively homogeneous,
    so superadditive: ``h(δ) ≥ Σ_j h(δ_j e_j)``, and ``h(δ) ≤ −h(−δ) ≤ −Σ_j h(−δ_j e_j)``; with
    ``h(e_j) = D₊_j`` and ``h(−e_j) = −D₋_j`` each term is one coordinate's one-sided slope, so over
    the box ``|δ_j| ≤ t_j`` ::

        low  = f + Σ_j t_j min(D₊_j, −D₋_j, 0),    high = f + Σ_j t_j max(D₋_j, −D₊_j, 0).

    A maximum (convex ``h``, subadditive) gives the mirror image.  Where the metric is smooth both
    are ``f ∓ Σ |∂f/∂x_j| t_j``.  The bounds hold for every point of the box (to first order); the
    corners returned are where each coordinate's term is attained, evaluated exactly as a check.
    """
    dp, dm = g.plus[0], g.minus[0]
    if int(g.shape[0]) == CONVEX:  # the mirror image: −f is concave
        neg = type(g)(-g.value, -g.plus, -g.minus, g.kinks, -g.shape)
        low, high, lo_c, hi_c = _kinked_bounds(neg, widths)
        return -high, -low, hi_c, lo_c
    down = np.minimum(np.minimum(dp, -dm), 0.0)
    up = np.maximum(np.maximum(dm, -dp), 0.0)
    lo_c = np.where(dp <= -dm, 1.0, -1.0) * widths
    hi_c = np.where(dm >= -dp, 1.0, -1.0) * widths
    return float(g.scalar + down @ widths), float(g.scalar + up @ widths), lo_c, hi_c


def active_set_changes(ctx: GradientContext, widths: np.ndarray) -> list[str]:
    """What the first-order model of the reference equilibria says would change within the box."""
    out = []
    try:
        ref = ctx.reference()
    except Infeasible:
        return out
    for i, (d, eq, o) in enumerate(ref):
        n = d.n
        s = output_slices(n)
        slope = np.maximum(np.abs(np.nan_to_num(o.plus, nan=np.inf)), np.abs(np.nan_to_num(o.minus, nan=np.inf)))
        reach = slope @ widths  # largest first-order change over the box, per output
        who = f"finger {i + 1}: " if len(ref) > 1 else ""
        active = {c.phalanx - 1 for c in eq.contacts}
        for j in range(n):
            if j in active and o.value[s["lam"]][j] - reach[s["lam"]][j] <= 0:
                out.append(f"{who}the contact on phalanx {j + 1} may lose its force")
            elif j not in active and o.value[s["gap"]][j] - reach[s["gap"]][j] <= 0:
                out.append(f"{who}phalanx {j + 1} may touch the object")
        for j, side in enumerate(eq.at_limit):
            if eq.locked[j]:
                continue
            if side is not None and abs(o.value[s["tau"]][j]) - reach[s["tau"]][j] <= 0:
                out.append(f"{who}joint {j + 1} may leave its {side} stop")
            elif side is None:
                room = min(eq.q[j] - d.lower[j], d.upper[j] - eq.q[j])
                if room - reach[s["q"]][j] <= 0:
                    out.append(f"{who}joint {j + 1} may reach a stop")
    return out


def tolerance_analysis(
    data: dict,
    kind: str,
    metrics: list[MetricRef],
    spec: TolerancesSpec,
    constraints=(),
    samples: int | None = None,
    seed: int | None = None,
    name: str = "",
    progress: bool | None = None,
) -> ToleranceAnalysis:
    """First-order worst case and Monte Carlo of ``metrics`` of the design ``data`` under ``spec``.

    Parameters
    ----------
    data : dict
        The design's problem mapping (file units).
    kind : {'finger', 'hand'}
    metrics : list of MetricRef
    spec : TolerancesSpec
    constraints : sequence of Constraint
        A study's requirements: the probability of meeting each.
    samples, seed : int, optional
        Override the block's.
    """
    if kind not in ("finger", "hand"):
        raise ConfigError("tolerances", f"a tolerance analysis needs a finger or hand problem, not a {kind} problem")
    t0 = time.perf_counter()
    tols = resolve_tolerances(spec, data, kind)
    coords = coordinates(data, kind, tols)
    ev = DesignEvaluation.of(data, kind)
    ctx = GradientContext(ev, coords.dirs)
    changes = active_set_changes(ctx, coords.widths)
    N = int(samples if samples is not None else spec.samples)
    sd = int(seed if seed is not None else spec.seed)
    corners, out = [], []
    for m in metrics:
        mt = MetricTolerance(m.label, m.metric.unit, None)
        try:
            mt.nominal = float(m(ev))
        except Infeasible as exc:
            mt.note = f"no value at the design: {exc}"
            out.append(mt)
            continue
        try:
            g = metric_gradient(m, ctx)
        except Infeasible as exc:
            mt.note = str(exc)
            out.append(mt)
            continue
        mt.slopes = {c: [float(a), float(b)] for c, a, b in zip(coords.names, g.plus[0], g.minus[0])}
        if not g.differentiable()[0].all():
            # one slope per coordinate is no first-order model at a kink (the smallest of two tied
            # fingers' forces drops with either finger's error), but where the directional
            # derivative is concave or convex it still bounds the worst case (_kinked_bounds)
            why = "not differentiable at the design (" + "; ".join(g.kinks) + ")"
            if int(g.shape[0]) not in (CONCAVE, CONVEX):
                mt.note = why + ": no first-order worst case"
                out.append(mt)
                continue
            mt.low, mt.high, lo_c, hi_c = _kinked_bounds(g, coords.widths)
            mt.smooth = False
            mt.note = "; ".join(
                [why + ": the first-order worst case is a bound from the one-sided derivatives", *changes]
            )
            corners.append((len(out), lo_c, hi_c))
            out.append(mt)
            continue
        mt.low, mt.high, mt.std, lo_c, hi_c = _first_order(g, coords.widths, spec.distribution, spec.sigmas)
        mt.smooth = not changes
        mt.note = "; ".join(changes)
        corners.append((len(out), lo_c, hi_c))
        out.append(mt)
    t1 = time.perf_counter()
    dev = deviations(coords.widths, N, spec.distribution, spec.sigmas, sd)
    extra = np.array([c for _, lo, hi in corners for c in (lo, hi)]).reshape(-1, coords.widths.size)
    all_dev = np.vstack([dev, extra]) if extra.size else dev
    s0 = coords.dirs.state.vector()
    states = s0[None, :] + all_dev @ coords.dirs.matrix.T
    sv = evaluate_states(ev.problem, kind, states, metrics, progress)
    for k, (i, _, _) in enumerate(corners):
        out[i].corner_low = _num(sv.values[out[i].label][N + 2 * k])
        out[i].corner_high = _num(sv.values[out[i].label][N + 2 * k + 1])
    values = {m.label: sv.values[m.label][:N] for m in metrics}
    for mt in out:
        v = values[mt.label]
        ok = v[np.isfinite(v)]
        mt.mc = {"n": int(ok.size), "no_value": int(N - ok.size)}
        if ok.size:
            mt.mc.update(
                mean=float(ok.mean()),
                std=float(ok.std(ddof=1)) if ok.size > 1 else 0.0,
                min=float(ok.min()),
                max=float(ok.max()),
                p01=float(np.quantile(ok, 0.01)),
                p99=float(np.quantile(ok, 0.99)),
            )
        if mt.std is not None and ok.size:
            # the first-order model at the same samples: where the metric is smooth over the box its
            # extremes are the Monte Carlo's, to second order
            grad = np.array([0.5 * (a + b) for a, b in mt.slopes.values()])
            lin = mt.nominal + dev @ grad
            res = np.abs(v - lin)[np.isfinite(v)]
            mt.linear_residual = float(res.max()) if res.size else None
            mt.mc.update(linear_min=float(lin.min()), linear_max=float(lin.max()))
    cons = []
    for c in constraints:
        v = values.get(c.label)
        if v is None:
            continue
        meets = np.array([c.g(None if not np.isfinite(x) else float(x)) <= 0 for x in v])
        p = float(meets.mean())
        cons.append(
            {
                "metric": c.label,
                "sense": c.sense,
                "bound": c.bound,
                "probability": p,
                "stderr": math.sqrt(max(p * (1 - p), 0.0) / N),
                "no_value": int(np.sum(~np.isfinite(v))),
            }
        )
    return ToleranceAnalysis(
        name,
        coords.names,
        coords.widths.tolist(),
        coords.units,
        [_text(t) for t in _per_coordinate(tols, coords)],
        spec.distribution,
        spec.sigmas,
        N,
        sd,
        out,
        cons,
        dev,
        values,
        {"first_order": t1 - t0, "monte_carlo": sv.seconds},
        sv.solves,
        {m.label: sv.reasons[m.label] for m in metrics},
    )


def _per_coordinate(tols, coords) -> list:
    by = {t.path: t for t in tols}
    return [by[c.split(" (finger")[0]] for c in coords.names]


def _text(t: Tolerance) -> str:
    return f"±{t.width:g} {parameter_unit(t.path)}" + (" (given in %)" if t.percent else "")


def _num(x) -> float | None:
    return None if x is None or not np.isfinite(x) else float(x)


__all__ = [
    "Coordinates",
    "MetricTolerance",
    "Tolerance",
    "ToleranceAnalysis",
    "active_set_changes",
    "coordinates",
    "resolve_tolerances",
    "tolerance_analysis",
]
