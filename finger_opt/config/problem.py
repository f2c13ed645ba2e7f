"""Problem files: typed, strict, in user units; converted to SI once, here.

A problem file is YAML in millimetres, degrees, newtons and N·m, with the
unit in every key name.  Pydantic checks types, ranges and unknown keys;
the checks that relate keys to each other (list lengths, limit order,
locked angles inside limits) follow with explicit key paths.  Every error
is raised as one :class:`~finger_opt.errors.ConfigError` line naming the
key path, e.g. ``finger.links_mm[1]: must be > 0``.

Defaults live in the model fields below and nowhere else.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal, Optional, Union

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, ValidationError

from ..analyses.brakes import DEFAULT_CURVE, DEFAULT_GAMMA, DEFAULT_MU, DEFAULT_SAFETY
from ..model.brake import DEFAULT_MAX_LAYERS, DEFAULT_MAX_OUTER_DIAMETER, ElectrolaminateModel
from ..errors import ConfigError, format_path
from ..model.design import FingerDesign
from .yaml_io import load_yaml, parse_yaml
from ..units import DEG_TO_RAD, KPA_TO_PA, MM_TO_M, UM_TO_M

# Defaults of the brake block are the brake model's own (finger_opt.model.brake), in user units:
# divided by the factor the loader multiplies with, so that they convert back to the model's exactly.
_EL = ElectrolaminateModel()

_STRICT = ConfigDict(extra="forbid", frozen=True, strict=True, allow_inf_nan=False)

PerJoint = Union[float, list[float]]


class FingerDesignSpec(BaseModel):
    """A finger's design without its placement (``hand.finger``)."""

    model_config = _STRICT

    links_mm: list[float] = Field(min_length=1)
    pad_radius_mm: float = Field(gt=0)
    joint_limits_deg: list[list[float]]
    pulley_radii_mm: list[float]
    stiffness_Nm_per_rad: PerJoint
    preload_deg: list[float]
    damping_Nms_per_rad: PerJoint = 0.0
    brake_limit_Nm: Optional[list[float]] = None


class FingerSpec(FingerDesignSpec):
    """``finger:`` — one finger's design and placement (user units)."""

    base_mm: list[float] = Field(default=[0.0, 0.0], min_length=2, max_length=2)
    flexion: Literal["ccw", "cw"] = "ccw"


class ObjectSpec(BaseModel):
    """``object:`` — the circular object (planar section of a sphere or cylinder)."""

    model_config = _STRICT

    radius_mm: float = Field(gt=0)
    center_mm: list[float] = Field(min_length=2, max_length=2)


class ExtraForceSpec(BaseModel):
    """An explicit extra force on the object at one contact (palm frame)."""

    model_config = _STRICT

    phalanx: int = Field(ge=1)
    force_N: list[float] = Field(min_length=2, max_length=2)


class LoadCaseSpec(BaseModel):
    """``brakes.load_cases[i]`` — one grip load the locked finger must hold."""

    model_config = _STRICT

    gamma: float = Field(default=1.0, ge=0)
    mu: float = Field(default=0.0, ge=0)
    extra_forces: list[ExtraForceSpec] = []


class CurveSpec(BaseModel):
    """``brakes.gamma_curve`` — the γ range of the required-torque curve."""

    model_config = _STRICT

    start: float = Field(default=DEFAULT_CURVE[0], ge=0)
    stop: float = Field(default=DEFAULT_CURVE[1], ge=0)
    count: int = Field(default=DEFAULT_CURVE[2], ge=2, le=10001)


class ElectrostaticSpec(BaseModel):
    """Electrostatic clamping pressure ½ ε₀ ε_r (V/t)²."""

    model_config = _STRICT

    model: Literal["electrostatic"]
    relative_permittivity: float = Field(default=_EL.relative_permittivity, gt=0)
    voltage_V: float = Field(default=_EL.voltage, gt=0)
    dielectric_thickness_um: float = Field(default=_EL.dielectric_thickness / UM_TO_M, gt=0)


