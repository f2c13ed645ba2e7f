"""Where the object comes to rest in a hand: the start of every pullout (IJRR 2014 §4.6).

From where it is put, the object follows eq. 33 with exact equilibria at every step (the hand's
force, no friction — the paper shakes the object before each test so that it starts from the same
equilibrium) until it rests.  Joints to lock are locked there.  A shaped object is free: it turns
under the hand's moment as it settles (eq. 33 on its pose, :mod:`.free_object`), from its own
angle.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..model.finger_object import ObjectPoses
from ..model.hand import Hand
from ..model.shape import Shape
from ..statics.equilibrium import SolverOptions
from .acquisition import ExactVelocity, integrate
from .field import hand_forces
from .free_object import PoseVelocity, integrate_pose
from .pullout_free import polished_rest


def settle(
    hand: Hand,
    radius: float,
    tendon: float,
    start,
    options: SolverOptions | None = None,
    step: float = 2.5e-4,
    max_steps: int = 4000,
) -> tuple[np.ndarray, str]:
    """Where the object comes to rest from ``start`` (eq. 33 with exact forces) and the outcome."""
    vel = ExactVelocity(hand, radius, tendon, options)
    big = 10.0
    tr = integrate(vel, np.atleast_2d(start), radius, (-big, big, radius, big), step, max_steps=max_steps)
    return tr.end[0], str(tr.outcome[0])


@dataclass
class SettledGrasp:
    """The frictionless grasp the object settles in.

    Attributes
    ----------
    position : ndarray, shape (2,)
        The object's centre at rest [m].
    postures : list of ndarray, shape (n_i,)
        Each finger's joint angles there [rad].
    outcome : str
        How settling ended (``rest``, ``left``, ``max_steps``).
    held : bool
        Every finger's solve converged there and some finger touches the object.
    angle : float
        The object's angle at rest in the palm frame [rad] (a circle's is immaterial: 0).
    """

    position: np.ndarray
    postures: list
    outcome: str
    held: bool
    angle: float = 0.0


def settle_pose(
    hand: Hand,
    shape: Shape,
    tendon: float,
    start,
    options: SolverOptions | None = None,
    step: float = 2.5e-4,
    max_steps: int = 4000,
) -> tuple[np.ndarray, str]:
    """Where a free shaped object comes to rest from ``start`` (``[x, y]`` at its own angle, or
    ``[x, y, θ]``), turning as it goes, and the outcome: its pose ``[x, y, θ]`` [m, m, rad].

    At rest the pose is polished to the exact wrench balance with the palm
    (:func:`~.pullout_free.polished_rest`) where Newton converges to a stable one nearby."""
    z0 = np.asarray(start, float)
    z0 = np.r_[z0, shape.angle] if z0.size == 2 else z0
    vel = PoseVelocity(hand, shape, tendon, options)
    big = 10.0
    tr = integrate_pose(vel, z0[None], shape, (-big, big, big), step, max_steps=max_steps)
    z = np.r_[tr.end[0], tr.end_angle[0]]
    if tr.outcome[0] == "rest":  # the exact balance where eq. 33 came to rest (within its rest force)
        z = polished_rest(hand, shape, tendon, z, options)[0]
    return z, str(tr.outcome[0])


def settled_grasp(
    hand: Hand, radius: float | Shape, tendon: float, start, options: SolverOptions | None = None
) -> SettledGrasp:
    """:func:`settle` from ``start``, and the fingers' postures where the object rests.

    ``radius``: a circle's [m]; or a shaped object, which settles free (:func:`settle_pose`, from
    its own angle) and whose settled angle the grasp carries."""
    if isinstance(radius, Shape) and radius.is_circle:
        radius = radius.radius
    if isinstance(radius, Shape):
        z, outcome = settle_pose(hand, radius, tendon, start, options)
        hf = hand_forces(hand, z[None, :2], ObjectPoses(radius, z[None]), tendon, options)
        x0, angle = z[:2], float(z[2])
    else:
        x0, outcome = settle(hand, radius, tendon, start, options)
        hf = hand_forces(hand, x0[None], radius, tendon, options)
        angle = 0.0
    held = bool(hf.ok[0]) and bool(hf.contacts[:, 0].sum() > 0)
    return SettledGrasp(x0, [b.q[0] for b in hf.batches], outcome, held, angle)
