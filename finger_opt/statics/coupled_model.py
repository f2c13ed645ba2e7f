"""A whole hand as one system: its potential, every candidate contact, and their derivatives.

The unknowns are every finger's joint angles stacked, ``z = [q_1 … q_F]`` (``Σ n_f``,)
[rad]; the object is fixed.  The potential is the sum of the fingers'
(:func:`~finger_opt.statics.potential.potential`, one tendon tension shared by all), and
the constraints are the candidate contact pairs (:func:`~finger_opt.model.shape.candidate_pairs`)
of

* the object (``A``) against every phalanx (``B``): today's convention, ``normal`` from
  the finger into the object, the finger's surface point ``point_b``;
* every phalanx of finger ``f`` (``A``) against every phalanx of a later finger
  ``h > f`` (``B``): capsule against capsule, four pairs each.

Each phalanx enters at its *proper* pose (``docs/design/shapes.md`` §0), placed at its
inboard joint ``J_{j−1}`` and turned by ``θ_j`` (``ccw``) or ``π − θ_j`` (``cw``), as its
capsule (the link segment ``(0, 0)–(ℓ, 0)`` grown by the pad radius) or its profile
(``FingerDesign.profiles``).  A ``cw`` finger's phalanx frame is a reflection, so its
profile enters reflected, ``(u, v) → (u, −v)`` with the vertex order reversed; the capsule
is its own mirror image.  The outlines are inputs (``outlines``, :func:`stacked_outlines`),
keyed by the *layout*: the vertex count of each phalanx, 2 for a capsule.

Derivatives with respect to ``z`` are the pose-level closed forms of
:mod:`finger_opt.model.shape_contact` composed with the phalanx poses: with ``P = ∂x/∂z``
(6, Σn) the Jacobian of the pair's two poses ``x = (pose_A, pose_B)``,

    ∂g/∂z = (∂g/∂x) P,    Σ_c w_c ∇²_z g_c = Pᵀ (Σ_c w_c ∂²g_c/∂x²) P + ∇²_z (aᵀ x(z)),
    a = Σ_c w_c ∂g_c/∂x   (held constant).

A pose depends on one finger only, so the mixed block between two fingers is
``P_fᵀ H_fh P_h``: not zero on a flat, where the edge's rotation and the vertex's
translation couple.  ``tests/test_coupled.py`` checks both against CasADi's automatic
derivatives of the gaps.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache

import casadi as ca
import numpy as np

from ..model.design import FingerDesign, design_size, design_vector
from ..model.phalanx import absolute_angles, joint_positions, unpack
from ..model.shape import Pair, Shape, candidate_pairs
from ..model.shape_contact import POSE_SIZE, shape_contacts
from .potential import potential

# Core vertices of a capsule phalanx: its inboard and outboard joint.
CAPSULE_VERTICES = 2


@dataclass(frozen=True)
class BodyPair:
    """Two bodies that may touch: ``a`` and ``b`` are ``"object"`` or ``(finger, phalanx)``
    (0-based); ``pairs`` their candidate pairs, which sit at ``offset …`` in the hand's list."""

    a: object
    b: tuple
    pairs: tuple
    offset: int

    @property
    def finger_finger(self) -> bool:
        return self.a != "object"

    @property
    def slice(self) -> slice:
        return slice(self.offset, self.offset + len(self.pairs))


def body_pairs(layouts: tuple[tuple[int, ...], ...], object_count: int) -> list[BodyPair]:
    """The hand's body pairs in order: the object against each finger's phalanges, then every
    phalanx of finger f against every phalanx of each later finger.  ``layouts``: per finger,
    the core vertex count of each phalanx (:func:`layout`)."""
    out, off = [], 0
    ns = [len(lay) for lay in layouts]
    for f, n in enumerate(ns):
        for j in range(n):
            prs = tuple(candidate_pairs(object_count, layouts[f][j]))
            out.append(BodyPair("object", (f, j), prs, off))
            off += len(prs)
    for f in range(len(ns)):
        for h in range(f + 1, len(ns)):
            for i in range(ns[f]):
                for j in range(ns[h]):
                    prs = tuple(candidate_pairs(layouts[f][i], layouts[h][j]))
                    out.append(BodyPair((f, i), (h, j), prs, off))
                    off += len(prs)
    return out


def _vertex_id(body, vertex: int, count: int):
    """One physical vertex: an object vertex, a profile's vertex, or a finger's joint point (a
    capsule's inboard vertex is joint ``j``, its outboard one joint ``j + 1``; two capsule
    phalanges j and j+1 share one)."""
    if body == "object":
        return ("object", vertex)
    f, j = body
    if count != CAPSULE_VERTICES:
        return ("profile", f, j, vertex)
    return ("joint", f, j + vertex)


