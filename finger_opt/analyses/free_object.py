"""A free shaped object that turns as well as moves: eq. 33 on its pose ``(x, y, θ)`` (design §4).

Eq. 33 moves the object along the resultant force with unit mobility.  A shape that is not a
circle also feels the hand's moment about its centre (``HandForces.moment``), and a free one turns:

    (ẋ, ẏ) = f_hand + f_ext,      θ̇ = m_hand / ρ_g²,

with ``ρ_g`` the radius of gyration of the uniform shape about its centre (:func:`gyration_radius`).
This is a modelling choice: quasi-static trajectories need a rotational mobility, and the mobility of
a uniform body per unit mass, ``1`` for translation and ``1/ρ_g²`` for rotation, is the planar
analogue of eq. 33's.  It fixes the path the object takes between equilibria (how far it slides
while it turns), never where it may rest: rest is ``f = 0`` and ``m = 0`` whatever the mobility.
In the coordinates ``(x, y, ρ_g θ)`` the motion is the generalised force ``(f_x, f_y, m/ρ_g)``
with unit mobility, and the step rule of :func:`~.acquisition.integrate` applies to it unchanged.

The palm is one candidate contact per object vertex against ``y ≤ 0`` (:func:`palm_support`):
``g_i = y + (R(θ) ξ_i)_y − r ≥ 0``, gradient ``(0, 1, (R(θ) ξ_i)_x)``.  On the palm the motion loses
the part into the palm by the palm's own reaction: a force along the active vertices' normals
(``λ ≥ 0``, one per vertex, at most two on a face) through the mobility, the projection of
:func:`_palm_projection`.  A vertex alone on the palm lets the object tip about it; a face flat on
the palm lets it slide only.

Every force is an exact equilibrium of every finger at the object's pose, batched over the
trajectories (:class:`PoseVelocity`).  A circle never turns (its moment is 0), so it is not
integrated here: the circle's analyses keep eq. 33 on ``(x, y)``.
"""

from __future__ import annotations

import math

import numpy as np

from ..model.finger_object import ObjectPoses
from ..model.hand import Hand
from ..model.shape import Shape
from ..statics.equilibrium import SolverOptions
from .field import hand_forces
from .trajectories import Trajectories

# Chords per quarter turn of a rounded corner in the moment of area (relative error below 1e-6).
ARC_CHORDS = 256
# A palm vertex within this fraction of the step of the palm is held by it (a face's second
# corner, as the face comes flat).
PALM_TOL = 1e-3


def gyration_radius(shape: Shape) -> float:
    """Radius of gyration of the uniform rounded polygon about its centre [m]: ``√(J / A)``.

    ``J`` and ``A`` are the polar moment and the area of the grown outline (its corner arcs as
    ``ARC_CHORDS`` chords a quarter turn), about the origin of the object frame (the centre the
    pose and the hand's moment refer to).  A circle of radius ``R``: ``R / √2``.
    """
    core, r = np.asarray(shape.vertices, float), float(shape.radius)
    if core.shape[0] == 1:
        return math.hypot(*core[0], r / math.sqrt(2)) if r > 0 else float(np.hypot(*core[0]))
    pts = []
    k = core.shape[0]
    for i in range(k):
        p, a, b = core[i], core[i - 1], core[(i + 1) % k]
        n0 = _outward(p - a)  # normal of the edge into the vertex
        n1 = _outward(b - p)  # of the edge out of it
        a0, a1 = math.atan2(n0[1], n0[0]), math.atan2(n1[1], n1[0])
        a1 = a1 if a1 >= a0 else a1 + 2 * math.pi
        m = max(1, int(math.ceil((a1 - a0) / (math.pi / 2) * ARC_CHORDS))) if r > 0 else 0
        for t in np.linspace(a0, a1, m + 1):
            pts.append(p + r * np.array([math.cos(t), math.sin(t)]))
    P = np.array(pts)
    x, y = P[:, 0], P[:, 1]
    xn, yn = np.roll(x, -1), np.roll(y, -1)
    c = x * yn - xn * y
    area = c.sum() / 2
    J = (c * (x * x + x * xn + xn * xn + y * y + y * yn + yn * yn)).sum() / 12
    return math.sqrt(J / area)


