"""A finger's design in a problem file (``finger:``, ``hand.finger``, focus ``fingers.*.finger``).

User units in the key names; :func:`finger_design` checks what pydantic cannot (list lengths, limit
order, positive lengths) with key paths and converts to the SI :class:`~finger_opt.model.design.FingerDesign`.
"""

from __future__ import annotations

from typing import Literal, Optional, Union

import numpy as np
from pydantic import BaseModel, Field

from ..errors import ConfigError
from ..model.design import FingerDesign
from ..model.shape import phalanx_profile
from ..units import DEG_TO_RAD, MM_TO_M
from .validate import STRICT

PerJoint = Union[float, list[float]]


class ProfileSpec(BaseModel):
    """``profiles[i]`` — a phalanx's outline: a convex polygon in the phalanx frame grown by ``radius_mm``.

    ``u`` (the first coordinate) runs along the link from the inboard joint, ``v`` across it towards
    the palmar side, both in mm; the vertices are listed counter-clockwise in that ``(u, v)`` frame.
    """

    model_config = STRICT

    vertices_mm: list[list[float]] = Field(min_length=1)
    radius_mm: float


class FingerDesignSpec(BaseModel):
    """A finger's design without its placement (``hand.finger``)."""

    model_config = STRICT

    links_mm: list[float] = Field(min_length=1)
    pad_radius_mm: float = Field(gt=0)
    joint_limits_deg: list[list[float]]
    pulley_radii_mm: list[float]
    stiffness_Nm_per_rad: PerJoint
    preload_deg: list[float]
    damping_Nms_per_rad: PerJoint = 0.0
    brake_limit_Nm: Optional[list[float]] = None
    profiles: Optional[list[Optional[ProfileSpec]]] = None


class FingerSpec(FingerDesignSpec):
    """``finger:`` — one finger's design and placement (user units)."""

    base_mm: list[float] = Field(default=[0.0, 0.0], min_length=2, max_length=2)
    flexion: Literal["ccw", "cw"] = "ccw"


def per_joint(value, n: int, path: str) -> list[float]:
    """A per-joint value: a list of ``n`` (checked), or one value for every joint."""
    if isinstance(value, list):
        if len(value) != n:
            raise ConfigError(path, f"must have {n} items (one per joint, as links_mm), got {len(value)}")
        return value
    return [value] * n


def check_lengths(lst, n: int, path: str) -> None:
    """``lst`` must have one item per joint."""
    if len(lst) != n:
        raise ConfigError(path, f"must have {n} items (one per joint, as links_mm), got {len(lst)}")


def finger_design(f: FingerDesignSpec, prefix: str = "finger", base=None, flexion: str | None = None) -> FingerDesign:
    """SI design from a finger spec; ``base`` [mm] and ``flexion`` default to the spec's own."""
    n = len(f.links_mm)
    for i, v in enumerate(f.links_mm):
        if not v > 0:
            raise ConfigError(f"{prefix}.links_mm[{i}]", "must be > 0")
    check_lengths(f.joint_limits_deg, n, f"{prefix}.joint_limits_deg")
    for i, pair in enumerate(f.joint_limits_deg):
        if len(pair) != 2:
            raise ConfigError(f"{prefix}.joint_limits_deg[{i}]", f"must be [lower, upper], got {len(pair)} items")
        if pair[0] > pair[1]:
            raise ConfigError(
                f"{prefix}.joint_limits_deg[{i}]", f"lower limit {pair[0]:g} is above upper limit {pair[1]:g}"
            )
    check_lengths(f.pulley_radii_mm, n, f"{prefix}.pulley_radii_mm")
    for i, v in enumerate(f.pulley_radii_mm):
        if not v > 0:
            raise ConfigError(f"{prefix}.pulley_radii_mm[{i}]", "must be > 0")
    stiff = per_joint(f.stiffness_Nm_per_rad, n, f"{prefix}.stiffness_Nm_per_rad")
    for i, v in enumerate(stiff):
        if not v > 0:
            sub = f"[{i}]" if isinstance(f.stiffness_Nm_per_rad, list) else ""
            raise ConfigError(f"{prefix}.stiffness_Nm_per_rad{sub}", "must be > 0")
    check_lengths(f.preload_deg, n, f"{prefix}.preload_deg")
    damp = per_joint(f.damping_Nms_per_rad, n, f"{prefix}.damping_Nms_per_rad")
    for i, v in enumerate(damp):
        if v < 0:
            sub = f"[{i}]" if isinstance(f.damping_Nms_per_rad, list) else ""
            raise ConfigError(f"{prefix}.damping_Nms_per_rad{sub}", "must be >= 0")
    brake = None
    if f.brake_limit_Nm is not None:
        check_lengths(f.brake_limit_Nm, n, f"{prefix}.brake_limit_Nm")
        for i, v in enumerate(f.brake_limit_Nm):
            if v < 0:
                raise ConfigError(f"{prefix}.brake_limit_Nm[{i}]", "must be >= 0")
        brake = np.array(f.brake_limit_Nm)
    return FingerDesign(
        profiles=phalanx_profiles(f.profiles, n, f"{prefix}.profiles"),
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


def phalanx_profiles(profiles, n: int, path: str) -> tuple | None:
    """``profiles:`` (one entry per phalanx, null: the capsule) as SI shapes in the phalanx frames."""
    if profiles is None:
        return None
    check_lengths(profiles, n, path)
    out = []
    for i, p in enumerate(profiles):
        if p is None:
            out.append(None)
            continue
        for j, v in enumerate(p.vertices_mm):
            if len(v) != 2:
                raise ConfigError(f"{path}[{i}].vertices_mm[{j}]", f"must be [u, v], got {len(v)} items")
        out.append(
            phalanx_profile(np.array(p.vertices_mm, float) * MM_TO_M, p.radius_mm * MM_TO_M, path=f"{path}[{i}]")
        )
    return None if all(p is None for p in out) else tuple(out)


def locked_angles(values, design: FingerDesign, path: str) -> np.ndarray:
    """``locked_deg`` (one value per joint, None free) → radians, NaN free, each within the limits."""
    n = design.n
    out = np.full(n, np.nan)
    if values is None:
        return out
    check_lengths(values, n, path)
    for i, v in enumerate(values):
        if v is None:
            continue
        lo, hi = np.degrees(design.joint_limits[i])
        if not lo - 1e-9 <= v <= hi + 1e-9:
            raise ConfigError(f"{path}[{i}]", f"must lie within the joint limits [{lo:g}, {hi:g}]")
        out[i] = v * DEG_TO_RAD
    return out
