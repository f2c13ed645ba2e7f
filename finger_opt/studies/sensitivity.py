"""Design sensitivities by key path: exact derivatives of metrics with respect to a problem's numbers.

A parameter is named as a study names it: a key path of the problem file in the file's units
(``finger.links_mm[0]``, ``hand.finger.pulley_radii_mm[1]``, ``tendon_N``, ``object.center_mm[0]``)
or a derived study parameter (``beta1`` … at constant tendon travel, ``tendon_travel_mm``,
``finger_length_mm``, ``phalanx_ratio``).  The derivatives chain three exact pieces:

1. the metric's derivative in the problem's SI state (:mod:`finger_opt.objectives.gradients`,
   implicit differentiation of the equilibria);
2. the state's derivative in the file's numbers.  The conversion to SI is affine in every
   differentiable key (unit factors, the opposed pair's mirrored bases, the default object
   centre on the palm), so its Jacobian is read off the converter itself — the same code every
   command runs — from the problem parsed at two nearby values, and checked to be affine at a
   third;
3. for a derived parameter, the derivative of the study's map (:mod:`.parameters`) from it to
   the links or radii it rewrites, by CasADi's automatic differentiation of that map's own
   formulas (:func:`~.parameters.radii_at_travel`, :func:`~.parameters.geometric_links`).

Each parameter is a coordinate of its own chart: ``∂/∂ links_mm[0]`` holds every other number of
the file, ``∂/∂ beta1`` holds the other ratios and the tendon travel (the study's map).
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, field

import numpy as np

from ..errors import ConfigError, format_path
from ..objectives.evaluation import DesignEvaluation
from ..objectives.gradients import GradientContext, equilibrium_outputs, metric_gradient
from ..objectives.registry import Infeasible, MetricRef
from ..objectives.state import Directions, problem_state
from ..statics.onesided import OneSided
from . import parameters as P

# Keys of a finger design that move the equilibrium (relative to the design's path).
_FINGER_KEYS = re.compile(
    r"(links_mm|pulley_radii_mm|preload_deg)\[\d+\]$|pad_radius_mm$|"
    r"stiffness_Nm_per_rad(\[\d+\])?$|joint_limits_deg\[\d+\]\[[01]\]$|base_mm\[[01]\]$"
)
_OTHER_KEYS = re.compile(
    r"tendon_N$|object\.radius_mm$|object\.center_mm\[[01]\]$|locked_deg\[\d+\]$|"
    r"hand\.locked_deg\[\d+\]$|hand\.base_spacing_mm$|hand\.fingers\[\d+\]\.base_mm\[[01]\]$|"
    r"hand\.fingers\[\d+\]\.locked_deg\[\d+\]$|brakes\.(gamma|mu)$|"
    r"brakes\.load_cases\[\d+\]\.(gamma|mu)$"
)
# Largest relative departure from affinity of the SI conversion (rounding only).
AFFINE_RTOL = 1e-7


def parameter_unit(path: str) -> str:
    """The unit of a parameter, from its key name (``mm``, ``deg``, ``N``, ``N·m/rad``; ``1`` for ratios)."""
    key = path if P.is_derived(path) else [k for k in P.parse_path(path) if isinstance(k, str)][-1]
    for suffix, unit in (("_Nm_per_rad", "N·m/rad"), ("_Nm", "N·m"), ("_mm", "mm"), ("_deg", "deg"), ("_N", "N")):
        if key.endswith(suffix):
            return unit
    return "1"


_DERIVED_WORDS = {
    "tendon_travel_mm": "tendon travel",
    "finger_length_mm": "finger length",
    "phalanx_ratio": "phalanx ratio",
}
_KEY_WORDS = {
    "links_mm": "length of link {}",
    "pulley_radii_mm": "radius of pulley {}",
    "preload_deg": "spring preload of joint {}",
    "stiffness_Nm_per_rad": "spring stiffness",
    "pad_radius_mm": "pad radius",
    "base_mm": "finger base {}",
    "locked_deg": "lock angle of joint {}",
    "tendon_N": "tendon tension",
    "radius_mm": "object radius",
    "center_mm": "object centre {}",
    "base_spacing_mm": "base spacing",
    "gamma": "grip load factor γ",
    "mu": "friction coefficient μ",
}
_LIMIT_WORDS = ("lower limit of joint {}", "upper limit of joint {}")


def parameter_quantity(path: str) -> str:
    """A parameter in words, for a plot's labels (``finger.links_mm[0]`` → ``length of link 1``;
    ``beta1`` → ``pulley ratio β1``); a finger of several is named by its number."""
    m = P.BETA.match(path)
    if m:
        return f"pulley ratio β{m.group(1)}"
    if path in _DERIVED_WORDS:
        return _DERIVED_WORDS[path]
    parts = P.parse_path(path)
    keys = [k for k in parts if isinstance(k, str)]
    key = keys[-1]
    idx = [k for k in parts[parts.index(key) + 1 :] if isinstance(k, int)]
    if key == "joint_limits_deg" and len(idx) == 2:
        words = _LIMIT_WORDS[idx[1]].format(idx[0] + 1)
    elif key in ("base_mm", "center_mm") and idx:
        words = _KEY_WORDS[key].format("xy"[idx[0]])
    elif key in _KEY_WORDS:
        words = _KEY_WORDS[key].format(*(i + 1 for i in idx[:1]))
    else:
        words = path
    if "load_cases" in keys:
        words += f" of load case {next(k for k in parts if isinstance(k, int)) + 1}"
    if "fingers" in keys:
        words = f"finger {parts[parts.index('fingers') + 1] + 1}: " + words
    return words


def output_quantity(label: str) -> str:
    """A finger equilibrium's own rows in words (``q_deg[2]`` → ``angle of joint 2``)."""
    m = re.fullmatch(r"q_deg\[(\d+)\]", label)
    if m:
        return f"angle of joint {m.group(1)}"
    m = re.fullmatch(r"force_on_object_N\[([xy])\]", label)
    return f"force on the object, {m.group(1)}" if m else label


