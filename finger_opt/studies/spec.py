"""Study files (``sweeps/*.yaml``): a base problem, parameters, metrics, objectives, a search.

```yaml
name: pulley_ratio                       # results/<name>/
problem: ../problems/aukes2014_study1.yaml  # relative to this file
overrides: {field.x_mm: [-20, 20, 5]}    # fixed changes to the base problem (any key path)
parameters:                              # a sweep: every combination of these grids
  - {path: beta1, start: 0.3, stop: 1.2, count: 10}          # linear (or scale: log)
  - {path: hand.base_spacing_mm, values: [20, 33, 60]}
metrics: [pull_in_N, tip_force_N]
objectives: {pull_in_N: maximize, tip_force_N: maximize}    # Pareto axes (default: metrics, own direction)
constraints: [{metric: brake_volume_mm3, max: 6000}]       # g = value − max ≤ 0 (or min: g = min − value)
search:                                  # a search (finger-opt search) instead of / beside the grid
  parameters:
    - {path: beta1, low: 0.3, high: 1.2}
    - {path: hand.base_spacing_mm, low: 20, high: 70, step: 1}
    - {path: tendon_N, low: 10, high: 50, log: true}
    - {path: pullout.lock_joints, choices: [[], [2]]}
  sampler: nsga2                         # nsga2, tpe, random, qmc, auto
  n_trials: 60
  seed: 1
report: {designs: true, references: {paper: {beta1: 0.7}}}   # reference designs to place
```

Validated strictly (pydantic), with one-line key-path errors; the parameter
paths and metric names are checked against the base problem here, before any
design is evaluated.
"""

from __future__ import annotations

import itertools
import math
import re
from dataclasses import dataclass, field
from decimal import Decimal, localcontext
from pathlib import Path
from typing import Any

import numpy as np

from ..config.kinds import KINDS
from ..config.tolerances import TolerancesSpec, split_tolerances, study_tolerances, with_tolerances
from ..config.validate import validate_spec
from ..config.yaml_io import load_yaml, parse_yaml
from ..errors import ConfigError
from ..objectives.registry import DIRECTIONS, MetricRef, resolve
from . import parameters as P
from .study_schema import NAME_CHARS, GridSpec, ReportSpec, SearchParameterSpec, SearchSpec, StudySpec


@dataclass(frozen=True)
class Constraint:
    """``value ≤ bound`` (sense 'max') or ``value ≥ bound`` ('min'); ``g = ±(value − bound)``."""

    label: str
    bound: float
    sense: str

    def g(self, value) -> float:
        if value is None or not math.isfinite(value):
            return math.inf
        return value - self.bound if self.sense == "max" else self.bound - value


@dataclass(frozen=True)
class SearchParameter:
    path: str
    kind: str  # 'float', 'int', 'categorical'
    low: float | None = None
    high: float | None = None
    log: bool = False
    step: float | None = None
    choices: tuple = ()


