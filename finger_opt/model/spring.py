"""Preloaded torsion springs at the joints (IJRR 2014 §4.3).

The spring at joint ``i`` resists flexion with torque ``k_i (q_i − p_i)``; the
preload ``p_i`` is the rest angle, usually beyond the lower limit so that the
finger is held open against its stops at zero tension.  The elastic energy
``½ Σ k_i (q_i − p_i)²`` is the spring part of the equilibrium potential.
"""

from __future__ import annotations

import casadi as ca

from .design import design_size
from .phalanx import unpack


def spring_torque(q: ca.SX, d: ca.SX, n: int) -> ca.SX:
    """``K (q − q_p)``, shape (n,) [N·m]."""
    p = unpack(d, n)
    return p["stiffness"] * (q - p["preload"])


def spring_energy(q: ca.SX, d: ca.SX, n: int) -> ca.SX:
    """``½ Σ k_i (q_i − p_i)²`` [J]; its gradient is :func:`spring_torque`."""
    p = unpack(d, n)
    return ca.dot(p["stiffness"], (q - p["preload"]) ** 2) / 2


def build_springs(n: int) -> dict[str, ca.Function]:
    """``spring_torque(q, design) -> tau (n)``."""
    q = ca.SX.sym("q", n)
    d = ca.SX.sym("design", design_size(n))
    return {
        "spring_torque": ca.Function("spring_torque", [q, d], [spring_torque(q, d, n)], ["q", "design"], ["tau_spring"])
    }
