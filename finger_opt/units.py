"""Unit conversions, in one place, each named for its direction.

Problem files and everything a user reads are in mm, deg, N, N·m (the unit in every key and column
name); everything inside is SI, converted once at load (:mod:`finger_opt.config`) and once on the way
out (:mod:`finger_opt.report`).  A factor is named ``FROM_TO_TO``: ``length_m = length_mm * MM_TO_M``,
``length_mm = length_m * M_TO_MM``.  There is no bare ``MM`` or ``DEG`` that means one direction in one
file and the other in the next.

The functions take scalars or array-likes and multiply by the factor, exactly as ``np.degrees`` and
``np.radians`` do (bit for bit).
"""

from __future__ import annotations

import math

import numpy as np

MM_TO_M = 1e-3
"""metres per millimetre"""
M_TO_MM = 1e3
"""millimetres per metre"""
UM_TO_M = 1e-6
"""metres per micrometre"""
M_TO_UM = 1e6
"""micrometres per metre"""
IN_TO_M = 0.0254
"""metres per inch (the Utah/MIT hand's tables)"""
M2_TO_MM2 = 1e6
"""mm² per m²"""
M3_TO_MM3 = 1e9
"""mm³ per m³"""
KPA_TO_PA = 1e3
"""pascals per kilopascal"""
PA_TO_KPA = 1e-3
"""kilopascals per pascal"""
DEG_TO_RAD = math.pi / 180.0
"""radians per degree"""
RAD_TO_DEG = 180.0 / math.pi
"""degrees per radian"""


def _scaled(x, factor: float):
    if isinstance(x, (int, float)):
        return x * factor
    return np.asarray(x, float) * factor


def mm_to_m(x):
    """Millimetres → metres (scalar, or an ndarray of an array-like)."""
    return _scaled(x, MM_TO_M)


def m_to_mm(x):
    """Metres → millimetres (scalar, or an ndarray of an array-like)."""
    return _scaled(x, M_TO_MM)


def deg_to_rad(x):
    """Degrees → radians (scalar, or an ndarray of an array-like); ``np.radians`` bit for bit."""
    return _scaled(x, DEG_TO_RAD)


def rad_to_deg(x):
    """Radians → degrees (scalar, or an ndarray of an array-like); ``np.degrees`` bit for bit."""
    return _scaled(x, RAD_TO_DEG)


def m2_to_mm2(x):
    """Square metres → square millimetres."""
    return _scaled(x, M2_TO_MM2)


__all__ = [
    "DEG_TO_RAD",
    "IN_TO_M",
    "KPA_TO_PA",
    "M2_TO_MM2",
    "M3_TO_MM3",
    "MM_TO_M",
    "M_TO_MM",
    "M_TO_UM",
    "PA_TO_KPA",
    "RAD_TO_DEG",
    "UM_TO_M",
    "deg_to_rad",
    "m2_to_mm2",
    "m_to_mm",
    "mm_to_m",
    "rad_to_deg",
]