def _outward(e: np.ndarray) -> np.ndarray:
    """Outward unit normal of a counter-clockwise edge ``e``."""
    return np.array([e[1], -e[0]]) / math.hypot(*e)


def palm_support(shape: Shape, angles) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The palm's candidates at each angle: ``(height (N,), lift (N, k), arm (N, k))`` [m].

    ``height``: the object's centre on the palm at that angle, ``r − min_i (R(θ) ξ_i)_y``;
    ``lift[:, i]``: how far vertex ``i`` is above the palm when the centre is at ``height``;
    ``arm[:, i] = (R(θ) ξ_i)_x``, the vertex's lever about the centre (``∂g_i/∂θ``).
    """
    th = np.atleast_1d(np.asarray(angles, float))
    xi = np.asarray(shape.vertices, float)
    c, s = np.cos(th)[:, None], np.sin(th)[:, None]
    low = s * xi[:, 0] + c * xi[:, 1]  # (R ξ_i)_y
    arm = c * xi[:, 0] - s * xi[:, 1]  # (R ξ_i)_x
    m = low.min(axis=1)
    height = shape.radius - m
    for _ in range(4):  # not below the palm in the solver's own rounding (palm_clearance's sum)
        under = (height[:, None] + s * xi[:, 0] + c * xi[:, 1]).min(axis=1) - shape.radius < 0
        if not under.any():
            break
        height = np.where(under, np.nextafter(height, np.inf), height)
    return height, low - m[:, None], arm


class PoseVelocity:
    """The hand's force and moment on a shaped object at the poses asked for, ``(M, 3) → (M, 3)``
    ``[f_x, f_y, m]`` [N, N, N·m] (NaN where some finger's solve failed or the pose is invalid):
    one batch of exact equilibria per call."""

    def __init__(self, hand: Hand, shape: Shape, tendon: float, options: SolverOptions | None = None):
        self.hand, self.shape, self.tendon, self.options = hand, shape, tendon, options

    def __call__(self, poses: np.ndarray) -> np.ndarray:
        poses = np.atleast_2d(np.asarray(poses, float))
        hf = hand_forces(self.hand, poses[:, :2], ObjectPoses(self.shape, poses), self.tendon, self.options)
        out = np.c_[hf.force, hf.moment]
        return np.where(hf.ok[:, None], out, np.nan)


def _palm_projection(v: np.ndarray, arms: np.ndarray) -> np.ndarray:
    """``v`` (3,) in ``(x, y, ρ_g θ)`` less what the palm's reaction at the active vertices takes.

    ``arms`` (a,) are the active vertices' ``(R ξ_i)_x / ρ_g`` (a ≤ 2): each vertex's constraint
    normal is ``n_i = (0, 1, arm_i)``.  The reaction ``N λ`` (``λ ≥ 0``) leaves ``v + N λ`` with no
    component into any of them (``n_iᵀ (v + N λ) ≥ 0``, complementary): the one vertex whose
    projection keeps every other clear, else both (a face flat on the palm)."""
    N = np.array([[0.0, 1.0, a] for a in arms])
    into = N @ v
    if (into >= 0).all():
        return v
    for i in np.argsort(into):
        if into[i] >= 0:
            break
        w = v - into[i] / (N[i] @ N[i]) * N[i]
        if (N @ w >= -1e-12 * np.linalg.norm(v)).all():
            return w
    lam, *_ = np.linalg.lstsq(N @ N.T, -into, rcond=None)
    return v + N.T @ np.maximum(lam, 0.0)


def _until_flat(shape: Shape, angles, turns, lowest) -> np.ndarray:
    """The fraction (N,) of each step that a shape rolling on the palm on vertex ``lowest`` may
    take: 1, or where the next vertex reaches the palm (the face between them flat), so that the
    step ends on the face instead of rocking across it."""
    xi = np.asarray(shape.vertices, float)
    k = xi.shape[0]
    frac = np.ones(len(angles))
    for r, (th, dth, i) in enumerate(zip(angles, turns, lowest)):
        if dth == 0.0:
            continue
        # turning counter-clockwise brings the vertex before i down to the palm, clockwise the one after
        j = (i - 1) % k if dth > 0 else (i + 1) % k
        e = xi[j] - xi[i]
        flat = math.atan2(-e[1], e[0])  # R(θ) e horizontal: sin θ e_x + cos θ e_y = 0
        t = ((flat - th) % math.pi) / dth if dth > 0 else -((th - flat) % math.pi) / dth
        if 1e-12 < t < 1.0:  # (0: the face is flat now, and the step turns away from it)
            frac[r] = t
    return frac


def _until_landing(shape: Shape, z, dz, iterations: int = 40) -> np.ndarray:
    """The fraction (N,) of each step ``dz`` from ``z`` (N, 3) before the object first touches the
    palm (1 where it does not reach it): bisection on the palm clearance along the step."""

    def clearance(t):
        p = z + t[:, None] * dz
        return p[:, 1] - palm_support(shape, p[:, 2])[0]

    one = np.ones(len(z))
    lands = clearance(one) < 0
    lo, hi = np.zeros(len(z)), one.copy()
    lo[~lands] = 1.0
    for _ in range(iterations):
        if not lands.any():
            break
        mid = 0.5 * (lo + hi)
        below = clearance(mid) < 0
        hi = np.where(lands & below, mid, hi)
        lo = np.where(lands & ~below, mid, lo)
    return np.where(lands, lo, 1.0)


def integrate_pose(
    velocity,
    starts,
    shape: Shape,
    bounds,
    step: float,
    f_ext=(0.0, 0.0),
    max_steps: int = 4000,
    force_scale: float | None = None,
    rest_force: float | None = None,
    keep_paths=None,
) -> Trajectories:
    """Eq. 33 on the pose ``(x, y, θ)`` of a free shaped object from every start at once.

    The step rule is :func:`~.acquisition.integrate`'s on the generalised force
    ``(f_x, f_y, m/ρ_g)`` in ``(x, y, ρ_g θ)``: a step of ``min(step, τ |f|)`` with
    ``τ = step / (0.05 force_scale)``, rest where ``|f| ≤ rest_force`` or where the pose stays within
    one step of where it was 40 steps earlier.  On the palm the palm's reaction is removed
    (:func:`_palm_projection`) and after the step the centre is kept at or above the palm height of
    the new angle.

    Parameters
    ----------
    velocity : callable
        ``(M, 3) poses -> (M, 3) [f_x, f_y, m]`` [N, N·m], NaN where invalid (:class:`PoseVelocity`).
    starts : array_like, shape (M, 3)
        ``[x, y, θ]`` [m, m, rad].
    shape : Shape
        The object (its core and radius; its own pose is ignored).
    bounds : (xmin, xmax, ymax)
        The workspace of the centre [m] (below, the palm).
    step, f_ext, max_steps, force_scale, rest_force, keep_paths
        As :func:`~.acquisition.integrate` (``f_ext`` (2,) or (M, 2), at the centre).

    Returns
    -------
    Trajectories
        Positions in ``paths``/``end``, the angles in ``path_angles``/``end_angle`` [rad].
    """
    z = np.array(starts, float, copy=True).reshape(-1, 3)
    M = z.shape[0]
    rho = gyration_radius(shape)
    f_ext = np.broadcast_to(np.asarray(f_ext, float), (M, 2))
    keep = np.arange(M) if keep_paths is None else np.unique(np.asarray(keep_paths, int))
    z[:, 1] = np.maximum(z[:, 1], palm_support(shape, z[:, 2])[0])
    trail = [z[keep].copy()]
    last = np.zeros(keep.size, int)
    outcome = np.array(["max_steps"] * M, dtype=object)
    active = np.ones(M, bool)
    scaled = np.array([1.0, 1.0, rho])  # (x, y, θ) -> (x, y, ρ_g θ)
    anchor = z * scaled
    window = 40
    xmin, xmax, ymax = bounds
    tau = None
    for k in range(max_steps):
        idx = np.flatnonzero(active)
        if idx.size == 0:
            break
        raw = velocity(z[idx])
        v = np.c_[raw[:, :2] + f_ext[idx], raw[:, 2] / rho]
        if tau is None:
            scale = force_scale or float(np.nanmax(np.linalg.norm(v, axis=1), initial=0.0)) or 1.0
            tau = step / (0.05 * scale)
            rest_force = rest_force if rest_force is not None else 1e-3 * scale
        height, lift, arm = palm_support(shape, z[idx, 2])
        on_palm = z[idx, 1] <= height + 1e-12
        held = lift <= PALM_TOL * step
        pressed = np.zeros(idx.size, bool)  # the palm pushes back: the step keeps the contact
        for r in np.flatnonzero(on_palm & np.isfinite(v).all(axis=1)):
            vr = v[r].copy()
            w = _palm_projection(vr, arm[r, held[r]] / rho)
            pressed[r] = w is not vr
            v[r] = w
        bad = ~np.isfinite(v).all(axis=1)
        outcome[idx[bad]] = "left"
        active[idx[bad]] = False
        speed = np.linalg.norm(v, axis=1)
        rest = ~bad & (speed <= rest_force)
        outcome[idx[rest]] = "rest"
        active[idx[rest]] = False
        move = ~bad & ~rest
        i2 = idx[move]
        h = np.minimum(tau, step / speed[move])
        dz = v[move] * h[:, None] / scaled
        lowest = np.argmin(lift[move], axis=1)
        rolls = on_palm[move]  # rolling on the palm: stop where a face comes flat on it
        dz[rolls] *= _until_flat(shape, z[i2[rolls], 2], dz[rolls, 2], lowest[rolls])[:, None]
        free = ~pressed[move]  # off the palm, or leaving it: stop where it lands on the palm
        dz[free] *= _until_landing(shape, z[i2[free]], dz[free])[:, None]
        z[i2] += dz
        height = palm_support(shape, z[i2, 2])[0]
        z[i2, 1] = np.where(pressed[move], height, np.maximum(z[i2, 1], height))
        if keep.size:
            trail.append(z[keep].copy())
            moved = np.zeros(M, bool)
            moved[i2] = True
            last = np.where(moved[keep], k + 1, last)
        out = (z[i2, 0] < xmin) | (z[i2, 0] > xmax) | (z[i2, 1] > ymax)
        outcome[i2[out]] = "left"
        active[i2[out]] = False
        if (k + 1) % window == 0:
            still = active & (np.linalg.norm(z * scaled - anchor, axis=1) < step)
            outcome[still] = "rest"
            active[still] = False
            anchor = z * scaled
    T = np.stack(trail)
    start = np.asarray(starts, float).reshape(-1, 3)
    paths = [np.array([start[j], z[j]]) for j in range(M)]
    for c, j in enumerate(keep):
        paths[j] = T[: last[c] + 1, c]
    return Trajectories(
        start[:, :2],
        [p[:, :2] for p in paths],
        z[:, :2].copy(),
        outcome,
        np.zeros(M, bool),
        z[:, 2].copy(),
        [p[:, 2] for p in paths],
    )


def free_trajectories(
    hand: Hand,
    shape: Shape,
    tendon: float,
    options: SolverOptions | None,
    points,
    bounds,
    step: float,
    f_ext,
    max_steps: int,
    force_scale: float,
    keep=None,
) -> Trajectories:
    """The acquisition's trajectories of a free shaped object from ``points`` (M, 2) [m], each
    starting at the object's own angle: :func:`integrate_pose` with :class:`PoseVelocity`.

    ``bounds`` is the acquisition's ``(xmin, xmax, ymin, ymax)`` [m] (the palm below)."""
    pts = np.atleast_2d(np.asarray(points, float))
    z = np.c_[pts, np.full(pts.shape[0], shape.angle)]
    vel = PoseVelocity(hand, shape, tendon, options)
    box = (bounds[0], bounds[1], bounds[3])
    return integrate_pose(vel, z, shape, box, step, f_ext, max_steps, force_scale, keep_paths=keep)


def end_heights(shape: Shape, tr: Trajectories) -> np.ndarray:
    """The palm height [m] at each trajectory's final angle (the goal's palm line)."""
    return palm_support(shape, tr.end_angle)[0]