def differentiable(path: str, data: dict, kind: str) -> bool:
    """Whether ``path`` names a number the smooth metrics depend on (a design quantity)."""
    if P.is_derived(path):
        return path not in P.DERIVED_PROFILE
    for fp in P.finger_paths(data, kind):
        prefix = _fmt(fp) + "."
        if path.startswith(prefix):
            return bool(_FINGER_KEYS.match(path[len(prefix) :]))
    return bool(_OTHER_KEYS.match(path))


def _fmt(parts) -> str:
    return format_path(tuple(parts))


def check_parameter(path: str, data: dict, kind: str, where: str) -> str:
    """Validate a sensitivity parameter: a path of the file (or a derived one) that is a design quantity."""
    if path in P.DERIVED_PROFILE:
        raise ConfigError(
            where,
            f"{path!r} is a phalanx profile, which the metrics are not differentiated in "
            "(profiles are outlines, not design-vector entries): sweep it instead",
        )
    if P.is_derived(path):
        P.check_derived(path, data, kind, where, [])
        return path
    P.check_direct_path(path, data, kind, where)
    if not differentiable(path, data, kind):
        raise ConfigError(
            where,
            f"{path!r} is not a design quantity the metrics are differentiated in "
            "(link lengths, pad radius, pulley radii, stiffness, preloads, joint limits, "
            "base positions, lock angles, tendon_N, the object, brakes.gamma and mu)",
        )
    if value_at(data, P.parse_path(path)) is None:
        raise ConfigError(where, f"{path!r} is not set in the problem file")
    return path


