"""Contact forces of a wedged grasp: a linear programme at a fixed posture (frictional pullout).

Where stuck contacts over-determine a locked finger's posture, the exact step's forces are not
unique and Newton's active-set corrections can cycle; at the posture reached, the equilibrium is
linear in the forces, and scipy's HiGHS finds forces that satisfy the cones, the stops and the brakes.
"""

from __future__ import annotations

import numpy as np


def wedged_forces(solver, z, P, masks, ref, locked, load_vec, s, z_prev):
    """Contact forces at the fixed posture ``z`` by a linear programme (wedged grasps).

    Where stuck contacts over-determine the posture (a locked finger pressed
    into the object by a stuck contact) the forces are not unique and Newton's
    active-set corrections can cycle.  At the posture the solver reached, the
    equilibrium is linear in the forces: find normal forces λ ≥ 0 on the
    closed contacts, friction ζ in the cones (|ζ| ≤ μλ where stuck, ζ = μλ sign δ
    where slipping), stop torques of the right sign and brake torques within
    their limits (scipy's HiGHS, least total normal force), then remove the LP's
    round-off by a least-squares correction.  Returns a checked StepState or None.

    ``solver`` is the :class:`~finger_opt.analyses.friction_step.StepSolver` of the step (its model,
    coefficients, limits and check).
    """
    from scipy.optimize import linprog

    active, stick, sgn, bmask, bval = masks
    Nz, C = solver.Nz, solver.C
    ones = np.ones(C)
    E, J = solver.sys.call(
        solver.sys.kkt,
        np.r_[z, np.zeros(2 * C + Nz)],
        P,
        solver.mu,
        ones,
        ones,
        np.zeros(C),
        np.zeros(Nz),
        np.zeros(Nz),
    )
    gradPi = E.ravel()[:Nz]
    J = J[0]
    Jg_T = -J[:Nz, Nz : Nz + C]  # columns: ∇g_c
    Jd_T = J[:Nz, Nz + C : Nz + 2 * C]  # columns: ∇δ_c
    A_c = np.flatnonzero(active > 0.5)
    B = np.flatnonzero(bmask > 0.5)
    nA, nB = A_c.size, B.size
    if nA == 0:
        return None
    # unknowns [λ_A, ζ_A, ν_B]; gradΠ − Σ λ ∇g + Σ ζ ∇δ − ν = 0
    A_eq = np.hstack([-Jg_T[:, A_c], Jd_T[:, A_c], -np.eye(Nz)[:, B]])
    b_eq = -gradPi
    A_ub, b_ub = [], []
    for k, c in enumerate(A_c):
        if stick[c] > 0.5:
            for sign in (1.0, -1.0):
                row = np.zeros(2 * nA + nB)
                row[nA + k], row[k] = sign, -solver.mu[c]
                A_ub.append(row)
                b_ub.append(0.0)
        else:
            row = np.zeros(2 * nA + nB)
            row[nA + k], row[k] = 1.0, -solver.mu[c] * sgn[c]
            A_eq = np.vstack([A_eq, row])
            b_eq = np.r_[b_eq, 0.0]

    def solve(brake_bounds: bool):
        bounds = [(0, None)] * nA + [(None, None)] * nA
        for j in B:
            if locked[j]:
                lim = solver.limit[j]
                bounds.append((-lim, lim) if brake_bounds and np.isfinite(lim) else (None, None))
            elif abs(bval[j] - solver.lo[j]) <= 1e-12:
                bounds.append((0, None))
            elif abs(bval[j] - solver.hi[j]) <= 1e-12:
                bounds.append((None, 0))
            else:
                bounds.append((None, None))
        cost = np.r_[np.ones(nA), np.zeros(nA + nB)]
        return linprog(
            cost,
            A_ub=np.array(A_ub) if A_ub else None,
            b_ub=np.array(b_ub) if b_ub else None,
            A_eq=A_eq,
            b_eq=b_eq,
            bounds=bounds,
            method="highs",
            options={"primal_feasibility_tolerance": 1e-10, "dual_feasibility_tolerance": 1e-10},
        )

    # forces the brakes can hold if there are any; else any forces, and the brake that
    # cannot hold is released by the caller (it slips)
    res = solve(True)
    if res.status != 0 and np.isfinite(solver.limit[B]).any():
        res = solve(False)
    if res.status != 0:
        return None
    m = res.x + np.linalg.lstsq(A_eq, b_eq - A_eq @ res.x, rcond=None)[0]
    lam, tau, nu = np.zeros(C), np.zeros(C), np.zeros(Nz)
    lam[A_c], nu[B] = m[:nA], m[2 * nA :]
    tau[A_c] = np.where(stick[A_c] > 0.5, m[nA : 2 * nA], 0.0)
    y = np.r_[z, lam, tau, nu]
    st, _why = solver.accept(y, P, masks, ref, load_vec, s, z_prev)
    return st
