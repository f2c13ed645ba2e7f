"""The per-point IPOPT baseline the benchmarks time finger-opt against."""

from __future__ import annotations

import casadi as ca

from finger_opt.model.contact import phalanx_gaps
from finger_opt.model.design import design_size
from finger_opt.statics.potential import potential


def ipopt_solver(n: int) -> ca.Function:
    """IPOPT (MUMPS) on min V(q) s.t. gaps ≥ 0, limits as bounds; p = [design, object, tendon].

    Built once per phalanx count: positions and designs are parameters, so the
    baseline does not pay for solver construction per point.
    """
    q = ca.SX.sym("q", n)
    d = ca.SX.sym("d", design_size(n))
    obj = ca.SX.sym("obj", 3)
    f = ca.SX.sym("f")
    nlp = {"x": q, "p": ca.vertcat(d, obj, f), "f": potential(q, d, f, n), "g": phalanx_gaps(q, d, obj, n)["gap"]}
    opts = {
        "ipopt.print_level": 0,
        "print_time": False,
        "ipopt.tol": 1e-12,
        "ipopt.acceptable_tol": 1e-12,
        "ipopt.constr_viol_tol": 1e-12,
        "ipopt.sb": "yes",
    }
    return ca.nlpsol("baseline", "ipopt", nlp, opts)
