"""The frictional pullout's tolerances and the state of one equilibrium on its path.

Shared by the step solver (:mod:`.friction_step`), the path (:mod:`.friction_path`) and the views of
the results; the method is in the README ("Frictional pullout").
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

STATES = ("separated", "stick", "slip")
"""Contact states, by their code in :attr:`StepState.state`."""


@dataclass(frozen=True)
class FrictionOptions:
    """Tolerances (SI) of the incremental solver.

    Attributes
    ----------
    residual_tol : float
        Largest accepted equilibrium residual: eq. 25 per joint [N·m], object
        force [N] and moment [N·m].
    gap_tol : float
        Largest accepted penetration [m]; a contact with a smaller gap and
        positive force is closed.
    force_tol : float
        Largest accepted cone violation ``|f_t| − μλ``, negative normal force or
        wrong-sign stop torque [N, N·m].
    slip_tol : float
        A contact slipped in a step when ``|δ| > slip_tol`` [m]; a stuck contact has
        ``|δ| ≤ slip_tol``.
    trust : float
        Largest object displacement in one step [m]; an equilibrium further away
        counts as none (the object is pulled out or snaps).
    newton_iterations, active_set_rounds, fixed_point_iterations : int
        Newton steps per active set, active-set corrections, and re-solves with
        updated normal forces.

    IPOPT, which only guesses the active set, runs at
    :data:`~finger_opt.analyses.friction_system.IPOPT_TOL`.
    """

    residual_tol: float = 1e-9
    gap_tol: float = 1e-10
    force_tol: float = 1e-9
    slip_tol: float = 1e-9
    trust: float = 0.01
    newton_iterations: int = 30
    active_set_rounds: int = 12
    fixed_point_iterations: int = 4


@dataclass
class StepState:
    """One equilibrium of the path (all SI).

    Attributes
    ----------
    load : float
        External force magnitude s [N].
    z : ndarray, shape (Nz,)
        Joint angles of every finger [rad], then object x, y [m] and rotation φ [rad].
    normal : ndarray, shape (C,)
        Normal force per contact [N]: for a circle one per phalanx (fingers in order), then the
        palm; for a shape its candidate pairs, then the palm under each object vertex (the
        result's ``contact_phalanx`` says whose each is).
    tangential : ndarray, shape (C,)
        Friction force on the object along t = n turned −90° [N].
    slip : ndarray, shape (C,)
        Slip δ of the step that reached this state [m] (object relative to finger, along t).
    state : ndarray of int, shape (C,)
        0 separated, 1 stick, 2 slip.
    hold : ndarray, shape (Nz,)
        Holding torque of stops and brakes in eq. 25's sense (positive resisting
        flexion) [N·m]; 0 on free joints and object coordinates.
    bound : ndarray of int, shape (Nz,)
        2 locked, ±1 at the upper/lower stop, 0 free.
    residual : float
        Largest equilibrium residual of the independent check [N or N·m].
    cone : float
        Largest ``|f_t| − μλ`` [N] (≤ force_tol).
    gap : ndarray, shape (C,)
        [m]
    """

    load: float
    z: np.ndarray
    normal: np.ndarray
    tangential: np.ndarray
    slip: np.ndarray
    state: np.ndarray
    hold: np.ndarray
    bound: np.ndarray
    residual: float
    cone: float
    gap: np.ndarray
    # solver internals carried to the next step
    y: np.ndarray = field(repr=False, default=None)
    masks: tuple = field(repr=False, default=None)
