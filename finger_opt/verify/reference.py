"""A reference equilibrium of a finger against a fixed object of any shape: IPOPT on the potential.

An equilibrium of a frictionless finger against a fixed object is a
constrained minimum of its potential (:func:`~finger_opt.statics.potential.potential`),

    min_q V(q)   s.t.   g_c(q) ≥ 0 for every candidate pair c,   lower ≤ q ≤ upper,

with the locked joints fixed.  The pairs are every vertex–edge pair between
the object and each phalanx (:func:`~finger_opt.model.shape.candidate_pairs`,
:func:`~finger_opt.model.shape_contact.vertex_feature`): the object is ``A``,
the phalanx ``B`` at its proper pose ``(J_{j−1}, θ̃_j)``, where ``θ̃_j`` is
the direction of ``a_x`` (for a ``cw`` finger ``π − θ_j``) and a ``cw``
profile is reflected, ``(u, v) → (u, −v)`` (docs/design/shapes.md §0).  A
capsule phalanx is its link segment grown by the pad radius; a capsule's
distal vertex and the next capsule's proximal one are the same point (the
joint) and enter once.

This module is *independent* of finger-opt's equilibrium solver: it is the
general-purpose interior-point method of ``benchmarks/baseline.py`` (IPOPT
with MUMPS through CasADi's ``nlpsol``) on the same potential, with IPOPT's
multipliers as the answer's forces: a pair's multiplier is its normal force,
a joint bound's the torque its stop holds.  ``finger-opt verify`` compares
MuJoCo's settled models of shaped objects and profiled phalanges with it.

IPOPT is not a descent method and finds *a* local minimum.  To stay on the
branch the quasi-statically closing finger follows, the tension is raised in
:data:`CONTINUATION_STEPS` levels from the open posture, each level started
from the last; or the caller gives a start posture (MuJoCo's, to ask whether
it is a minimum of this model too).  And IPOPT's steps are kept short: each
solve is confined to a box of half-width ``δ`` round its start, repeated
until no side of the box holds the answer.  The pair gaps alone cannot see a
phalanx that has passed *through* the object (a link crossing a box with
every vertex and every end clear of the other's outline); in a box of
``δ`` no point of the finger moves more than ``δ · reach`` (``reach`` the
distance from the base to the farthest point of the finger), and with that
below the sum of radii ``r_object + r_phalanx`` a pair's core distance cannot
go from one side of an edge to the other without going below zero.  The
answer's exact gap (:func:`~finger_opt.model.shape.gap`) checks it.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cache

import casadi as ca
import numpy as np

from ..model.design import FingerDesign, design_size, design_vector
from ..model.phalanx import absolute_angles, joint_positions, phalanx_axes, unpack
from ..model.shape import Shape, candidate_pairs, gap
from ..model.shape_contact import vertex_feature
from ..statics.potential import potential

CONTINUATION_STEPS = 16  # tension levels from 0 to the tendon tension
MAX_STEP = 0.1  # rad: the largest half-width of a solve's box of joint angles
STEP_FRACTION = 0.5  # of the smallest radius sum over the finger's reach: the box's half-width
MAX_SOLVES = 400  # boxes per answer
IPOPT_TOL = 1e-12  # IPOPT's tolerances (as the benchmarks' baseline)
IPOPT_ACCEPTABLE_TOL = 1e-9
MAX_ITER = 500
AT_BOUND = 1e-7  # rad: a joint this close to a limit is at its stop
PENETRATION_TOL = 1e-9  # m: the exact gap of an answer may be this negative
START_PENETRATION = 1e-4  # m: a given start (a settled soft-contact state) may overlap this much
RESIDUAL_TOL = 1e-7  # N·m: the stationarity an answer must meet, with non-negative forces
CAPSULE = 0  # layout entry of a phalanx without a profile


@dataclass
class ReferenceEquilibrium:
    """The reference answer, as one-row arrays (the fields of ``BatchEquilibrium`` verify reads).

    Attributes
    ----------
    q : ndarray, shape (1, n)
        [rad]
    converged, valid : ndarray of bool, shape (1,)
    reason : list of str
    force_on_object : ndarray, shape (1, 2)
        The finger's resultant force on the object [N].
    bound : ndarray of int, shape (1, n)
        −1 lower stop, +1 upper stop, 0 off, 2 locked.
    hold : ndarray, shape (1, n)
        Torque of each stop or lock in eq. 25's sense (positive at an upper stop) [N·m].
    pair_force : ndarray, shape (1, m)
        Normal force of each candidate pair [N] (see ``pair_phalanx``, ``pairs``).
    pair_gap : ndarray, shape (1, m)
        [m]
    normal : ndarray, shape (1, 2, m)
        Unit normal of each pair, from the phalanx into the object.
    point : ndarray, shape (1, 2, m)
        Each pair's contact point on the phalanx [m].
    pair_phalanx : ndarray of int, shape (m,)
        Phalanx (0-based) of each pair.
    pairs : list of Pair
        Each pair, the object as ``A`` (``owner == "a"``: an object vertex).
    min_gap : ndarray, shape (1,)
        Smallest exact gap of a phalanx and the object (:func:`~finger_opt.model.shape.gap`) [m].
    residual : ndarray, shape (1,)
        Largest joint residual of the stationarity condition [N·m].
    iterations : int
        IPOPT iterations over all levels.
    """

    q: np.ndarray
    converged: np.ndarray
    valid: np.ndarray
    reason: list
    force_on_object: np.ndarray
    bound: np.ndarray
    hold: np.ndarray
    pair_force: np.ndarray
    pair_gap: np.ndarray
    normal: np.ndarray
    point: np.ndarray
    pair_phalanx: np.ndarray
    pairs: list
    min_gap: np.ndarray
    residual: np.ndarray
    iterations: int = 0

    def active(self, force_tol: float = 1e-9) -> np.ndarray:
        """Pairs that carry a force (m,) of bool."""
        return self.pair_force[0] > force_tol


def layout(design: FingerDesign) -> tuple[int, ...]:
    """Per phalanx :data:`CAPSULE` or its profile's vertex count."""
    profiles = design.profiles or (None,) * design.n
    return tuple(CAPSULE if p is None else p.count for p in profiles)


