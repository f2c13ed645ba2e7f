"""The thesis's planar-grasp model of the Utah/MIT hand (Zayas 1992, ch. II, app. F–G).

Three fingers — 0 the thumb, 1 index, 2 middle — each four revolute joints
with the two distal joints coupled (θ3 = θ2), grasping a cylinder whose axis
is tilted by α_b in the palm.  Values are the thesis's (inches in its tables,
converted here); where the OCR'd text is garbled the value is reconstructed
from the program listings and the thesis's own equations:

* contact rows of eq. 2.18 and eq. 3.16 (signs lost in print, restored so the
  matrices are rotations and agree with the program);
* ``Rpb = 0.695 in`` (listing prints 0.605; equal to ``Rp0`` by construction);
* finger-k joint-0 limits 65…115° (the table prints "115 to 63"), finger-0
  joint-2 limits −90…−6.5° (the table lost the sign).

Joint torque limits (eq. 3.19) are 2.958, 2.958, 1.139, 0.427 N·m for joints
0–3 of every finger.
"""

from __future__ import annotations

import numpy as np

from ..units import DEG_TO_RAD, IN_TO_M
from .serial_chain import SerialFinger

L1, L2, L3 = 1.7 * IN_TO_M, 1.3 * IN_TO_M, 0.735 * IN_TO_M
H0 = 0.4 * IN_TO_M
RP = (0.695 * IN_TO_M, 0.0, 1.39 * IN_TO_M)
HP, LP, PHI_P = 0.95 * IN_TO_M, 1.05 * IN_TO_M, 12 * DEG_TO_RAD
L0, PHI_0 = 1.2 * IN_TO_M, 30 * DEG_TO_RAD
RB = 0.695 * IN_TO_M
ALPHA_B = -24.07773221758005 * DEG_TO_RAD
RADIUS = 1.0812 * IN_TO_M  # 27.46 mm
TORQUE_LIMITS = np.array([2.958, 2.958, 1.139, 0.427])
COUPLING = np.array([[1, 0, 0], [0, 1, 0], [0, 0, 1], [0, 0, 1]], float)

# named object poses (Table 4-1): d3 (bias) and d4 (extension) [m]
D3 = {"thumb": 0.52 * IN_TO_M, "neutral": 1.16335 * IN_TO_M, "finger": 1.8067 * IN_TO_M, "retracted_finger": 38.96e-3}
D4 = {"retracted": 3.01969 * IN_TO_M, "intermediate": 3.46 * IN_TO_M, "extended": 3.9055 * IN_TO_M}


def fingers() -> tuple[SerialFinger, SerialFinger, SerialFinger]:
    """The thumb and the two fingers as DH chains in the palm frame."""
    thumb_base = np.array([[0, 0, 1, 0], [0, -1, 0, RP[0]], [1, 0, 0, 0], [0, 0, 0, 1]], float)
    rows0 = np.array([[0, H0, -np.pi / 2], [0, L1, 0], [0, L2, 0], [0, L3, 0]])
    lim0 = np.array([[-45, 45], [-60, 15], [-90, -6.5], [-90, 0]]) * DEG_TO_RAD
    out = [SerialFinger("thumb", thumb_base, rows0, COUPLING, lim0, TORQUE_LIMITS)]
    s, c = np.sin(PHI_P), np.cos(PHI_P)
    rowsk = np.array(
        [[LP / c + L0 * np.cos(PHI_0), L0 * np.sin(PHI_0), -np.pi / 2], [0, L1, 0], [0, L2, 0], [0, L3, 0]]
    )
    limk = np.array([[65, 115], [-60, 11], [6.5, 90], [0, 90]]) * DEG_TO_RAD
    for k, name in ((1, "index"), (2, "middle")):
        base = np.array([[0, s, c, 0], [1, 0, 0, RP[k]], [0, c, -s, LP * np.tan(PHI_P) - HP], [0, 0, 0, 1]], float)
        out.append(SerialFinger(name, base, rowsk, COUPLING, limk, TORQUE_LIMITS))
    return tuple(out)


def cylinder_frame(d3: float, d4: float, alpha_b: float = ALPHA_B, rb: float = RB):
    """Centre (3,) and in-plane axes x_B0, y_B0 (3,) of the cylinder section in the palm frame.

    A contact at body angle θ = φ_b + ψ lies at ``c + r (−sin θ x_B0 + cos θ y_B0)`` (eq. 2.20).
    """
    ca_, sa = np.cos(alpha_b), np.sin(alpha_b)
    centre = np.array([d3 * ca_ - d4 * sa, rb, d4 * ca_ + d3 * sa])
    return centre, np.array([ca_, 0.0, sa]), np.array([0.0, -1.0, 0.0])
