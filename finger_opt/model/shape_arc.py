"""Arc length along the boundary of a rounded convex shape, at a candidate pair's contact (symbolic).

The frictional pullout measures slip as the distance a contact point travels along each body's
surface (:mod:`finger_opt.analyses.friction_shaped`).  The boundary of a shape ``P ⊕ D(r)``
(:mod:`.shape`) is, counter-clockwise in the shape's own frame, the corner arc of vertex 0 (radius
``r``, turning through the exterior angle ``ψ_0``), the flat of edge 0 (length ``|ε_1 − ε_0|``), the
arc of vertex 1, and so on.  With ``S_i`` the boundary length before vertex ``i``'s arc:

* a contact on the flat of edge ``i`` at ``t`` has ``σ = S_i + r ψ_i + t |e_i|``;
* a contact on the arc of vertex ``i`` whose outward normal makes angle ``β`` (shape frame) has
  ``σ = S_i + r (β − β_i)``, ``β_i`` the normal of the edge arriving at vertex ``i`` (the start of
  its cone).  A sharp corner (``r = 0``) has no arc: a contact there pivots without sliding.

A segment (a capsule's core) has two flats, its right side ``ε_0 → ε_1`` and its left side back, and
two half-turn caps; a point (a circle) has one full-turn arc, ``σ = r β`` as the circle's slip
``R (α − φ)`` has always been.  A candidate pair whose edge parameter is clipped (``t = 0`` or
``1``) is a vertex against a vertex: the edge owner's contact is then on the arc of that end vertex,
and ``σ`` is continuous where ``t`` reaches the end.  The coordinate is periodic with the perimeter
``Σ |e_i| + 2π r``; :func:`arc_change` takes the change between two postures on the short way round.
"""

from __future__ import annotations

import math

import casadi as ca


def _wrap(a):
    return ca.atan2(ca.sin(a), ca.cos(a))


def _angle(v):
    return ca.atan2(v[1], v[0])


def boundary(vertices: ca.SX, radius: ca.SX) -> dict:
    """The arc-length layout of a shape's boundary (symbolic).

    Parameters
    ----------
    vertices : SX (2, k)
        Core vertices in the shape's frame, counter-clockwise, one per column [m].
    radius : SX
        [m]

    Returns
    -------
    dict
        ``k``; per vertex ``start`` (S_i) [m], ``beta`` (β_i) [rad], ``cone`` (ψ_i) [rad];
        ``length`` per edge [m]; ``perimeter`` [m]; ``vertices``, ``radius``.
    """
    k = vertices.shape[1]
    r = radius
    if k == 1:
        return {
            "k": 1,
            "start": [ca.SX(0)],
            "beta": [ca.SX(0)],
            "cone": [ca.SX(2 * math.pi)],
            "length": [],
            "perimeter": 2 * math.pi * r,
            "vertices": vertices,
            "radius": r,
        }
    if k == 2:
        e = vertices[:, 1] - vertices[:, 0]
        ell = ca.norm_2(e)
        right = _angle(ca.vertcat(e[1], -e[0]))  # outward normal of the right side (ε0 → ε1)
        return {
            "k": 2,
            "start": [2 * ell + math.pi * r, ell],
            "beta": [_wrap(right + math.pi), right],
            "cone": [ca.SX(math.pi), ca.SX(math.pi)],
            "length": [ell],
            "perimeter": 2 * ell + 2 * math.pi * r,
            "vertices": vertices,
            "radius": r,
        }
    es = [vertices[:, (i + 1) % k] - vertices[:, i] for i in range(k)]
    length = [ca.norm_2(e) for e in es]
    normal = [_angle(ca.vertcat(e[1], -e[0])) for e in es]  # outward normal of edge i
    beta = [normal[i - 1] for i in range(k)]  # the cone of vertex i starts at edge i−1's normal
    cone = [_wrap(normal[i] - normal[i - 1]) for i in range(k)]  # exterior angle, in (0, π)
    start, acc = [], ca.SX(0)
    for i in range(k):
        start.append(acc)
        acc = acc + r * cone[i] + length[i]
    return {
        "k": k,
        "start": start,
        "beta": beta,
        "cone": cone,
        "length": length,
        "perimeter": acc,
        "vertices": vertices,
        "radius": r,
    }


def vertex_arc(bd: dict, i: int, beta) -> ca.SX:
    """σ of a contact on vertex ``i``'s arc whose outward normal is at ``beta`` (shape frame) [m].

    The angle is measured within the cone on the short way round from its middle, so ``σ`` is smooth
    for every normal the vertex can have (a contact whose normal leaves the cone is on a flat).
    """
    half = bd["cone"][i] / 2
    return bd["start"][i] + bd["radius"] * (half + _wrap(beta - bd["beta"][i] - half))


def edge_arc(bd: dict, edge: tuple, t, beta) -> ca.SX:
    """σ of a contact at ``t`` on ``edge = (start, end)`` whose outward normal is at ``beta`` [m].

    ``t`` clipped to 0 or 1 puts the contact on that end vertex's arc.
    """
    s, e = edge
    k = bd["k"]
    if k == 2:
        vec = bd["vertices"][:, 1] - bd["vertices"][:, 0]
        m = ca.vertcat(ca.cos(beta), ca.sin(beta))
        right = vec[0] * m[1] - vec[1] * m[0] < 0
        ell, r = bd["length"][0], bd["radius"]
        flat = ca.if_else(right, t * ell, ell + math.pi * r + (1 - t) * ell)
    else:
        flat = bd["start"][s] + bd["radius"] * bd["cone"][s] + t * bd["length"][s]
    return ca.if_else(t <= 0, vertex_arc(bd, s, beta), ca.if_else(t >= 1, vertex_arc(bd, e, beta), flat))


def arc_change(sigma, sigma_prev, perimeter) -> ca.SX:
    """``σ − σ_prev`` the short way round a boundary of length ``perimeter`` [m]."""
    d = sigma - sigma_prev
    return d - perimeter * ca.floor(d / perimeter + 0.5)
