"""Planar phalanx kinematics (IJRR 2014 §4.1, eqs. 6–12, generalised to n phalanges).

Joint angles ``q`` are relative to the previous phalanx; the first is measured
from the palm frame's +x axis (``ccw``) or, for the mirror-image ``cw`` finger,
from −x.  Positive angles flex the finger towards the palm's +y half-plane.

A point of phalanx ``i`` (1-based) is given in that phalanx's frame by
``(u, v)``: ``u`` along the link from its inboard joint towards the fingertip,
``v`` across it towards the palmar (flexor) side, as in eq. 9.  The palmar side
is where the pad sits, so the pad surface is ``v = pad_radius``.

The functions here are symbolic helpers used inside builders; they take the
design vector pieces as CasADi expressions, never literal numbers.
"""

from __future__ import annotations

import casadi as ca

from .design import design_size, design_slices


def unpack(d: ca.SX, n: int) -> dict[str, ca.SX]:
    """Split a symbolic design vector into named pieces (see ``design_vector``)."""
    s = design_slices(n)
    return {name: d[idx] for name, idx in s.items()}


def absolute_angles(q: ca.SX) -> list[ca.SX]:
    """Phalanx orientations in the (un-mirrored) palm frame: cumulative sums of q [rad]."""
    out, acc = [], 0
    for i in range(q.numel()):
        acc = acc + q[i]
        out.append(acc)
    return out


def phalanx_axes(theta: ca.SX, mirror: ca.SX) -> tuple[ca.SX, ca.SX]:
    """Unit vectors ``a_x`` (along the link, distal) and ``a_y`` (palmar) in the palm frame.

    The ``cw`` finger is the ``ccw`` one reflected in the palm's y axis, so its
    x components are multiplied by ``mirror = -1``.
    """
    ax = ca.vertcat(mirror * ca.cos(theta), ca.sin(theta))
    ay = ca.vertcat(-mirror * ca.sin(theta), ca.cos(theta))
    return ax, ay


def contact_rotation(q: ca.SX, d: ca.SX, phi: ca.SX, n: int) -> ca.SX:
    """Block-diagonal ᴬRᶜ (2n, 2n): contact-frame (normal, tangential) → palm frame.

    The normal of the contact on phalanx ``i`` makes angle ``phi_i`` with its
    ``a_x``; the tangent is the normal turned −90° (towards the fingertip on
    the pad, where ``phi = 90°``).
    """
    p = unpack(d, n)
    blocks = []
    for i, th in enumerate(absolute_angles(q)):
        ax, ay = phalanx_axes(th, p["mirror"])
        normal = ca.cos(phi[i]) * ax + ca.sin(phi[i]) * ay
        tangent = ca.sin(phi[i]) * ax - ca.cos(phi[i]) * ay
        blocks.append(ca.horzcat(normal, tangent))
    return ca.diagcat(*blocks)


def joint_positions(q: ca.SX, d: ca.SX, n: int) -> list[ca.SX]:
    """Joint positions ``[J_0 (base), J_1, ..., J_n (fingertip)]``, each 2×1 [m] (eqs. 6–8)."""
    p = unpack(d, n)
    pts = [ca.vertcat(p["base_x"], p["base_y"])]
    for i, th in enumerate(absolute_angles(q)):
        ax, _ = phalanx_axes(th, p["mirror"])
        pts.append(pts[-1] + p["links"][i] * ax)
    return pts


def material_points(q: ca.SX, d: ca.SX, u: ca.SX, v: ca.SX, n: int) -> list[ca.SX]:
    """Points fixed to each phalanx at local coordinates ``(u_i, v_i)`` (eq. 9), each 2×1 [m]."""
    p = unpack(d, n)
    joints = joint_positions(q, d, n)
    out = []
    for i, th in enumerate(absolute_angles(q)):
        ax, ay = phalanx_axes(th, p["mirror"])
        out.append(joints[i] + u[i] * ax + v[i] * ay)
    return out


def build_kinematics(n: int) -> dict[str, ca.Function]:
    """Named kinematics Functions for an ``n``-phalanx finger.

    Returns
    -------
    dict
        ``joint_positions(q, design) -> joints (2, n+1)``;
        ``contact_points(q, design, u, v) -> points (2, n)``;
        ``contact_jacobian(q, design, u, v) -> J (2n, n)``: rows ``2i, 2i+1`` are
        ∂(x, y)/∂q of the point of phalanx ``i+1`` — the partial velocities of
        Kane's method (eqs. 10–12);
        ``contact_rotation(q, design, phi) -> R (2n, 2n)``: block-diagonal map
        from contact-frame components (normal, tangential) to the palm frame,
        where the contact normal makes angle ``phi_i`` with ``a_x`` of phalanx
        ``i`` and the tangent is the normal turned −90° (towards the fingertip
        on the pad).
    """
    q = ca.SX.sym("q", n)
    d = ca.SX.sym("design", design_size(n))
    u = ca.SX.sym("u", n)
    v = ca.SX.sym("v", n)
    phi = ca.SX.sym("phi", n)
    joints = ca.horzcat(*joint_positions(q, d, n))
    pts = material_points(q, d, u, v, n)
    pts_stacked = ca.vertcat(*pts)
    J = ca.jacobian(pts_stacked, q)
    R = contact_rotation(q, d, phi, n)
    return {
        "joint_positions": ca.Function("joint_positions", [q, d], [joints], ["q", "design"], ["joints"]),
        "contact_points": ca.Function(
            "contact_points", [q, d, u, v], [ca.horzcat(*pts)], ["q", "design", "u", "v"], ["points"]
        ),
        "contact_jacobian": ca.Function(
            "contact_jacobian", [q, d, u, v], [J], ["q", "design", "u", "v"], ["J_contact"]
        ),
        "contact_rotation": ca.Function("contact_rotation", [q, d, phi], [R], ["q", "design", "phi"], ["R"]),
    }
