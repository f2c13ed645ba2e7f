"""Where a shaped object comes to rest in a hand without friction, by minimising movements.

The frictional pullout starts from the frictionless settled grasp (:mod:`.settle`).  For a circle
that is eq. 33 with the equilibrium solver's exact forces; the solver does not take shaped objects
yet, so a shaped object settles in the frictional pullout's own model (:mod:`.friction_shaped`)
with every coefficient 0 and no load: from the open hand (every free joint at its lower limit) and
the object where it is put, each move minimises the hand's potential with the object confined to
``trust`` of its last position (:meth:`~.friction_path.FrictionalPull.snap`, a discrete overdamped
motion of the fingers and the object together) until an exact equilibrium passes the checks.
"""

from __future__ import annotations

import numpy as np

from ..model.friction import FrictionModel
from ..model.hand import Hand
from ..model.shape import Shape
from .friction_path import FrictionalPull
from .friction_step import FrictionOptions, StepState
from .settle import SettledGrasp


def settle_shape(
    hand: Hand, obj: Shape, tendon: float, options: FrictionOptions | None = None, max_moves: int = 200
) -> SettledGrasp:
    """The frictionless grasp a shaped object settles in from its pose (``obj.center``, ``obj.angle``).

    Parameters
    ----------
    hand : Hand
        Its locked joints stay locked.
    obj : Shape
        The object, where it is put [m, rad].
    tendon : float
        [N]
    options : FrictionOptions, optional
    max_moves : int
        Moves of at most ``options.trust`` before settling counts as failed.

    Returns
    -------
    SettledGrasp
        ``outcome`` ``rest`` (held: an exact equilibrium with a finger touching) or why not.
    """
    solver = FrictionalPull(hand, obj, tendon, FrictionModel.none(hand), options or FrictionOptions())
    lk = np.concatenate(hand.locked)
    locked = np.r_[np.isfinite(lk), False, False, False]
    lockval = np.r_[np.nan_to_num(lk), 0.0, 0.0, 0.0]
    q0 = np.concatenate([d.lower for d in hand.fingers])
    z0 = np.r_[np.where(np.isfinite(lk), np.nan_to_num(lk), q0), obj.center, obj.angle]
    C, Nz = solver.C, solver.Nz
    open_hand = StepState(
        0.0,
        z0,
        np.zeros(C),
        np.zeros(C),
        np.zeros(C),
        np.zeros(C, int),
        np.zeros(Nz),
        np.zeros(Nz, int),
        0.0,
        0.0,
        np.zeros(C),
    )
    st, why = solver.snap(open_hand, 0.0, np.zeros(2), locked, lockval, max_moves=max_moves)
    if st is None:
        return SettledGrasp(
            np.asarray(obj.center, float), [d.lower.copy() for d in hand.fingers], why, False, obj.angle
        )
    off = solver.sys.offsets
    postures = [st.z[off[f] : off[f + 1]].copy() for f in range(len(hand.fingers))]
    return SettledGrasp(st.z[-3:-1].copy(), postures, "rest", True, float(st.z[-1]))
