"""The frictionless pullout's equilibria of a free shaped object: the 3×3 wrench balance (design §4).

A shaped object under the load ``s u`` is at rest where the hand's force and moment and the load
balance, with the palm pushing where it rests on it:

    (f_hand, m_hand) + s (u, 0) + Σ_i λ_i (0, 1, (R(θ) ξ_i)_x) = 0,   λ_i ≥ 0,

one palm candidate per object vertex (:func:`~.free_object.palm_support`).  Newton's method runs in
the coordinates the palm leaves free: ``(x, y, θ)`` off the palm; ``x`` and the roll about the one
vertex on it (``y`` follows ``θ``); ``x`` alone with a face flat on it.  In each, the residual is the
generalised force along those coordinates (``ρ_g θ`` for a turn, :func:`~.free_object.gyration_radius`,
so every component is a force) with central differences of the exact hand force and moment; a
converged point is kept where the palm's reactions are ≥ 0 and the hand's stiffness on the free
coordinates is negative definite (stable).  Where Newton fails (a jump of the hand's force) the
object follows eq. 33 on its pose under the load to rest (:func:`~.free_object.integrate_pose`).
"""

from __future__ import annotations

import numpy as np

from ..model.finger_object import ObjectPoses
from ..model.shape import Shape
from .field import hand_forces
from .free_object import gyration_radius, integrate_pose, palm_support

FD_STEP = 2e-5  # m (and ρ_g θ): central differences of the hand's force and moment
NEWTON_TOL = 1e-7  # N: generalised-force residual accepted
TRUST = 2e-3  # m: largest Newton step (in x, y, ρ_g θ)
MAX_NEWTON = 25
ON_PALM = 1e-9  # m: a vertex this close to the palm rests on it


class PoseForces:
    """The hand's exact ``[f_x, f_y, m]`` on a shaped object at poses ``(M, 3)``, with a counter;
    also whether some finger touches it."""

    def __init__(self, hand, shape: Shape, tendon: float, options):
        self.hand, self.shape, self.tendon, self.options = hand, shape, tendon, options
        self.count = 0

    def __call__(self, z):
        z = np.atleast_2d(z)
        hf = hand_forces(self.hand, z[:, :2], ObjectPoses(self.shape, z), self.tendon, self.options)
        self.count += z.shape[0]
        touching = hf.contacts.sum(axis=0) > 0
        return np.where(hf.ok[:, None], np.c_[hf.force, hf.moment], np.nan), hf.ok & touching


def _chart(shape: Shape, z: np.ndarray, rho: float):
    """The palm's coordinates at ``z``: ``(T (3, k), pivot)``, ``T``'s columns the free directions in
    ``(x, y, θ)`` per unit of ``(x, y, ρ_g θ)``; ``pivot`` the vertex rolled about (−1: none)."""
    height, lift, arm = palm_support(shape, [z[2]])
    if z[1] > height[0] + ON_PALM:
        return np.eye(3) * np.array([1.0, 1.0, 1.0 / rho]), -1
    on = np.flatnonzero(lift[0] <= ON_PALM)
    if on.size >= 2:
        return np.array([[1.0], [0.0], [0.0]]), -2
    i = int(on[0])
    return np.array([[1.0, 0.0], [0.0, -arm[0, i] / rho], [0.0, 1.0 / rho]]), i


def _retract(shape: Shape, z: np.ndarray, pivot: int) -> np.ndarray:
    """``z`` back on the palm where it rolls on ``pivot`` (or above the palm anywhere)."""
    z = z.copy()
    if pivot >= 0:
        xi = shape.vertices[pivot]
        z[1] = shape.radius - (np.sin(z[2]) * xi[0] + np.cos(z[2]) * xi[1])
    z[1] = max(z[1], palm_support(shape, [z[2]])[0][0])
    return z


def _reactions(shape: Shape, z, G) -> bool:
    """The palm's reactions that balance ``G`` on the vertices resting on it are all ≥ 0."""
    _, lift, arm = palm_support(shape, [z[2]])
    on = np.flatnonzero(lift[0] <= ON_PALM)
    if on.size == 1:
        return -G[1] >= -NEWTON_TOL
    lam = np.linalg.lstsq(np.array([np.ones(on.size), arm[0, on]]), -G[1:3], rcond=None)[0]
    return bool(np.all(lam >= -NEWTON_TOL))


