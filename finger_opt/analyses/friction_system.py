"""The CasADi model of the frictional pullout: a hand and a free object, for one finger structure.

The unknowns, the contacts' gaps and slips, the exact step's equations on an active set (with their
Jacobian) and the maximum-dissipation problem IPOPT guesses the active set from, as named Functions.
The method is in the README ("Frictional pullout"); the solver that uses this is :mod:`.friction_step`.
"""

from __future__ import annotations

from functools import lru_cache

import casadi as ca
import numpy as np

from ..model.contact import phalanx_gaps
from ..model.design import design_size
from ..model.phalanx import unpack
from ..statics.kernels import Packed
from ..statics.potential import potential

IPOPT_TOL = 1e-10  # the active-set guess; every answer is then solved exactly and checked


def wrap_angle(a):
    """``a`` wrapped to (−π, π] (symbolic)."""
    return ca.atan2(ca.sin(a), ca.cos(a))


class FrictionSystem:
    """CasADi model of a hand + free object for one finger structure ``ns`` (phalanges per finger).

    Unknowns ``z = [q_1 (n_1), …, q_F (n_F), x, y, φ]`` (Nz = Σn + 3); contacts ``c = 0..C−1``:
    finger phalanges in order, then the palm (C = Σn + 1).
    Parameters ``P = [design_1, …, design_F, tendon, R, load (2), s_f,prev (C), α_prev (C), φ_prev]``.
    """

    def __init__(self, ns: tuple):
        self.ns = ns
        self.F = len(ns)
        Nq = self.Nq = int(sum(ns))
        Nz = self.Nz = Nq + 3
        C = self.C = Nq + 1
        self.offsets = np.r_[0, np.cumsum(ns)].astype(int)
        z = ca.SX.sym("z", Nz)
        D = [ca.SX.sym(f"design{f}", design_size(n)) for f, n in enumerate(ns)]
        ft, R = ca.SX.sym("tendon"), ca.SX.sym("R")
        load = ca.SX.sym("load", 2)
        sf_prev, al_prev, phi_prev = ca.SX.sym("sf_prev", C), ca.SX.sym("al_prev", C), ca.SX.sym("phi_prev")
        P = ca.vertcat(*D, ft, R, load, sf_prev, al_prev, phi_prev)
        pos, phi = z[Nq : Nq + 2], z[Nq + 2]
        obj = ca.vertcat(pos, R)
        V = 0
        gaps, sfs, als, normals, points, us, vs, phis = [], [], [], [], [], [], [], []
        for f, n in enumerate(ns):
            q = z[self.offsets[f] : self.offsets[f + 1]]
            V = V + potential(q, D[f], ft, n)
            geo = phalanx_gaps(q, D[f], obj, n)
            pd_ = unpack(D[f], n)
            for i in range(n):
                nrm = geo["normal"][:, i]
                t, v, psi = geo["t"][i], geo["v"][i], geo["phi"][i]
                psi_w = ca.if_else(psi < -np.pi / 2, psi + 2 * np.pi, psi)
                dorsal_pad = ca.logic_and(v < 0, ca.logic_and(t > 0, t < 1))
                h = ca.if_else(dorsal_pad, 2 - t, t)
                # arc length along the capsule boundary, in the direction of t = rot(-90°) n
                sfs.append(pd_["mirror"] * (pd_["links"][i] * h + pd_["pad_radius"] * (np.pi / 2 - psi_w)))
                als.append(ca.atan2(-nrm[1], -nrm[0]))
                gaps.append(geo["gap"][i])
                normals.append(nrm)
                points.append(geo["point"][:, i])
            us.append(geo["u"])
            vs.append(geo["v"])
            phis.append(geo["phi"])
        # palm: the half-plane y <= 0, normal +y, tangent +x
        gaps.append(pos[1] - R)
        sfs.append(pos[0])
        als.append(ca.SX(-np.pi / 2))
        normals.append(ca.vertcat(0, 1))
        points.append(ca.vertcat(pos[0], 0))
        gap = ca.vertcat(*gaps)
        s_f = ca.vertcat(*sfs)
        alpha = ca.vertcat(*als)
        delta = (s_f - sf_prev) - R * (wrap_angle(alpha - al_prev) - (phi - phi_prev))
        Pi = V - ca.dot(load, pos)
        self.contact_phalanx = np.r_[np.arange(Nq), -1]
        self.geometry_names = ("gap", "delta", "s_f", "alpha", "normal", "point", "u", "v", "phi")
        self.build_step(
            "_".join(map(str, ns)),
            z,
            P,
            Pi,
            gap,
            delta,
            [s_f, alpha, ca.horzcat(*normals), ca.horzcat(*points)] + [ca.vertcat(*x) for x in (us, vs, phis)],
        )

    def build_step(self, name: str, z, P, Pi, gap, delta, rest: list, compile: bool = True) -> None:
        """The named Functions of a model: its geometry (``gap``, ``delta`` and ``rest``, named
        :attr:`geometry_names`), the exact step's equations on an active set with their Jacobian,
        and the maximum-dissipation problem; ``Pi`` is the potential with the load's work.
        ``compile``: as C kernels (else CasADi's virtual machine)."""
        Nz, C = self.Nz, self.C
        self.P_size = int(P.numel())
        self.geometry = Packed(
            ca.Function("fr_geometry_" + name, [z, P], [gap, delta, *rest], ["z", "P"], list(self.geometry_names)),
            matrices=("normal", "point"),
            compile=compile,
        )
        # ---- exact step on an active set -------------------------------------------------
        lam, tau, nu = ca.SX.sym("lam", C), ca.SX.sym("tau", C), ca.SX.sym("nu", Nz)
        mu, active, stick, sgn = (ca.SX.sym(k, C) for k in ("mu", "active", "stick", "sgn"))
        bmask, bval = ca.SX.sym("bmask", Nz), ca.SX.sym("bval", Nz)
        zeta = stick * tau + (1 - stick) * active * mu * sgn * lam
        stat = ca.gradient(Pi, z) - ca.jacobian(gap, z).T @ lam + ca.jacobian(delta, z).T @ zeta - nu
        e2 = active * gap + (1 - active) * lam
        e3 = stick * delta + (1 - stick) * tau
        e4 = bmask * (z - bval) + (1 - bmask) * nu
        E = ca.vertcat(stat, e2, e3, e4)
        y = ca.vertcat(z, lam, tau, nu)
        self.Ny = int(y.numel())
        self.kkt = Packed(
            ca.Function(
                "fr_kkt_" + name,
                [y, P, mu, active, stick, sgn, bmask, bval],
                [E, ca.jacobian(E, y)],
                ["y", "P", "mu", "active", "stick", "sgn", "bmask", "bval"],
                ["E", "J"],
            ),
            matrices=("J",),
            compile=compile,
        )
        # ---- maximum-dissipation (Tresca) problem for IPOPT ------------------------------
        pp, mm = ca.SX.sym("pp", C), ca.SX.sym("mm", C)
        w = ca.SX.sym("w", C)
        x = ca.vertcat(z, pp, mm)
        nlp = {"x": x, "p": ca.vertcat(P, w), "f": Pi + ca.dot(w, pp + mm), "g": ca.vertcat(gap, delta - pp + mm)}
        self.ipopt = ca.nlpsol(
            "fr_step",
            "ipopt",
            nlp,
            {
                "print_time": False,
                "ipopt.print_level": 0,
                "ipopt.sb": "yes",
                "ipopt.tol": IPOPT_TOL,
                "ipopt.max_iter": 300,
                "ipopt.mu_strategy": "adaptive",
                "ipopt.bound_relax_factor": 0.0,
            },
        )

    def call(self, packed: Packed, *cols) -> list:
        """``packed`` evaluated at the concatenation of ``cols``, split into its outputs."""
        y = np.asarray(packed.fn(np.concatenate([np.ravel(c) for c in cols])))
        return packed.split(y.reshape(-1, 1))


@lru_cache(maxsize=8)
def friction_system(ns: tuple) -> FrictionSystem:
    """The model of a hand whose fingers have ``ns`` phalanges, built once per structure."""
    return FrictionSystem(ns)