class CalibratedSpec(BaseModel):
    """A measured holding stress μ·p per interface."""

    model_config = _STRICT

    model: Literal["calibrated"]
    holding_stress_kPa: float = Field(gt=0)


class BrakesSpec(BaseModel):
    """``brakes:`` — grip loads to hold and the electrolaminate brakes to size (see model.brake)."""

    model_config = _STRICT

    gamma: float = Field(default=DEFAULT_GAMMA, ge=0)
    mu: float = Field(default=DEFAULT_MU, ge=0)
    safety_factor: float = Field(default=DEFAULT_SAFETY, ge=1)
    load_cases: list[LoadCaseSpec] = []
    gamma_curve: CurveSpec = CurveSpec()
    friction_coefficient: float = Field(default=_EL.friction_coefficient, gt=0)
    pressure: Union[ElectrostaticSpec, CalibratedSpec] = Field(
        default=ElectrostaticSpec(model="electrostatic"), discriminator="model")
    inner_diameter_mm: float = Field(default=_EL.inner_diameter / MM_TO_M, gt=0)
    sheet_thickness_um: float = Field(default=_EL.sheet_thickness / UM_TO_M, gt=0)
    spacer_thickness_um: float = Field(default=_EL.spacer_thickness / UM_TO_M, ge=0)
    diameter_step_mm: float = Field(default=_EL.diameter_step / MM_TO_M, gt=0)
    max_outer_diameter_mm: PerJoint = DEFAULT_MAX_OUTER_DIAMETER / MM_TO_M
    max_layers: Union[int, list[int]] = DEFAULT_MAX_LAYERS


class ProblemSpec(BaseModel):
    """The whole problem file."""

    model_config = _STRICT

    name: str = ""
    finger: FingerSpec
    tendon_N: float = Field(ge=0)
    object: ObjectSpec
    locked_deg: Optional[list[Optional[float]]] = None
    brakes: Optional[BrakesSpec] = None


# ---- error translation -------------------------------------------------------------------------
def _message(err: dict) -> str:
    kind, ctx = err["type"], err.get("ctx", {})
    if kind == "greater_than":
        return f"must be > {ctx['gt']:g}"
    if kind == "greater_than_equal":
        return f"must be >= {ctx['ge']:g}"
    if kind == "less_than_equal":
        return f"must be <= {ctx['le']:g}"
    if kind == "extra_forbidden":
        return "unknown key"
    if kind == "missing":
        return "required key is missing"
    if kind == "int_type" and isinstance(err.get("input"), float):
        return _not_whole(err["input"])
    if kind in ("float_type", "int_type", "float_parsing"):
        return f"must be a number, not {type(err.get('input')).__name__}"
    if kind == "finite_number":
        return "must be a finite number"
    if kind == "list_type":
        return f"must be a list, not {type(err.get('input')).__name__}"
    if kind == "too_short":
        exp = ctx.get("min_length")
        return f"must have at least {exp} item{'s' if exp != 1 else ''}, got {ctx.get('actual_length')}"
    if kind == "too_long":
        return f"must have at most {ctx.get('max_length')} items, got {ctx.get('actual_length')}"
    if kind == "literal_error":
        return f"must be one of {ctx.get('expected')}"
    if kind == "string_type":
        return "must be a string"
    if kind in ("model_type", "dict_type", "model_attributes_type"):
        return f"must be a mapping of keys, not {type(err.get('input')).__name__}"
    return err["msg"]


def _not_whole(v: float) -> str:
    """The message for a float where a whole number belongs (``count: 2.5``, ``.nan``, ``.inf``)."""
    if math.isnan(v):
        return "must be a whole number, not NaN"
    if math.isinf(v):
        return f"must be a whole number, not {'-' if v < 0 else ''}infinity"
    if v != int(v):
        return f"must be a whole number, got {v:g}"
    return f"must be a whole number, written without a decimal point (got {v!r})"