def merge_key(bp: BodyPair, pr: Pair, t: float, counts=(CAPSULE_VERTICES, CAPSULE_VERTICES)):
    """Pairs with equal keys are the same function near a contact (``docs/design/shapes.md`` §3.2).

    Vertex against vertex (``t`` clipped to an end of the edge, or two points): the unordered
    pair of the two vertices.  Vertex on the flat of an edge: the vertex and that edge.
    ``counts``: the core vertex counts of ``bp.a`` and ``bp.b``."""
    (own, k_own), (other, k_other) = ((bp.a, counts[0]), (bp.b, counts[1]))[:: 1 if pr.owner == "a" else -1]
    v = _vertex_id(own, pr.vertex, k_own)
    s, e = pr.edge
    if s == e or t <= 0.0:
        return frozenset((v, _vertex_id(other, s, k_other)))
    if t >= 1.0:
        return frozenset((v, _vertex_id(other, e, k_other)))
    return ("flat", v, other, pr.edge)


def _phalanx_poses(q: ca.SX, d: ca.SX, n: int) -> list[ca.SX]:
    """Proper poses ``[x, y, θ]`` of an n-phalanx finger's capsules (symbolic)."""
    p = unpack(d, n)
    m = p["mirror"]
    joints = joint_positions(q, d, n)
    return [ca.vertcat(joints[j], (1 - m) / 2 * math.pi + m * th) for j, th in enumerate(absolute_angles(q))]


def layout(design: FingerDesign) -> tuple[int, ...]:
    """Core vertex count of each phalanx: 2 for a capsule, the profile's otherwise."""
    prof = design.profiles or (None,) * design.n
    return tuple(CAPSULE_VERTICES if p is None else p.count for p in prof)


def proper_outlines(design: FingerDesign) -> list[tuple[np.ndarray, float]]:
    """Each phalanx's core vertices (k, 2) in its proper pose's frame [m] and radius [m]: the capsule,
    or the profile (reflected across the link for a ``cw`` finger, order reversed)."""
    prof = design.profiles or (None,) * design.n
    out = []
    for j, p in enumerate(prof):
        if p is None:
            out.append((np.array([[0.0, 0.0], [design.links[j], 0.0]]), design.pad_radius))
        elif design.mirror > 0:
            out.append((p.vertices.copy(), p.radius))
        else:
            out.append(((p.vertices * np.array([1.0, -1.0]))[::-1].copy(), p.radius))
    return out


def stacked_outlines(designs) -> np.ndarray:
    """The ``outlines`` input: every phalanx's proper vertices (column-major, (2, k)) then its radius."""
    return np.concatenate([np.r_[v.T.ravel(order="F"), r] for d in designs for v, r in proper_outlines(d)])


def phalanx_shapes(design: FingerDesign, q) -> list[Shape]:
    """The phalanges (capsules or profiles) of a finger at posture ``q`` (n,) [rad], placed in the
    palm frame (numpy)."""
    th = np.cumsum(np.asarray(q, float))
    x = design.mirror * np.cos(th)
    y = np.sin(th)
    joints = design.base + np.r_[np.zeros((1, 2)), np.cumsum(design.links[:, None] * np.c_[x, y], axis=0)]
    ang = (1 - design.mirror) / 2 * math.pi + design.mirror * th
    return [Shape(v, r, joints[j], float(ang[j])) for j, (v, r) in enumerate(proper_outlines(design))]


def _split(z: ca.SX, D: ca.SX, ns):
    qs, ds, a, b = [], [], 0, 0
    for n in ns:
        qs.append(z[a : a + n])
        ds.append(D[b : b + design_size(n)])
        a, b = a + n, b + design_size(n)
    return qs, ds


