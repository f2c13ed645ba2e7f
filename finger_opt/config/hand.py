"""Hand problem files (``hand:`` instead of ``finger:``): fields, acquisition, pull-in, pullout.

Same conventions as :mod:`finger_opt.config.problem`: user units in the key
names, strict validation with one-line key-path errors, SI once, here.

```yaml
hand:
  finger: {links_mm: [57, 40, 28], pad_radius_mm: 10, ...}   # design without base/flexion
  base_spacing_mm: 33          # opposed pair: ccw at (+33, 0), cw at (-33, 0)
  # or fingers: [{base_mm: [33, 0], flexion: ccw}, {base_mm: [-33, 0], flexion: cw}]
  locked_deg: [null, 30, null] # optional, every finger (or per finger in fingers[i])
tendon_N: 25
object: {radius_mm: 45, center_mm: [0, 45]}   # centre optional: pull-in position, pullout start
field: {x_mm: [-60, 60, 41], y_mm: [0, 150, 41]}
acquisition: {goal_half_width_mm: 5, goal_gap_mm: 1, external_force_N: [0, 0], refine: 0}
pullout: {angles_deg: [0, 15, 30, 45, 60], lock_joints: [2], increment_N: 0.1}
friction: {mu: 0.5, palm_mu: 0.5, object_rotation: free}   # optional; mu may be per phalanx [.., .., ..]
```
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any, ClassVar, Literal, Optional, Union

import numpy as np
from pydantic import BaseModel, Field, model_validator

from ..errors import ConfigError
from ..model.friction import FrictionModel
from ..model.hand import Hand
from ..model.scene import Scene
from ..model.shape import HoldsObject, Shape
from ..units import MM_TO_M
from .brakes import BrakeSettings, BrakesSpec, brake_settings
from .finger import FingerDesignSpec, finger_design, locked_angles
from .objects import HandObjectSpec, object_shape
from .tolerances import TolerancesSpec, tolerance_validator
from .validate import STRICT, validate_spec
from .yaml_io import load_yaml, parse_yaml


class HandFingerSpec(BaseModel):
    """``hand.fingers[i]`` — one finger's placement (and, optionally, its own design)."""

    model_config = STRICT

    base_mm: list[float] = Field(min_length=2, max_length=2)
    flexion: Literal["ccw", "cw"] = "ccw"
    finger: Optional[FingerDesignSpec] = None
    locked_deg: Optional[list[Optional[float]]] = None


class HandSpec(BaseModel):
    """``hand:`` — the fingers around the object."""

    model_config = STRICT

    finger: Optional[FingerDesignSpec] = None
    base_spacing_mm: Optional[float] = Field(default=None, gt=0)
    fingers: Optional[list[HandFingerSpec]] = Field(default=None, min_length=1)
    locked_deg: Optional[list[Optional[float]]] = None
    coupled: Union[bool, Literal["auto"]] = "auto"


class FieldSpec(BaseModel):
    """``field:`` — the grid of object positions, ``[start, stop, count]`` per axis."""

    model_config = STRICT

    x_mm: list[float] = Field(default=[-60.0, 60.0, 41], min_length=3, max_length=3)
    y_mm: list[float] = Field(default=[0.0, 150.0, 41], min_length=3, max_length=3)


class AcquisitionSpec(BaseModel):
    """``acquisition:`` — trajectories and the goal region."""

    model_config = STRICT

    goal_half_width_mm: float = Field(default=5.0, gt=0)
    goal_gap_mm: float = Field(default=1.0, gt=0)
    external_force_N: list[float] = Field(default=[0.0, 0.0], min_length=2, max_length=2)
    goal: Literal["palm", "grasp"] = "palm"
    refine: int = Field(default=0, ge=0, le=4)
    exact: bool = False
    step_mm: Optional[float] = Field(default=None, gt=0)
    max_steps: int = Field(default=4000, ge=10)


class PulloutSpec(BaseModel):
    """``pullout:`` — pull directions and locked joints."""

    model_config = STRICT

    angles_deg: list[float] = Field(default=[0.0, 15.0, 30.0, 45.0, 60.0], min_length=1)
    lock_joints: list[int] = []
    max_force_N: float = Field(default=200.0, gt=0)
    tolerance_N: float = Field(default=0.01, gt=0)
    increment_N: float = Field(default=0.1, gt=0)


class FrictionSpec(BaseModel):
    """``friction:`` — Coulomb friction for the frictional pullout (finger_opt.analyses.friction)."""

    model_config = STRICT

    mu: Union[float, list[float]]
    palm_mu: Optional[float] = None
    object_rotation: Literal["free", "fixed"] = "free"


