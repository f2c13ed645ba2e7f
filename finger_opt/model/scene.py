"""A hand, its object and the tendon tension: what a finger or hand problem describes physically.

Built by the problem files (:meth:`FingerProblem.scene`, :meth:`HandProblem.scene`) and read by the
MuJoCo export and ``finger-opt verify``, so that they need not know which kind of file it came from.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .friction import FrictionModel
from .hand import Hand
from .shape import Shape, circle_radius


@dataclass(frozen=True)
class Scene:
    """A hand around an object (SI).

    Attributes
    ----------
    hand : Hand
        The fingers and their locked joints (NaN free) [rad].
    object : Shape
        The object's outline, placed (its ``center`` and ``angle`` in the palm frame).
    tendon : float
        Tendon tension of every finger [N].
    friction : FrictionModel or None
        Coulomb friction at the contacts (None: frictionless).
    name : str
    """

    hand: Hand
    object: Shape
    tendon: float
    friction: FrictionModel | None = None
    name: str = ""

    @property
    def object_center(self) -> np.ndarray:
        """The object's centre (2,) [m]."""
        return self.object.center

    @property
    def object_radius(self) -> float:
        """A circular object's radius [m] (``TypeError`` for another shape)."""
        return circle_radius(self.object)

    @property
    def fingers(self) -> list:
        return list(self.hand.fingers)

    @property
    def locked(self) -> list:
        return list(self.hand.locked)
