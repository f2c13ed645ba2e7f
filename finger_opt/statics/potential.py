"""The potential whose constrained minima are the frictionless equilibria.

With frictionless contacts, a constant tendon tension ``f_t`` and an object
fixed in space the finger is conservative:

    V(q) = ½ Σ k_i (q_i − p_i)² − f_t · l(q),     l = tendon travel (eq. 18)

and an equilibrium is a minimum of ``V`` subject to the joint limits and
``g_i(q) ≥ 0`` (no penetration).  Its KKT conditions are eq. 25 with the
contact multipliers as normal forces and the bound multipliers as the
joint-stop torques.  The solver works with

* a quadratic exterior penalty ``Φ = V + ½ κ Σ min(0, g_i)²`` (smooth, C¹),
  minimised by projected Newton over the box of joint limits — a descent
  method, so from the previous equilibrium it falls into the same basin the
  physical (dissipative) finger would;
* the exact KKT system with the active contacts as equalities, to polish
  the penalty answer to machine precision.
"""

from __future__ import annotations

from functools import lru_cache

import casadi as ca

from ..model.design import design_size
from ..model.finger_object import contact_dims, key_gap_derivatives
from ..model.pulley import tendon_length
from ..model.spring import spring_energy


def potential(q: ca.SX, d: ca.SX, f_t: ca.SX, n: int) -> ca.SX:
    """``V(q)`` [J]: spring energy minus tendon work."""
    return spring_energy(q, d, n) - f_t * tendon_length(q, d, n)


@lru_cache(maxsize=None)
def solver_functions(key) -> dict[str, ca.Function]:
    """Functions the equilibrium solver evaluates (batched with ``map``).

    ``key`` is the phalanx count ``n`` (a circle against capsules: one gap per phalanx) or a
    :class:`~finger_opt.model.finger_object.ContactLayout` (``m`` pair gaps; below, ``(n)`` for
    the gaps reads ``(m)``).

    ``penalty_data(q, design, object, f_tendon, kappa) -> value, grad_V (n), gap (n), dgap (n, n), hess_L (n, n)``
        Penalised potential, the gradient of the unpenalised potential, the
        gaps, their Jacobian and the Lagrangian Hessian at the penalty's
        multipliers ``λ = κ max(0, −g)``: what the solver needs to build its
        piecewise-quadratic model of the penalised potential.
    ``penalty_value(q, design, object, f_tendon, kappa) -> value``
        For the line search.
    ``kkt_data(q, lam, design, object, f_tendon) -> grad_V (n), gap (n), dgap (n, n), hess_L (n, n), t (n)``
        Pieces of the exact KKT system of ``min V s.t. g ≥ 0``:
        ``hess_L = ∇²V − Σ λ_i ∇²g_i``.
    ``free_gaps(q, design, object) -> gap (n)``
        Gaps alone, for sampling the contact-free closing path.
    """
    n, m, object_size, _tag = contact_dims(key)
    q = ca.SX.sym("q", n)
    d = ca.SX.sym("design", design_size(n))
    obj = ca.SX.sym("object", object_size)
    f_t = ca.SX.sym("f_tendon")
    kappa = ca.SX.sym("kappa")
    lam = ca.SX.sym("lam", m)
    V = potential(q, d, f_t, n)
    grad_V = ca.gradient(V, q)
    hess_V = ca.hessian(V, q)[0]
    # Gaps and their derivatives in closed form (model.contact.gap_derivatives):
    # a fifth of the instructions of CasADi's second derivatives of
    # phalanx_gaps, which the proof keeps using, independently.
    gap = key_gap_derivatives(q, d, obj, key)["gap"]
    pen = ca.fmin(gap, 0)
    value = V + kappa * ca.dot(pen, pen) / 2
    # The penalty's own multiplier estimate λ = κ·max(0, −g): the curvature of
    # the constraints weighted by it is what keeps full Newton steps along a
    # curved contact surface acceptable (without it they are rejected).
    pd = key_gap_derivatives(q, d, obj, key, kappa * pen)
    hess_curv = hess_V + pd["hess"]
    kd = key_gap_derivatives(q, d, obj, key, -lam)
    hess_L = hess_V + kd["hess"]
    # cse: the penalty weights and the gap derivatives share the gaps
    opts = {"cse": True}
    return {
        "penalty_data": ca.Function(
            "penalty_data",
            [q, d, obj, f_t, kappa],
            [value, grad_V, pd["gap"], pd["dgap"], hess_curv],
            ["q", "design", "object", "f_tendon", "kappa"],
            ["value", "grad_V", "gap", "dgap", "hess_L"],
            opts,
        ),
        "penalty_value": ca.Function(
            "penalty_value",
            [q, d, obj, f_t, kappa],
            [value],
            ["q", "design", "object", "f_tendon", "kappa"],
            ["value"],
            opts,
        ),
        "kkt_data": ca.Function(
            "kkt_data",
            [q, lam, d, obj, f_t],
            [grad_V, kd["gap"], kd["dgap"], hess_L, kd["t"]],
            ["q", "lam", "design", "object", "f_tendon"],
            ["grad_V", "gap", "dgap", "hess_L", "t"],
            opts,
        ),
        "free_gaps": ca.Function("free_gaps", [q, d, obj], [gap], ["q", "design", "object"], ["gap"], opts),
    }
