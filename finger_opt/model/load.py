"""Grip loads on a locked finger (IJRR 2014 §4.4): a load case, and the paper's design case.

A load case scales every contact's equilibrium normal force by γ, lets a tangential force up to
μ times it act along the phalanx surface, and may add explicit forces on the object at given
contacts.  The brake analysis (:mod:`finger_opt.analyses.brakes`) finds the torque the brakes must
hold for each; a problem file's ``brakes:`` block lists them (:mod:`finger_opt.config.brakes`).
"""

from __future__ import annotations

from dataclasses import dataclass, field

# The paper's §4.4 case: twice the equilibrium normal force, friction up to 0.5.
DEFAULT_GAMMA = 2.0
DEFAULT_MU = 0.5
# A common machine-design safety factor on a friction device's holding torque.
DEFAULT_SAFETY = 1.5
# γ range (start, stop, count) of the required-torque curve.
DEFAULT_CURVE = (0.0, 3.0, 31)


@dataclass(frozen=True)
class LoadCase:
    """One grip load on the locked finger.

    Attributes
    ----------
    gamma : float
        Scale of every contact's equilibrium normal force.
    mu : float
        Friction bound: λ_k ranges over [−μ, μ] (0 = frictionless).
    extra_forces : dict of int to ndarray, shape (2,)
        Extra force on the object at the contact on phalanx ``k`` (1-based),
        palm frame [N], added to the scaled load.
    label : str
    """

    gamma: float = 1.0
    mu: float = 0.0
    extra_forces: dict = field(default_factory=dict)
    label: str = ""

    def name(self) -> str:
        if self.label:
            return self.label
        s = f"gamma={self.gamma:g} mu={self.mu:g}"
        if self.extra_forces:
            s += " + " + ", ".join(f"F{k}=({v[0]:g}, {v[1]:g}) N" for k, v in sorted(self.extra_forces.items()))
        return s
