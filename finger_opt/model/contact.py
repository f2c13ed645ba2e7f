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
        "gap": ca.vertcat(*gaps), "t": ca.vertcat(*ts), "normal": ca.horzcat(*normals),
        "point": ca.horzcat(*points), "u": ca.vertcat(*us), "v": ca.vertcat(*vs),
        "phi": ca.vertcat(*phis),
    }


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
        "phalanx_gaps": ca.Function("phalanx_gaps", [q, d, obj], [geo[k] for k in names],
                                    ["q", "design", "object"], names),
        "gap_jacobian": ca.Function("gap_jacobian", [q, d, obj], [ca.jacobian(geo["gap"], q)],
                                    ["q", "design", "object"], ["dgap_dq"]),
        "palm_gap": ca.Function("palm_gap", [obj], [palm_gap(obj)], ["object"], ["gap"]),
    }
