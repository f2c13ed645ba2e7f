"""Grasp-focus problem files (``focus:`` and, optionally, ``fingers:``).

```yaml
name: zayas1992-retracted-finger-bias
focus:
  object_radius_mm: 27.46
  contact_angles_deg: [90, -50, -130]   # ψ from +y, counter-clockwise (body frame)
  friction: 0.59
  moment_Nm: 0.9                        # M_Bz on the object, counter-clockwise positive
  grasp_force_N: 67                     # sum of the internal force magnitudes
  map: {half_width_radii: 0.3, points: 201}
  rotation_deg: {start: 50, stop: -50, count: 21}   # optional
  error_radius_mm: 1.0                  # optional: robust maximum moment
  focus_mm: [0, 0]                      # optional: the desired focus (default: the centre)
fingers:                                # optional; without it the analysis stops at the stable region
  utah_mit: {d3_mm: 38.96, d4_mm: 76.7} # the thesis's hand, object pose (bias d3, extension d4)
  # or tendon: {...}  underactuated planar fingers with brakes (see finger_opt.analyses.focus)
```
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any, ClassVar, Optional

import numpy as np
from pydantic import BaseModel, Field

from ..errors import ConfigError
from ..model.design import FingerDesign
from ..model.focus_hand import FocusHand, PlanarFocusHand, TendonFocusHand
from ..model.grasp import Grasp, focus_grid
from ..units import DEG_TO_RAD, M_TO_MM, MM_TO_M
from .finger import FingerDesignSpec, finger_design
from .validate import STRICT, validate_spec
from .yaml_io import load_yaml, parse_yaml


class MapSpec(BaseModel):
    model_config = STRICT
    half_width_radii: float = Field(default=1.0, gt=0, le=10)
    points: int = Field(default=201, ge=3, le=4001)


class RotationSpec(BaseModel):
    model_config = STRICT
    start: float
    stop: float
    count: int = Field(ge=1, le=721)


class FocusSpec(BaseModel):
    """``focus:`` — the grasp and the map."""

    model_config = STRICT
    object_radius_mm: float = Field(gt=0)
    contact_angles_deg: list[float] = Field(min_length=3, max_length=3)
    friction: float = Field(gt=0)
    moment_Nm: float
    grasp_force_N: float = Field(gt=0)
    map: MapSpec = MapSpec()
    rotation_deg: Optional[RotationSpec] = None
    error_radius_mm: Optional[float] = Field(default=None, ge=0)
    focus_mm: list[float] = Field(default=[0.0, 0.0], min_length=2, max_length=2)


class UtahMITSpec(BaseModel):
    """``fingers.utah_mit`` — the thesis's hand at an object pose."""

    model_config = STRICT
    d3_mm: float
    d4_mm: float = Field(gt=0)


class SerialFingerSpec(BaseModel):
    """``fingers.serial.fingers[i]`` — a spatial serial finger from DH parameters."""

    model_config = STRICT
    name: str = ""
    base: list[list[float]] = Field(min_length=3, max_length=3)  # 3 × 4 [R | t], t in mm
    dh: list[list[float]] = Field(min_length=1)  # [d_mm, a_mm, alpha_deg] per joint
    coupling: Optional[list[list[float]]] = None  # θ = C θ_independent
    joint_limits_deg: list[list[float]]
    torque_limits_Nm: list[float]


class SerialObjectSpec(BaseModel):
    model_config = STRICT
    center_mm: list[float] = Field(min_length=3, max_length=3)
    x_axis: list[float] = Field(min_length=3, max_length=3)
    y_axis: list[float] = Field(min_length=3, max_length=3)


class SerialHandSpec(BaseModel):
    """``fingers.serial`` — fully actuated spatial fingers and the object section's pose (palm frame)."""

    model_config = STRICT
    fingers: list[SerialFingerSpec] = Field(min_length=3, max_length=3)
    object: SerialObjectSpec


class _PlanarFingersSpec(BaseModel):
    """What planar focus hands share: one finger design at three placements around the object."""

    model_config = STRICT
    finger: FingerDesignSpec
    bases_mm: list[list[float]] = Field(min_length=3, max_length=3)
    flexion: list[str] = Field(min_length=3, max_length=3)
    base_angles_deg: list[float] = Field(default=[0.0, 0.0, 0.0], min_length=3, max_length=3)
    object_center_mm: list[float] = Field(min_length=2, max_length=2)
    pad_position: float = Field(default=0.5, ge=0, le=1)


class PlanarHandSpec(_PlanarFingersSpec):
    """``fingers.planar`` — fully actuated planar fingers (one per contact) in the object's plane."""

    torque_limits_Nm: list[float] = Field(min_length=1)


