"""A hand, its object and the tendon tension: what a finger or hand problem describes physically.

Built by the problem files (:meth:`FingerProblem.scene`, :meth:`HandProblem.scene`) and read by the
MuJoCo export and ``finger-opt verify``, so that they need not know which kind of file it came from.
"""

from __future__ import annotations

from dataclasses import dataclass

from .friction import FrictionModel
from .hand import Hand
from .shape import HoldsObject, Shape


@dataclass(frozen=True)
class Scene(HoldsObject):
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
    def fingers(self) -> list:
        return list(self.hand.fingers)

    @property
    def locked(self) -> list:
        return list(self.hand.locked)