def _valid_keys(model: type[BaseModel], loc: tuple) -> list[str] | None:
    """Field names of the model that owns the key at ``loc`` (for 'unknown key' hints)."""
    cur: Any = model
    for part in loc[:-1]:
        if isinstance(cur, type) and issubclass(cur, BaseModel) and isinstance(part, str):
            f = cur.model_fields.get(part)
            if f is None:
                return None
            cur = f.annotation
            # unwrap Optional[...] and list[...]
            for _ in range(3):
                args = getattr(cur, "__args__", None)
                if args and not (isinstance(cur, type) and issubclass(cur, BaseModel)):
                    cands = [a for a in args if isinstance(a, type) and issubclass(a, BaseModel)]
                    cur = cands[0] if cands else args[0]
        elif isinstance(part, int):
            continue
        else:
            return None
    if isinstance(cur, type) and issubclass(cur, BaseModel):
        return list(cur.model_fields)
    return None


def _first_error(exc: ValidationError, model: type[BaseModel], prefix: tuple = ()) -> ConfigError:
    errs = exc.errors(include_url=False)
    # Union members show up as extra location parts ('float', 'list[float]'); keep
    # the most specific error whose location is a real key path.
    def clean(loc):
        return tuple(p for p in loc if isinstance(p, int) or not ("[" in p or p in ("float", "int", "str", "bool")))
    # A number-or-list field reports one error per union member; the one that
    # reaches deepest (an index into the list) is the one the user needs.
    err = max(errs, key=lambda e: len(clean(e["loc"])))
    loc = clean(err["loc"])
    msg = _message(err)
    if err["type"] == "extra_forbidden":
        keys = _valid_keys(model, err["loc"])
        if keys:
            msg += f" (valid keys: {', '.join(keys)})"
    return ConfigError(format_path(prefix + loc), msg)


# ---- the validated problem ----------------------------------------------------------------------
@dataclass(frozen=True)
class BrakeSettings:
    """The ``brakes:`` block in SI units.

    Attributes
    ----------
    gamma, mu, safety_factor : float
    load_cases : list of LoadCase
    curve : tuple (start, stop, count)
    model : ElectrolaminateModel
    max_outer_diameter : ndarray, shape (n,)
        [m]
    max_layers : ndarray of int, shape (n,)
    """

    gamma: float
    mu: float
    safety_factor: float
    load_cases: list
    curve: tuple
    model: Any
    max_outer_diameter: np.ndarray
    max_layers: np.ndarray


@dataclass(frozen=True)
class Problem:
    """A validated problem in SI units.

    Attributes
    ----------
    name : str
    design : FingerDesign
    tendon : float
        Tendon tension [N].
    object_center : ndarray, shape (2,)
        [m]
    object_radius : float
        [m]
    locked : ndarray, shape (n,)
        Locked joint angles [rad], NaN for free joints.
    spec : ProblemSpec
        The file as validated, in user units (for echoing back).
    source : str
        Where the problem came from.
    brakes : BrakeSettings or None
        The ``brakes:`` block, if present.
    """

    name: str
    design: FingerDesign
    tendon: float
    object_center: np.ndarray
    object_radius: float
    locked: np.ndarray
    spec: ProblemSpec
    source: str = ""
    brakes: Optional[BrakeSettings] = None


def _per_joint(value, n: int, path: str) -> list[float]:
    if isinstance(value, list):
        if len(value) != n:
            raise ConfigError(path, f"must have {n} items (one per joint, as links_mm), got {len(value)}")
        return value
    return [value] * n


def _check_lengths(lst, n: int, path: str):
    if len(lst) != n:
        raise ConfigError(path, f"must have {n} items (one per joint, as links_mm), got {len(lst)}")