class TendonHandSpec(_PlanarFingersSpec):
    """``fingers.tendon`` — underactuated planar tendon fingers (one per contact), with brakes or not."""

    tendon_max_N: float = Field(gt=0)
    brakes: bool = True


class FingersSpec(BaseModel):
    model_config = STRICT
    utah_mit: Optional[UtahMITSpec] = None
    serial: Optional[SerialHandSpec] = None
    planar: Optional[PlanarHandSpec] = None
    tendon: Optional[TendonHandSpec] = None


class FocusProblemSpec(BaseModel):
    model_config = STRICT
    name: str = ""
    focus: FocusSpec
    fingers: Optional[FingersSpec] = None


@dataclass(frozen=True)
class FocusProblem:
    """A validated focus problem (SI): ``grasp``, grid ``xs`` [m], ``rotations`` [rad],
    ``hand`` (None: stable region only), ``error_radius`` [m] or None, ``focus`` (2,) [m]."""

    name: str
    grasp: Any
    xs: np.ndarray
    rotations: np.ndarray
    hand: Any
    error_radius: float | None
    focus: np.ndarray
    spec: FocusProblemSpec
    source: str = ""
    kind: ClassVar[str] = "focus"

    @property
    def designs(self) -> list:
        """The planar finger designs of the hand (planar and tendon hands; none for DH chains)."""
        return [f for f in (getattr(self.hand, "fingers", ()) or ()) if isinstance(f, FingerDesign)]


def _serial_hand(sp: "SerialHandSpec"):
    from ..model.serial_chain import SerialFinger

    fingers = []
    for i, f in enumerate(sp.fingers):
        path = f"fingers.serial.fingers[{i}]"
        for r, row in enumerate(f.base):
            if len(row) != 4:
                raise ConfigError(f"{path}.base[{r}]", f"must have 4 items [r1, r2, r3, t_mm], got {len(row)}")
        base = np.eye(4)
        base[:3, :3] = np.array([row[:3] for row in f.base])
        base[:3, 3] = np.array([row[3] for row in f.base]) * MM_TO_M
        if not np.allclose(base[:3, :3] @ base[:3, :3].T, np.eye(3), atol=1e-6) or np.linalg.det(base[:3, :3]) < 0:
            raise ConfigError(f"{path}.base", "the 3 × 3 part must be a rotation")
        m = len(f.dh)
        if f.coupling is not None:
            for r, row in enumerate(f.coupling):
                if len(row) != len(f.coupling[0]):
                    raise ConfigError(f"{path}.coupling[{r}]", f"must have {len(f.coupling[0])} items like row 0")
        for r, row in enumerate(f.dh):
            if len(row) != 3:
                raise ConfigError(f"{path}.dh[{r}]", f"must be [d_mm, a_mm, alpha_deg], got {len(row)} items")
        dh = np.array([[row[0] * MM_TO_M, row[1] * MM_TO_M, row[2] * DEG_TO_RAD] for row in f.dh])
        C = np.eye(m) if f.coupling is None else np.array(f.coupling, float)
        if C.ndim != 2 or C.shape[0] != m:
            raise ConfigError(f"{path}.coupling", f"must have {m} rows (one per joint)")
        if not 1 <= C.shape[1] <= m or np.linalg.matrix_rank(C) < C.shape[1]:
            raise ConfigError(f"{path}.coupling", f"must have 1 to {m} independent columns (full column rank)")
        if len(f.joint_limits_deg) != m:
            raise ConfigError(f"{path}.joint_limits_deg", f"must have {m} items (one per joint)")
        for r, pair in enumerate(f.joint_limits_deg):
            if len(pair) != 2 or pair[0] > pair[1]:
                raise ConfigError(f"{path}.joint_limits_deg[{r}]", "must be [lower, upper] with lower <= upper")
        if len(f.torque_limits_Nm) != m or min(f.torque_limits_Nm) <= 0:
            raise ConfigError(f"{path}.torque_limits_Nm", f"must have {m} values > 0")
        fingers.append(
            SerialFinger(
                f.name or f"finger{i}",
                base,
                dh,
                C,
                np.array(f.joint_limits_deg) * DEG_TO_RAD,
                np.array(f.torque_limits_Nm, float),
            )
        )
    o = sp.object
    xa, ya = np.array(o.x_axis, float), np.array(o.y_axis, float)
    for key, v in (("x_axis", xa), ("y_axis", ya)):
        if abs(np.linalg.norm(v) - 1.0) > 1e-6:
            raise ConfigError(f"fingers.serial.object.{key}", f"must be a unit vector, |v| = {np.linalg.norm(v):g}")
    if abs(xa @ ya) > 1e-6:
        raise ConfigError("fingers.serial.object.y_axis", "must be perpendicular to x_axis")
    return FocusHand(
        tuple(fingers), np.array(o.center_mm) * MM_TO_M, np.array(o.x_axis, float), np.array(o.y_axis, float)
    )