def _newton(forces: PoseForces, z0, s, u, shape: Shape):
    """Equilibria of the wrench balance from ``z0`` (A, 3), batched over the rows; ok only for
    converged, stable equilibria with the object touched and the palm pushing only."""
    rho = gyration_radius(shape)
    z = z0.copy()
    A = z.shape[0]
    done, ok, alive = np.zeros(A, bool), np.zeros(A, bool), np.ones(A, bool)
    h = FD_STEP
    for _ in range(MAX_NEWTON):
        idx = np.flatnonzero(alive & ~done)
        if idx.size == 0:
            break
        charts = [_chart(shape, z[a], rho) for a in idx]
        pts, spans = [], []
        for a, (T, piv) in zip(idx, charts):
            pts.append(z[a])
            for j in range(T.shape[1]):
                pts += [_retract(shape, z[a] + h * T[:, j], piv), _retract(shape, z[a] - h * T[:, j], piv)]
            spans.append(1 + 2 * T.shape[1])
        W, touch = forces(np.array(pts))
        start = 0
        for a, (T, piv), n in zip(idx, charts, spans):
            Wa, ta = W[start : start + n], touch[start]
            start += n
            G = Wa[0] + np.r_[s[a] * u[a], 0.0]
            if not (np.isfinite(Wa).all() and ta):
                alive[a] = False
                continue
            r = T.T @ G
            if piv != -1 and not _reactions(shape, z[a], G):  # the palm would pull: lift off
                T, piv = np.eye(3) * np.array([1.0, 1.0, 1.0 / rho]), -1
                r = T.T @ G
                if n != 7:  # no stencil in these directions: next iteration
                    z[a, 1] += ON_PALM * 2
                    continue
            k = T.shape[1]
            J = np.stack([T.T @ (Wa[1 + 2 * j] - Wa[2 + 2 * j]) / (2 * h) for j in range(k)], axis=1)
            if np.linalg.norm(r) <= NEWTON_TOL * (1.0 + s[a]):
                done[a] = True
                ok[a] = bool(np.all(np.linalg.eigvalsh(0.5 * (J + J.T)) < 0))
                alive[a] = ok[a]
                continue
            with np.errstate(all="ignore"):
                dw = -np.linalg.lstsq(J, r, rcond=None)[0]
            if not np.isfinite(dw).all():
                alive[a] = False
                continue
            dw *= min(1.0, TRUST / max(np.linalg.norm(dw), 1e-300))
            z[a] = _retract(shape, z[a] + T @ dw, piv)
    return z, ok & alive


def free_equilibria(forces: PoseForces, z0, s, u, shape: Shape):
    """Newton where the hand's force and moment are smooth, eq. 33 on the pose to rest where not.

    Parameters
    ----------
    forces : PoseForces
    z0 : ndarray, shape (A, 3)
        Start poses ``[x, y, θ]`` [m, m, rad].
    s : ndarray, shape (A,)
        Loads [N].
    u : ndarray, shape (A, 2)
        Unit pull directions.
    shape : Shape

    Returns
    -------
    (z (A, 3), ok (A,))
    """
    z, ok = _newton(forces, np.asarray(z0, float).copy(), s, u, shape)
    bad = np.flatnonzero(~ok)
    if bad.size:
        tr = integrate_pose(
            lambda p: forces(p)[0], z0[bad], shape, (-10.0, 10.0, 10.0), 2.5e-4, s[bad, None] * u[bad], 400
        )
        rest = tr.outcome == "rest"
        zr = np.c_[tr.end, tr.end_angle]
        if rest.any():
            rest[np.flatnonzero(rest)] = forces(zr[rest])[1]
        z[bad], ok[bad] = zr, rest
    return z, ok


def polished_rest(hand, shape: Shape, tendon: float, z, options=None):
    """The exact rest pose near ``z`` (3,) where eq. 33 stopped (within its rest force): Newton on
    the wrench balance without load.  Returns ``(pose (3,), ok)``; ``ok`` False leaves ``z``."""
    forces = PoseForces(hand, shape, tendon, options)
    zp, ok = _newton(forces, np.asarray(z, float)[None], np.zeros(1), np.zeros((1, 2)), shape)
    return (zp[0], True) if ok[0] else (np.asarray(z, float), False)