@dataclass
class Study:
    """A validated study.

    Attributes
    ----------
    name : str
    source : str
        The study file.
    problem_path : str
    base : dict
        The base problem mapping (user units).
    kind : {'finger', 'hand', 'focus'}
    parameters : list of Parameter
        The grid's parameters, in file order.
    grids : list of ndarray
        Values per grid parameter.
    metrics : list of MetricRef
        Everything computed per design (metrics, then objectives and constraints not listed).
    objectives : list of (label, direction)
    constraints : list of Constraint
    search : list of SearchParameter or None
    search_settings : SearchSpec or None
    report : ReportSpec
    spec : StudySpec
    references : dict
        Reference design name → ``{parameter path: value}`` (validated, in file order).
    """

    name: str
    source: str
    problem_path: str
    base: dict
    kind: str
    parameters: list
    grids: list
    metrics: list
    objectives: list
    constraints: list
    search: list | None
    search_settings: SearchSpec | None
    report: ReportSpec
    spec: StudySpec
    description: str = ""
    base_travel: list = field(default_factory=list)
    references: dict = field(default_factory=dict)
    tolerances: TolerancesSpec | None = None

    @property
    def n_points(self) -> int:
        return int(np.prod([len(g) for g in self.grids])) if self.grids else 1

    def points(self):
        """``(index, {path: value})`` for every grid point, last parameter fastest."""
        paths = [p.path for p in self.parameters]
        for i, combo in enumerate(itertools.product(*[list(g) for g in self.grids])):
            yield i, {p: python_number(v) for p, v in zip(paths, combo)}

    def point_problem(self, values: dict) -> dict:
        """The problem mapping of one point (raises ConfigError for a value the design cannot take)."""
        return P.apply(self.base, self.kind, values, self.base_travel or None)

    def config(self) -> dict:
        """The resolved study: the file as validated plus the base problem inline (its tolerances: too)."""
        base = self.base if self.spec.tolerances is not None else with_tolerances(self.base, self.tolerances)
        return {
            "study": self.spec.model_dump(mode="json"),
            "base_problem": base,
            "kind": self.kind,
            "metrics": [m.label for m in self.metrics],
        }

    def config_hash(self) -> str:
        """The hash of what decides the results: the study less its report:, description and tolerances."""
        cfg = self.config()
        cfg["study"] = {k: v for k, v in cfg["study"].items() if k not in ("report", "description", "tolerances")}
        cfg["base_problem"] = self.base
        return P.config_hash(cfg)

    def metric_payload(self) -> dict:
        """What a worker process needs to evaluate points (picklable, small)."""
        return {
            "base": self.base,
            "kind": self.kind,
            "metrics": [m.label for m in self.metrics],
            "base_travel": self.base_travel,
            "name": self.name,
        }

    @property
    def parameter_paths(self) -> list[str]:
        """The design parameters: the grid's, then the search's not on the grid."""
        paths = [p.path for p in self.parameters]
        return paths + [p.path for p in (self.search or []) if p.path not in paths]

    def metric_info(self) -> dict:
        """Metric label → ``{quantity, unit, direction}`` from the registry (stored for the report)."""
        return {m.label: m.info() for m in self.metrics}


def python_number(v):
    """numpy scalars → Python numbers (for JSON and YAML)."""
    if isinstance(v, (np.integer,)):
        return int(v)
    if isinstance(v, (np.floating,)):
        return float(v)
    return v


def linear_grid(start: float, stop: float, count: int) -> np.ndarray:
    """``count`` values from ``start`` to ``stop``, each the float nearest the exact decimal.

    The file's numbers are decimals (``0.3``, ``1.2``); ``numpy.linspace`` adds binary
    rounding (``0.39999999999999997``), so a table filtered on ``== 0.4`` would find nothing.
    The values are computed in decimal arithmetic from the numbers as written (their shortest
    repr) and rounded once to the nearest float, so ``0.3 … 1.2`` in 10 gives exactly the floats
    of ``0.3, 0.4, … 1.2``.
    """
    a, b = Decimal(repr(start)), Decimal(repr(stop))
    if count == 1:
        return np.array([float(a)])
    with localcontext() as ctx:
        ctx.prec = 40
        step = (b - a) / (count - 1)
        return np.array([float(a + i * step) for i in range(count)])


def _grid(g: GridSpec, where: str, kind: str) -> np.ndarray:
    given_range = [k for k in ("start", "stop", "count") if getattr(g, k) is not None]
    if g.values is not None and given_range:
        raise ConfigError(f"{where}.values", "give values or start/stop/count, not both")
    if g.values is not None:
        if not g.values:
            raise ConfigError(f"{where}.values", "must have at least 1 item (an empty grid evaluates nothing)")
        vals = np.array(g.values, float)
        if len(set(vals.tolist())) != len(vals):
            raise ConfigError(f"{where}.values", "has repeated values (each grid point is evaluated once)")
    else:
        missing = [k for k in ("start", "stop", "count") if getattr(g, k) is None]
        if missing:
            raise ConfigError(f"{where}.{missing[0]}", "required key is missing (or give values)")
        if g.count == 1 and g.start != g.stop:
            raise ConfigError(f"{where}.count", "must be >= 2 when start and stop differ")
        if g.scale == "log":
            if not (g.start > 0 and g.stop > 0):
                raise ConfigError(f"{where}.start", "a log grid needs start > 0 and stop > 0")
            vals = np.geomspace(g.start, g.stop, g.count)
            vals[[0, -1]] = g.start, g.stop  # the ends exactly as written
        else:
            vals = linear_grid(g.start, g.stop, g.count)
    if kind == "int":
        if not np.all(vals == np.round(vals)):
            raise ConfigError(
                where, f"{g.path!r} takes whole numbers; the grid has {vals[vals != np.round(vals)][0]:g}"
            )
        vals = vals.astype(int)
    return vals


