"""Spatial serial fingers from Denavit–Hartenberg parameters (fully actuated, torque-limited).

Used by the grasp-focus analysis for hands like the thesis's Utah/MIT model:
each finger is a base transform in the palm frame followed by DH rows
``A_i = Rot_z(θ_i) Trans_z(d_i) Trans_x(a_i) Rot_x(α_i)``; its contact point
is the end of the chain.  Joints may be coupled linearly to fewer
independent ones, ``θ = C θ_ind`` (the thesis couples the two distal joints,
``θ3 = θ2``).  Forward kinematics and the 3 × m positional Jacobian are named
CasADi Functions; the Jacobian differentiates every joint independently (the
torque each joint must produce, τ = Jᵀ f, is what its limit bounds).
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from functools import cached_property

import casadi as ca
import numpy as np


def _dh(theta, d, a, alpha):
    ct, st = ca.cos(theta), ca.sin(theta)
    ca_, sa = np.cos(alpha), np.sin(alpha)
    return ca.vertcat(
        ca.horzcat(ct, -st * ca_, st * sa, a * ct),
        ca.horzcat(st, ct * ca_, -ct * sa, a * st),
        ca.horzcat(0, sa, ca_, d),
        ca.horzcat(0, 0, 0, 1),
    )


@dataclass(frozen=True)
class SerialFinger:
    """A spatial serial finger (SI).

    Attributes
    ----------
    name : str
    base : ndarray, shape (4, 4)
        Homogeneous transform of the first joint frame in the palm frame.
    dh : ndarray, shape (m, 3)
        ``[d, a, alpha]`` per joint [m, m, rad].
    coupling : ndarray, shape (m, k)
        θ = coupling · θ_independent.
    limits : ndarray, shape (m, 2)
        Joint limits [rad].
    torque_limits : ndarray, shape (m,)
        Largest |τ| each joint produces [N·m].
    """

    name: str
    base: np.ndarray
    dh: np.ndarray
    coupling: np.ndarray
    limits: np.ndarray
    torque_limits: np.ndarray

    @property
    def m(self) -> int:
        return self.dh.shape[0]

    @cached_property
    def functions(self) -> dict[str, ca.Function]:
        """``fk(theta) -> p (3,)`` and ``jacobian(theta) -> J (3, m)``, palm frame."""
        th = ca.SX.sym("theta", self.m)
        # CasADi names must be identifiers; the display name stays as given
        ident = "finger_" + re.sub(r"\W", "_", self.name)
        T = ca.DM(self.base)
        for i in range(self.m):
            T = T @ _dh(th[i], *self.dh[i])
        p = T[0:3, 3]
        return {
            "fk": ca.Function(f"{ident}_fk", [th], [p], ["theta"], ["p"]),
            "jacobian": ca.Function(f"{ident}_jacobian", [th], [ca.jacobian(p, th)], ["theta"], ["J"]),
        }

    def fk(self, theta) -> np.ndarray:
        return np.asarray(self.functions["fk"](theta)).ravel()

    def jacobian(self, theta) -> np.ndarray:
        return np.asarray(self.functions["jacobian"](theta))

    def ik(self, target, guess=None, tol: float = 1e-12, iterations: int = 60):
        """Joint angles (m,) reaching ``target`` (3,) [m] with the coupling, by damped Gauss–Newton.

        Starts from ``guess`` (independent angles) or the middle of the limits;
        returns ``(theta, ok)`` with ``ok`` False when the target is not reached
        or a joint leaves its limits.
        """
        C = self.coupling
        x = np.linalg.lstsq(C, self.limits.mean(axis=1), rcond=None)[0] if guess is None else np.asarray(guess, float)
        target = np.asarray(target, float)
        for _ in range(iterations):
            th = C @ x
            r = self.fk(th) - target
            if np.linalg.norm(r) <= tol:
                break
            Jx = self.jacobian(th) @ C
            x = x - np.linalg.lstsq(Jx, r, rcond=None)[0]
        th = C @ x
        reached = np.linalg.norm(self.fk(th) - target) <= 1e-9
        inside = np.all(th >= self.limits[:, 0] - 1e-9) and np.all(th <= self.limits[:, 1] + 1e-9)
        return th, bool(reached and inside)
