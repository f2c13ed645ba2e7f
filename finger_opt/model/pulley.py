"""Tendon transmission with constant pulley radii (IJRR 2014 §4.2, eqs. 17–23).

The tendon wraps a pulley of radius ``r_i`` at every joint, so its pulled
length grows by ``r_i`` per radian of flexion: ``l = Σ r_i (q_i − q_ll,i)``
(eq. 18 without the constant ``C_2``, i.e. the tendon travel from the
all-lower-limit posture), ``J_tr = r`` (eq. 23) and the tendon tension
``f_t`` applies joint torques ``J_trᵀ f_t`` (eq. 20).  Over the joints' whole ranges it travels
``s_t = Σ r_i (q_i⁺ − q_i⁻)`` (eq. 36), which the pulley-ratio studies hold constant.
"""

from __future__ import annotations

import casadi as ca

from .design import design_size
from .phalanx import unpack


def tendon_length(q: ca.SX, d: ca.SX, n: int) -> ca.SX:
    """Tendon travel from the lower-limit posture, eq. 18 [m]."""
    p = unpack(d, n)
    return ca.dot(p["pulley_radii"], q - p["lower"])


def tendon_travel(pulley_radii, joint_ranges):
    """Eq. 36: the tendon travel ``s_t = Σ r_i (q_i⁺ − q_i⁻)`` from all-lower to all-upper limits.

    Parameters
    ----------
    pulley_radii : sequence of float, shape (n,)
        In any length unit; ``s_t`` comes out in it.
    joint_ranges : sequence of float, shape (n,)
        ``q⁺ − q⁻`` per joint [rad].
    """
    return sum(r * dq for r, dq in zip(pulley_radii, joint_ranges))


def build_transmission(n: int) -> dict[str, ca.Function]:
    """``tendon_length(q, design) -> length`` and ``tendon_jacobian(q, design) -> J_tr (1, n)``."""
    q = ca.SX.sym("q", n)
    d = ca.SX.sym("design", design_size(n))
    length = tendon_length(q, d, n)
    return {
        "tendon_length": ca.Function("tendon_length", [q, d], [length], ["q", "design"], ["length"]),
        "tendon_jacobian": ca.Function("tendon_jacobian", [q, d], [ca.jacobian(length, q)], ["q", "design"], ["J_tr"]),
    }