def parse_focus_problem(data: Any, source: str = "") -> FocusProblem:
    """Validate a parsed focus problem and convert it to SI (one-line key-path errors)."""
    from ..model import utah_mit

    spec = validate_spec(FocusProblemSpec, data, source)
    f = spec.focus
    psi = np.radians(f.contact_angles_deg)
    if len(set(np.round(np.mod(f.contact_angles_deg, 360), 9))) < 3:
        raise ConfigError("focus.contact_angles_deg", "the three contacts must be at different angles")
    grasp = Grasp(f.object_radius_mm * MM_TO_M, psi, f.friction, f.moment_Nm, f.grasp_force_N)
    xs = focus_grid(grasp.radius, f.map.half_width_radii, f.map.points)
    rot = (
        np.zeros(1)
        if f.rotation_deg is None
        else np.radians(np.linspace(f.rotation_deg.start, f.rotation_deg.stop, f.rotation_deg.count))
    )
    hand = None
    if spec.fingers is not None:
        fs = spec.fingers
        given = [k for k in ("utah_mit", "serial", "planar", "tendon") if getattr(fs, k) is not None]
        if len(given) != 1:
            raise ConfigError("fingers", "give exactly one of utah_mit, serial, planar, tendon")
        if fs.serial is not None:
            hand = _serial_hand(fs.serial)
        elif fs.utah_mit is not None:
            c, xb, yb = utah_mit.cylinder_frame(fs.utah_mit.d3_mm * MM_TO_M, fs.utah_mit.d4_mm * MM_TO_M)
            hand = FocusHand(utah_mit.fingers(), c, xb, yb)
        else:
            key = given[0]
            t = getattr(fs, key)
            designs = []
            for i, (b, fl) in enumerate(zip(t.bases_mm, t.flexion)):
                if len(b) != 2:
                    raise ConfigError(f"fingers.{key}.bases_mm[{i}]", f"must be [x, y], got {len(b)} items")
                if fl not in ("ccw", "cw"):
                    raise ConfigError(f"fingers.{key}.flexion[{i}]", "must be one of ('ccw', 'cw')")
                designs.append(finger_design(t.finger, f"fingers.{key}.finger", base=b, flexion=fl))
            if designs[0].n != 3:
                raise ConfigError(f"fingers.{key}.finger.links_mm", "planar focus fingers need 3 phalanges")
            frames = tuple(np.radians(t.base_angles_deg))
            centre = np.array(t.object_center_mm) * MM_TO_M
            if key == "planar":
                lim = t.torque_limits_Nm
                if len(lim) not in (1, 3) or min(lim) <= 0:
                    raise ConfigError("fingers.planar.torque_limits_Nm", "must be one or three values > 0")
                lim = np.broadcast_to(np.array(lim, float), (3,))
                hand = PlanarFocusHand(
                    tuple(designs), centre, t.pad_position, frames, torque_limits=np.tile(lim, (3, 1))
                )
            else:
                if t.brakes and designs[0].brake_limit is None:
                    raise ConfigError(
                        "fingers.tendon.finger.brake_limit_Nm",
                        "required key is missing (brakes: true needs the brakes' limits)",
                    )
                hand = TendonFocusHand(
                    tuple(designs), centre, t.pad_position, frames, tendon_max=t.tendon_max_N, brakes=t.brakes
                )
    err = None if f.error_radius_mm is None else f.error_radius_mm * MM_TO_M
    w = xs[-1]
    focus = np.array(f.focus_mm) * MM_TO_M
    if np.any(np.abs(focus) > w + 1e-12):
        raise ConfigError("focus.focus_mm", f"must lie inside the map (half-width {w * M_TO_MM:g} mm)")
    if err is not None:
        if np.any(np.abs(focus) + err > w + 1e-12):
            raise ConfigError(
                "focus.error_radius_mm", f"the error disk must lie inside the map (half-width {w * M_TO_MM:g} mm)"
            )
        if f.moment_Nm == 0:
            raise ConfigError(
                "focus.moment_Nm",
                "must be non-zero with error_radius_mm: the maximum moment scales the given moment at fixed c_map",
            )
    return FocusProblem(
        spec.name or (Path(source).stem if source else ""), grasp, xs, rot, hand, err, focus, spec, source
    )


def load_focus_problem(path: str | Path) -> FocusProblem:
    return parse_focus_problem(load_yaml(path), str(path))


def focus_problem_from_text(text: str, source: str = "<string>") -> FocusProblem:
    return parse_focus_problem(parse_yaml(text, source), source)


__all__ = ["FocusProblem", "parse_focus_problem", "load_focus_problem", "focus_problem_from_text"]
