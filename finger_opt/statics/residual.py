"""The static equilibrium of eq. 25 (IJRR 2014 §4.3) as a named Function.

    J_contactᵀ ᴬRᶜ f_contact + K (q − q_p) + τ_brake + τ_limit = J_trᵀ f_tendon

* ``f_contact`` stacks, per phalanx, the (normal, tangential) components of
  the force the finger applies **on the object**, in the contact frame of
  :func:`finger_opt.model.phalanx.build_kinematics` (normal at angle ``phi``
  from the phalanx axis, tangent the normal turned −90°, i.e. towards the
  fingertip on the pad).  This is the sign the paper uses in §4.4, where the
  force on the sphere is (−1.66, −1.18) N.
* ``τ_brake`` and ``τ_limit`` are holding torques in the same sense as the
  paper's ``t_brake``: the torque a brake or a joint stop takes up, positive
  when it resists flexion (a joint at its upper stop has τ_limit ≥ 0, at its
  lower stop τ_limit ≤ 0).  The torque the stop applies to the phalanx is
  ``−τ_limit``.

The residual is computed from the contact Jacobian of the material contact
points (Kane's partial velocities), independently of the gap gradients the
equilibrium solver uses, so evaluating it is a genuine check of a solution.
"""

from __future__ import annotations

from functools import lru_cache

import casadi as ca

from ..model.design import design_size
from ..model.phalanx import contact_rotation, material_points
from ..model.pulley import tendon_length
from ..model.spring import spring_torque


@lru_cache(maxsize=None)
def statics_function(n: int, per: int = 1) -> ca.Function:
    """``statics(q, design, u, v, phi, f_contact, f_tendon, tau_brake, tau_limit) -> residual``.

    Shapes: q, tau_brake, tau_limit (n,); u, v, phi (per·n,); f_contact (2·per·n,); f_tendon
    scalar; residual (n,) [N·m].  ``(u_i, v_i)`` locate the contact on phalanx
    ``i`` in its frame [m]; a phalanx without contact has zero force there.  With ``per``
    contacts per phalanx (a flat pad on a box face has two), contact ``s·n + i`` is the
    ``s``-th on phalanx ``i``.
    """
    q = ca.SX.sym("q", n)
    d = ca.SX.sym("design", design_size(n))
    u, v, phi = ca.SX.sym("u", per * n), ca.SX.sym("v", per * n), ca.SX.sym("phi", per * n)
    f_c = ca.SX.sym("f_contact", 2 * per * n)
    f_t = ca.SX.sym("f_tendon")
    tau_b, tau_l = ca.SX.sym("tau_brake", n), ca.SX.sym("tau_limit", n)
    slots = [slice(s * n, (s + 1) * n) for s in range(per)]
    J = ca.jacobian(ca.vertcat(*[p for sl in slots for p in material_points(q, d, u[sl], v[sl], n)]), q)
    R = ca.diagcat(*[contact_rotation(q, d, phi[sl], n) for sl in slots])
    J_tr = ca.jacobian(tendon_length(q, d, n), q)
    res = J.T @ (R @ f_c) + spring_torque(q, d, n) + tau_b + tau_l - J_tr.T * f_t
    return ca.Function(
        "statics",
        [q, d, u, v, phi, f_c, f_t, tau_b, tau_l],
        [res],
        ["q", "design", "u", "v", "phi", "f_contact", "f_tendon", "tau_brake", "tau_limit"],
        ["residual"],
    )


@lru_cache(maxsize=None)
def joint_load_function(n: int, per: int = 1) -> ca.Function:
    """``joint_load(q, design, u, v, phi, f_tendon) -> hold_free (n), JR (n, 2·per·n)``.

    Eq. 25 solved for the total holding torque of brakes and stops,

        τ_hold = J_trᵀ f_tendon − K (q − q_p) − J_contactᵀ ᴬRᶜ f_contact
               = hold_free − JR · f_contact,

    split into the part without contact forces (tendon against springs) and
    the map ``JR = J_contactᵀ ᴬRᶜ`` from contact-frame forces on the object
    (normal, tangential per phalanx, as in :func:`statics_function`) to joint
    torques.  The brake-sizing analysis builds the paper's eqs. 30–32 from
    these two pieces.  With ``per`` contacts per phalanx, ``u, v, phi`` are (per·n,) and
    contact ``s·n + i`` is the ``s``-th on phalanx ``i`` (columns ``2(s·n + i)``, ``+1``), as in
    :func:`statics_function`; ``per = 1`` is the one-contact Function, unchanged.
    """
    q = ca.SX.sym("q", n)
    d = ca.SX.sym("design", design_size(n))
    u, v, phi = ca.SX.sym("u", per * n), ca.SX.sym("v", per * n), ca.SX.sym("phi", per * n)
    f_t = ca.SX.sym("f_tendon")
    if per == 1:
        J = ca.jacobian(ca.vertcat(*material_points(q, d, u, v, n)), q)
        R = contact_rotation(q, d, phi, n)
    else:
        slots = [slice(s * n, (s + 1) * n) for s in range(per)]
        J = ca.jacobian(ca.vertcat(*[p for sl in slots for p in material_points(q, d, u[sl], v[sl], n)]), q)
        R = ca.diagcat(*[contact_rotation(q, d, phi[sl], n) for sl in slots])
    J_tr = ca.jacobian(tendon_length(q, d, n), q)
    hold_free = J_tr.T * f_t - spring_torque(q, d, n)
    return ca.Function(
        "joint_load",
        [q, d, u, v, phi, f_t],
        [hold_free, J.T @ R],
        ["q", "design", "u", "v", "phi", "f_tendon"],
        ["hold_free", "JR"],
    )