def default_parameters(data: dict, kind: str) -> list[str]:
    """Every design quantity of the problem file, then the derived study parameters that apply."""
    out = []

    def walk(prefix: tuple, value):
        if isinstance(value, dict):
            for k, v in value.items():
                walk(prefix + (k,), v)
        elif isinstance(value, list):
            for i, v in enumerate(value):
                walk(prefix + (i,), v)
        elif isinstance(value, (int, float)) and not isinstance(value, bool):
            path = _fmt(prefix)
            if differentiable(path, data, kind):
                out.append(path)

    walk((), {k: v for k, v in data.items() if k != "tolerances"})
    fps = [fp for fp in P.finger_paths(data, kind) if "pulley_radii_mm" in value_at(data, fp)]
    if fps:
        n = len(value_at(data, fps[0])["links_mm"])
        out += [f"beta{k}" for k in range(1, n)] + ["tendon_travel_mm", "finger_length_mm"]
        if n > 1 and all(_geometric(value_at(data, fp)) for fp in fps):
            out.append("phalanx_ratio")
    return out


def value_at(data, parts):
    cur = data
    for p in parts:
        if isinstance(p, int):
            if not isinstance(cur, list) or p >= len(cur):
                return None
        elif not isinstance(cur, dict) or p not in cur:
            return None
        cur = cur[p]
    return cur


def _geometric(f: dict) -> bool:
    links = [float(v) for v in f["links_mm"]]
    a = P.derived_values(f)["phalanx_ratio"]
    return np.allclose(P.geometric_links(a, sum(links), len(links)), links, rtol=1e-9, atol=0)


class _Probe:
    """The SI state of a problem mapping with single numbers changed (the affine conversion's Jacobian)."""

    def __init__(self, data: dict, kind: str):
        self.data, self.kind = data, kind
        self.state = problem_state(DesignEvaluation.of(data, kind).problem, kind)
        self.s0 = self.state.vector()

    def _at(self, parts, value) -> np.ndarray | None:
        import copy

        data = copy.deepcopy(self.data)
        P.set_path(data, parts, value)
        try:
            return problem_state(DesignEvaluation.of(data, self.kind).problem, self.kind).vector()
        except ConfigError:
            return None

    def column(self, path: str) -> np.ndarray:
        """d state / d (the number at ``path``), exact for the affine conversion."""
        parts = P.parse_path(path)
        v0 = float(value_at(self.data, parts))
        h = 1e-3 * max(abs(v0), 1.0)
        up, down = self._at(parts, v0 + h), self._at(parts, v0 - h)
        if up is not None and down is not None:
            col, curv = (up - down) / (2 * h), up - 2 * self.s0 + down
        elif up is not None:
            up2 = self._at(parts, v0 + 2 * h)
            col, curv = (up - self.s0) / h, (up2 - 2 * up + self.s0) if up2 is not None else 0 * up
        elif down is not None:
            down2 = self._at(parts, v0 - 2 * h)
            col, curv = (self.s0 - down) / h, (self.s0 - 2 * down + down2) if down2 is not None else 0 * down
        else:
            raise ConfigError(path, f"the problem does not validate on either side of {v0:g}")
        scale = np.abs(col).max() * h + 1e-300
        if np.abs(curv).max() > AFFINE_RTOL * scale + 1e-15 * np.abs(self.s0).max():
            raise RuntimeError(
                f"the SI conversion of {path} is not affine: its derivative would need finite differences"
            )
        return col


