"""Grasp-force-focus constraint sets for three-contact planar grasps (Zayas 1992, ch. III–V).

The grasp and its forces are :mod:`finger_opt.model.grasp`, the fingers' torques
:mod:`finger_opt.model.focus_hand`.  Here: the contact codes over a grid of foci (the *stable*
region, code 111), the *safe-and-stable* (SAS) region per rotation sample (stable with every
constraint within its limit), the *net* SAS region (the intersection over the rotation samples), and
the robust maximum moment.

c_map = M_Bz / (m_g r_c) fixes the force pattern up to scale, so the code map
in units of r_c depends only on ψ, μ and c_map, and at fixed c_map all torques
scale with m_g.  Hence the robust maximum moment over an error disk E is exact
without a search:  ``m_g,max = min_{g∈E, φ, joint} τ_max / |τ̂(g, φ)|`` with τ̂
the torques at m_g = 1, and ``M_max = c_map r_c m_g,max``.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass, field

import numpy as np

from ..model.grasp import Grasp, contact_codes


@dataclass
class FocusMap:
    """Constraint sets on a square grid of foci (body frame).

    Attributes
    ----------
    grasp : Grasp
    xs : ndarray, shape (P,)
        Grid coordinates [m] (the same for x and y).
    code : ndarray of int, shape (P, P)
        Three-digit contact code, indexed [iy, ix].
    X, Z : ndarray, shape (P, P, 3)
        Contact forces [N].
    rotations : ndarray, shape (R,)
        φ_b samples [rad] (empty without fingers).
    torque_ratio : ndarray, shape (R, F, m, P, P)
        |τ| / τ_max per rotation, finger and joint (NaN where the posture is unreachable).
    reachable : ndarray of bool, shape (R, F)
        Whether each finger reaches its contact within its joint limits.
    joint_angles : ndarray, shape (R, F, m)
        [rad]
    finger_names : list of str
    """

    grasp: Grasp
    xs: np.ndarray
    code: np.ndarray
    X: np.ndarray
    Z: np.ndarray
    rotations: np.ndarray = field(default_factory=lambda: np.zeros(0))
    torque_ratio: np.ndarray | None = None
    reachable: np.ndarray | None = None
    joint_angles: np.ndarray | None = None
    finger_names: list = field(default_factory=list)
    linear: bool = True
    names: list = field(default_factory=list)  # constraint names per finger (default J{joint}{finger})

    @property
    def cell_area(self) -> float:
        h = float(self.xs[1] - self.xs[0])
        return h * h

    @property
    def stable(self) -> np.ndarray:
        """(P, P) code 111."""
        return self.code == 111

    def feasible(self) -> np.ndarray:
        """(R, P, P): every joint of every finger within its limit (and every finger reaching)."""
        # NaN marks padding (fingers with fewer joints) and unreachable postures; the
        # latter are caught by ``reachable``, so only a ratio above 1 fails here.
        ok = ~np.any(self.torque_ratio > 1.0, axis=(1, 2))
        return ok & np.all(self.reachable, axis=1)[:, None, None]

    def sas(self) -> np.ndarray:
        """(R, P, P) safe-and-stable per rotation sample."""
        return self.stable[None] & self.feasible()

    def net_sas(self) -> np.ndarray:
        """(P, P) intersection of the SAS regions over the rotation samples."""
        return np.all(self.sas(), axis=0)

    def limiting_joints(self) -> list[str]:
        """Joints ``J{joint}{finger}`` (thesis naming) that exceed their limit somewhere in the
        stable region at some rotation sample, most points first."""
        st = self.stable
        counts = {}
        R, F, m = self.torque_ratio.shape[:3]
        for f in range(F):
            for j in range(m):
                c = int(np.sum((self.torque_ratio[:, f, j] > 1.0) & st[None]))
                if c:
                    counts[self.names[f][j] if self.names else f"J{j}{f}"] = c
        return sorted(counts, key=lambda k: -counts[k])


def focus_map(grasp: Grasp, xs, hand=None, rotations=()) -> FocusMap:
    """Contact codes over the grid, and joint torques for every rotation sample.

    Parameters
    ----------
    grasp : Grasp
    xs : array_like, shape (P,)
        Grid coordinates [m].
    hand : FocusHand, optional
        The fingers that make the contacts; without it only the stable region is computed.
    rotations : array_like
        φ_b samples [rad].
    """
    xs = np.asarray(xs, float)
    Xg, Yg = np.meshgrid(xs, xs)
    X, Z = grasp.forces(Xg.ravel(), Yg.ravel())
    P = xs.size
    codes = contact_codes(X, Z, grasp.friction)
    code = (100 * codes[:, 0] + 10 * codes[:, 1] + codes[:, 2]).reshape(P, P)
    fm = FocusMap(grasp, xs, code, X.reshape(P, P, 3), Z.reshape(P, P, 3))
    if hand is None:
        return fm
    rot = np.atleast_1d(np.asarray(rotations, float))
    if rot.size == 0:
        rot = np.zeros(1)
    F = len(hand.fingers)
    m = hand.constraints_per_finger
    ratio = np.full((rot.size, F, m, P, P), np.nan)
    reach = np.zeros((rot.size, F), bool)
    angles = np.full((rot.size, F, m), np.nan)
    for r_i, phi in enumerate(rot):
        rat, ok, th = hand.evaluate(grasp, phi, X, Z)
        reach[r_i] = ok
        ratio[r_i] = rat.reshape(F, m, P, P)
        for f in range(F):
            angles[r_i, f, : th[f].size] = th[f]
    fm.rotations, fm.torque_ratio, fm.reachable = rot, ratio, reach
    fm.joint_angles, fm.finger_names = angles, [getattr(f, "name", f"finger {i}") for i, f in enumerate(hand.fingers)]
    fm.linear = hand.linear
    if hasattr(hand, "constraint_names"):
        fm.names = [hand.constraint_names(f) for f in range(F)]
    return fm


@dataclass
class RobustMoment:
    """The robust maximum moment and the most robust focus.

    Attributes
    ----------
    moment : float
        Largest M_Bz [N·m] for which the error disk stays in the net SAS region.
    grasp_force : float
        Its m_g [N].
    error_radius : float
        [m]
    centre : ndarray, shape (2,)
        The desired focus [m].
    limiting : str
        The joint (J{joint}{finger}) and rotation sample that bind.
    best_point : ndarray, shape (2,) or None
        The single focus with the largest admissible moment [m] (None when no focus is both
        stable and reachable), and ``best_point_moment`` there.  Moments carry the sign of the
        problem's M_Bz: the analysis scales the given moment, so a negative (clockwise) moment
        gives a negative maximum of the same direction.
    best_point_moment : float
    """

    moment: float
    grasp_force: float
    error_radius: float
    centre: np.ndarray
    limiting: str
    best_point: np.ndarray
    best_point_moment: float | None


def robust_maximum_moment(fm: FocusMap, error_radius: float, centre=(0.0, 0.0)) -> RobustMoment:
    """At the map's c_map, the largest M_Bz whose error disk stays safe and stable at every sample.

    ``fm`` must carry torques; they scale with m_g at fixed c_map, so the
    answer is read off the torque ratios exactly (no search).  The disk must
    lie inside the stable region (which does not change with m_g at fixed
    c_map), otherwise the moment is 0.
    """
    if not fm.linear:
        raise ValueError(
            "the exact maximum moment needs torques linear in the contact forces; "
            "use robust_maximum_moment_search for tendon hands"
        )
    g = fm.grasp
    xs = fm.xs
    Xg, Yg = np.meshgrid(xs, xs)
    cx, cy = centre
    disk = (Xg - cx) ** 2 + (Yg - cy) ** 2 <= error_radius**2 + 1e-18
    if not disk.any():  # a disk smaller than the grid: the nearest point
        disk = np.zeros_like(disk)
        disk[np.argmin(np.abs(xs - cy)), np.argmin(np.abs(xs - cx))] = True
    # per point, the largest m_g: τ_max/|τ̂| = m_g / ratio
    with warnings.catch_warnings():  # all-NaN where no finger reaches: handled below
        warnings.simplefilter("ignore", RuntimeWarning)
        worst = np.nanmax(fm.torque_ratio, axis=(0, 1, 2))  # (P, P) at the map's m_g
    reach = np.all(fm.reachable)
    with np.errstate(divide="ignore"):
        mg_point = np.where(fm.stable & reach, g.grasp_force / worst, 0.0)
    if not reach:
        bad = [
            f"{fm.finger_names[f]} at phi_b = {np.degrees(fm.rotations[r]):g} deg"
            for r, f in zip(*np.nonzero(~fm.reachable))
        ]
        mg = 0.0
        limiting = "fingers cannot reach their contacts: " + ", ".join(bad[:4])
    elif not np.all(fm.stable[disk]):
        mg = 0.0
        limiting = "error disk leaves the stable region"
    else:
        mg = float(np.min(mg_point[disk]))
        # which joint and rotation bind at the worst point of the disk
        k = np.argmin(np.where(disk, mg_point, np.inf))
        iy, ix = np.unravel_index(k, mg_point.shape)
        r_i, f, j = np.unravel_index(np.nanargmax(fm.torque_ratio[:, :, :, iy, ix]), fm.torque_ratio.shape[:3])
        limiting = f"J{j}{f} at phi_b = {np.degrees(fm.rotations[r_i]):g} deg"
    scale = g.c_map * g.radius
    if mg_point.max() > 0:
        by, bx = np.unravel_index(int(np.argmax(mg_point)), mg_point.shape)
        best, best_m = np.array([xs[bx], xs[by]]), float(scale * mg_point[by, bx])
    else:  # nothing stable and reachable: there is no best focus
        best, best_m = None, 0.0
    return RobustMoment(
        moment=scale * mg,
        grasp_force=mg,
        error_radius=error_radius,
        centre=np.asarray(centre, float),
        limiting=limiting,
        best_point=best,
        best_point_moment=best_m,
    )


def most_robust_focus(region: np.ndarray, xs) -> tuple[np.ndarray, float]:
    """The point of ``region`` (P, P) farthest from its boundary, and that clearance [m]."""
    from scipy.ndimage import distance_transform_edt

    if not region.any():
        return np.array([np.nan, np.nan]), 0.0
    h = float(xs[1] - xs[0])
    dist = distance_transform_edt(np.pad(region, 1))[1:-1, 1:-1] * h
    k = int(np.argmax(dist))
    iy, ix = np.unravel_index(k, region.shape)
    return np.array([xs[ix], xs[iy]]), float(dist[iy, ix] - 0.5 * h)


def robust_maximum_moment_search(
    grasp: Grasp,
    xs,
    hand,
    rotations,
    error_radius: float,
    centre=(0.0, 0.0),
    tol: float = 1e-3,
    max_grasp_force: float = 1e4,
):
    """The same for hands whose limits are not linear in m_g (tendon fingers): bisection on m_g at
    fixed c_map, recomputing the maps.  Returns ``(moment, grasp_force)`` [N·m, N].

    Assumes that the disk stays safe and stable for every m_g below the answer (checked on the
    bundled examples for several brake settings, not proved: the springs' torques do not scale)."""
    from dataclasses import replace

    Xg, Yg = np.meshgrid(xs, xs)
    disk = (Xg - centre[0]) ** 2 + (Yg - centre[1]) ** 2 <= error_radius**2 + 1e-18
    if not disk.any():
        disk[np.argmin(np.abs(xs - centre[1])), np.argmin(np.abs(xs - centre[0]))] = True
    c = grasp.c_map

    def holds(mg):
        g = replace(grasp, grasp_force=mg, moment=c * grasp.radius * mg)
        return bool(np.all(focus_map(g, xs, hand, rotations).net_sas()[disk]))

    lo, hi = 0.0, grasp.grasp_force
    while holds(hi) and hi < max_grasp_force:
        lo, hi = hi, 2 * hi
    if lo == 0.0 and not holds(1e-9 * grasp.grasp_force + 1e-12):
        return 0.0, 0.0
    while hi - lo > tol * max(hi, 1.0):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if holds(mid) else (lo, mid)
    return c * grasp.radius * lo, lo


def focus_map_for_problem(problem) -> FocusMap:
    """:func:`focus_map` of a focus problem: its grasp, map grid, fingers and rotation samples."""
    return focus_map(problem.grasp, problem.xs, problem.hand, problem.rotations)


def robust_moment_for_problem(problem, fm: FocusMap | None = None) -> RobustMoment | None:
    """The robust maximum moment of a focus problem over its error disk about ``focus.focus_mm``.

    Exact from the map's torque ratios where the hand's limits are linear in the contact forces
    (:func:`robust_maximum_moment`), else by bisection on m_g (:func:`robust_maximum_moment_search`,
    tendon hands).  None where the problem has no fingers or no ``focus.error_radius_mm``.

    Parameters
    ----------
    problem : FocusProblem
    fm : FocusMap, optional
        The problem's map, if already computed (:func:`focus_map_for_problem`).
    """
    if problem.hand is None or problem.error_radius is None:
        return None
    fm = focus_map_for_problem(problem) if fm is None else fm
    if fm.linear:
        return robust_maximum_moment(fm, problem.error_radius, problem.focus)
    mom, mg = robust_maximum_moment_search(
        problem.grasp, problem.xs, problem.hand, problem.rotations, problem.error_radius, problem.focus
    )
    return RobustMoment(
        moment=mom,
        grasp_force=mg,
        error_radius=problem.error_radius,
        centre=problem.focus,
        limiting="bisection on m_g at fixed c_map",
        best_point=None,
        best_point_moment=None,
    )


@dataclass
class FocusAnalysis:
    """What ``finger-opt focus`` computes of a focus problem.

    Attributes
    ----------
    map : FocusMap
    best_focus : (ndarray (2,), float) or None
        The most robust focus of the net SAS region and its clearance [m] (:func:`most_robust_focus`);
        None without fingers.
    robust : RobustMoment or None
        :func:`robust_moment_for_problem`.
    """

    map: FocusMap
    best_focus: tuple | None
    robust: RobustMoment | None


def focus_analysis_for_problem(problem) -> FocusAnalysis:
    """The focus map, the most robust focus and the robust maximum moment of a focus problem."""
    fm = focus_map_for_problem(problem)
    best = most_robust_focus(fm.net_sas(), problem.xs) if problem.hand is not None else None
    return FocusAnalysis(fm, best, robust_moment_for_problem(problem, fm))
