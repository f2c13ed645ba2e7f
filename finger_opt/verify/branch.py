"""Is a posture an equilibrium of finger-opt's model?  The check behind a "branch" diagnosis.

Where MuJoCo settles a finger elsewhere than finger-opt, there are two
possibilities: the exported model is not finger-opt's model (a bug of the
export or of MuJoCo's approximations), or both models have several stable
equilibria and the two processes reached different ones.  This module decides
which, with finger-opt's own statics: at MuJoCo's posture it finds the
non-negative contact forces (on the phalanges that touch the object there)
and the stop and lock torques (each pushing the way its stop can) that best
satisfy eq. 25, by bounded least squares, and reports what is left.  A
residual at the level of MuJoCo's soft constraints means MuJoCo's state *is*
an equilibrium of finger-opt's model: a different branch, not a different
physics.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import lsq_linear

from ..model.design import FingerDesign, design_vector
from ..model.finger import finger_functions
from ..statics.residual import joint_load_function

CONTACT_GAP = 1e-5  # m: a phalanx this close to the object may carry a contact force
AT_STOP = 1e-4  # rad: a joint this close to a limit may carry a stop torque
RESIDUAL_TOL = 1e-5  # N·m: eq. 25 left over at a soft-constraint equilibrium (measured ≤ 1e-6)


@dataclass(frozen=True)
class PostureCheck:
    """Eq. 25 at a given posture with the best admissible forces.

    Attributes
    ----------
    residual : float
        Largest joint residual of eq. 25 [N·m].
    normal_force : ndarray, shape (n,)
        Contact normal force per phalanx [N] (0 where the phalanx does not touch).
    hold : ndarray, shape (n,)
        Stop or lock torque per joint in eq. 25's sense [N·m].
    gap : ndarray, shape (n,)
        Phalanx–object gaps of finger-opt's geometry at the posture [m].
    force_on_object : ndarray, shape (2,)
        [N]
    """

    residual: float
    normal_force: np.ndarray
    hold: np.ndarray
    gap: np.ndarray
    force_on_object: np.ndarray

    @property
    def is_equilibrium(self) -> bool:
        return bool(self.residual <= RESIDUAL_TOL and np.min(self.gap) >= -CONTACT_GAP)


def check_posture(
    design: FingerDesign, object_center, object_radius: float, tendon: float, q, locked=None
) -> PostureCheck:
    """The best eq. 25 balance of ``design`` at posture ``q`` [rad] against the fixed object.

    Parameters
    ----------
    design : FingerDesign
    object_center : array_like, shape (2,)
        [m]
    object_radius : float
        [m]
    tendon : float
        [N]
    q : array_like, shape (n,)
        [rad]
    locked : array_like, shape (n,), optional
        Locked angles [rad] (NaN free); a locked joint's torque has either sign.
    """
    n = design.n
    q = np.asarray(q, float)
    dv = design_vector(design)
    obj = np.r_[np.asarray(object_center, float), object_radius]
    geo = finger_functions(n).phalanx_gaps(q=q, design=dv, object=obj)
    gap = np.asarray(geo["gap"]).ravel()
    u, v, phi = (np.asarray(geo[k]).ravel() for k in ("u", "v", "phi"))
    jl = joint_load_function(n)(q=q, design=dv, u=u, v=v, phi=phi, f_tendon=tendon)
    b = np.asarray(jl["hold_free"]).ravel()
    JR = np.asarray(jl["JR"])
    lk = np.full(n, np.nan) if locked is None else np.asarray(locked, float)
    touching = np.flatnonzero(gap <= CONTACT_GAP)
    cols, lo, hi = [], [], []
    for j in touching:  # normal forces on the object, ≥ 0
        cols.append(JR[:, 2 * j])
        lo.append(0.0)
        hi.append(np.inf)
    holds = []
    for j in range(n):  # stops push one way; locks either way
        at_lo = abs(q[j] - design.lower[j]) <= AT_STOP
        at_hi = abs(q[j] - design.upper[j]) <= AT_STOP
        if np.isfinite(lk[j]) or at_lo or at_hi:
            e = np.zeros(n)
            e[j] = 1.0
            cols.append(e)
            lo.append(-np.inf if (np.isfinite(lk[j]) or at_lo) else 0.0)
            hi.append(np.inf if (np.isfinite(lk[j]) or at_hi) else 0.0)
            holds.append(j)
    lam = np.zeros(n)
    hold = np.zeros(n)
    if cols:
        A = np.column_stack(cols)
        sol = lsq_linear(A, b, bounds=(np.array(lo), np.array(hi)), method="bvls", tol=1e-14)
        x = sol.x
        lam[touching] = x[: touching.size]
        hold[holds] = x[touching.size :]
        res = b - A @ x
    else:
        res = b
    normal = np.asarray(geo["normal"])
    return PostureCheck(float(np.max(np.abs(res))), lam, hold, gap, normal @ lam)