def _derived_jacobian(f: dict, path: str) -> tuple[str, np.ndarray]:
    """``(field, d field[i] / d path)`` of the study map for one finger mapping (exact, CasADi)."""
    import casadi as ca

    links = [float(v) for v in f["links_mm"]]
    radii = [float(v) for v in f["pulley_radii_mm"]]
    n = len(links)
    dv = P.derived_values(f)
    x = ca.SX.sym("x")
    m = P.BETA.match(path)
    if m or path == "tendon_travel_mm":
        betas = [ca.SX(b) for b in dv["beta"]]
        travel = ca.SX(dv["travel_mm"])
        if m:
            betas[int(m.group(1)) - 1] = x
            x0 = dv["beta"][int(m.group(1)) - 1]
        else:
            travel, x0 = x, dv["travel_mm"]
        deltas = [math.radians(float(hi) - float(lo)) for lo, hi in f["joint_limits_deg"]]
        expr, fld, now = P.radii_at_travel(betas, travel, deltas), "pulley_radii_mm", radii
    elif path == "phalanx_ratio":
        if not _geometric(f):
            raise ConfigError(
                path,
                "the links are not a geometric series, so the study's map would rewrite "
                "them: the derivative has no meaning at this design",
            )
        expr, fld, now, x0 = P.geometric_links(x, sum(links), n), "links_mm", links, dv["phalanx_ratio"]
    else:  # finger_length_mm: every link scaled alike
        total = sum(links)
        expr, fld, now, x0 = [v * x / total for v in links], "links_mm", links, total
    fn = ca.Function("study_map", [x], [ca.vertcat(*expr), ca.jacobian(ca.vertcat(*expr), x)])
    val, jac = (np.asarray(v).ravel() for v in fn(x0))
    if not np.allclose(val, now, rtol=1e-9, atol=1e-12):
        raise ConfigError(path, "the design is not the study map's image at its own value")
    return fld, jac


def directions(data: dict, kind: str, params: list[str]) -> Directions:
    """d (SI state) / d (each parameter) of the problem mapping ``data`` (:class:`Directions`)."""
    probe = _Probe(data, kind)
    cols = []
    for p in params:
        if not P.is_derived(p):
            cols.append(probe.column(p))
            continue
        col = np.zeros_like(probe.s0)
        for fp in P.finger_paths(data, kind):
            f = value_at(data, fp)
            if not isinstance(f, dict) or "pulley_radii_mm" not in f:
                continue
            fld, jac = _derived_jacobian(f, p)
            for i, dj in enumerate(jac):
                if dj != 0.0:
                    col += dj * probe.column(f"{_fmt(fp)}.{fld}[{i}]")
        cols.append(col)
    return Directions(probe.state, np.stack(cols, axis=1) if cols else np.zeros((probe.s0.size, 0)), list(params))


@dataclass
class Sensitivity:
    """Metrics (rows) with their derivatives in parameters (columns), in the file's units.

    ``plus``/``minus`` hold the one-sided derivatives (equal where the derivative exists);
    ``smooth[row]`` is True where the metric is smooth and differentiable in every parameter at
    this design; ``notes[row]`` says why not, or what kink it sits on.
    """

    parameters: list
    parameter_units: list
    metrics: list
    units: dict
    values: dict
    plus: dict
    minus: dict
    smooth: dict
    notes: dict = field(default_factory=dict)
    parameter_values: list = field(default_factory=list)

    def derivative(self, metric: str) -> np.ndarray:
        """(m,) the derivative per parameter, NaN where only one-sided ones exist (or none)."""
        p, q = self.plus.get(metric), self.minus.get(metric)
        if p is None:
            return np.full(len(self.parameters), np.nan)
        same = np.abs(p - q) <= 1e-7 * np.maximum(np.abs(p), np.abs(q)) + 1e-300
        return np.where(same & np.isfinite(p), 0.5 * (p + q), np.nan)

    def to_json(self) -> dict:
        """``{parameters, metrics, values, gradient, smooth}`` (gradient null where not differentiable)."""

        def num(x):
            return None if x is None or not np.isfinite(x) else float(x)

        return {
            "parameters": list(self.parameters),
            "metrics": list(self.metrics),
            "values": {m: num(self.values.get(m)) for m in self.metrics},
            "gradient": {m: {p: num(v) for p, v in zip(self.parameters, self.derivative(m))} for m in self.metrics},
            "smooth": {m: bool(self.smooth[m]) for m in self.metrics},
        }

    def details(self) -> dict:
        """Everything: the JSON plus units, one-sided derivatives and notes."""
        out = self.to_json()
        out["parameter_units"] = dict(zip(self.parameters, self.parameter_units))
        out["units"] = dict(self.units)
        out["one_sided"] = {
            m: {p: [float(a), float(b)] for p, a, b in zip(self.parameters, self.plus[m], self.minus[m])}
            for m in self.metrics
            if self.plus.get(m) is not None
        }
        out["notes"] = dict(self.notes)
        # as the file would write them: 0.3, not 0.30000000000000004 (a ratio of two radii)
        out["parameter_values"] = {
            p: None if v is None else float(f"{v:.12g}") for p, v in zip(self.parameters, self.parameter_values)
        }
        return _finite(out)


