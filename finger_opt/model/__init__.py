"""The finger model: kinematics (phalanx), transmission (pulley), springs, contact geometry."""

from .design import FingerDesign, design_size, design_slices, design_vector
from .finger import FingerFunctions, finger_functions

__all__ = ["FingerDesign", "design_vector", "design_size", "design_slices", "FingerFunctions", "finger_functions"]
