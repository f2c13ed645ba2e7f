"""Force fields: the hand's resultant force on a fixed object over a grid of positions (§4.5).

Every grid point is an exact equilibrium of every finger — the solver's own
answer, with its tolerances and its branch choice (the finger closing from its
open posture as the tension rises) — and the hand's force is the sum of its
fingers' (superposition, :mod:`finger_opt.model.hand`) or, with ``coupled``, the
whole hand's equilibrium with finger–finger contact where the fingers meet
(:mod:`.coupling`).  A point where the object overlaps the palm or
any open finger is invalid and not solved; a point where some finger's solve
fails is recorded as failed, with the reason, and carries no force.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from ..model.finger_object import ObjectPoses, palm_height
from ..model.hand import Hand
from ..model.shape import Shape
from ..statics.equilibrium import BatchEquilibrium, SolverOptions, solve_equilibria
from ..units import M_TO_MM

if TYPE_CHECKING:  # (pandas is imported where a frame is built: 0.3 s)
    import pandas as pd

# Largest number of points per batched solve: large enough to amortise the
# per-call overhead (a few ms per solve), small enough for a progress bar that
# moves and bounded memory.  A grid is cut into equal chunks of at most this.
CHUNK = 4096


@dataclass
class HandForces:
    """The hand's equilibria at M object positions.

    Attributes
    ----------
    points : ndarray, shape (M, 2)
        Object centres [m].
    force : ndarray, shape (M, 2)
        Resultant force of the hand on the object [N] (0 where not ok).
    finger_force : ndarray, shape (F, M, 2)
        Per finger [N].
    contacts : ndarray of int, shape (F, M)
        Active contacts per finger.
    valid : ndarray of bool, shape (M,)
        False where the object overlaps the palm or an open finger.
    ok : ndarray of bool, shape (M,)
        Valid and every finger converged.
    reason : list of str
        Empty where ok.
    batches : list of BatchEquilibrium
        Per finger, everything the solver returned (the superposed answers, also where a
        point was re-solved coupled).
    coupled : ndarray of bool, shape (M,)
        True where the coupled hand (finger–finger contact, :mod:`.coupling`) answered the
        point, False where superposition did.
    superposition_force : ndarray, shape (M, 2)
        The superposed resultant at every point [N]: ``force`` itself where ``coupled`` is
        False, what superposition said where the coupled answer replaced it.
    moment : ndarray, shape (M,) or None
        The hand's moment on the object about its centre [N·m], ``Σ_c (p_c − c) × λ_c n_c`` over
        every active contact (0 where not ok, NaN where the coupled hand answered).  Exactly 0 on a
        circle, whose normals all pass through the centre (it is then not computed).
    """

    points: np.ndarray
    force: np.ndarray
    finger_force: np.ndarray
    contacts: np.ndarray
    valid: np.ndarray
    ok: np.ndarray
    reason: list
    batches: list
    coupled: np.ndarray | None = None
    superposition_force: np.ndarray | None = None
    moment: np.ndarray | None = None

    def __post_init__(self):
        if self.coupled is None:
            self.coupled = np.zeros(self.points.shape[0], bool)
        if self.superposition_force is None:
            self.superposition_force = self.force.copy()

    def rows(self, rows) -> HandForces:
        """The positions ``rows`` (indices, shape (K,)), as forces of their own."""
        rows = np.asarray(rows)
        return HandForces(
            self.points[rows],
            self.force[rows],
            self.finger_force[:, rows],
            self.contacts[:, rows],
            self.valid[rows],
            self.ok[rows],
            [self.reason[k] for k in rows],
            [take(b, rows) for b in self.batches],
            self.coupled[rows],
            self.superposition_force[rows],
            None if self.moment is None else self.moment[rows],
        )


def hand_forces(
    hand: Hand,
    points,
    radius: float | Shape,
    tendon,
    options: SolverOptions | None = None,
    progress=None,
    coupled: bool | None = False,
) -> HandForces:
    """Solve every finger of ``hand`` against the object at each of ``points``.

    Parameters
    ----------
    hand : Hand
    points : array_like, shape (M, 2)
        Object centres [m].
    radius : float, Shape or ObjectPoses
        Object radius [m] (a circle); or the object's :class:`~finger_opt.model.shape.Shape`, moved to
        each point at its own angle (the orientation is held); or a shape at one pose per point
        (:class:`~finger_opt.model.finger_object.ObjectPoses`, whose centres are ``points``: a free
        object that turns).
    tendon : float or array_like, shape (M,)
        Tendon tension of every finger [N].
    options : SolverOptions, optional
    progress : callable, optional
        Called with the number of point-solves just finished (for a progress bar).
    coupled : bool or None
        False (default): superposition, each finger alone against the object.  None (``auto``)
        or True: points that need finger–finger contact are re-solved with the hand as one
        system (:func:`~.coupling.couple`).
    """
    pts = np.atleast_2d(np.asarray(points, float))
    M = pts.shape[0]
    if isinstance(radius, Shape) and radius.is_circle:
        radius = radius.radius
    shaped = isinstance(radius, (Shape, ObjectPoses))
    if isinstance(radius, ObjectPoses):
        obj = radius
    else:
        obj = ObjectPoses.at(radius, pts) if shaped else np.c_[pts, np.full(M, radius)]
    ften = np.broadcast_to(np.asarray(tendon, float), (M,))
    batches = []
    for design, lk in zip(hand.fingers, hand.locked):
        parts = []
        size = -(-M // max(1, -(-M // CHUNK)))  # equal chunks, none of a few points
        for a in range(0, M, size):
            b = min(M, a + size)
            chunk = ObjectPoses(obj.shape, obj.poses[a:b]) if shaped else obj[a:b]
            parts.append(solve_equilibria(design, chunk, ften[a:b], locked=lk, options=options))
            if progress is not None:
                progress(b - a)
        batches.append(concat(parts))
    hf = combine(batches, pts)
    if coupled is False:
        return hf
    from .coupling import couple

    return couple(hf, hand, radius, ften, coupled, options)


def combine(batches: list[BatchEquilibrium], points) -> HandForces:
    """The hand's forces at M object positions from each finger's batch of equilibria there.

    Parameters
    ----------
    batches : list of BatchEquilibrium
        One per finger, each of the M positions (in order).
    points : array_like, shape (M, 2)
        The object centres [m].
    """
    pts = np.atleast_2d(np.asarray(points, float))
    M, F = pts.shape[0], len(batches)
    finger_force = np.zeros((F, M, 2))
    contacts = np.zeros((F, M), int)
    valid = np.ones(M, bool)
    conv = np.ones(M, bool)
    reason = [""] * M
    for fi, batch in enumerate(batches):
        finger_force[fi] = np.where(batch.converged[:, None], batch.force_on_object, 0.0)
        contacts[fi] = np.where(batch.converged, batch.active.sum(axis=1), 0)
        for k in np.flatnonzero(~batch.converged):
            if not reason[k]:
                reason[k] = f"finger {fi + 1}: {batch.reason[k]}"
        valid &= batch.valid
        conv &= batch.converged
    ok = valid & conv
    for k in np.flatnonzero(ok):
        if reason[k]:
            reason[k] = ""
    force = np.where(ok[:, None], finger_force.sum(axis=0), 0.0)
    finger_force = np.where(ok[None, :, None], finger_force, 0.0)
    moment = np.zeros(M)
    for batch in batches:
        if batch.pairs is not None:
            pr = batch.pairs
            arm = pr.point - pts[:, :, None]  # (M, 2, m)
            f = pr.lam[:, None, :] * pr.normal
            moment += np.where(batch.converged, (arm[:, 0] * f[:, 1] - arm[:, 1] * f[:, 0]).sum(axis=1), 0.0)
    moment = np.where(ok, moment, 0.0)
    return HandForces(pts, force, finger_force, contacts, valid, ok, reason, list(batches), moment=moment)


def take(batch: BatchEquilibrium, rows) -> BatchEquilibrium:
    """The problems ``rows`` of a batch, as a batch of their own."""
    rows = np.asarray(rows)
    kw = {}
    for name in BatchEquilibrium.__dataclass_fields__:
        v = getattr(batch, name)
        if v is None:
            kw[name] = None
        elif name == "pairs":
            kw[name] = v.take(rows)
        elif isinstance(v, list):
            kw[name] = [v[k] for k in rows]
        else:
            kw[name] = v[rows]
    return BatchEquilibrium(**kw)


def concat(parts: list[BatchEquilibrium]) -> BatchEquilibrium:
    """Batches of equilibria one after the other, as one batch."""
    if len(parts) == 1:
        return parts[0]
    kw = {}
    for name in BatchEquilibrium.__dataclass_fields__:
        vals = [getattr(p, name) for p in parts]
        if name in ("reason", "path") and vals[0] is not None:
            kw[name] = [r for v in vals for r in v]
        elif vals[0] is None:
            kw[name] = None
        elif name == "pairs":
            kw[name] = vals[0].concat(vals)
        else:
            kw[name] = np.concatenate(vals, axis=0)
    return BatchEquilibrium(**kw)


@dataclass
class ForceField:
    """The hand's force on the object over a grid (arrays indexed [iy, ix]).

    Attributes
    ----------
    xs, ys : ndarray, shape (Nx,), (Ny,)
        Grid of object centres [m].
    radius, tendon : float
        [m], [N]; ``radius`` is NaN for an object that is not a circle.
    forces : HandForces
        Flattened in row-major order (y outer, x inner).
    seconds : float
        Wall time of the solves.
    palm : HandForces or None
        The hand's force with the object resting on the palm (centres ``(xs, palm_height)``):
        the row the acquisition's trajectories slide along, solved in the same batch as the grid
        (None where the field was built without it).
    object : Shape or None
        The object's outline at its angle (its centre is each grid point); None for a circle
        given by its radius.
    """

    xs: np.ndarray
    ys: np.ndarray
    radius: float
    tendon: float
    forces: HandForces
    seconds: float
    palm: HandForces | None = None
    object: Shape | None = None

    @property
    def solve_object(self) -> float | Shape:
        """What :func:`hand_forces` takes for this field's object: the radius, or the Shape."""
        return self.radius if self.object is None else self.object

    @property
    def palm_height(self) -> float:
        """Height of the object's centre when it rests on the palm [m]: the radius of a circle,
        ``r − min_i (R(θ) ξ_i)_y`` of a shape (its orientation held)."""
        return self.radius if self.object is None else palm_height(self.object)

    @property
    def shape(self) -> tuple[int, int]:
        return (self.ys.size, self.xs.size)

    def grid(self, a: np.ndarray) -> np.ndarray:
        """Reshape a per-point array (M, ...) to the grid (Ny, Nx, ...)."""
        return np.asarray(a).reshape(self.shape + np.asarray(a).shape[1:])

    @property
    def force(self) -> np.ndarray:
        """(Ny, Nx, 2) [N]."""
        return self.grid(self.forces.force)

    @property
    def valid(self) -> np.ndarray:
        return self.grid(self.forces.valid)

    @property
    def ok(self) -> np.ndarray:
        return self.grid(self.forces.ok)

    def columns(self) -> dict:
        """The columns of :meth:`frame` as arrays, in order (no pandas needed)."""
        h = self.forces
        status = np.where(h.ok, "ok", np.where(h.valid, "failed", "invalid"))
        cols = {
            "x_mm": h.points[:, 0] * M_TO_MM,
            "y_mm": h.points[:, 1] * M_TO_MM,
            "valid": h.valid,
            "status": status,
            "fx_N": h.force[:, 0],
            "fy_N": h.force[:, 1],
        }
        if self.object is not None and h.moment is not None:  # (0 on a circle: not a column there)
            cols["mz_Nm"] = h.moment
        for i in range(h.finger_force.shape[0]):
            cols[f"finger{i + 1}_fx_N"] = h.finger_force[i, :, 0]
            cols[f"finger{i + 1}_fy_N"] = h.finger_force[i, :, 1]
            cols[f"finger{i + 1}_contacts"] = h.contacts[i]
        if h.coupled.any():  # only then: a superposed field's table is today's
            cols["method"] = np.where(h.coupled, "coupled", "superposition").astype(object)
            cols["superposition_fx_N"] = h.superposition_force[:, 0]
            cols["superposition_fy_N"] = h.superposition_force[:, 1]
        cols["reason"] = np.asarray(h.reason, dtype=object)
        return cols

    def frame(self) -> "pd.DataFrame":
        """One row per grid point: ``x_mm, y_mm, valid, status, fx_N, fy_N, mz_Nm`` (the hand's moment
        on the object about its centre), per finger
        ``finger{i}_fx_N, finger{i}_fy_N, finger{i}_contacts``, and ``reason``."""
        import pandas as pd

        return pd.DataFrame(self.columns())


