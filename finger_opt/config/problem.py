"""Finger problem files (``finger:``): typed, strict, in user units; converted to SI once, here.

A problem file is YAML in millimetres, degrees, newtons and N·m, with the unit in every key name
(see the README's "Problem files").  Pydantic checks types, ranges and unknown keys; the checks that
relate keys to each other (list lengths, limit order, locked angles inside limits) follow with
explicit key paths, each raised as one :class:`~finger_opt.errors.ConfigError` line.  Hand and focus
problem files are :mod:`.hand` and :mod:`.focus`; :mod:`.kinds` tells the three apart.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any, ClassVar, Optional

import numpy as np
from pydantic import BaseModel, Field, model_validator

from ..model.design import FingerDesign
from ..model.hand import Hand
from ..model.scene import Scene
from ..model.shape import HoldsObject, Shape
from .brakes import BrakeSettings, BrakesSpec, brake_settings
from .finger import FingerSpec, finger_design, locked_angles
from .objects import ObjectSpec, object_shape
from .tolerances import TolerancesSpec, tolerance_validator
from .validate import STRICT, validate_spec
from .yaml_io import load_yaml, parse_yaml


class ProblemSpec(BaseModel):
    """The whole problem file."""

    model_config = STRICT

    name: str = ""
    finger: FingerSpec
    tendon_N: float = Field(ge=0)
    object: ObjectSpec
    locked_deg: Optional[list[Optional[float]]] = None
    brakes: Optional[BrakesSpec] = None
    tolerances: Optional[TolerancesSpec] = None

    _tolerances = model_validator(mode="after")(tolerance_validator)


@dataclass(frozen=True)
class FingerProblem(HoldsObject):
    """A validated finger problem in SI units (a ``finger:`` file).

    Attributes
    ----------
    name : str
    design : FingerDesign
    tendon : float
        Tendon tension [N].
    object : Shape
        The object, placed at ``object.center_mm`` and turned by ``object.angle_deg``.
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
    object: Shape
    locked: np.ndarray
    spec: ProblemSpec
    source: str = ""
    brakes: Optional[BrakeSettings] = None
    kind: ClassVar[str] = "finger"

    @property
    def designs(self) -> list[FingerDesign]:
        """The finger designs of the problem: its one finger."""
        return [self.design]

    @property
    def locks(self) -> list[np.ndarray]:
        """Per finger its locked angles [rad] (NaN: free), as :attr:`designs`."""
        return [self.locked]

    def scene(self) -> Scene:
        """The finger (a hand of one, its ``locked_deg``) with its object, frictionless."""
        return Scene(Hand((self.design,), (self.locked,)), self.object, self.tendon, None, self.name)


def parse_problem(data: Any, source: str = "") -> FingerProblem:
    """Validate a parsed problem mapping and convert it to SI.

    Raises
    ------
    ConfigError
        With the key path of the first problem found.
    """
    spec = validate_spec(ProblemSpec, data, source)
    design = finger_design(spec.finger)
    locked = locked_angles(spec.locked_deg, design, "locked_deg")
    brakes = None if spec.brakes is None else brake_settings(spec.brakes, design.n)
    return FingerProblem(
        name=spec.name or (Path(source).stem if source else ""),
        design=design,
        tendon=float(spec.tendon_N),
        object=object_shape(spec.object),
        locked=locked,
        spec=spec,
        source=source,
        brakes=brakes,
    )


def load_problem(path: str | Path) -> FingerProblem:
    """Read, validate and convert a problem file (see :func:`parse_problem`)."""
    return parse_problem(load_yaml(path), str(path))


def problem_from_text(text: str, source: str = "<string>") -> FingerProblem:
    """Parse a problem from YAML text (tests, notebooks)."""
    return parse_problem(parse_yaml(text, source), source)


Problem = FingerProblem
"""The former name of :class:`FingerProblem` (kept for scripts that import it)."""