@lru_cache(maxsize=None)
def hand_functions(layouts: tuple[tuple[int, ...], ...], object_count: int) -> dict[str, ca.Function]:
    """Named Functions of a hand of fingers with phalanges of ``layouts`` (per finger, each
    phalanx's core vertex count, :func:`layout`) around an object of ``object_count`` core vertices.

    Inputs: ``z`` (Σn,) [rad]; ``designs`` the fingers' design vectors stacked
    (:func:`stacked_designs`); ``outlines`` the phalanges' proper outlines
    (:func:`stacked_outlines`); ``object_vertices`` (2, k) [m] in the object's frame,
    ``object_radius`` [m], ``object_pose`` (3,) [m, m, rad]; ``f_tendon`` [N]; ``lam`` (m,)
    one multiplier per candidate pair [N].

    ``hand_value(z, designs, outlines, object_vertices, object_radius, object_pose, f_tendon) -> V, gap``
        The potential [J] and every pair's gap (m,) [m].
    ``hand_kkt(z, lam, designs, outlines, object_vertices, object_radius, object_pose, f_tendon)
    -> V, grad_V, gap, dgap, hess_L, t, normal, point_a, point_b``
        ``dgap`` (m, Σn); ``hess_L = ∇²V − Σ_c lam_c ∇²g_c`` (Σn, Σn); per pair its edge
        parameter ``t`` (m,), unit ``normal`` (2, m) from B to A and the contact points on A
        and B (2, m) [m].
    """
    ns = tuple(len(lay) for lay in layouts)
    nz = sum(ns)
    z = ca.SX.sym("z", nz)
    D = ca.SX.sym("designs", sum(design_size(n) for n in ns))
    outl = ca.SX.sym("outlines", sum(2 * k + 1 for lay in layouts for k in lay))
    ov = ca.SX.sym("object_vertices", 2, object_count)
    orad = ca.SX.sym("object_radius")
    opose = ca.SX.sym("object_pose", POSE_SIZE)
    f_t = ca.SX.sym("f_tendon")
    bps = body_pairs(layouts, object_count)
    m = bps[-1].offset + len(bps[-1].pairs)
    lam = ca.SX.sym("lam", m)
    qs, ds = _split(z, D, ns)
    poses = [_phalanx_poses(q, d, n) for q, d, n in zip(qs, ds, ns)]
    shapes, at = [], 0
    for lay in layouts:
        shapes.append([])
        for k in lay:
            shapes[-1].append((ca.reshape(outl[at : at + 2 * k], 2, k), outl[at + 2 * k]))
            at += 2 * k + 1

    def body(b):
        if b == "object":
            return ov, orad, opose
        f, j = b
        return (*shapes[f][j], poses[f][j])

    V = sum((potential(q, d, f_t, n) for q, d, n in zip(qs, ds, ns)), ca.SX(0))
    out = {k: [] for k in ("gap", "t", "normal", "point_a", "point_b", "dgap")}
    whess = ca.SX.zeros(nz, nz)
    for bp in bps:
        va, ra, pa = body(bp.a)
        vb, rb, pb = body(bp.b)
        sc = shape_contacts(va, ra, pa, vb, rb, pb)
        x = ca.vertcat(pa, pb)
        P = ca.jacobian(x, z)
        w = lam[bp.slice]
        W = ca.SX.zeros(2 * POSE_SIZE, 2 * POSE_SIZE)
        for c in range(len(bp.pairs)):
            W += w[c] * sc["hess"][2 * POSE_SIZE * c : 2 * POSE_SIZE * (c + 1), :]
        a = ca.mtimes(w.T, sc["dgap"]).T
        a_held = ca.SX.sym("a", 2 * POSE_SIZE)
        second = ca.substitute(ca.hessian(ca.dot(a_held, x), z)[0], a_held, a)
        whess += ca.mtimes(P.T, ca.mtimes(W, P)) + second
        for key in ("gap", "t", "normal", "point_a", "point_b"):
            out[key].append(sc[key])
        out["dgap"].append(ca.mtimes(sc["dgap"], P))
    gap, t = ca.vertcat(*out["gap"]), ca.vertcat(*out["t"])
    normal, pt_a, pt_b = (ca.horzcat(*out[k]) for k in ("normal", "point_a", "point_b"))
    dgap = ca.vertcat(*out["dgap"])
    hess_L = ca.hessian(V, z)[0] - whess
    opts = {"cse": True}
    geo = ["designs", "outlines", "object_vertices", "object_radius", "object_pose", "f_tendon"]
    return {
        "hand_value": ca.Function(
            "hand_value", [z, D, outl, ov, orad, opose, f_t], [V, gap], ["z", *geo], ["V", "gap"], opts
        ),
        "hand_kkt": ca.Function(
            "hand_kkt",
            [z, lam, D, outl, ov, orad, opose, f_t],
            [V, ca.gradient(V, z), gap, dgap, hess_L, t, normal, pt_a, pt_b],
            ["z", "lam", *geo],
            ["V", "grad_V", "gap", "dgap", "hess_L", "t", "normal", "point_a", "point_b"],
            opts,
        ),
    }


def stacked_designs(designs) -> np.ndarray:
    """The fingers' design vectors one after the other (the ``designs`` input)."""
    return np.concatenate([design_vector(d) for d in designs])
