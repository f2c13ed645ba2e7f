"""What the equilibrium solver returns: one equilibrium, its contacts, and a batch of them as arrays."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..model.finger_object import ContactLayout, FingerPair
from .path import ClosingPath


@dataclass(frozen=True)
class Contact:
    """One active finger–object contact.

    Attributes
    ----------
    phalanx : int
        1 = proximal.  A contact exactly at the joint between phalanges ``i``
        and ``i+1`` is reported once, on phalanx ``i`` with ``region='joint'``.
    point : ndarray, shape (2,)
        Contact point in the palm frame [m].
    normal : ndarray, shape (2,)
        Unit normal from the finger into the object.
    normal_force : float
        Normal force magnitude [N] (≥ 0).
    u, v : float
        Contact point in the phalanx frame [m] (eq. 9).
    phi : float
        Angle of the normal from the phalanx's ``a_x`` [rad] (90° on the pad).
    region : {'pad', 'inboard end', 'outboard end', 'joint', 'profile edge i', 'profile vertex i'}
        Where on the capsule (or on the phalanx's profile) the contact lies.
    pair : FingerPair or None
        The candidate pair (:class:`~finger_opt.model.finger_object.FingerPair`) on a shaped object or
        profiled phalanx; None against a circle with capsules (one pair per phalanx).
    point_object : ndarray, shape (2,) or None
        Contact point on the object's surface [m] (shaped objects).
    """

    phalanx: int
    point: np.ndarray
    normal: np.ndarray
    normal_force: float
    u: float
    v: float
    phi: float
    region: str
    pair: FingerPair | None = None
    point_object: np.ndarray | None = None

    @property
    def force_on_object(self) -> np.ndarray:
        """Force the finger applies on the object at this contact [N], shape (2,)."""
        return self.normal_force * self.normal


@dataclass
class Equilibrium:
    """A solved (or failed) equilibrium of one finger against one object.

    Attributes
    ----------
    converged : bool
        True only if every check of the module docstring passed.
    reason : str
        Empty when converged; otherwise why not (or why the point is invalid).
    valid : bool
        False when the object overlaps the palm or the open finger (not solved).
    q : ndarray, shape (n,)
        Joint angles [rad] (NaN when not converged).
    tendon : float
        Tendon tension [N].
    contacts : list of Contact
    force_on_object : ndarray, shape (2,)
        Resultant force of the finger on the object [N].
    joint_limit_torque : ndarray, shape (n,)
        Holding torque of each joint stop in eq. 25's sense [N·m]
        (positive at an upper stop); 0 for joints off their stops.
    at_limit : list of {'lower', 'upper', None}
    brake_torque : ndarray, shape (n,)
        Holding torque of each locked joint's brake, eq. 25 [N·m]; 0 elsewhere.
    locked : ndarray of bool, shape (n,)
    brake_holds : ndarray of bool or None
        For locked joints with a brake limit: |brake torque| ≤ limit.
    residual : float
        max |eq. 25 residual| [N·m].
    min_gap : float
        Smallest phalanx–object gap [m] (negative = penetration).
    min_reduced_eig : float
        Smallest eigenvalue of the reduced Hessian [N·m/rad] (≥ 0: local minimum).
    iterations : int
        Newton iterations spent on this point (descent and polish).
    residual_tol : float
        The residual tolerance this answer was checked against [N·m]
        (``SolverOptions.residual_tol``, relative to the torques involved).
    path : ClosingPath or None
        The checked closing path (with ``SolverOptions.record_path``).
    """

    converged: bool
    reason: str
    valid: bool
    q: np.ndarray
    tendon: float
    contacts: list[Contact] = field(default_factory=list)
    force_on_object: np.ndarray = field(default_factory=lambda: np.zeros(2))
    joint_limit_torque: np.ndarray = field(default_factory=lambda: np.zeros(0))
    at_limit: list = field(default_factory=list)
    brake_torque: np.ndarray = field(default_factory=lambda: np.zeros(0))
    locked: np.ndarray = field(default_factory=lambda: np.zeros(0, bool))
    brake_holds: np.ndarray | None = None
    residual: float = float("nan")
    min_gap: float = float("nan")
    min_reduced_eig: float = float("nan")
    iterations: int = 0
    residual_tol: float = float("nan")
    path: ClosingPath | None = None


@dataclass
class BatchEquilibrium:
    """Equilibria of a batch of N problems, as arrays (shapes in brackets).

    ``q`` (N, n) [rad]; ``lam`` (N, n) normal force per phalanx [N];
    ``active`` (N, n) contact flags; ``hold`` (N, n) eq.-25 holding torques of
    stops and brakes [N·m]; ``bound`` (N, n) −1 lower stop, +1 upper stop, 0 off,
    2 locked; ``converged``, ``valid`` (N,); ``reason`` list of N strings;
    ``residual``, ``min_gap``, ``min_reduced_eig`` (N,); ``force_on_object``
    (N, 2) [N]; ``normal`` (N, 2, n); ``point`` (N, 2, n) [m]; ``u``, ``v``,
    ``t``, ``phi`` (N, n); ``iterations`` (N,); ``merged`` (N, n) contact on phalanx j also
    touching phalanx j+1 at their shared joint; ``residual_tol`` (N,) the residual
    tolerance each point was checked against [N·m]; ``path`` list of N
    :class:`~.path.ClosingPath` (with ``SolverOptions.record_path``, else None).

    On a shaped object or with profiled phalanges (``pairs`` not None) a phalanx can touch at
    several pairs (a flat pad on a face: two): the per-phalanx arrays then describe each phalanx's
    strongest active pair (its nearest pair where none is active), ``active`` is any pair of it
    active, and ``pairs`` (:class:`PairArrays`) holds every pair; ``force_on_object`` sums them all.
    """

    q: np.ndarray
    lam: np.ndarray
    active: np.ndarray
    hold: np.ndarray
    bound: np.ndarray
    converged: np.ndarray
    valid: np.ndarray
    reason: list
    residual: np.ndarray
    min_gap: np.ndarray
    min_reduced_eig: np.ndarray
    force_on_object: np.ndarray
    normal: np.ndarray
    point: np.ndarray
    u: np.ndarray
    v: np.ndarray
    t: np.ndarray
    phi: np.ndarray
    tendon: np.ndarray
    iterations: np.ndarray
    merged: np.ndarray
    brake_limit: np.ndarray | None = None
    residual_tol: np.ndarray | None = None
    path: list | None = None
    pairs: PairArrays | None = None

    def __len__(self) -> int:
        return len(self.converged)

    def point_result(self, k: int) -> Equilibrium:
        """The k-th problem as an :class:`Equilibrium`."""
        n = self.q.shape[1]
        locked = self.bound[k] == 2
        if not self.converged[k]:
            return Equilibrium(
                converged=False,
                reason=self.reason[k],
                valid=bool(self.valid[k]),
                q=np.full(n, np.nan),
                tendon=float(self.tendon[k]),
                joint_limit_torque=np.full(n, np.nan),
                at_limit=[None] * n,
                brake_torque=np.full(n, np.nan),
                locked=locked,
                residual=float(self.residual[k]),
                min_gap=float(self.min_gap[k]),
                iterations=int(self.iterations[k]),
                residual_tol=self._res_tol(k),
                path=None if self.path is None else self.path[k],
            )
        contacts = [] if self.pairs is None else self.pairs.contacts(k)
        for j in np.flatnonzero(self.active[k]) if self.pairs is None else ():
            t = self.t[k, j]
            if t <= 0.0:
                region = "inboard end"
            elif t >= 1.0:
                region = "joint" if (j + 1 < n and self.active_merged(k, j)) else "outboard end"
            else:
                region = "pad"
            contacts.append(
                Contact(
                    phalanx=int(j + 1),
                    point=self.point[k, :, j].copy(),
                    normal=self.normal[k, :, j].copy(),
                    normal_force=float(self.lam[k, j]),
                    u=float(self.u[k, j]),
                    v=float(self.v[k, j]),
                    phi=float(self.phi[k, j]),
                    region=region,
                )
            )
        at_limit = [{-1: "lower", 1: "upper"}.get(int(b)) for b in self.bound[k]]
        limit_t = np.where(np.abs(self.bound[k]) == 1, self.hold[k], 0.0)
        brake_t = np.where(locked, self.hold[k], 0.0)
        holds = None
        if self.brake_limit is not None and locked.any():
            holds = np.where(locked, np.abs(brake_t) <= self.brake_limit[k] + 1e-12, True)
        return Equilibrium(
            converged=True,
            reason="",
            valid=True,
            q=self.q[k].copy(),
            tendon=float(self.tendon[k]),
            contacts=contacts,
            force_on_object=self.force_on_object[k].copy(),
            joint_limit_torque=limit_t,
            at_limit=at_limit,
            brake_torque=brake_t,
            locked=locked,
            brake_holds=holds,
            residual=float(self.residual[k]),
            min_gap=float(self.min_gap[k]),
            min_reduced_eig=float(self.min_reduced_eig[k]),
            iterations=int(self.iterations[k]),
            residual_tol=self._res_tol(k),
            path=None if self.path is None else self.path[k],
        )

    def _res_tol(self, k: int) -> float:
        return float("nan") if self.residual_tol is None else float(self.residual_tol[k])

    def active_merged(self, k: int, j: int) -> bool:
        """Whether the contact on phalanx j+1 (0-based j) also touches phalanx j+2 at their joint."""
        return bool(self.merged[k, j])


@dataclass
class PairArrays:
    """Every candidate pair of a batch on a shaped object (N points, m pairs of ``layout``).

    ``lam`` (N, m) normal forces [N]; ``active`` (N, m); ``normal`` (N, 2, m) from the finger into
    the object; ``point`` (N, 2, m) on the finger surface, ``point_object`` (N, 2, m) on the object's
    [m]; ``u``, ``v``, ``phi``, ``t`` (N, m) as the per-phalanx arrays; ``phalanx`` (m,) 0-based.
    ``key(k, c)`` is pair ``c``'s merge key at point ``k`` (design §3.2).
    """

    layout: ContactLayout
    lam: np.ndarray
    active: np.ndarray
    normal: np.ndarray
    point: np.ndarray
    t: np.ndarray
    point_object: np.ndarray | None = None
    u: np.ndarray | None = None
    v: np.ndarray | None = None
    phi: np.ndarray | None = None

    @property
    def phalanx(self) -> np.ndarray:
        return self.layout.pair_phalanx

    _ARRAYS = ("lam", "active", "normal", "point", "t", "point_object", "u", "v", "phi")

    def take(self, rows) -> PairArrays:
        """The points ``rows`` only."""
        kw = {k: None if getattr(self, k) is None else getattr(self, k)[rows] for k in self._ARRAYS}
        return PairArrays(self.layout, **kw)

    @staticmethod
    def concat(parts: list) -> PairArrays:
        """Batches of points one after the other."""
        kw = {}
        for k in PairArrays._ARRAYS:
            vals = [getattr(p, k) for p in parts]
            kw[k] = None if vals[0] is None else np.concatenate(vals, axis=0)
        return PairArrays(parts[0].layout, **kw)

    def key(self, k: int, c: int):
        return self.layout.merge_key(c, float(self.t[k, c]))

    def per_phalanx(self, gap: np.ndarray, merged: np.ndarray):
        """The per-phalanx arrays of :class:`BatchEquilibrium` from the pairs: ``lam, active, normal,
        point, u, v, t, phi, merged`` of each phalanx's strongest active pair (nearest if none)."""
        N, n = self.lam.shape[0], self.layout.n
        score = np.where(self.active, self.lam, -np.inf)
        out_idx = np.zeros((N, n), int)
        for j in range(n):
            cols = np.flatnonzero(self.phalanx == j)
            strongest = cols[np.argmax(score[:, cols], axis=1)]
            nearest = cols[np.argmin(np.nan_to_num(gap[:, cols], nan=np.inf), axis=1)]
            out_idx[:, j] = np.where(self.active[:, cols].any(axis=1), strongest, nearest)
        rows = np.arange(N)[:, None]

        def pick(a):
            return a[rows, out_idx]

        def pick2(a):
            return np.stack([a[:, 0][rows, out_idx], a[:, 1][rows, out_idx]], axis=1)

        act = np.stack([self.active[:, self.phalanx == j].any(axis=1) for j in range(n)], axis=1)
        mrg = pick(merged) & act
        return (
            pick(self.lam),
            act,
            pick2(self.normal),
            pick2(self.point),
            pick(self.u),
            pick(self.v),
            pick(self.t),
            pick(self.phi),
            mrg,
        )

    def region(self, k: int, c: int) -> str:
        """Where on the finger pair ``c`` touches at point ``k`` (see :class:`Contact`)."""
        pr = self.layout.pairs[c]
        capsule = self.layout.profiles[pr.phalanx] == 0
        t = float(self.t[k, c])
        if pr.kind == "object":  # an object vertex on a finger edge
            if capsule:
                return "pad" if 0.0 < t < 1.0 else ("inboard end" if t <= 0.0 else "outboard end")
            if 0.0 < t < 1.0:
                return f"profile edge {pr.edge[0]}"
            return f"profile vertex {pr.edge[0] if t <= 0.0 else pr.edge[1]}"
        if not capsule:
            return f"profile vertex {pr.vertex}"
        if pr.vertex == 0:
            return "inboard end"
        inner = pr.phalanx + 1 < self.layout.n and self.layout.profiles[pr.phalanx + 1] == 0
        return "joint" if inner else "outboard end"

    def contacts(self, k: int) -> list[Contact]:
        """The active pairs of point ``k`` as :class:`Contact` s (a merged pair once)."""
        out = []
        for c in np.flatnonzero(self.active[k]):
            out.append(
                Contact(
                    phalanx=int(self.phalanx[c] + 1),
                    point=self.point[k, :, c].copy(),
                    normal=self.normal[k, :, c].copy(),
                    normal_force=float(self.lam[k, c]),
                    u=float(self.u[k, c]),
                    v=float(self.v[k, c]),
                    phi=float(self.phi[k, c]),
                    region=self.region(k, c),
                    pair=self.layout.pairs[c],
                    point_object=None if self.point_object is None else self.point_object[k, :, c].copy(),
                )
            )
        return out
