"""A three-contact planar grasp of a circle and its contact forces (Zayas 1992, ch. III, eqs. 3.5–3.11).

Conventions (the thesis's, body frame B of the object section, x right, y up)
----------------------------------------------------------------------------
* Contact j sits at ``p_j = r_c (−sin ψ_j, cos ψ_j)``: ψ is measured from +y,
  counter-clockwise.  Its frame: tangent ``x_C = (−cos ψ, −sin ψ)``, inward
  normal ``z_C = (sin ψ, −cos ψ)``; the force the finger applies to the object
  is ``f_j = X_j x_C + Z_j z_C``, so ``Z_j > 0`` pushes.
* ``M_Bz`` is the external moment on the object about +z, positive
  counter-clockwise; the fingers' balancing tangential forces satisfy
  ``r_c Σ X_jE = −M_Bz`` (eq. 3.5).
* ``m_g`` is the sum of the three internal force magnitudes (eq. 3.8).

Forces (eqs. 3.5–3.11)
----------------------
The particular solution balances the moment with tangential forces only
(a 3 × 3 solve).  The homogeneous solution is the internal force system whose
lines of action pass through the focus ``g`` — for each contact
``(x_g sin ψ − y_g cos ψ + r_c) X + (x_g cos ψ + y_g sin ψ) Z = 0`` (the printed
eq. 3.9 drops ``+ r_c``; the program has it) — with zero resultant force and
moment: a 6 × 6 system of rank 5 whose null vector is computed, at every focus
at once, as the generalised cross product (signed 5 × 5 minors) of the five
rows the thesis's program keeps.  It is scaled so the magnitudes sum to
``m_g`` with ``Z_2 > 0`` (the program's sign; inside the contact triangle all
three normals then push).  Per contact: code 3 separating (``Z ≤ 0``), 2
slipping (``|X| ≥ μ Z``), 1 stable; the focus's code is ``100 c0 + 10 c1 + c2``
and the *stable region* is code 111.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


def particular_forces(psi, moment: float, radius: float) -> np.ndarray:
    """Tangential forces X_jE (3,) [N] balancing ``moment`` [N·m] (eqs. 3.5–3.7)."""
    psi = np.asarray(psi, float)
    A = np.array([np.cos(psi), np.sin(psi), np.full(3, -radius)])
    return np.linalg.solve(A, np.array([0.0, 0.0, moment]))


def internal_forces(psi, xg, yg, grasp_force: float, radius: float):
    """Internal forces through the focus (x_g, y_g) [m], magnitudes summing to ``grasp_force``.

    Returns ``X, Z`` of shape (G, 3) [N]; NaN where the focus makes the system
    degenerate (on a line through two contacts, for instance).
    """
    psi = np.asarray(psi, float)
    xg = np.atleast_1d(np.asarray(xg, float)).ravel()
    yg = np.atleast_1d(np.asarray(yg, float)).ravel()
    G = xg.size
    c, s = np.cos(psi), np.sin(psi)
    rows = np.zeros((G, 5, 6))
    rows[:, 0, 0::2], rows[:, 0, 1::2] = -c, s  # Σ f · x_B = 0
    rows[:, 1, 0::2], rows[:, 1, 1::2] = -s, -c  # Σ f · y_B = 0
    rows[:, 2, 0::2] = 1.0  # moment: Σ X = 0
    for r_, j in ((3, 1), (4, 2)):  # lines of contacts 1, 2 through g
        rows[:, r_, 2 * j] = xg * s[j] - yg * c[j] + radius
        rows[:, r_, 2 * j + 1] = xg * c[j] + yg * s[j]
    # null vector of the 5 × 6 system: v_k = (−1)^k det(rows without column k)
    v = np.stack([(-1) ** k * np.linalg.det(np.delete(rows, k, axis=2)) for k in range(6)], axis=1)
    X, Z = v[:, 0::2], v[:, 1::2]
    total = np.hypot(X, Z).sum(axis=1)
    sign = np.where(Z[:, 2] < 0, -1.0, 1.0)
    with np.errstate(divide="ignore", invalid="ignore"):
        scale = np.where(total > 1e-300, grasp_force * sign / total, np.nan)
    return X * scale[:, None], Z * scale[:, None]


def contact_codes(X, Z, mu: float) -> np.ndarray:
    """Per contact 1 stable, 2 slipping, 3 separating; (G, 3) of int (0 where undefined)."""
    code = np.where(Z <= 0, 3, np.where(np.abs(X) >= mu * Z, 2, 1))
    return np.where(np.isfinite(X) & np.isfinite(Z), code, 0)


@dataclass(frozen=True)
class Grasp:
    """A three-contact planar grasp of a circle.

    Attributes
    ----------
    radius : float
        r_c [m].
    angles : ndarray, shape (3,)
        ψ_j [rad].
    friction : float
        μ.
    moment : float
        M_Bz [N·m], counter-clockwise positive.
    grasp_force : float
        m_g [N].
    """

    radius: float
    angles: np.ndarray
    friction: float
    moment: float
    grasp_force: float

    @property
    def c_map(self) -> float:
        """M_Bz / (m_g r_c)."""
        return self.moment / (self.grasp_force * self.radius)

    def contact_points(self) -> np.ndarray:
        """(3, 2) body frame [m]."""
        return self.radius * np.c_[-np.sin(self.angles), np.cos(self.angles)]

    def forces(self, xg, yg):
        """Total ``X, Z`` (G, 3) [N] for foci (x_g, y_g) [m]."""
        XE = particular_forces(self.angles, self.moment, self.radius)
        Xi, Zi = internal_forces(self.angles, xg, yg, self.grasp_force, self.radius)
        return Xi + XE[None, :], Zi


def focus_grid(radius: float, half_width_radii: float, points: int) -> np.ndarray:
    """Square grid coordinates [m]: ``points`` from −w to +w, w = half_width_radii · r_c."""
    w = half_width_radii * radius
    return np.linspace(-w, w, int(points))