def _pair_list(k_obj: int, lay: tuple[int, ...]) -> list[tuple[int, object]]:
    """``(phalanx, Pair)`` of every candidate pair; a joint shared by two capsules enters once."""
    out = []
    for j, k in enumerate(lay):
        for pr in candidate_pairs(k_obj, 2 if k == CAPSULE else k):
            shared = j > 0 and k == CAPSULE and lay[j - 1] == CAPSULE and pr.owner == "b" and pr.vertex == 0
            if not shared:
                out.append((j, pr))
    return out


@cache
def _functions(n: int, k_obj: int, lay: tuple[int, ...]):
    """The NLP and the answer's Functions for ``n`` phalanges, a ``k_obj``-vertex object, ``lay``.

    Parameters ``p = [design, f_tendon, object vertices (column-major), object radius, object pose,
    then per profiled phalanx its vertices (column-major) and radius]``.
    """
    q = ca.SX.sym("q", n)
    d = ca.SX.sym("design", design_size(n))
    f_t = ca.SX.sym("f_tendon")
    ov, orad, opose = ca.SX.sym("object_vertices", 2, k_obj), ca.SX.sym("object_radius"), ca.SX.sym("object_pose", 3)
    parts, profiles = [d, f_t, ca.vec(ov), orad, opose], []
    pd = unpack(d, n)
    for j, k in enumerate(lay):
        if k == CAPSULE:
            zero = ca.SX.zeros(1)
            verts = ca.horzcat(ca.vertcat(zero, zero), ca.vertcat(pd["links"][j], zero))
            profiles.append((verts, pd["pad_radius"]))
        else:
            pv, pr = ca.SX.sym(f"profile{j + 1}", 2, k), ca.SX.sym(f"profile{j + 1}_radius")
            parts += [ca.vec(pv), pr]
            profiles.append((pv, pr))
    p = ca.vertcat(*parts)
    joints = joint_positions(q, d, n)
    poses = []
    for j, th in enumerate(absolute_angles(q)):
        ax, _ = phalanx_axes(th, pd["mirror"])
        poses.append(ca.vertcat(joints[j], ca.atan2(ax[1], ax[0])))  # the proper pose of a_x
    gaps, normals, points = [], [], []
    for j, pr in _pair_list(k_obj, lay):
        pv, prad = profiles[j]
        s, e = pr.edge
        if pr.owner == "a":  # an object vertex against a phalanx edge
            f = vertex_feature(ov[:, pr.vertex], orad, opose, pv[:, s], None if s == e else pv[:, e], prad, poses[j])
            normals.append(f["normal"])
            points.append(f["point_e"])
        else:  # a phalanx vertex against an object edge
            f = vertex_feature(pv[:, pr.vertex], prad, poses[j], ov[:, s], ov[:, e], orad, opose)
            normals.append(-f["normal"])
            points.append(f["point_v"])
        gaps.append(f["gap"])
    g = ca.vertcat(*gaps)
    V = potential(q, d, f_t, n)
    lam_g = ca.SX.sym("lam_g", g.numel())
    stat = ca.gradient(V, q) + ca.mtimes(ca.jacobian(g, q).T, lam_g)
    opts = {
        "ipopt.print_level": 0,
        "print_time": False,
        "ipopt.tol": IPOPT_TOL,
        "ipopt.acceptable_tol": IPOPT_ACCEPTABLE_TOL,
        "ipopt.constr_viol_tol": IPOPT_TOL,
        "ipopt.max_iter": MAX_ITER,
        "ipopt.sb": "yes",
    }
    solver = ca.nlpsol("reference", "ipopt", {"x": q, "p": p, "f": V, "g": g}, opts)
    answer = ca.Function(
        "reference_answer",
        [q, p, lam_g],
        [g, ca.horzcat(*normals), ca.horzcat(*points), stat, ca.horzcat(*joints), ca.vertcat(*[ps[2] for ps in poses])],
        ["q", "p", "lam_g"],
        ["gap", "normal", "point", "stationarity", "joints", "angles"],
    )
    return solver, answer