def _search_param(s: SearchParameterSpec, where: str, param: P.Parameter) -> SearchParameter:
    if s.choices is not None:
        if s.low is not None or s.high is not None:
            raise ConfigError(f"{where}.choices", "give choices or low/high, not both")
        return SearchParameter(s.path, "categorical", choices=tuple(s.choices))
    for k in ("low", "high"):
        if getattr(s, k) is None:
            raise ConfigError(f"{where}.{k}", "required key is missing (or give choices)")
    if not s.high > s.low:
        raise ConfigError(f"{where}.high", f"must be > low ({s.low:g}), got {s.high:g}")
    if s.log and s.low <= 0:
        raise ConfigError(f"{where}.low", "must be > 0 for a log range")
    if s.log and s.step is not None:
        raise ConfigError(f"{where}.step", "a log range takes no step")
    kind = "int" if (s.type == "int" or param.kind == "int") else "float"
    if kind == "int" and (s.low != int(s.low) or s.high != int(s.high)):
        raise ConfigError(f"{where}.low", f"{s.path!r} takes whole numbers")
    return SearchParameter(s.path, kind, float(s.low), float(s.high), s.log, None if s.step is None else float(s.step))


def _check_paths(
    paths: list[str], where: list[str], base: dict, kind: str, categorical: list[bool] | None = None
) -> list[P.Parameter]:
    seen = {}
    direct = [p for p in paths if not P.is_derived(p)]
    out = []
    for k, (p, w) in enumerate(zip(paths, where)):
        if p in seen:
            raise ConfigError(f"{w}.path", f"{p!r} is already a parameter ({seen[p]})")
        seen[p] = w
        cat = bool(categorical and categorical[k])
        out.append(
            P.check_derived(p, base, kind, f"{w}.path", direct)
            if P.is_derived(p)
            else P.check_direct_path(p, base, kind, f"{w}.path", numeric=not cat)
        )
    return out


def parse_study(data: Any, source: str = "<string>", problem_data: dict | None = None) -> Study:
    """Validate a study mapping (and its base problem) into a :class:`Study`.

    Parameters
    ----------
    data : dict
        The parsed study file.
    source : str
        Its path: the base problem's path is relative to it.
    problem_data : dict, optional
        The base problem mapping, instead of reading ``problem`` (for tests and the API).
    """
    spec = validate_spec(StudySpec, data, source)
    base_dir = Path(source).parent if source and not source.startswith("<") else Path(".")
    ppath = (base_dir / spec.problem) if not Path(spec.problem).is_absolute() else Path(spec.problem)
    if problem_data is None:
        if ppath.is_dir():
            raise ConfigError("problem", f"{ppath} is a directory, not a problem file")
        if not ppath.is_file():
            raise ConfigError("problem", f"no such problem file: {ppath}")
        problem_data = load_yaml(ppath)
    kind = P.problem_kind(problem_data)
    problem_data, base_tol = split_tolerances(problem_data)
    if spec.overrides:
        import copy

        problem_data = copy.deepcopy(problem_data)
        for path, value in spec.overrides.items():
            try:
                P.set_path(problem_data, P.parse_path(path), value)
            except (ValueError, KeyError, IndexError, TypeError) as exc:
                raise ConfigError(f"overrides.{path}", f"cannot set it in the base problem ({exc})") from None
    # the base problem itself must be valid: a study of an invalid design is a user's mistake
    try:
        base_problem = KINDS[kind].parse({**problem_data, **({"tolerances": base_tol} if base_tol else {})}, str(ppath))
    except ConfigError as exc:
        where = "overrides" if spec.overrides else "problem"
        raise ConfigError(f"{where} ({ppath})", str(exc)) from None
    tolerances = study_tolerances(spec.tolerances, base_problem.spec)

    params = _check_paths(
        [g.path for g in spec.parameters], [f"parameters[{i}]" for i in range(len(spec.parameters))], problem_data, kind
    )
    grids = [_grid(g, f"parameters[{i}]", p.kind) for i, (g, p) in enumerate(zip(spec.parameters, params))]

    labels: list[str] = []
    refs: list[MetricRef] = []

    def add(label, where):
        if label not in labels:
            refs.append(resolve(label, kind, where))
            labels.append(label)

    for i, m in enumerate(spec.metrics):
        if m in labels:
            raise ConfigError(f"metrics[{i}]", f"{m!r} is listed twice")
        add(m, f"metrics[{i}]")
    objectives = []
    for label, direction in spec.objectives.items():
        add(label, f"objectives.{label}")
        if direction not in DIRECTIONS:  # pydantic checks too; kept for the API path
            raise ConfigError(f"objectives.{label}", f"must be one of {DIRECTIONS}")
        objectives.append((label, direction))
    if not objectives:
        objectives = [(r.label, r.direction) for r in refs]
    constraints = []
    for i, c in enumerate(spec.constraints):
        add(c.metric, f"constraints[{i}].metric")
        if (c.max is None) == (c.min is None):
            raise ConfigError(f"constraints[{i}]", "give exactly one of max or min")
        constraints.append(
            Constraint(c.metric, c.max if c.max is not None else c.min, "max" if c.max is not None else "min")
        )

    search = None
    if spec.search is not None:
        sp = spec.search.parameters
        sparams = _check_paths(
            [s.path for s in sp],
            [f"search.parameters[{i}]" for i in range(len(sp))],
            problem_data,
            kind,
            categorical=[s.choices is not None for s in sp],
        )
        search = [_search_param(s, f"search.parameters[{i}]", p) for i, (s, p) in enumerate(zip(sp, sparams))]
        if not spec.objectives:
            raise ConfigError("objectives", "a search needs objectives (metric: maximize|minimize)")

    fps = P.finger_paths(problem_data, kind)
    travel = [
        P.tendon_travel_mm(P.get_path(problem_data, fp))
        for fp in fps
        if "pulley_radii_mm" in P.get_path(problem_data, fp)
    ]
    study = Study(
        name=spec.name,
        source=source,
        problem_path=str(ppath),
        base=problem_data,
        kind=kind,
        parameters=params,
        grids=grids,
        metrics=refs,
        objectives=objectives,
        constraints=constraints,
        search=search,
        search_settings=spec.search,
        report=spec.report,
        spec=spec,
        description=spec.description,
        base_travel=travel,
        tolerances=tolerances,
    )
    study.references = _references(study, params)
    for k, v in spec.report.conditions.items():
        where = f"report.conditions.{k}"
        grid = dict(zip([p.path for p in params], grids)).get(k)
        if grid is None:
            raise ConfigError(
                where, f"not a grid parameter of this study (parameters: {', '.join(p.path for p in params) or 'none'})"
            )
        if not np.any(np.asarray(grid, float) == float(v)):
            raise ConfigError(where, f"{v!r} is not on the grid ({', '.join(f'{g:g}' for g in grid)})")
    return study


