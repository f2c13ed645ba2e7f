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
    """

    starts: np.ndarray
    paths: list
    end: np.ndarray
    outcome: np.ndarray
    acquired: np.ndarray