def _parameters(design: FingerDesign, obj: Shape, tendon: float, lay) -> np.ndarray:
    parts = [design_vector(design), [tendon], obj.vertices.ravel(), [obj.radius], obj.pose]
    for j, k in enumerate(lay):
        if k != CAPSULE:
            prof = design.profiles[j]
            v = prof.vertices * (np.array([1.0, -1.0]) if design.flexion == "cw" else 1.0)
            if design.flexion == "cw" and k >= 3:
                v = v[::-1]  # reflected, and counter-clockwise again
            parts += [v.ravel(), [prof.radius]]
    return np.concatenate([np.asarray(a, float).ravel() for a in parts])


def _exact_gap(design: FingerDesign, obj: Shape, lay, joints: np.ndarray, angles: np.ndarray, p) -> float:
    """Smallest exact gap (cores overlapping included) of the phalanges at their poses [m]."""
    out = np.inf
    for j, k in enumerate(lay):
        if k == CAPSULE:
            shape = Shape(np.array([[0.0, 0.0], [design.links[j], 0.0]]), design.pad_radius)
        else:
            shape = design.profiles[j]
            v = shape.vertices * (np.array([1.0, -1.0]) if design.flexion == "cw" else 1.0)
            shape = Shape(v[::-1] if design.flexion == "cw" and k >= 3 else v, shape.radius)
        out = min(out, gap(obj, shape.placed(joints[:, j], float(angles[j]))))
    return float(out)


def step_size(design: FingerDesign, obj: Shape) -> float:
    """Half-width ``δ`` of a solve's box of joint angles [rad] (see the module's docstring)."""
    profiles = design.profiles or (None,) * design.n
    radii, reach = [], 0.0
    for j, prof in enumerate(profiles):
        if prof is None:
            radii.append(design.pad_radius)
            extent = design.links[j] + design.pad_radius
        else:
            radii.append(prof.radius)
            extent = float(np.max(np.hypot(*prof.vertices.T))) + prof.radius
        reach = max(reach, float(np.sum(design.links[:j])) + extent)
    return min(MAX_STEP, STEP_FRACTION * (obj.radius + min(radii)) / reach)


