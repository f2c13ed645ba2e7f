"""The equilibrium solver's compiled kernels, in one place.

The iterations of the solver's stages are built as symbolic Functions and compiled
(:class:`~.packed.Packed`, kept across processes by :func:`~.packed.stored`): the descent
(:mod:`.descent`), the exact polish on the KKT equations (:mod:`.kkt`) and the first contact on the
free closing path (:mod:`.first_contact`).  This module names them all and holds the kernels that
evaluate the model itself: the gaps, the contact geometry and the eq. 25 residual.
"""

from __future__ import annotations

from functools import lru_cache

from ..model.finger_object import ContactLayout, shaped_geometry
from .descent import ARMIJO, BIND_EPS_MAX, BOUND_EPS, descent_block, descent_loop, descent_trace
from .first_contact import first_contact_dense, first_contact_kernel, free_posture
from .kkt import kkt_kernel, polish_block, polish_loop
from .ldl import finite_or_zero, ldl, ldl_pivots_ok, spd_solve
from .packed import Packed, stored
from .potential import solver_functions

__all__ = [
    "ARMIJO",
    "BIND_EPS_MAX",
    "BOUND_EPS",
    "Packed",
    "descent_block",
    "descent_loop",
    "descent_trace",
    "finite_or_zero",
    "first_contact_dense",
    "first_contact_kernel",
    "free_posture",
    "gaps_kernel",
    "geometry_kernel",
    "kkt_kernel",
    "ldl",
    "ldl_pivots_ok",
    "polish_block",
    "polish_loop",
    "solver_functions",
    "spd_solve",
    "statics_kernel",
    "stored",
]


@lru_cache(maxsize=None)
@stored
def gaps_kernel(n) -> Packed:
    """Packed, compiled ``free_gaps(q, design, object) -> gap`` (m,) [m] (``n``: the kernels' key)."""
    return Packed(solver_functions(n)["free_gaps"])


@lru_cache(maxsize=None)
@stored
def geometry_kernel(n) -> Packed:
    """Packed, compiled ``phalanx_gaps`` (see :func:`finger_opt.model.contact.build_contact`); for a
    :class:`~finger_opt.model.finger_object.ContactLayout` the same per pair, with ``point_object``
    (:func:`~finger_opt.model.finger_object.shaped_geometry`)."""
    if isinstance(n, ContactLayout):
        import casadi as ca

        from ..model.design import design_size

        q = ca.SX.sym("q", n.n)
        d = ca.SX.sym("design", design_size(n.n))
        obj = ca.SX.sym("object", n.object_size)
        geo = shaped_geometry(q, d, obj, n)
        names = ["gap", "t", "normal", "point", "u", "v", "phi", "point_object"]
        fn = ca.Function(
            f"pair_geometry_{n.tag}", [q, d, obj], [geo[k] for k in names], ["q", "design", "object"], names
        )
        return Packed(fn, matrices=("normal", "point", "point_object"))
    from ..model.finger import finger_functions

    return Packed(finger_functions(n).phalanx_gaps, matrices=("normal", "point"))


@lru_cache(maxsize=None)
@stored
def statics_kernel(n: int, per: int = 1) -> Packed:
    """Packed, compiled eq. 25 residual (:func:`finger_opt.statics.residual.statics_function`), with
    ``per`` contacts per phalanx."""
    from .residual import statics_function

    return Packed(statics_function(n) if per == 1 else statics_function(n, per))