def _finger_design(f: FingerDesignSpec, prefix: str = "finger", base=None,
                   flexion: str | None = None) -> FingerDesign:
    """SI design from a finger spec; ``base`` [mm] and ``flexion`` default to the spec's own."""
    n = len(f.links_mm)
    for i, v in enumerate(f.links_mm):
        if not v > 0:
            raise ConfigError(f"{prefix}.links_mm[{i}]", "must be > 0")
    _check_lengths(f.joint_limits_deg, n, f"{prefix}.joint_limits_deg")
    for i, pair in enumerate(f.joint_limits_deg):
        if len(pair) != 2:
            raise ConfigError(f"{prefix}.joint_limits_deg[{i}]", f"must be [lower, upper], got {len(pair)} items")
        if pair[0] > pair[1]:
            raise ConfigError(f"{prefix}.joint_limits_deg[{i}]",
                              f"lower limit {pair[0]:g} is above upper limit {pair[1]:g}")
    _check_lengths(f.pulley_radii_mm, n, f"{prefix}.pulley_radii_mm")
    for i, v in enumerate(f.pulley_radii_mm):
        if not v > 0:
            raise ConfigError(f"{prefix}.pulley_radii_mm[{i}]", "must be > 0")
    stiff = _per_joint(f.stiffness_Nm_per_rad, n, f"{prefix}.stiffness_Nm_per_rad")
    for i, v in enumerate(stiff):
        if not v > 0:
            sub = f"[{i}]" if isinstance(f.stiffness_Nm_per_rad, list) else ""
            raise ConfigError(f"{prefix}.stiffness_Nm_per_rad{sub}", "must be > 0")
    _check_lengths(f.preload_deg, n, f"{prefix}.preload_deg")
    damp = _per_joint(f.damping_Nms_per_rad, n, f"{prefix}.damping_Nms_per_rad")
    for i, v in enumerate(damp):
        if v < 0:
            sub = f"[{i}]" if isinstance(f.damping_Nms_per_rad, list) else ""
            raise ConfigError(f"{prefix}.damping_Nms_per_rad{sub}", "must be >= 0")
    brake = None
    if f.brake_limit_Nm is not None:
        _check_lengths(f.brake_limit_Nm, n, f"{prefix}.brake_limit_Nm")
        for i, v in enumerate(f.brake_limit_Nm):
            if v < 0:
                raise ConfigError(f"{prefix}.brake_limit_Nm[{i}]", "must be >= 0")
        brake = np.array(f.brake_limit_Nm)
    return FingerDesign(
        links=np.array(f.links_mm) * MM_TO_M,
        pad_radius=f.pad_radius_mm * MM_TO_M,
        joint_limits=np.array(f.joint_limits_deg) * DEG_TO_RAD,
        pulley_radii=np.array(f.pulley_radii_mm) * MM_TO_M,
        stiffness=np.array(stiff),
        preload=np.array(f.preload_deg) * DEG_TO_RAD,
        damping=np.array(damp),
        brake_limit=brake,
        base=np.array(base if base is not None else getattr(f, "base_mm", [0.0, 0.0])) * MM_TO_M,
        flexion=flexion or getattr(f, "flexion", "ccw"),
    )


