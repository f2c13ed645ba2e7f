"""Candidate contacts between two rounded convex shapes: gap, normal, points and derivatives.

A candidate pair (:class:`~finger_opt.model.shape.Pair`) is a vertex ``ξ`` of
one shape, the *vertex owner* ``V`` grown by ``r_V``, against an edge
``(ε₀, ε₁)`` of the other, the *edge owner* ``E`` grown by ``r_E``; both are
given in their shape's own frame and placed by the poses
``x_V = (c_V, θ_V)``, ``x_E = (c_E, θ_E)``.  In the palm frame

    p = c_V + R(θ_V) ξ,   a = c_E + R(θ_E) ε₀,   b = c_E + R(θ_E) ε₁,
    t = clip((p − a)·(b − a) / |b − a|², 0, 1),   s = a + t (b − a),
    g = |p − s| − r_V − r_E,   n = (p − s) / |p − s|,

the gap between the vertex's disc and the edge's capsule, exactly today's
capsule–circle gap (:mod:`.contact`).  ``n`` points from the edge owner to the
vertex owner.  The contact points are ``p − r_V n`` on ``V`` and
``s + r_E n = p − (|p − s| − r_E) n`` on ``E``.  Two points (both shapes
circles) are the one pair with ``ε₀ = ε₁`` and ``s = a``.

Derivatives with respect to ``x = (c_V, θ_V, c_E, θ_E)`` (6,), in closed
form.  Write ``u^⊥ = (−u_y, u_x)`` (the planar ``k × u``),
``D_p = ∂p/∂x = [I, (p − c_V)^⊥, 0, 0]`` and ``D_s = [0, 0, I, (s − c_E)^⊥]``
(the motion of the edge's material point at ``s``), ``D = D_p − D_s``.
The closest point's slide along the edge drops out (envelope theorem):

    ∂g/∂x = nᵀ D.

On the rounded end (``t`` clipped, the vertex seen from a corner of ``E``:
curved) ``n`` turns with the whole relative motion,

    ∂n/∂x = (I − n nᵀ) D / |p − s|,
    ∂²g/∂x² = Dᵀ (I − n nᵀ) D / |p − s| + diag(0, 0, −n·(p − c_V), 0, 0, n·(s − c_E));

on the flat (``0 < t < 1``) ``n`` is the edge's normal and turns with ``E``
alone, ``∂n/∂θ_E = n^⊥``, and ``g = n·(p − a) − r_V − r_E`` gives

    ∂²g/∂c_V∂θ_E = n^⊥,   ∂²g/∂c_E∂θ_E = −n^⊥,   ∂²g/∂θ_V² = −n·(p − c_V),
    ∂²g/∂θ_V∂θ_E = n·(p − c_V),   ∂²g/∂θ_E² = −n·(p − c_E),   the rest 0.

Both pieces agree in ``g`` and ``∂g/∂x`` where ``t`` reaches 0 or 1 (the gap
is C¹ wherever the vertex is off the edge); the curvature jumps there, as at
the end of today's capsule.  The contact points follow:
``∂(p − r_V n)/∂x = D_p − r_V ∂n/∂x`` and
``∂(s + r_E n)/∂x = D_p − n ∂g/∂x − (|p − s| − r_E) ∂n/∂x``.

:func:`shape_contacts` gathers every candidate pair of two shapes with ``k_A``
and ``k_B`` core vertices, oriented from ``B`` to ``A`` (the force on ``A``
of an active pair is ``+λ n``) and differentiated with respect to
``(pose_A, pose_B)``; :func:`build_shape_contacts` wraps both as named
Functions.  Shape data (vertices, radii) are inputs, not constants, so one
Function serves every pair of shapes with those vertex counts.
"""

from __future__ import annotations

from functools import cache

import casadi as ca

from .shape import candidate_pairs

# Pose layout: [x, y, θ] in metres and radians.
POSE_SIZE = 3
# Names of the per-pair outputs, in order.
PAIR_OUTPUTS = ("gap", "t", "normal", "point_a", "point_b", "dgap", "hess", "dnormal", "dpoint_a", "dpoint_b")
# ``(pose_E, pose_V)`` → ``(pose_V, pose_E)``: the derivative columns of a pair
# whose vertex owner is B, seen from (A, B).
_SWAP = [3, 4, 5, 0, 1, 2]


def _rot(theta: ca.SX) -> ca.SX:
    c, s = ca.cos(theta), ca.sin(theta)
    return ca.vertcat(ca.horzcat(c, -s), ca.horzcat(s, c))


def _perp(u: ca.SX) -> ca.SX:
    """``k × u`` for a planar vector: ``(−u_y, u_x)``."""
    return ca.vertcat(-u[1], u[0])


