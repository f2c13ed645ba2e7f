"""A hand: several planar fingers around one object in the palm plane.

With the object held fixed, each finger's equilibrium depends only on the
object's position, so the hand's force on the object is the sum of its
fingers' (IJRR 2014 §4.5, superposition), with the fingers passing through
each other.  This is exact as long as the fingers do not touch, which holds
for opposed fingers on objects larger than the gap between their fingertips,
and is the paper's assumption.  Where they touch, the hand is solved as one
system with finger–finger contact (:mod:`finger_opt.statics.coupled`,
``hand: {coupled: ...}``).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .design import FingerDesign


@dataclass(frozen=True)
class Hand:
    """Fingers (each with its own base and flexion sense) and their locked joints.

    Attributes
    ----------
    fingers : tuple of FingerDesign
    locked : tuple of ndarray, shape (n_i,)
        Locked joint angles per finger [rad], NaN for free joints.
    """

    fingers: tuple
    locked: tuple = field(default=())

    def __post_init__(self):
        if not self.fingers:
            raise ValueError("a hand needs at least one finger")
        if not self.locked:
            object.__setattr__(self, "locked", tuple(np.full(f.n, np.nan) for f in self.fingers))
        if len(self.locked) != len(self.fingers):
            raise ValueError("one locked-angle vector per finger")

    def __len__(self) -> int:
        return len(self.fingers)

    def with_locked(self, locked) -> "Hand":
        """The same hand with other locked joints (one (n_i,) vector per finger, NaN free)."""
        return Hand(self.fingers, tuple(np.asarray(v, float) for v in locked))


def opposed_pair(design: FingerDesign, base_spacing: float, locked=None) -> Hand:
    """Two fingers of one design: ``ccw`` at (+s, 0) and its mirror ``cw`` at (−s, 0).

    Parameters
    ----------
    design : FingerDesign
        Base and flexion are replaced.
    base_spacing : float
        s [m]: each proximal joint's distance from the palm's centre line.
    locked : array_like, shape (n,), optional
        Locked angles applied to both fingers [rad], NaN free.
    """
    right = design.with_(base=np.array([base_spacing, 0.0]), flexion="ccw")
    left = right.mirrored()
    lk = np.full(design.n, np.nan) if locked is None else np.asarray(locked, float)
    return Hand((right, left), (lk.copy(), lk.copy()))
