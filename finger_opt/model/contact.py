"""Contact geometry between capsule phalanges, a circular object and the palm.

Each phalanx is a capsule: every point within ``pad_radius`` of its link
segment ``J_{i-1} J_i``, i.e. a flat pad at ``v = ±pad_radius`` with rounded
ends.  The object is a circle (the planar section of a sphere or a cylinder)
with centre ``c`` and radius ``R``; the palm is the half-plane ``y ≤ 0``.

For phalanx ``i`` the signed gap is ``g_i = |c − s_i| − R − ρ`` where ``s_i``
is the point of the segment closest to ``c``.  ``g_i`` is continuously
differentiable wherever ``c`` is off the segment, including across the
switch from pad to rounded end, which is what lets a Newton method slide a
contact round the end of a phalanx.  Its gradient is ``−uᵀ J_s`` with ``u``
the unit normal from ``s_i`` to ``c`` and ``J_s`` the Jacobian of the
phalanx's material point at ``s_i`` (the motion of ``s_i`` along the segment
is perpendicular to ``u`` and drops out).

Contacts are frictionless here: the force on the object at an active
contact is ``λ_i u_i`` with ``λ_i ≥ 0`` the multiplier of ``g_i ≥ 0``.
"""

from __future__ import annotations

import casadi as ca

from .design import design_size
from .phalanx import absolute_angles, joint_positions, phalanx_axes, unpack

# Object vector layout: [centre_x, centre_y, radius] in metres.
OBJECT_SIZE = 3


def phalanx_gaps(q: ca.SX, d: ca.SX, obj: ca.SX, n: int) -> dict[str, ca.SX]:
    """Signed gaps and contact geometry of every phalanx against the object.

    Returns
    -------
    dict of SX
        ``gap`` (n,) [m]; ``t`` (n,) closest-point parameter along each link
        (0 = inboard joint, 1 = outboard joint); ``normal`` (2, n) unit vectors
        from the finger into the object; ``point`` (2, n) contact point on the
        finger surface [m]; ``u``, ``v`` (n,) that point in the phalanx frame
        [m]; ``phi`` (n,) the normal's angle from the phalanx's ``a_x`` [rad].
    """
    p = unpack(d, n)
    joints = joint_positions(q, d, n)
    c = obj[0:2]
    radius = obj[2]
    rho = p["pad_radius"]
    gaps, ts, normals, points, us, vs, phis = [], [], [], [], [], [], []
    for i, th in enumerate(absolute_angles(q)):
        a, b = joints[i], joints[i + 1]
        seg = b - a
        t = ca.fmin(ca.fmax(ca.dot(c - a, seg) / ca.dot(seg, seg), 0), 1)
        s = a + t * seg
        w = c - s
        dist = ca.norm_2(w)
        nrm = w / dist
        cp = s + rho * nrm
        ax, ay = phalanx_axes(th, p["mirror"])
        gaps.append(dist - radius - rho)
        ts.append(t)
        normals.append(nrm)
        points.append(cp)
        us.append(ca.dot(cp - a, ax))
        vs.append(ca.dot(cp - a, ay))
        phis.append(ca.atan2(ca.dot(nrm, ay), ca.dot(nrm, ax)))
    return {
        "gap": ca.vertcat(*gaps),
        "t": ca.vertcat(*ts),
        "normal": ca.horzcat(*normals),
        "point": ca.horzcat(*points),
        "u": ca.vertcat(*us),
        "v": ca.vertcat(*vs),
        "phi": ca.vertcat(*phis),
    }