def force_field(
    hand: Hand,
    xs,
    ys,
    radius: float | Shape,
    tendon: float,
    options: SolverOptions | None = None,
    progress: bool | None = None,
    coupled: bool | None = False,
) -> ForceField:
    """The hand's force on the object at every point of the grid ``xs × ys``.

    Parameters
    ----------
    hand : Hand
    xs, ys : array_like
        Object-centre coordinates [m].
    radius : float or Shape
        The circle's radius [m], or the object (any outline, held at its angle; its centre is each
        grid point).
    tendon : float
        [N]
    options : SolverOptions, optional
    progress : bool, optional
        Show a progress bar with ETA (default: when the grid has over 2000 point-solves).
    coupled : bool or None
        As :func:`hand_forces`'s.
    """
    xs = np.asarray(xs, float)
    ys = np.asarray(ys, float)
    X, Y = np.meshgrid(xs, ys)
    grid = np.c_[X.ravel(), Y.ravel()]
    # the palm row in the same batch: the acquisition needs it, and a few more points of a large
    # batch cost less than a batch of their own
    shape = radius if isinstance(radius, Shape) and not radius.is_circle else None
    if isinstance(radius, Shape) and radius.is_circle:
        radius = radius.radius
    rest = radius if shape is None else palm_height(shape)
    pts = np.r_[grid, np.c_[xs, np.full(xs.size, rest)]]
    total = pts.shape[0] * len(hand)
    bar = None
    if progress or (progress is None and total > 2000):
        from tqdm import tqdm

        # disable=None: no bar when stderr is not a terminal (logs, CI)
        bar = tqdm(total=total, unit="solve", desc="force field", leave=False, disable=None)
    t0 = time.perf_counter()
    try:
        hf = hand_forces(
            hand, pts, shape or radius, tendon, options, progress=bar.update if bar else None, coupled=coupled
        )
    finally:
        if bar is not None:
            bar.close()
    seconds = time.perf_counter() - t0
    n = grid.shape[0]
    R = radius if shape is None else float("nan")
    return ForceField(xs, ys, R, tendon, hf.rows(np.arange(n)), seconds, hf.rows(np.arange(n, pts.shape[0])), shape)
