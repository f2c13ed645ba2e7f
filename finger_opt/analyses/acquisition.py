"""Acquisition regions and pull-in forces (IJRR 2014 §4.5, §5.2).

Quasi-static object trajectories follow eq. 33, ``ẋ = f_hand(x) + f_ext``:
with unit mobility the object moves along the resultant force, and the
palm (``y = R``: the object touching it) is a sliding boundary that removes
the component into the palm.  A trajectory ends when it comes to rest, leaves
the grid or enters positions with no valid equilibrium (the object would
overlap an open finger).  Its start point is *acquired* when it rests in the
goal region: by default the object pressed against the palm (gap ≤
``goal_gap``) within ``goal_half_width`` of the centre line.

The acquisition area is the union of the acquired grid cells (each grid point
the centre of one dx × dy cell), exact to the grid; ``refine`` levels split the
cells along the region's boundary into 2 × 2 and integrate from their centres,
halving the boundary error each level.  Beside it the paper's measure, the
convex hull of the acquired start points: it fills every concavity and hole of
the region (where it overestimates), but leaves out the half-cell border the
cell union counts, so on a nearly convex region it can come out smaller.

Speed: trajectories use the field interpolated bilinearly on the
grid plus one extra row of exact solves on the palm line ``y = R``, which the
sliding boundary needs.  ``exact=True`` solves the equilibria at every step
instead (all trajectories in one batch per step), for a check of the
interpolation error.

A shaped object's ``orientation`` is ``held`` (its ``angle_deg``: the field over ``(x, y)`` at that
angle, the palm line its resting height there, ``y = r − min_i (R(θ) ξ_i)_y``, the hand's moment
not integrated) or ``free`` (it turns: eq. 33 on its pose ``(x, y, θ)``, exact equilibria at every
step, :mod:`.free_object`).  ``AcquisitionRegion.orientation_held`` and the output say which.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from ..model.finger_object import ObjectPoses
from ..model.hand import Hand
from ..statics.equilibrium import SolverOptions
from .field import ForceField, HandForces, hand_forces
from .free_object import end_heights, free_trajectories
from .trajectories import Trajectories


@dataclass
class AcquisitionRegion:
    """Where the hand acquires the object from.

    Attributes
    ----------
    field : ForceField
    acquired : ndarray of bool, shape (Ny, Nx)
        Per grid start point (False where the point is not valid).
    area : float
        Union of acquired cells, refined along the boundary [m²].
    grid_area : float
        The same without refinement [m²].
    hull_area : float
        Convex hull of the acquired start points [m²] (the paper's measure).
    hull : ndarray, shape (K, 2)
        Hull vertices [m] (empty when fewer than three points are acquired).
    trajectories : Trajectories
        From every valid grid point (whole paths of the drawn ones, :func:`drawn`; the
        others start and end only).
    cells : ndarray, shape (C, 5)
        Refined cells ``[cx, cy, w, h, acquired]`` [m].
    goal : tuple
        ``(half_width, gap)`` [m].
    goal_kind : str
        'palm' or 'grasp'.
    external_force : ndarray, shape (2,)
        [N]
    exact : bool
    seconds : float
        Wall time of the acquisition (trajectories, goal tests, refinement) [s].
    """

    field: ForceField
    acquired: np.ndarray
    area: float
    grid_area: float
    hull_area: float
    hull: np.ndarray
    trajectories: Trajectories
    cells: np.ndarray
    goal: tuple
    external_force: np.ndarray
    exact: bool = False
    goal_kind: str = "palm"
    seconds: float = 0.0

    @property
    def orientation_held(self) -> bool:
        """The object is not a circle and its trajectories kept its angle (see the module docstring)."""
        return self.field.object is not None and not self.trajectories.turned

    @property
    def orientation_free(self) -> bool:
        """The object is not a circle and it turned along its trajectories (:mod:`.free_object`)."""
        return self.trajectories.turned


class FieldVelocity:
    """``f_hand`` interpolated on the field grid, with an exact row on the palm line.

    Rows of the field at or below ``y = R`` overlap the palm and are replaced
    by exact solves at ``y = R``; positions whose surrounding grid points are
    not all valid give NaN (treated as leaving the workspace).
    """

    def __init__(self, ff: ForceField, hand: Hand, options: SolverOptions | None = None):
        R = ff.palm_height
        keep = ff.ys > R + 1e-12
        ys = np.r_[R, ff.ys[keep]]
        F = np.where(ff.ok[..., None], ff.force, np.nan)[keep]
        palm = ff.palm
        if palm is None:  # a field built without its palm row
            palm = hand_forces(hand, np.c_[ff.xs, np.full(ff.xs.size, R)], ff.solve_object, ff.tendon, options)
        Fp = np.where(palm.ok[:, None], palm.force, np.nan)[None]
        self.values = np.concatenate([Fp, F], axis=0)
        # where some finger touches the object (the grid of values; for the basin's classes)
        touch = ff.grid((ff.forces.contacts.sum(axis=0) > 0) & ff.forces.ok)[keep]
        touch_palm = ((palm.contacts.sum(axis=0) > 0) & palm.ok)[None]
        self.touching = np.concatenate([touch_palm, touch], axis=0)
        self.palm = palm
        self.ys, self.xs = ys, ff.xs

    def __call__(self, pts: np.ndarray) -> np.ndarray:
        # Bilinear, written out rather than scipy's RegularGridInterpolator: a
        # corner with zero weight must not matter even when it is NaN (invalid),
        # or a path along a grid line next to the invalid region stops on one
        # side of a symmetric hand and not on the other.
        xs, ys, V = self.xs, self.ys, self.values
        x, y = pts[:, 0], pts[:, 1]
        inside = (x >= xs[0]) & (x <= xs[-1]) & (y >= ys[0]) & (y <= ys[-1])
        i = np.clip(np.searchsorted(xs, x, side="right") - 1, 0, xs.size - 2)
        j = np.clip(np.searchsorted(ys, y, side="right") - 1, 0, ys.size - 2)
        tx = np.clip((x - xs[i]) / (xs[i + 1] - xs[i]), 0.0, 1.0)
        ty = np.clip((y - ys[j]) / (ys[j + 1] - ys[j]), 0.0, 1.0)
        out = np.zeros((x.size, 2))
        bad = ~inside
        for dj, di, w in ((0, 0, (1 - tx) * (1 - ty)), (0, 1, tx * (1 - ty)), (1, 0, (1 - tx) * ty), (1, 1, tx * ty)):
            v = V[j + dj, i + di]
            used = w > 1e-12
            bad |= used & ~np.isfinite(v).all(axis=1)
            out += np.where(used[:, None], w[:, None] * np.nan_to_num(v), 0.0)
        out[bad] = np.nan
        return out


class ExactVelocity:
    """``f_hand`` from exact equilibria at the positions asked for (one batch per call)."""

    def __init__(self, hand: Hand, radius, tendon: float, options: SolverOptions | None = None):
        # radius: a circle's [m], or the object's Shape (orientation held)
        self.hand, self.radius, self.tendon, self.options = hand, radius, tendon, options

    def __call__(self, pts: np.ndarray) -> np.ndarray:
        hf = hand_forces(self.hand, pts, self.radius, self.tendon, self.options)
        return np.where(hf.ok[:, None], hf.force, np.nan)


def integrate(
    velocity,
    starts,
    radius: float,
    bounds,
    step: float,
    f_ext=(0.0, 0.0),
    max_steps: int = 4000,
    force_scale: float | None = None,
    rest_force: float | None = None,
    keep_paths=None,
) -> Trajectories:
    """Integrate eq. 33 from every start point at once (explicit, step-length limited).

    Each step moves ``min(step, τ |f|)`` along ``f = f_hand + f_ext`` with
    ``τ = step / (0.05 force_scale)``: forces above 5 % of the field's scale
    move a full step, weaker ones proportionally less, so the path slows into
    a stable equilibrium instead of overshooting it.  At the palm the
    component into the palm is removed.  A path is at rest when ``|f|`` falls
    below ``rest_force`` or when it stays within one step of where it was 40
    steps earlier (a limit cycle of the discrete map round an equilibrium).

    Parameters
    ----------
    velocity : callable
        ``(M, 2) positions -> (M, 2) f_hand`` [N], NaN outside the valid region.
    starts : array_like, shape (M, 2)
    radius : float
        The palm line is ``y = radius``.
    bounds : (xmin, xmax, ymin, ymax)
        The workspace [m].
    step : float
        Largest step [m].
    f_ext : array_like, shape (2,) or (M, 2)
        Constant external force [N], one for all or one per start point.
    force_scale, rest_force : float, optional
        [N]; default from the first evaluation (largest |f| and 1e-3 of it).
    keep_paths : array_like of int, optional
        Start points whose whole path is kept (default: all).  The others keep
        their start and end only: the positions are the same either way, but a
        Python list of every point of every path cost most of the time.
    """
    x = np.array(starts, float, copy=True)
    M = x.shape[0]
    f_ext = np.broadcast_to(np.asarray(f_ext, float), (M, 2))
    keep = np.arange(M) if keep_paths is None else np.unique(np.asarray(keep_paths, int))
    kept = np.zeros(M, bool)
    kept[keep] = True
    # rows of the kept paths, one array per step (positions of the kept starts only)
    trail = [x[keep].copy()]
    last = np.zeros(keep.size, int)  # the step each kept path last moved at
    outcome = np.array(["max_steps"] * M, dtype=object)
    active = np.ones(M, bool)
    anchor = x.copy()
    window = 40
    xmin, xmax, ymin, ymax = bounds
    tau = None
    for k in range(max_steps):
        idx = np.flatnonzero(active)
        if idx.size == 0:
            break
        f = velocity(x[idx]) + f_ext[idx]
        if tau is None:
            scale = force_scale or float(np.nanmax(np.linalg.norm(f, axis=1), initial=0.0)) or 1.0
            tau = step / (0.05 * scale)
            rest_force = rest_force if rest_force is not None else 1e-3 * scale
        on_palm = x[idx, 1] <= radius + 1e-12
        f[:, 1] = np.where(on_palm & (f[:, 1] < 0), 0.0, f[:, 1])
        bad = ~np.isfinite(f).all(axis=1)
        outcome[idx[bad]] = "left"
        active[idx[bad]] = False
        speed = np.linalg.norm(f, axis=1)
        rest = ~bad & (speed <= rest_force)
        outcome[idx[rest]] = "rest"
        active[idx[rest]] = False
        move = ~bad & ~rest
        i2 = idx[move]
        sp = speed[move]
        h = np.minimum(tau, step / sp)
        x[i2] += f[move] * h[:, None]
        x[i2, 1] = np.maximum(x[i2, 1], radius)
        if keep.size:
            trail.append(x[keep].copy())
            moved = np.zeros(M, bool)
            moved[i2] = True
            last = np.where(moved[keep], k + 1, last)
        out = (x[i2, 0] < xmin) | (x[i2, 0] > xmax) | (x[i2, 1] < ymin) | (x[i2, 1] > ymax)
        outcome[i2[out]] = "left"
        active[i2[out]] = False
        if (k + 1) % window == 0:
            still = active & (np.linalg.norm(x - anchor, axis=1) < step)
            outcome[still] = "rest"
            active[still] = False
            anchor = x.copy()
    T = np.stack(trail)  # (steps + 1, kept, 2)
    paths = [None] * M
    start = np.asarray(starts, float)
    for c, j in enumerate(keep):
        paths[j] = T[: last[c] + 1, c]
    for j in np.flatnonzero(~kept):
        paths[j] = np.array([start[j], x[j]])
    return Trajectories(start, paths, x, outcome, np.zeros(M, bool))


GOALS = ("palm", "grasp")
# Trajectories drawn in the acquisition plot (evenly spread over the start points): the
# only ones whose whole path is kept.
DRAWN_PATHS = 400


def drawn(count: int, limit: int = DRAWN_PATHS) -> np.ndarray:
    """Indices of the trajectories drawn of ``count`` (all when there are at most ``limit``)."""
    return np.arange(count) if count <= limit else np.linspace(0, count - 1, limit).astype(int)


def _in_goal(end, outcome, radius, half_width, gap, goal="palm", contact=None):
    rest = outcome == "rest"
    if goal == "grasp":  # at rest, held by the fingers (or fingers and palm), anywhere
        return rest & contact(end)
    return rest & (np.abs(end[:, 0]) <= half_width) & (end[:, 1] - radius <= gap)


def _boundary(cells: np.ndarray) -> np.ndarray:
    """Cells touching (edge-adjacent, any sizes) a cell of the other label."""
    from scipy.spatial import cKDTree

    c = cells
    r = float(np.max(np.hypot(c[:, 2], c[:, 3]))) if len(c) else 0.0
    pairs = cKDTree(c[:, :2]).query_pairs(r, output_type="ndarray")
    out = np.zeros(len(c), bool)
    if pairs.size == 0:
        return out
    a, b = pairs[:, 0], pairs[:, 1]
    dx = np.abs(c[a, 0] - c[b, 0])
    dy = np.abs(c[a, 1] - c[b, 1])
    hw = (c[a, 2] + c[b, 2]) / 2
    hh = (c[a, 3] + c[b, 3]) / 2
    tol = 1e-9
    touch = ((np.abs(dx - hw) < tol) & (dy < hh - tol)) | ((np.abs(dy - hh) < tol) & (dx < hw - tol))
    hit = touch & (c[a, 4] != c[b, 4])
    out[a[hit]] = True
    out[b[hit]] = True
    return out


def acquisition_region(
    hand: Hand,
    ff: ForceField,
    goal_half_width: float = 5e-3,
    goal_gap: float = 1e-3,
    external_force=(0.0, 0.0),
    refine: int = 0,
    exact: bool = False,
    step: float | None = None,
    max_steps: int = 4000,
    options: SolverOptions | None = None,
    goal: str = "palm",
    method: str = "basin",
    orientation: str = "held",
) -> AcquisitionRegion:
    """Integrate from every valid grid point and measure where the object is acquired.

    Parameters
    ----------
    hand : Hand
    ff : ForceField
        The field the trajectories start from (and interpolate, unless ``exact``).
    goal_half_width, goal_gap : float
        Goal region [m].
    external_force : (2,)
        Constant force on the object [N] (e.g. its weight).
    refine : int
        Boundary refinement levels (each halves the cells along the boundary).
    exact : bool
        Exact equilibria at every step instead of the interpolated field.
    step : float, optional
        Trajectory step [m]; default a quarter of the smaller grid spacing.
    max_steps : int
    goal : {'palm', 'grasp'}
        ``palm``: at rest pressed against the palm near the centre line (the
        paper's Fig. 12, upper); ``grasp``: at rest anywhere with at least one
        finger touching the object (a stable grasp, e.g. the locked-joint
        equilibrium of Fig. 12, lower).
    method : {'basin', 'integrate'}
        On the interpolated field: ``basin`` (default) follows the trajectories in
        compiled code, sharing outcomes between them (:mod:`.basin`; the same
        acquired cells); ``integrate`` every trajectory to its end in numpy (the
        reference it is tested against; also the fallback without a C compiler).
    orientation : {'held', 'free'}
        A shaped object's: kept at its angle, or turning under the hand's moment (exact equilibria
        at every step, :func:`~.free_object.free_trajectories`; ``method`` and ``exact`` do not
        apply).  A circle never turns: it ignores this.
    """
    t0 = time.perf_counter()
    if goal not in GOALS:
        raise ValueError(f"goal must be one of {GOALS}, not {goal!r}")
    if method not in ("basin", "integrate"):
        raise ValueError(f"method must be 'basin' or 'integrate', not {method!r}")
    if orientation not in ("held", "free"):
        raise ValueError(f"orientation must be 'held' or 'free', not {orientation!r}")
    free = orientation == "free" and ff.object is not None
    R = ff.palm_height  # the palm line: the circle's radius, a shape's resting height at its angle
    dx = float(np.diff(ff.xs).min()) if ff.xs.size > 1 else 1e-3
    dy = float(np.diff(ff.ys).min()) if ff.ys.size > 1 else 1e-3
    step = step or 0.25 * min(dx, dy)
    fv = FieldVelocity(ff, hand, options)
    vel = ExactVelocity(hand, ff.solve_object, ff.tendon, options) if exact else fv
    bounds = (ff.xs[0], ff.xs[-1], R, ff.ys[-1])
    ok = ff.forces.ok
    pts = ff.forces.points
    scale = float(np.nanmax(np.linalg.norm(fv.values, axis=-1), initial=0.0)) or 1.0
    starts = pts[ok]

    def contact(end):
        # one exact solve per distinct end point (trajectories that took a cell's outcome
        # share the end of the one they took it from)
        uniq, inv = np.unique(end, axis=0, return_inverse=True)
        hf = hand_forces(hand, uniq[:, :2], poses(uniq), ff.tendon, options)
        return (hf.ok & (hf.contacts.sum(axis=0) > 0))[np.ravel(inv)]

    def poses(z):  # a turned object's end poses (x, y, θ), else the object at its own angle
        return ObjectPoses(ff.object, z) if z.shape[1] == 3 else ff.solve_object

    def in_goal(tr):  # a turned object's palm line at each end's own angle
        z, at = (tr.end, R) if not tr.turned else (np.c_[tr.end, tr.end_angle], end_heights(ff.object, tr))
        return _in_goal(z, tr.outcome, at, goal_half_width, goal_gap, goal, contact)

    def trajectories(points, keep):
        if free:
            args = (hand, ff.object, ff.tendon, options, points, bounds, step, external_force, max_steps, scale)
            return free_trajectories(*args, keep)
        if not exact and method == "basin":
            from .basin import basin_trajectories

            tr = basin_trajectories(
                fv, points, R, bounds, step, external_force, max_steps, scale, keep, goal, goal_half_width, goal_gap
            )
            if tr is not None:
                return tr
        return integrate(vel, points, R, bounds, step, external_force, max_steps, force_scale=scale, keep_paths=keep)

    tr = trajectories(np.c_[starts[:, 0], np.maximum(starts[:, 1], R)], drawn(starts.shape[0]))
    tr.acquired = in_goal(tr)
    acquired = np.zeros(pts.shape[0], bool)
    acquired[ok] = tr.acquired
    grid_area = float(acquired.sum()) * dx * dy
    cells = np.c_[starts, np.full(starts.shape[0], dx), np.full(starts.shape[0], dy), tr.acquired.astype(float)]
    for _ in range(refine):
        edge = _boundary(cells)
        if not edge.any():
            break
        parent = cells[edge]
        off = np.array([[-1, -1], [1, -1], [-1, 1], [1, 1]]) / 4.0
        kids = np.concatenate(
            [
                np.c_[
                    parent[:, 0] + o[0] * parent[:, 2],
                    parent[:, 1] + o[1] * parent[:, 3],
                    parent[:, 2] / 2,
                    parent[:, 3] / 2,
                    np.zeros(len(parent)),
                ]
                for o in off
            ]
        )
        inside = kids[:, 1] >= R
        kids = kids[inside]
        if kids.size:
            sub = trajectories(kids[:, :2], ())
            kids[:, 4] = in_goal(sub)
        cells = np.concatenate([cells[~edge], kids])
    area = float(np.sum(cells[:, 2] * cells[:, 3] * cells[:, 4]))
    acq_pts = starts[tr.acquired]
    hull = np.zeros((0, 2))
    hull_area = 0.0
    if acq_pts.shape[0] >= 3:
        from scipy.spatial import ConvexHull, QhullError

        try:
            h = ConvexHull(acq_pts)
            hull, hull_area = acq_pts[h.vertices], float(h.volume)
        except QhullError:  # collinear points: no area
            pass
    return AcquisitionRegion(
        ff,
        ff.grid(acquired),
        area,
        grid_area,
        hull_area,
        hull,
        tr,
        cells,
        (goal_half_width, goal_gap),
        np.asarray(external_force, float),
        exact,
        goal,
        time.perf_counter() - t0,
    )


@dataclass
class PullIn:
    """The pull-in force: the resultant's component into the palm, −F_y [N].

    Attributes
    ----------
    position : ndarray, shape (2,)
        Where it is evaluated [m].
    force : float
        −F_y there [N] (NaN if the point has no valid equilibrium).
    resultant : ndarray, shape (2,)
    max_force : float
        Largest −F_y over the field's valid points [N].
    max_position : ndarray, shape (2,)
    """

    position: np.ndarray
    force: float
    resultant: np.ndarray
    max_force: float
    max_position: np.ndarray
    forces: HandForces = field(repr=False, default=None)


def pull_in(hand: Hand, ff: ForceField, position=None, options: SolverOptions | None = None) -> PullIn:
    """Pull-in at ``position`` (default: centre line, touching the palm) and its maximum over ``ff``."""
    R = ff.palm_height
    pos = np.array([0.0, R]) if position is None else np.asarray(position, float)
    hf = hand_forces(hand, pos[None], ff.solve_object, ff.tendon, options)
    F = hf.force[0]
    force = float(-F[1]) if hf.ok[0] else float("nan")
    h = ff.forces
    pin = np.where(h.ok, -h.force[:, 1], -np.inf)
    k = int(np.argmax(pin))
    mx = float(pin[k]) if np.isfinite(pin[k]) else float("nan")
    return PullIn(pos, force, F, mx, h.points[k].copy(), hf)
