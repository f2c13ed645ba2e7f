"""All symbolic model Functions of an n-phalanx finger, built once per structure.

Design parameters are inputs (the ``design`` vector of
:func:`finger_opt.model.design.design_vector`), not baked-in constants, so the
same Functions serve every design with ``n`` phalanges: a sweep over link
lengths or pulley radii reuses them, and ``Function.map`` evaluates a batch
of designs and postures in one call.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import casadi as ca

from .contact import build_contact
from .phalanx import build_kinematics
from .pulley import build_transmission
from .spring import build_springs


@dataclass(frozen=True)
class FingerFunctions:
    """Named CasADi Functions of the finger model (see each builder for signatures)."""

    n: int
    joint_positions: ca.Function
    contact_points: ca.Function
    contact_jacobian: ca.Function
    contact_rotation: ca.Function
    tendon_length: ca.Function
    tendon_jacobian: ca.Function
    spring_torque: ca.Function
    phalanx_gaps: ca.Function
    gap_jacobian: ca.Function
    palm_gap: ca.Function


@lru_cache(maxsize=None)
def finger_functions(n: int) -> FingerFunctions:
    """Build (once per ``n``) the model Functions of an ``n``-phalanx finger."""
    if n < 1:
        raise ValueError("a finger needs at least one phalanx")
    fns: dict[str, ca.Function] = {}
    for builder in (build_kinematics, build_transmission, build_springs, build_contact):
        fns.update(builder(n))
    return FingerFunctions(n=n, **fns)


_MAPPED: dict[tuple[str, int, int], ca.Function] = {}


def mapped(fn: ca.Function, count: int, threads: int = 1) -> ca.Function:
    """``fn.map(count)``, cached: building a map is far dearer than calling it.

    With ``threads > 1`` the map evaluates its points on that many threads
    (CasADi's ``thread`` parallelisation); worth it only for large batches of
    a compiled Function, so small maps stay serial.
    """
    if count == 1:
        return fn
    threads = threads if count >= 64 else 1
    key = (fn.name() + str(id(fn)), count, threads)
    out = _MAPPED.get(key)
    if out is None:
        if len(_MAPPED) > 256:
            _MAPPED.clear()
        out = _MAPPED[key] = fn.map(count, "thread", threads) if threads > 1 else fn.map(count)
    return out
