"""The object of a finger or hand problem (``object:``): a circle, a box or a rounded polygon.

``shape`` selects the outline (default ``circle``, so every file written before shapes existed reads as
before).  Each shape has its own keys; a key of another shape is refused with the keys this shape takes.
The outline is converted once, here, to an SI :class:`~finger_opt.model.shape.Shape` placed at
``center_mm`` and turned by ``angle_deg`` (counter-clockwise about the centre).  The geometry's own
checks (convex, counter-clockwise, corner radius inside the box) live in :mod:`finger_opt.model.shape`
and report the key path given here.
"""

from __future__ import annotations

import math
from typing import Literal, Optional

import numpy as np
from pydantic import BaseModel, Field

from ..errors import ConfigError
from ..model.shape import Shape, box, circle, rotation, rounded_polygon
from ..units import DEG_TO_RAD, MM_TO_M
from .validate import STRICT

# The keys each shape takes (besides ``shape``), and the one it cannot do without.
SHAPE_KEYS = {
    "circle": ("radius_mm", "center_mm"),
    "box": ("size_mm", "corner_radius_mm", "center_mm", "angle_deg"),
    "rounded_polygon": ("vertices_mm", "corner_radius_mm", "center_mm", "angle_deg"),
}
REQUIRED_KEY = {"circle": "radius_mm", "box": "size_mm", "rounded_polygon": "vertices_mm"}


class ObjectSpec(BaseModel):
    """``object:`` — the object's outline (its planar section) and where it is."""

    model_config = STRICT

    shape: Literal["circle", "box", "rounded_polygon"] = "circle"
    radius_mm: Optional[float] = Field(default=None, gt=0)
    size_mm: Optional[list[float]] = Field(default=None, min_length=2, max_length=2)
    corner_radius_mm: Optional[float] = Field(default=None, ge=0)
    vertices_mm: Optional[list[list[float]]] = Field(default=None, min_length=1)
    center_mm: list[float] = Field(min_length=2, max_length=2)
    angle_deg: Optional[float] = None

    @classmethod
    def valid_keys(cls, block: dict) -> list[str]:
        """The keys of the block's shape (for the unknown-key hint); every key where the shape is unknown."""
        shape = block.get("shape", "circle")
        return ["shape", *SHAPE_KEYS[shape]] if shape in SHAPE_KEYS else list(cls.model_fields)


class HandObjectSpec(ObjectSpec):
    """``object:`` of a hand problem: the centre is optional (default: resting on the palm at x = 0)."""

    center_mm: Optional[list[float]] = Field(default=None, min_length=2, max_length=2)


def _check_keys(spec: ObjectSpec, path: str) -> None:
    """Keys of another shape are refused, the shape's own required key demanded."""
    allowed = SHAPE_KEYS[spec.shape]
    for key in type(spec).model_fields:
        if key != "shape" and key not in allowed and key in spec.model_fields_set:
            raise ConfigError(
                f"{path}.{key}", f"is not a key of a {spec.shape} (its keys: shape, {', '.join(allowed)})"
            )
    need = REQUIRED_KEY[spec.shape]
    if getattr(spec, need) is None:
        raise ConfigError(f"{path}.{need}", f"required key is missing (a {spec.shape} needs it)")


def palm_clearance(shape: Shape) -> float:
    """Height of the centre above the palm at which the shape touches it [m]: ``r − min_i (R(θ) ξ_i)_y``."""
    return float(shape.radius - np.min((shape.vertices @ rotation(shape.angle).T)[:, 1]))


def object_shape(spec: ObjectSpec, path: str = "object", *, on_palm: bool = False) -> Shape:
    """The SI shape of an ``object:`` block, placed and turned.

    Parameters
    ----------
    spec : ObjectSpec
        As validated (user units).
    path : str
        Key path of the block, for the messages.
    on_palm : bool
        A hand problem: a missing centre rests the object on the palm at ``x = 0``, and a centre that
        would sink it into the palm (``y ≤ 0``) is refused.
    """
    _check_keys(spec, path)
    angle = 0.0 if spec.angle_deg is None else spec.angle_deg * DEG_TO_RAD
    if spec.shape == "circle":
        shape = circle(spec.radius_mm * MM_TO_M, path=path)
    elif spec.shape == "box":
        corner = 0.0 if spec.corner_radius_mm is None else spec.corner_radius_mm * MM_TO_M
        shape = box(np.array(spec.size_mm, float) * MM_TO_M, corner, angle=angle, path=path)
    else:
        for i, v in enumerate(spec.vertices_mm):
            if len(v) != 2:
                raise ConfigError(f"{path}.vertices_mm[{i}]", f"must be [x, y], got {len(v)} items")
        corner = 0.0 if spec.corner_radius_mm is None else spec.corner_radius_mm * MM_TO_M
        shape = rounded_polygon(np.array(spec.vertices_mm, float) * MM_TO_M, corner, angle=angle, path=path)
    lift = palm_clearance(shape)
    if spec.center_mm is None:
        return shape.placed([0.0, lift], shape.angle)
    center = np.array(spec.center_mm, float) * MM_TO_M
    if on_palm and center[1] < lift - 1e-12:
        where = (
            f"radius_mm ({spec.radius_mm:g})"
            if spec.shape == "circle"
            else f"{lift / MM_TO_M:.6g} (this {spec.shape} rests on it at angle_deg {math.degrees(shape.angle):g})"
        )
        raise ConfigError(f"{path}.center_mm[1]", f"must be >= {where}: the object would overlap the palm")
    return shape.placed(center, shape.angle)
