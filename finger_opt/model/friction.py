"""Coulomb friction at the contacts of a hand and the object, and what the object may do.

Used by the frictional pullout (:mod:`finger_opt.analyses.friction`) and the MuJoCo export; a hand
problem's ``friction:`` block is converted into this (:mod:`finger_opt.config.hand`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .hand import Hand

ROTATIONS = ("free", "fixed")


@dataclass(frozen=True)
class FrictionModel:
    """Coulomb coefficients and what the object may do.

    Attributes
    ----------
    mu : tuple of ndarray, shape (n_i,)
        Friction coefficient of each finger's phalanges (finger order of the hand).
    palm_mu : float
        Friction coefficient between object and palm.
    rotation : {'free', 'fixed'}
        The object turns freely (no rolling resistance: friction moments must
        cancel) or is held at its orientation.
    """

    mu: tuple
    palm_mu: float = 0.0
    rotation: str = "free"

    def __post_init__(self):
        if self.rotation not in ROTATIONS:
            raise ValueError(f"rotation must be 'free' or 'fixed', not {self.rotation!r}")
        mu = tuple(np.asarray(m, float).ravel() for m in self.mu)
        if any((m < 0).any() or not np.isfinite(m).all() for m in mu) or not self.palm_mu >= 0:
            raise ValueError("friction coefficients must be finite and >= 0")
        object.__setattr__(self, "mu", mu)

    @classmethod
    def uniform(cls, hand: Hand, mu: float, palm_mu: float | None = None, rotation: str = "free") -> FrictionModel:
        """The same μ on every phalanx (and on the palm unless ``palm_mu`` is given)."""
        return cls(
            tuple(np.full(f.n, float(mu)) for f in hand.fingers), float(mu if palm_mu is None else palm_mu), rotation
        )

    @classmethod
    def none(cls, hand: Hand, rotation: str = "free") -> FrictionModel:
        """No friction anywhere (μ = 0 on every phalanx and the palm)."""
        return cls(tuple(np.zeros(f.n) for f in hand.fingers), 0.0, rotation)

    def without_friction(self) -> FrictionModel:
        """The same contacts and object rotation with every coefficient 0."""
        return FrictionModel(tuple(np.zeros_like(m) for m in self.mu), 0.0, self.rotation)

    def contact_mu(self) -> np.ndarray:
        """μ per contact: every finger's phalanges in order, then the palm, shape (C,)."""
        return np.r_[np.concatenate(self.mu), self.palm_mu]

    @property
    def frictionless(self) -> bool:
        return not (self.contact_mu() > 0).any()
