"""Unrolled LDLᵀ factorisation of small symmetric matrices, symbolic (CasADi SX).

The solver's Newton matrices are n×n for an n-phalanx finger; unrolled without pivoting they cost
under half the instructions of ``ca.solve``'s QR.  Convexity is tested by the pivots (Sylvester's
criterion), which accepts exactly the positive-definite matrices.
"""

from __future__ import annotations

import casadi as ca


def ldl(H: ca.SX, n: int, threshold: ca.SX | None = None):
    """Unrolled LDLᵀ factorisation of symmetric ``H`` (n×n) without pivoting:
    ``L`` (lists, unit lower triangle), ``D`` (pivots) and, with ``threshold``,
    ``ok`` = 1 where every pivot exceeds it (failed pivots are replaced by 1 to
    keep later divisions finite; the answer is 0 already)."""
    L = [[None] * n for _ in range(n)]
    D = []
    ok = 1
    for j in range(n):
        dj = H[j, j] - sum((L[j][k] ** 2 * D[k] for k in range(j)), 0)
        if threshold is not None:
            ok = ok * (dj > threshold)
            dj = ca.if_else(dj > threshold, dj, 1)
        D.append(dj)
        for i in range(j + 1, n):
            L[i][j] = (H[i, j] - sum((L[i][k] * L[j][k] * D[k] for k in range(j)), 0)) / dj
    return L, D, ok


def ldl_pivots_ok(H: ca.SX, n: int, threshold: ca.SX) -> ca.SX:
    """1 where every LDLᵀ pivot of symmetric ``H`` (n×n) exceeds ``threshold``, else 0."""
    return ldl(H, n, threshold)[2]


def spd_solve(H: ca.SX, b: ca.SX, n: int) -> ca.SX:
    """``H⁻¹ b`` for symmetric positive-definite ``H`` (n×n) by an unrolled LDLᵀ
    factorisation without pivoting: under half the instructions of ``ca.solve``'s
    QR.  Every Newton matrix of the descent is positive definite by construction
    (see :func:`finger_opt.statics.descent.descent_block`), so no pivoting is needed."""
    L, D, _ = ldl(H, n)
    y = []
    for i in range(n):  # L y = b
        y.append(b[i] - sum((L[i][k] * y[k] for k in range(i)), 0))
    x = [None] * n
    for i in reversed(range(n)):  # D Lᵀ x = y
        x[i] = y[i] / D[i] - sum((L[k][i] * x[k] for k in range(i + 1, n)), 0)
    return ca.vertcat(*x)


def finite_or_zero(x: ca.SX) -> ca.SX:
    # NaN compares false, so NaN and ±inf both become 0.
    return ca.if_else(ca.fabs(x) < ca.inf, x, 0)