def shape_equilibrium(
    design: FingerDesign,
    obj: Shape,
    tendon: float,
    locked=None,
    start=None,
    steps: int = CONTINUATION_STEPS,
) -> ReferenceEquilibrium:
    """The reference equilibrium of ``design`` against the fixed object ``obj`` at ``tendon`` [N].

    Parameters
    ----------
    design : FingerDesign
        Its ``profiles`` (where it has them) are the phalanges' shapes.
    obj : Shape
        The placed object [m, rad].
    tendon : float
        [N]
    locked : array_like, shape (n,), optional
        Locked angles [rad], NaN free.
    start : array_like, shape (n,), optional
        Solve at the full tension from this posture [rad] (e.g. MuJoCo's) instead of raising the
        tension from the open posture.
    steps : int
        Tension levels of the continuation.
    """
    n, lay = design.n, layout(design)
    solver, answer = _functions(n, obj.count, lay)
    lk = np.full(n, np.nan) if locked is None else np.asarray(locked, float)
    fixed = np.isfinite(lk)
    lbx, ubx = np.where(fixed, lk, design.lower), np.where(fixed, lk, design.upper)
    q0 = np.where(fixed, lk, design.open_posture if start is None else np.clip(start, lbx, ubx))
    pairs = _pair_list(obj.count, lay)
    m = len(pairs)
    levels = [tendon] if start is not None else list(np.linspace(0.0, tendon, steps + 1)[1:])
    reason, iterations = "", 0
    p0 = _parameters(design, obj, 0.0 if start is None else tendon, lay)
    g0, _, _, _, j0, a0 = (np.asarray(x) for x in answer(q0, p0, np.zeros(m)))
    allowed = PENETRATION_TOL if start is None else START_PENETRATION
    if _exact_gap(design, obj, lay, j0, a0.ravel(), p0) < -allowed:
        reason = "the finger overlaps the object where it starts"
        return _failed(n, m, pairs, reason, valid=start is not None)
    q, lam_g, lam_x = q0, np.zeros(m), np.zeros(n)
    delta, solves = step_size(design, obj), 0
    for f in levels:
        p = _parameters(design, obj, f, lay)
        while True:
            lo, hi = np.maximum(lbx, q - delta), np.minimum(ubx, q + delta)
            sol = solver(x0=q, p=p, lbx=lo, ubx=hi, lbg=0.0, ubg=np.inf)
            st = solver.stats()
            iterations, solves = iterations + int(st.get("iter_count", 0)), solves + 1
            if not st["success"]:
                return _failed(n, m, pairs, f"IPOPT: {st['return_status']} at {f:g} N", iterations=iterations)
            q_new = np.asarray(sol["x"]).ravel()
            lam_g, lam_x = np.asarray(sol["lam_g"]).ravel(), np.asarray(sol["lam_x"]).ravel()
            boxed = ((lo > lbx) & (q_new - lo < AT_BOUND)) | ((hi < ubx) & (hi - q_new < AT_BOUND))
            q = q_new
            if not boxed.any():
                break
            if solves >= MAX_SOLVES:
                return _failed(
                    n, m, pairs, f"no answer within {MAX_SOLVES} steps of {delta:.3g} rad", iterations=iterations
                )
    g, normal, point, stat, joints, angles = (np.asarray(x) for x in answer(q, p, lam_g))
    force = np.maximum(-lam_g, 0.0)  # CasADi's multiplier of an active lower bound is ≤ 0
    residual = float(np.max(np.abs(np.where(fixed, 0.0, stat.ravel() + lam_x)), initial=0.0))
    at_lo, at_hi = (~fixed) & (q - lbx < AT_BOUND), (~fixed) & (ubx - q < AT_BOUND)
    bound = np.where(fixed, 2, np.where(at_lo, -1, np.where(at_hi, 1, 0)))
    hold = np.where(bound != 0, lam_x, 0.0)
    min_gap = _exact_gap(design, obj, lay, joints, angles.ravel(), p)
    if min_gap < -PENETRATION_TOL:
        reason = f"the answer penetrates the object by {-min_gap:.1e} m"
    elif residual > RESIDUAL_TOL or np.min(-lam_g, initial=0.0) < -RESIDUAL_TOL:
        reason = f"the answer's stationarity residual is {residual:.1e} N·m"
    return ReferenceEquilibrium(
        q=q[None],
        converged=np.array([not reason]),
        valid=np.array([True]),
        reason=[reason],
        force_on_object=(normal @ force)[None],
        bound=bound[None],
        hold=hold[None],
        pair_force=force[None],
        pair_gap=g.ravel()[None],
        normal=normal[None],
        point=point[None],
        pair_phalanx=np.array([j for j, _ in pairs]),
        pairs=[pr for _, pr in pairs],
        min_gap=np.array([min_gap]),
        residual=np.array([residual]),
        iterations=iterations,
    )


def _failed(n, m, pairs, reason, valid=True, iterations=0) -> ReferenceEquilibrium:
    nan = np.full((1, n), np.nan)
    return ReferenceEquilibrium(
        q=nan,
        converged=np.array([False]),
        valid=np.array([valid]),
        reason=[reason],
        force_on_object=np.full((1, 2), np.nan),
        bound=np.zeros((1, n), int),
        hold=nan.copy(),
        pair_force=np.full((1, m), np.nan),
        pair_gap=np.full((1, m), np.nan),
        normal=np.full((1, 2, m), np.nan),
        point=np.full((1, 2, m), np.nan),
        pair_phalanx=np.array([j for j, _ in pairs]),
        pairs=[pr for _, pr in pairs],
        min_gap=np.array([np.nan]),
        residual=np.array([np.nan]),
        iterations=iterations,
    )


__all__ = ["CONTINUATION_STEPS", "ReferenceEquilibrium", "layout", "shape_equilibrium"]
