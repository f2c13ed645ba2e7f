"""The ``brakes:`` block of a problem file: grip loads to hold, and the electrolaminate brakes to size.

Its defaults are the model's own: the paper's §4.4 load case (:mod:`finger_opt.model.load`) and the
brake model's materials and packaging limits (:mod:`finger_opt.model.brake`), in user units.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Literal, Union

import numpy as np
from pydantic import BaseModel, Field

from ..errors import ConfigError
from ..model.brake import DEFAULT_MAX_LAYERS, DEFAULT_MAX_OUTER_DIAMETER, ElectrolaminateModel
from ..model.load import DEFAULT_CURVE, DEFAULT_GAMMA, DEFAULT_MU, DEFAULT_SAFETY, LoadCase
from ..units import KPA_TO_PA, MM_TO_M, UM_TO_M
from .finger import PerJoint, per_joint
from .validate import STRICT

# In user units: the model's SI defaults divided by the factor the loader multiplies with, so that
# they convert back to the model's exactly.
_EL = ElectrolaminateModel()


class ExtraForceSpec(BaseModel):
    """An explicit extra force on the object at one contact (palm frame)."""

    model_config = STRICT

    phalanx: int = Field(ge=1)
    force_N: list[float] = Field(min_length=2, max_length=2)


class LoadCaseSpec(BaseModel):
    """``brakes.load_cases[i]`` — one grip load the locked finger must hold."""

    model_config = STRICT

    gamma: float = Field(default=1.0, ge=0)
    mu: float = Field(default=0.0, ge=0)
    extra_forces: list[ExtraForceSpec] = []


class CurveSpec(BaseModel):
    """``brakes.gamma_curve`` — the γ range of the required-torque curve."""

    model_config = STRICT

    start: float = Field(default=DEFAULT_CURVE[0], ge=0)
    stop: float = Field(default=DEFAULT_CURVE[1], ge=0)
    count: int = Field(default=DEFAULT_CURVE[2], ge=2, le=10001)


class ElectrostaticSpec(BaseModel):
    """Electrostatic clamping pressure ½ ε₀ ε_r (V/t)²."""

    model_config = STRICT

    model: Literal["electrostatic"]
    relative_permittivity: float = Field(default=_EL.relative_permittivity, gt=0)
    voltage_V: float = Field(default=_EL.voltage, gt=0)
    dielectric_thickness_um: float = Field(default=_EL.dielectric_thickness / UM_TO_M, gt=0)


class CalibratedSpec(BaseModel):
    """A measured holding stress μ·p per interface."""

    model_config = STRICT

    model: Literal["calibrated"]
    holding_stress_kPa: float = Field(gt=0)


class BrakesSpec(BaseModel):
    """``brakes:`` — grip loads to hold and the electrolaminate brakes to size (see model.brake)."""

    model_config = STRICT

    gamma: float = Field(default=DEFAULT_GAMMA, ge=0)
    mu: float = Field(default=DEFAULT_MU, ge=0)
    safety_factor: float = Field(default=DEFAULT_SAFETY, ge=1)
    load_cases: list[LoadCaseSpec] = []
    gamma_curve: CurveSpec = CurveSpec()
    friction_coefficient: float = Field(default=_EL.friction_coefficient, gt=0)
    pressure: Union[ElectrostaticSpec, CalibratedSpec] = Field(
        default=ElectrostaticSpec(model="electrostatic"), discriminator="model"
    )
    inner_diameter_mm: float = Field(default=_EL.inner_diameter / MM_TO_M, gt=0)
    sheet_thickness_um: float = Field(default=_EL.sheet_thickness / UM_TO_M, gt=0)
    spacer_thickness_um: float = Field(default=_EL.spacer_thickness / UM_TO_M, ge=0)
    diameter_step_mm: float = Field(default=_EL.diameter_step / MM_TO_M, gt=0)
    max_outer_diameter_mm: PerJoint = DEFAULT_MAX_OUTER_DIAMETER / MM_TO_M
    max_layers: Union[int, list[int]] = DEFAULT_MAX_LAYERS


@dataclass(frozen=True)
class BrakeSettings:
    """The ``brakes:`` block in SI units.

    Attributes
    ----------
    gamma, mu, safety_factor : float
    load_cases : list of LoadCase
        Further grip loads beside (gamma, mu).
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


def brake_settings(b: BrakesSpec, n: int) -> BrakeSettings:
    """The ``brakes:`` block of an ``n``-joint finger in SI (load cases, brake model, packaging limits)."""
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
        raise ConfigError(
            "brakes.gamma_curve.stop", f"must be > start ({b.gamma_curve.start:g}), got {b.gamma_curve.stop:g}"
        )
    od = per_joint(b.max_outer_diameter_mm, n, "brakes.max_outer_diameter_mm")
    for i, v in enumerate(od):
        sub = f"[{i}]" if isinstance(b.max_outer_diameter_mm, list) else ""
        if not v >= b.inner_diameter_mm + b.diameter_step_mm:
            raise ConfigError(
                f"brakes.max_outer_diameter_mm{sub}",
                f"must be >= inner_diameter_mm + diameter_step_mm "
                f"({b.inner_diameter_mm + b.diameter_step_mm:g}), got {v:g}",
            )
    layers = per_joint(b.max_layers, n, "brakes.max_layers")
    for i, v in enumerate(layers):
        if v < 1:
            sub = f"[{i}]" if isinstance(b.max_layers, list) else ""
            raise ConfigError(f"brakes.max_layers{sub}", "must be >= 1")
    pr = b.pressure
    common = dict(
        friction_coefficient=b.friction_coefficient,
        inner_diameter=b.inner_diameter_mm * MM_TO_M,
        sheet_thickness=b.sheet_thickness_um * UM_TO_M,
        spacer_thickness=b.spacer_thickness_um * UM_TO_M,
        diameter_step=b.diameter_step_mm * MM_TO_M,
    )
    if isinstance(pr, CalibratedSpec):
        model = ElectrolaminateModel(
            pressure_model="calibrated", holding_stress=pr.holding_stress_kPa * KPA_TO_PA, **common
        )
    else:
        model = ElectrolaminateModel(
            relative_permittivity=pr.relative_permittivity,
            voltage=pr.voltage_V,
            dielectric_thickness=pr.dielectric_thickness_um * UM_TO_M,
            **common,
        )
    return BrakeSettings(
        gamma=b.gamma,
        mu=b.mu,
        safety_factor=b.safety_factor,
        load_cases=cases,
        curve=(b.gamma_curve.start, b.gamma_curve.stop, b.gamma_curve.count),
        model=model,
        max_outer_diameter=np.array(od, float) * MM_TO_M,
        max_layers=np.array(layers, int),
    )