def gap_derivatives(q: ca.SX, d: ca.SX, obj: ca.SX, n: int, weights: ca.SX | None = None) -> dict[str, ca.SX]:
    """The gaps of :func:`phalanx_gaps` with their Jacobian and weighted Hessian in closed form.

    The equilibrium solver needs ``g``, ``∂g/∂q`` and ``Σ_j w_j ∇²g_j`` at every
    iteration; CasADi's automatic second derivatives of :func:`phalanx_gaps`
    cost about three times these formulas.  They follow from rigid planar
    motion.  Work in the frame reflected so that every finger flexes
    counter-clockwise (``x̃ = mirror·x``): there the joints are
    ``J_k = J_{k-1} + L_k e(θ_k)``.  Let ``d_k = c − J_{k-1}`` be the object centre
    seen from joint ``k``, ``x_j`` the point of link ``j`` closest to ``c``, and
    ``n_j = (c − x_j)/|c − x_j|``.  Turning joint ``k ≤ j`` rotates link ``j``
    about ``J_{k-1}``, so (envelope theorem: the closest point's slide along the
    link drops out)

        ∂g_j/∂q_k = n_j × d_k = n_x d_{k,y} − n_y d_{k,x},

    and, differentiating once more in the frame of link ``j`` (where the object
    centre moves by ``−S(r − p_k)`` and ``∂²r/∂q_k∂q_m = −(r − p_min(k,m))``),

        ∂²g_j/∂q_k∂q_m = o_j (n_j·d_k)(n_j·d_m)/|c − x_j| − n_j·d_min(k,m),

    with ``o_j = 1`` where the closest point is an end of the link (the rounded
    end cap, curved) and 0 on the pad (flat).  Both are zero for ``k > j``.

    Parameters
    ----------
    q : SX (n,)
    d : SX, design vector
    obj : SX (3,), ``[cx, cy, R]`` [m]
    n : int
    weights : SX (n,), optional
        ``w`` of the weighted Hessian; omitted: only gaps and ``t``.

    Returns
    -------
    dict of SX
        ``gap`` (n,) [m], ``t`` (n,) as in :func:`phalanx_gaps`; with ``weights``
        also ``dgap`` (n, n) [m/rad] and ``hess`` (n, n) ``Σ_j w_j ∇²g_j``.
    """
    p = unpack(d, n)
    m = p["mirror"]
    c = ca.vertcat(m * obj[0], obj[1])
    joint = ca.vertcat(m * p["base_x"], p["base_y"])
    radius, rho = obj[2], p["pad_radius"]
    dk, gaps, ts, rows = [], [], [], []
    hess = ca.SX.zeros(n, n) if weights is not None else None
    for j, th in enumerate(absolute_angles(q)):
        L = p["links"][j]
        e = ca.vertcat(ca.cos(th), ca.sin(th))
        dj = c - joint
        dk.append(dj)
        s = ca.fmin(ca.fmax(ca.dot(dj, e), 0), L)
        w = dj - s * e
        dist = ca.norm_2(w)
        gaps.append(dist - radius - rho)
        ts.append(s / L)
        joint = joint + L * e
        if weights is None:
            continue
        nx, ny = w[0] / dist, w[1] / dist
        rows.append(ca.horzcat(*[nx * dk[k][1] - ny * dk[k][0] for k in range(j + 1)], *([0] * (n - j - 1))))
        nd = [nx * dk[k][0] + ny * dk[k][1] for k in range(j + 1)]
        cap = ca.if_else(s == ca.dot(dj, e), 0, weights[j] / dist)  # end cap: curved
        for k in range(j + 1):
            for i in range(k + 1):  # i ≤ k: min(i, k) = i
                add_symmetric(hess, k, i, cap * nd[k] * nd[i] - weights[j] * nd[i])
    return derivative_outputs(gaps, ts, rows, hess)


def add_symmetric(hess: ca.SX, k: int, i: int, h: ca.SX) -> None:
    """Add ``h`` to entries ``(k, i)`` and ``(i, k)`` of a symmetric Hessian (once on the diagonal)."""
    hess[k, i] += h
    if i != k:
        hess[i, k] += h


def derivative_outputs(gaps: list, ts: list, rows: list, hess: ca.SX | None) -> dict[str, ca.SX]:
    """The dict of :func:`gap_derivatives` (and its shaped counterpart): ``gap``, ``t``, and where the
    Hessian was built ``dgap`` (stacked ``rows``) and ``hess``."""
    out = {"gap": ca.vertcat(*gaps), "t": ca.vertcat(*ts)}
    if hess is not None:
        out["dgap"] = ca.vertcat(*rows)
        out["hess"] = hess
    return out


def palm_gap(obj: ca.SX) -> ca.SX:
    """Signed gap between the object and the palm half-plane ``y ≤ 0`` [m]."""
    return obj[1] - obj[2]


def build_contact(n: int) -> dict[str, ca.Function]:
    """Named contact Functions for an ``n``-phalanx finger.

    ``phalanx_gaps(q, design, object) -> gap, t, normal, point, u, v, phi``;
    ``gap_jacobian(q, design, object) -> dgap_dq (n, n)``;
    ``palm_gap(object) -> gap``.  ``object = [cx, cy, R]`` in metres.
    """
    q = ca.SX.sym("q", n)
    d = ca.SX.sym("design", design_size(n))
    obj = ca.SX.sym("object", OBJECT_SIZE)
    geo = phalanx_gaps(q, d, obj, n)
    names = ["gap", "t", "normal", "point", "u", "v", "phi"]
    return {
        "phalanx_gaps": ca.Function(
            "phalanx_gaps", [q, d, obj], [geo[k] for k in names], ["q", "design", "object"], names
        ),
        "gap_jacobian": ca.Function(
            "gap_jacobian", [q, d, obj], [ca.jacobian(geo["gap"], q)], ["q", "design", "object"], ["dgap_dq"]
        ),
        "palm_gap": ca.Function("palm_gap", [obj], [palm_gap(obj)], ["object"], ["gap"]),
    }