def _finite(x):
    """JSON-ready: non-finite numbers as None."""
    if isinstance(x, dict):
        return {k: _finite(v) for k, v in x.items()}
    if isinstance(x, list):
        return [_finite(v) for v in x]
    if isinstance(x, float) and not math.isfinite(x):
        return None
    return x


def design_sensitivity(
    data: dict,
    kind: str,
    metrics: list[MetricRef],
    params: list[str],
    posture: bool = True,
    ev: DesignEvaluation | None = None,
) -> Sensitivity:
    """Exact derivatives of ``metrics`` of the design ``data`` in ``params``.

    Parameters
    ----------
    data : dict
        The problem mapping (file units).
    kind : {'finger', 'hand', 'focus'}
    metrics : list of MetricRef
    params : list of str
        Key paths or derived parameters (checked by :func:`check_parameter`).
    posture : bool
        For a finger problem, also the rows ``q_deg[i]`` and ``force_on_object_N[x|y]``.
    ev : DesignEvaluation, optional
        The design's evaluation if it has one already (its analyses are reused).
    """
    ev = ev or DesignEvaluation.of(data, kind)
    ctx = GradientContext(ev, directions(data, kind, params))
    rows: dict = {}
    units, notes = {}, {}
    if posture and kind == "finger":
        try:
            for k, v in equilibrium_outputs(ctx).items():
                rows[k] = v
                units[k] = "deg" if k.startswith("q_deg") else "N"
        except Infeasible as exc:
            notes["posture"] = str(exc)
    for ref in metrics:
        units[ref.label] = ref.metric.unit
        try:
            rows[ref.label] = metric_gradient(ref, ctx)
        except Infeasible as exc:
            notes[ref.label] = str(exc)
            try:
                rows[ref.label] = float(ref(ev))  # its value, without derivatives
            except Infeasible:
                rows[ref.label] = None
    values, plus, minus, smooth = {}, {}, {}, {}
    for k, r in rows.items():
        if not isinstance(r, OneSided):
            values[k], plus[k], minus[k], smooth[k] = r, None, None, False
            continue
        values[k], plus[k], minus[k] = r.scalar, r.plus[0], r.minus[0]
        smooth[k] = bool(r.differentiable()[0].all())
        if r.kinks:
            notes[k] = "; ".join(r.kinks)
    names = list(rows)
    return Sensitivity(
        list(params),
        [parameter_unit(p) for p in params],
        names,
        units,
        values,
        plus,
        minus,
        smooth,
        notes,
        [parameter_value(data, kind, p) for p in params],
    )


def parameter_value(data: dict, kind: str, path: str) -> float:
    """A parameter's value at the design (file units; a derived one from the first finger)."""
    if not P.is_derived(path):
        return float(value_at(data, P.parse_path(path)))
    fps = [fp for fp in P.finger_paths(data, kind) if "pulley_radii_mm" in (value_at(data, fp) or {})]
    dv = P.derived_values(value_at(data, fps[0]))
    m = P.BETA.match(path)
    if m:
        return float(dv["beta"][int(m.group(1)) - 1])
    return float(dv["travel_mm"] if path == "tendon_travel_mm" else dv[path])


__all__ = [
    "Sensitivity",
    "check_parameter",
    "default_parameters",
    "design_sensitivity",
    "differentiable",
    "directions",
    "output_quantity",
    "parameter_quantity",
    "parameter_unit",
    "parameter_value",
    "value_at",
]