def vertex_feature(
    vertex: ca.SX, r_v: ca.SX, pose_v: ca.SX, edge_start: ca.SX, edge_end: ca.SX | None, r_e: ca.SX, pose_e: ca.SX
) -> dict[str, ca.SX]:
    """One candidate pair, vertex owner first (symbolic); see the module's equations.

    Parameters
    ----------
    vertex : SX (2,)
        ``ξ`` in the vertex owner's frame [m].
    r_v, r_e : SX
        Radii of the vertex owner and of the edge owner [m].
    pose_v, pose_e : SX (3,)
        ``[x, y, θ]`` of each [m, m, rad].
    edge_start, edge_end : SX (2,)
        ``ε₀, ε₁`` in the edge owner's frame [m]; ``edge_end=None``: the edge
        owner is a point ``ε₀`` (vertex against vertex).

    Returns
    -------
    dict of SX
        ``gap`` [m]; ``t`` (0 = ``ε₀``, 1 = ``ε₁``; 0 for a point);
        ``normal`` (2,) from the edge owner to the vertex owner;
        ``point_v``, ``point_e`` (2,) contact points on each surface [m];
        with respect to ``x = (pose_v, pose_e)`` (6,): ``dgap`` (1, 6) [m/m, m/rad],
        ``hess`` (6, 6), ``dnormal`` (2, 6), ``dpoint_v``, ``dpoint_e`` (2, 6).
    """
    cv, ce = pose_v[0:2], pose_e[0:2]
    rot_e = _rot(pose_e[2])
    p = cv + ca.mtimes(_rot(pose_v[2]), vertex)
    a = ce + ca.mtimes(rot_e, edge_start)
    if edge_end is None:
        t, s, flat = ca.SX.zeros(1), a, None
    else:
        e = ca.mtimes(rot_e, edge_end - edge_start)
        t_line = ca.dot(p - a, e) / ca.dot(e, e)
        t = ca.fmin(ca.fmax(t_line, 0), 1)
        s = a + t * e
        flat = t == t_line
    w = p - s
    dist = ca.norm_2(w)
    n = w / dist
    zero = ca.SX.zeros(2, POSE_SIZE)
    eye = ca.SX.eye(2)
    Dp = ca.horzcat(eye, _perp(p - cv), zero)
    D = Dp - ca.horzcat(zero, eye, _perp(s - ce))
    dgap = ca.mtimes(n.T, D)
    proj = eye - ca.mtimes(n, n.T)
    dn = ca.mtimes(proj, D) / dist
    arm_v, arm_e = ca.dot(n, p - cv), ca.dot(n, s - ce)
    hess = ca.mtimes(D.T, ca.mtimes(proj, D)) / dist
    hess[2, 2] -= arm_v
    hess[5, 5] += arm_e
    if flat is not None:
        perp = _perp(n)
        dn_flat = ca.horzcat(ca.SX.zeros(2, 2 * POSE_SIZE - 1), perp)
        h_flat = ca.SX.zeros(2 * POSE_SIZE, 2 * POSE_SIZE)
        h_flat[0:2, 5] = perp
        h_flat[3:5, 5] = -perp
        h_flat[5, 0:2] = perp.T
        h_flat[5, 3:5] = -perp.T
        h_flat[2, 2] = -arm_v
        h_flat[2, 5] = arm_v
        h_flat[5, 2] = arm_v
        h_flat[5, 5] = -ca.dot(n, p - ce)
        dn = ca.if_else(flat, dn_flat, dn)
        hess = ca.if_else(flat, h_flat, hess)
    return {
        "gap": dist - r_v - r_e,
        "t": t,
        "normal": n,
        "point_v": p - r_v * n,
        "point_e": s + r_e * n,
        "dgap": dgap,
        "hess": hess,
        "dnormal": dn,
        "dpoint_v": Dp - r_v * dn,
        "dpoint_e": Dp - ca.mtimes(n, dgap) - (dist - r_e) * dn,
    }