def _brake_settings(b: BrakesSpec, n: int) -> BrakeSettings:
    # imported here: the config layer sits at the edge and builds library objects
    from ..analyses.brakes import LoadCase

    cases = []
    for i, lc in enumerate(b.load_cases):
        extra = {}
        for j, ef in enumerate(lc.extra_forces):
            path = f"brakes.load_cases[{i}].extra_forces[{j}].phalanx"
            if ef.phalanx > n:
                raise ConfigError(path, f"must be <= {n} (the finger has {n} phalanges)")
            if ef.phalanx in extra:
                raise ConfigError(path, f"phalanx {ef.phalanx} appears twice in this load case")
            extra[ef.phalanx] = np.array(ef.force_N, float)
        cases.append(LoadCase(gamma=lc.gamma, mu=lc.mu, extra_forces=extra))
    if not b.gamma_curve.stop > b.gamma_curve.start:
        raise ConfigError("brakes.gamma_curve.stop",
                          f"must be > start ({b.gamma_curve.start:g}), got {b.gamma_curve.stop:g}")
    od = _per_joint(b.max_outer_diameter_mm, n, "brakes.max_outer_diameter_mm")
    for i, v in enumerate(od):
        sub = f"[{i}]" if isinstance(b.max_outer_diameter_mm, list) else ""
        if not v >= b.inner_diameter_mm + b.diameter_step_mm:
            raise ConfigError(f"brakes.max_outer_diameter_mm{sub}",
                              f"must be >= inner_diameter_mm + diameter_step_mm "
                              f"({b.inner_diameter_mm + b.diameter_step_mm:g}), got {v:g}")
    layers = _per_joint(b.max_layers, n, "brakes.max_layers")
    for i, v in enumerate(layers):
        if v < 1:
            sub = f"[{i}]" if isinstance(b.max_layers, list) else ""
            raise ConfigError(f"brakes.max_layers{sub}", "must be >= 1")
    pr = b.pressure
    common = dict(friction_coefficient=b.friction_coefficient, inner_diameter=b.inner_diameter_mm * MM_TO_M,
                  sheet_thickness=b.sheet_thickness_um * UM_TO_M, spacer_thickness=b.spacer_thickness_um * UM_TO_M,
                  diameter_step=b.diameter_step_mm * MM_TO_M)
    if isinstance(pr, CalibratedSpec):
        model = ElectrolaminateModel(pressure_model="calibrated",
                                     holding_stress=pr.holding_stress_kPa * KPA_TO_PA, **common)
    else:
        model = ElectrolaminateModel(relative_permittivity=pr.relative_permittivity,
                                     voltage=pr.voltage_V,
                                     dielectric_thickness=pr.dielectric_thickness_um * UM_TO_M, **common)
    return BrakeSettings(gamma=b.gamma, mu=b.mu, safety_factor=b.safety_factor, load_cases=cases,
                         curve=(b.gamma_curve.start, b.gamma_curve.stop, b.gamma_curve.count),
                         model=model, max_outer_diameter=np.array(od, float) * MM_TO_M,
                         max_layers=np.array(layers, int))


def validate_spec(model: type[BaseModel], data: Any, source: str = ""):
    """``model`` validated from parsed YAML, or one :class:`ConfigError` naming the key path."""
    if not isinstance(data, dict):
        raise ConfigError("", f"{source or 'problem'}: must be a mapping of keys at the top level")
    try:
        return model.model_validate(data)
    except ValidationError as exc:
        raise _first_error(exc, model) from None


def parse_problem(data: Any, source: str = "") -> Problem:
    """Validate a parsed problem mapping and convert it to SI.

    Raises
    ------
    ConfigError
        With the key path of the first problem found.
    """
    spec = validate_spec(ProblemSpec, data, source)
    design = _finger_design(spec.finger)
    n = design.n
    locked = np.full(n, np.nan)
    if spec.locked_deg is not None:
        _check_lengths(spec.locked_deg, n, "locked_deg")
        for i, v in enumerate(spec.locked_deg):
            if v is None:
                continue
            lo, hi = spec.finger.joint_limits_deg[i]
            if not lo <= v <= hi:
                raise ConfigError(f"locked_deg[{i}]", f"must lie within the joint limits [{lo:g}, {hi:g}]")
            locked[i] = v * DEG_TO_RAD
    brakes = None if spec.brakes is None else _brake_settings(spec.brakes, n)
    return Problem(
        name=spec.name or (Path(source).stem if source else ""),
        design=design, tendon=float(spec.tendon_N),
        object_center=np.array(spec.object.center_mm) * MM_TO_M,
        object_radius=spec.object.radius_mm * MM_TO_M,
        locked=locked, spec=spec, source=source, brakes=brakes,
    )


def load_problem(path: str | Path) -> Problem:
    """Read, validate and convert a problem file (see :func:`parse_problem`)."""
    return parse_problem(load_yaml(path), str(path))


def problem_from_text(text: str, source: str = "<string>") -> Problem:
    """Parse a problem from YAML text (tests, notebooks)."""
    return parse_problem(parse_yaml(text, source), source)