class HandProblemSpec(BaseModel):
    """A hand problem file."""

    model_config = STRICT

    name: str = ""
    hand: HandSpec
    tendon_N: float = Field(ge=0)
    object: HandObjectSpec
    field: FieldSpec = FieldSpec()
    acquisition: AcquisitionSpec = AcquisitionSpec()
    pullout: PulloutSpec = PulloutSpec()
    brakes: Optional[BrakesSpec] = None
    friction: Optional[FrictionSpec] = None
    tolerances: Optional[TolerancesSpec] = None

    _tolerances = model_validator(mode="after")(tolerance_validator)


@dataclass(frozen=True)
class HandProblem(HoldsObject):
    """A validated hand problem in SI units.

    Attributes
    ----------
    name : str
    hand : Hand
    tendon : float
        [N], the same for every finger.
    object : Shape
        The object, placed at the pull-in position and pullout start (``object.center_mm``; default: on
        the centre line resting on the palm) and turned by ``object.angle_deg``.
    xs, ys : ndarray
        Field grid [m].
    goal : {'palm', 'grasp'}
        Acquired: at rest against the palm near the centre line, or in any stable grasp.
    goal_half_width, goal_gap : float
        Palm goal region: |x| ≤ half width, gap to the palm ≤ goal_gap [m].
    external_force : ndarray, shape (2,)
        Constant external force on the object during acquisition [N].
    refine : int
        Boundary refinement levels of the acquisition region.
    exact : bool
        Trajectories from exact equilibria instead of the interpolated field.
    step : float or None
        Trajectory step length [m] (default: a quarter of the grid spacing).
    max_steps : int
    angles : ndarray
        Pullout directions [rad], 0 = straight out of the palm (+y), positive towards +x.
    lock_joints : list of int
        Joints (1-based) each finger locks at the settled grasp before pulling.
    max_force, force_tol : float
        Pullout search limit and tolerance [N].
    friction : FrictionModel or None
        The ``friction:`` block (coefficients per finger and phalanx, palm, object rotation).
    increment : float
        Load increment of the frictional pullout [N].
    coupled : bool or None
        ``hand.coupled``: solve the fingers as one system with finger–finger contact (True), each finger
        alone against the object (False, superposition), or None (``auto``): coupled where fingers reach
        each other.
    spec : HandProblemSpec
    source : str
    brakes : BrakeSettings or None
        The ``brakes:`` block (grip loads and brake model, for every finger at the pull-in position).
    """

    name: str
    hand: Hand
    tendon: float
    object: Shape
    xs: np.ndarray
    ys: np.ndarray
    goal: str
    goal_half_width: float
    goal_gap: float
    external_force: np.ndarray
    refine: int
    exact: bool
    step: float | None
    max_steps: int
    angles: np.ndarray
    lock_joints: list
    max_force: float
    force_tol: float
    spec: HandProblemSpec
    source: str = ""
    brakes: Optional[BrakeSettings] = None
    friction: Any = None
    increment: float = 0.1
    coupled: bool | None = None
    kind: ClassVar[str] = "hand"

    @property
    def designs(self) -> list:
        """The finger designs of the problem, one per finger."""
        return list(self.hand.fingers)

    @property
    def locks(self) -> list:
        """Per finger its locked angles [rad] (NaN: free), as :attr:`designs`."""
        return list(self.hand.locked)

    def scene(self) -> Scene:
        """The hand and its object at ``object.center_mm``, with the ``friction:`` block."""
        return Scene(self.hand, self.object, self.tendon, self.friction, self.name)


def _friction(spec: FrictionSpec | None, fingers) -> Any:
    """The ``friction:`` block as a FrictionModel (or None)."""
    if spec is None:
        return None

    def coefficient(v, path):
        if not np.isfinite(v) or v < 0:
            raise ConfigError(path, f"must be a finite number >= 0, got {v:g}")
        return float(v)

    if isinstance(spec.mu, list):
        for f, d in enumerate(fingers):
            if len(spec.mu) != d.n:
                raise ConfigError(
                    "friction.mu",
                    f"must have one coefficient per phalanx ({d.n} for finger {f + 1}), got {len(spec.mu)}",
                )
        mu = [coefficient(v, f"friction.mu[{i}]") for i, v in enumerate(spec.mu)]
        per = tuple(np.array(mu) for _ in fingers)
        top = max(mu)
    else:
        top = coefficient(spec.mu, "friction.mu")
        per = tuple(np.full(d.n, top) for d in fingers)
    palm = top if spec.palm_mu is None else coefficient(spec.palm_mu, "friction.palm_mu")
    return FrictionModel(per, palm, spec.object_rotation)