def shape_contacts(
    vert_a: ca.SX, r_a: ca.SX, pose_a: ca.SX, vert_b: ca.SX, r_b: ca.SX, pose_b: ca.SX
) -> dict[str, ca.SX]:
    """Every candidate pair of two shapes, oriented from ``B`` to ``A`` (symbolic).

    Parameters
    ----------
    vert_a, vert_b : SX (2, k_A), (2, k_B)
        Core vertices, one per column, in each shape's frame [m].
    r_a, r_b : SX
        Radii [m].
    pose_a, pose_b : SX (3,)
        ``[x, y, θ]`` [m, m, rad].

    Returns
    -------
    dict of SX
        For the ``m`` pairs of :func:`~finger_opt.model.shape.candidate_pairs`,
        in its order: ``gap`` (m,) [m]; ``t`` (m,) along each pair's edge;
        ``normal`` (2, m) unit, from ``B`` to ``A``; ``point_a``, ``point_b``
        (2, m) contact points on each surface [m]; with respect to
        ``x = (pose_a, pose_b)`` (6,): ``dgap`` (m, 6); ``hess`` (6m, 6), rows
        ``6c … 6c+5`` the Hessian of pair ``c``; ``dnormal``, ``dpoint_a``,
        ``dpoint_b`` (2m, 6), rows ``2c, 2c+1`` for pair ``c``.
    """
    cols = {key: [] for key in PAIR_OUTPUTS}
    for pr in candidate_pairs(vert_a.shape[1], vert_b.shape[1]):
        own, other = (vert_a, vert_b) if pr.owner == "a" else (vert_b, vert_a)
        s, e = pr.edge
        args = (
            (own[:, pr.vertex], r_a, pose_a, other[:, s], None if s == e else other[:, e], r_b, pose_b)
            if pr.owner == "a"
            else (own[:, pr.vertex], r_b, pose_b, other[:, s], other[:, e], r_a, pose_a)
        )
        f = vertex_feature(*args)
        if pr.owner == "a":
            out = {
                "normal": f["normal"],
                "point_a": f["point_v"],
                "point_b": f["point_e"],
                "dgap": f["dgap"],
                "hess": f["hess"],
                "dnormal": f["dnormal"],
                "dpoint_a": f["dpoint_v"],
                "dpoint_b": f["dpoint_e"],
            }
        else:  # seen from (B, A): turn the normal round and reorder the pose columns
            out = {
                "normal": -f["normal"],
                "point_a": f["point_e"],
                "point_b": f["point_v"],
                "dgap": f["dgap"][:, _SWAP],
                "hess": f["hess"][_SWAP, _SWAP],
                "dnormal": -f["dnormal"][:, _SWAP],
                "dpoint_a": f["dpoint_e"][:, _SWAP],
                "dpoint_b": f["dpoint_v"][:, _SWAP],
            }
        out["gap"], out["t"] = f["gap"], f["t"]
        for key in PAIR_OUTPUTS:
            cols[key].append(out[key])
    stack = {"gap": ca.vertcat, "t": ca.vertcat, "normal": ca.horzcat, "point_a": ca.horzcat, "point_b": ca.horzcat}
    return {key: stack.get(key, ca.vertcat)(*cols[key]) for key in PAIR_OUTPUTS}


@cache
def build_shape_contacts(count_a: int, count_b: int) -> dict[str, ca.Function]:
    """Named Functions of the candidate contacts between shapes of ``count_a`` and ``count_b`` vertices.

    ``shape_contacts(vertices_a, radius_a, pose_a, vertices_b, radius_b, pose_b)
    -> gap, t, normal, point_a, point_b, dgap, hess, dnormal, dpoint_a, dpoint_b``
    (shapes as in :func:`shape_contacts`; vertices (2, k), one per column);
    ``vertex_edge(vertex, radius_v, pose_v, edge_start, edge_end, radius_e, pose_e)
    -> gap, t, normal, point_v, point_e, dgap, hess, dnormal, dpoint_v, dpoint_e``
    (one pair, vertex owner first, as in :func:`vertex_feature`).
    """
    if count_a < 1 or count_b < 1:
        raise ValueError("a shape has at least one vertex")
    va, vb = ca.SX.sym("vertices_a", 2, count_a), ca.SX.sym("vertices_b", 2, count_b)
    ra, rb = ca.SX.sym("radius_a"), ca.SX.sym("radius_b")
    pa, pb = ca.SX.sym("pose_a", POSE_SIZE), ca.SX.sym("pose_b", POSE_SIZE)
    sc = shape_contacts(va, ra, pa, vb, rb, pb)
    xi, e0, e1 = ca.SX.sym("vertex", 2), ca.SX.sym("edge_start", 2), ca.SX.sym("edge_end", 2)
    pair = vertex_feature(xi, ra, pa, e0, e1, rb, pb)
    pair_out = ["gap", "t", "normal", "point_v", "point_e", "dgap", "hess", "dnormal", "dpoint_v", "dpoint_e"]
    opts = {"cse": True}
    return {
        "shape_contacts": ca.Function(
            "shape_contacts",
            [va, ra, pa, vb, rb, pb],
            [sc[k] for k in PAIR_OUTPUTS],
            ["vertices_a", "radius_a", "pose_a", "vertices_b", "radius_b", "pose_b"],
            list(PAIR_OUTPUTS),
            opts,
        ),
        "vertex_edge": ca.Function(
            "vertex_edge",
            [xi, ra, pa, e0, e1, rb, pb],
            [pair[k] for k in pair_out],
            ["vertex", "radius_v", "pose_v", "edge_start", "edge_end", "radius_e", "pose_e"],
            pair_out,
            opts,
        ),
    }
