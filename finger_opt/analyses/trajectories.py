"""Quasi-static object paths (eq. 33): what the acquisition analysis and its compiled basin
integration both return."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass
class Trajectories:
    """Quasi-static object paths from M start points.

    Attributes
    ----------
    starts : ndarray, shape (M, 2)
        [m]
    paths : list of ndarray, shape (K_i, 2)
        Positions visited [m].
    end : ndarray, shape (M, 2)
        Final positions [m].
    outcome : ndarray of str, shape (M,)
        'rest', 'left' (the grid or the valid region), 'max_steps'.
    acquired : ndarray of bool, shape (M,)
    end_angle : ndarray, shape (M,) or None
        A free shaped object's final angle [rad] (:mod:`.free_object`); None where the angle is
        held (a circle, or a shape at its own angle).
    path_angles : list of ndarray, shape (K_i,), or None
        Its angle along each path [rad].
    """

    starts: np.ndarray
    paths: list
    end: np.ndarray
    outcome: np.ndarray
    acquired: np.ndarray
    end_angle: np.ndarray | None = None
    path_angles: list | None = None

    @property
    def turned(self) -> bool:
        """The object's angle was integrated (it may turn), not held."""
        return self.end_angle is not None