def _grid(values, path: str) -> np.ndarray:
    start, stop, count = values
    if count != int(count) or not 2 <= count <= 2001:
        raise ConfigError(f"{path}[2]", f"must be a whole number of points from 2 to 2001, got {count:g}")
    if not stop > start:
        raise ConfigError(f"{path}[1]", f"must be > start ({start:g}), got {stop:g}")
    return np.linspace(start, stop, int(count)) * MM_TO_M


def parse_hand_problem(data: Any, source: str = "") -> HandProblem:
    """Validate a parsed hand problem mapping and convert it to SI.

    Raises
    ------
    ConfigError
        With the key path of the first problem found.
    """
    if isinstance(data, dict) and "finger" in data and "hand" not in data:
        raise ConfigError(
            "hand",
            "required key is missing (this command takes a hand problem file; "
            "a single finger is `hand: {finger: ..., fingers: [{base_mm: ..., flexion: ...}]}`)",
        )
    spec = validate_spec(HandProblemSpec, data, source)
    h = spec.hand
    if h.fingers is None and h.base_spacing_mm is None:
        raise ConfigError("hand", "give base_spacing_mm (an opposed pair) or fingers (a list of placements)")
    if h.fingers is not None and h.base_spacing_mm is not None:
        raise ConfigError("hand.base_spacing_mm", "give base_spacing_mm or fingers, not both")
    placements = (
        h.fingers
        if h.fingers is not None
        else [
            HandFingerSpec(base_mm=[h.base_spacing_mm, 0.0], flexion="ccw"),
            HandFingerSpec(base_mm=[-h.base_spacing_mm, 0.0], flexion="cw"),
        ]
    )
    fingers, locked = [], []
    for i, pl in enumerate(placements):
        if pl.finger is None and h.finger is None:
            raise ConfigError(f"hand.fingers[{i}].finger", "required key is missing (no hand.finger to default to)")
        fspec = pl.finger if pl.finger is not None else h.finger
        prefix = f"hand.fingers[{i}].finger" if pl.finger is not None else "hand.finger"
        d = finger_design(fspec, prefix, base=pl.base_mm, flexion=pl.flexion)
        fingers.append(d)
        if pl.locked_deg is not None:
            locked.append(locked_angles(pl.locked_deg, d, f"hand.fingers[{i}].locked_deg"))
        else:
            locked.append(locked_angles(h.locked_deg, d, "hand.locked_deg"))
    shape = object_shape(spec.object, on_palm=True)
    xs = _grid(spec.field.x_mm, "field.x_mm")
    ys = _grid(spec.field.y_mm, "field.y_mm")
    nmin = min(f.n for f in fingers)  # a locked joint must exist on every finger
    for j, jt in enumerate(spec.pullout.lock_joints):
        if not 1 <= jt <= nmin:
            raise ConfigError(f"pullout.lock_joints[{j}]", f"must be a joint number 1..{nmin}")
    acq = spec.acquisition
    return HandProblem(
        name=spec.name or (Path(source).stem if source else ""),
        hand=Hand(tuple(fingers), tuple(locked)),
        tendon=float(spec.tendon_N),
        object=shape,
        coupled={"auto": None, True: True, False: False}[h.coupled],
        xs=xs,
        ys=ys,
        goal=acq.goal,
        goal_half_width=acq.goal_half_width_mm * MM_TO_M,
        goal_gap=acq.goal_gap_mm * MM_TO_M,
        external_force=np.array(acq.external_force_N, float),
        refine=acq.refine,
        exact=acq.exact,
        step=None if acq.step_mm is None else acq.step_mm * MM_TO_M,
        max_steps=acq.max_steps,
        angles=np.radians(spec.pullout.angles_deg),
        lock_joints=list(spec.pullout.lock_joints),
        max_force=spec.pullout.max_force_N,
        force_tol=spec.pullout.tolerance_N,
        spec=spec,
        source=source,
        brakes=None if spec.brakes is None else brake_settings(spec.brakes, nmin),
        friction=_friction(spec.friction, fingers),
        increment=spec.pullout.increment_N,
    )


def load_hand_problem(path: str | Path) -> HandProblem:
    """Read, validate and convert a hand problem file."""
    return parse_hand_problem(load_yaml(path), str(path))


def hand_problem_from_text(text: str, source: str = "<string>") -> HandProblem:
    """Parse a hand problem from YAML text."""
    return parse_hand_problem(parse_yaml(text, source), source)