def _references(study: Study, grid_params: list) -> dict:
    """``report.references``: every one a full point of the study's parameter space, a design it can take."""
    kinds = {p.path: p.kind for p in grid_params}
    choices = {}
    for p in study.search or []:
        kinds.setdefault(p.path, p.kind)
        if p.kind == "categorical":
            choices[p.path] = p.choices
    paths = study.parameter_paths
    out = {}
    for name, values in study.report.references.items():
        where = f"report.references.{name}"
        if not re.match(NAME_CHARS, name):
            raise ConfigError(where, "a reference name takes letters, digits, '_', '.' and '-'")
        if not paths:
            raise ConfigError(where, "the study has no parameters to place a reference design in")
        for k in values:
            if k not in kinds:
                raise ConfigError(f"{where}.{k}", f"not a parameter of this study (parameters: {', '.join(paths)})")
        for k in paths:
            if k not in values:
                raise ConfigError(
                    where, f"missing parameter {k!r} (a reference gives every parameter: {', '.join(paths)})"
                )
        point = {}
        for k in paths:
            v = values[k]
            if k in choices:
                if v not in choices[k]:
                    raise ConfigError(f"{where}.{k}", f"must be one of the search's choices {list(choices[k])}")
            elif isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
                raise ConfigError(f"{where}.{k}", f"must be a finite number, got {v!r}")
            elif kinds[k] == "int" and v != int(v):
                raise ConfigError(f"{where}.{k}", f"{k!r} takes whole numbers, got {v!r}")
            else:
                v = int(v) if kinds[k] == "int" else float(v)  # as the grid holds it (same design hash)
            point[k] = v
        try:
            data = study.point_problem(point)
            KINDS[study.kind].parse(data, where)
        except ConfigError as exc:
            raise ConfigError(where, f"not a design this study can take ({exc})") from None
        out[name] = point
    return out


def load_study(path: str | Path) -> Study:
    """Read and validate a study file."""
    return parse_study(load_yaml(path), str(path))


def study_from_text(text: str, source: str = "<string>", problem_data: dict | None = None) -> Study:
    return parse_study(parse_yaml(text, source), source, problem_data)
