"""What a verification returns: rows of finger-opt's and MuJoCo's answers side by side, each with its
difference and the tolerance it must meet (:mod:`.compare` makes them)."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .simulate import SettleSettings


@dataclass(frozen=True)
class Tolerances:
    """What counts as agreement (user units); the README says what each one covers.

    Attributes
    ----------
    posture_deg : float
        Largest joint-angle difference [deg].
    force_rel, force_abs : float
        Largest difference of a force vector (its norm): ``force_rel`` × finger-opt's
        magnitude plus ``force_abs`` [N], the floor for forces near zero.
    torque_rel, torque_abs : float
        The same for the torques of stops and locks [–, N·m].
    pullout_rel : float
        Largest pullout-force difference, relative; never below twice the file's
        ``pullout.tolerance_N`` (the resolution of both searches).
    position_mm : float
        Largest difference of the settled object centre a pull starts from [mm].
    """

    posture_deg: float = 0.1
    force_rel: float = 0.02
    force_abs: float = 1e-3
    torque_rel: float = 0.02
    torque_abs: float = 1e-4
    pullout_rel: float = 0.03
    position_mm: float = 0.5


# What a disagreement was traced to (Row.cause)
BRANCH = "branch"
SNAP = "snap"


@dataclass(frozen=True)
class Row:
    """One quantity, finger-opt beside MuJoCo.

    ``error`` and ``tolerance`` are in the quantity's unit: the largest component
    difference for postures and scalars, the norm of the difference for forces.
    ``note`` says why a row could not be compared (it then disagrees);
    ``diagnosis`` what a disagreement was traced to, in words, and ``cause`` its kind:
    :data:`BRANCH` (MuJoCo settled in another equilibrium of finger-opt's own model) or
    :data:`SNAP` (finger-opt's pull ends in a snap, whose end depends on how it dissipates).
    """

    case: str
    quantity: str
    unit: str
    finger_opt: tuple
    mujoco: tuple
    error: float
    tolerance: float
    note: str = ""
    diagnosis: str = ""
    cause: str = ""

    @property
    def agrees(self) -> bool:
        return not self.note and bool(np.isfinite(self.error)) and self.error <= self.tolerance


@dataclass
class Verification:
    """The comparison of one problem.

    Attributes
    ----------
    problem : str
    kind : {'finger', 'field', 'pullout'}
    rows : list of Row
    soft : dict
        Largest effects of MuJoCo's soft constraints over the settled states compared:
        ``penetration_mm``, ``stop_overshoot_deg``, ``lock_error_deg``.
    settings : SettleSettings
    tolerances : Tolerances
    mujoco_version : str
    notes : list of str
    """

    problem: str
    kind: str
    rows: list
    soft: dict
    settings: SettleSettings
    tolerances: Tolerances
    mujoco_version: str
    notes: list = field(default_factory=list)

    @property
    def agrees(self) -> bool:
        return bool(self.rows) and all(r.agrees for r in self.rows)

    def disagreeing(self) -> list:
        return [r for r in self.rows if not r.agrees]


# ---- rows ----------------------------------------------------------------------------------------
