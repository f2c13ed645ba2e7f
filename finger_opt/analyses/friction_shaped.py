"""The frictional pullout's model for a shaped object: candidate pairs, arc-length slip, the moment.

The object is a rounded convex shape (:mod:`finger_opt.model.shape`) at the pose ``(x, y, φ)``,
three unknowns of ``z`` like the circle's (:mod:`.friction_system`).  Its contacts are the
candidate vertex–edge pairs (:mod:`finger_opt.model.shape_contact`) of the object against every
phalanx's capsule, each a contact of its own with its normal force and friction, then the palm (the
half-plane ``y ≤ 0``) against every object vertex.  A joint is the end of two capsules: its pairs
against the object's edges are kept once, on the inboard phalanx.  So a flat pad on a box face, or
a box face on the palm, carries two contacts, one at each end.

The gaps and contact points depend on ``φ`` through the object's pose, so the object's moment
balance is the stationarity row for ``φ`` (``ca.jacobian`` as for every other coordinate); for a
circle it reduces to ``R Σ f_t = 0``.  The slip of a contact is the change of its arc-length
coordinate on the phalanx minus that on the object (:mod:`finger_opt.model.shape_arc`), both along
``t = n`` turned −90°: the object's boundary runs counter-clockwise along ``t`` and the phalanx's
clockwise.  A sharp corner has no arc, so a contact there pivots without sliding on the object.
"""

from __future__ import annotations

import math
from functools import lru_cache

import casadi as ca
import numpy as np

from ..model.design import design_size, design_vector
from ..model.phalanx import absolute_angles, joint_positions, phalanx_axes, unpack
from ..model.shape import Shape, candidate_pairs
from ..model.shape_arc import arc_change, boundary, edge_arc, vertex_arc
from ..model.shape_contact import shape_contacts
from ..statics.potential import potential
from ..statics.residual import joint_load_function
from .friction_system import FrictionSystem

CAPSULE = 2  # core vertices of a capsule phalanx


JOINT_TOL = 1e-12  # [m] an outline vertex this close to a joint is the joint


def finger_pairs(k: int, layout: tuple) -> list[tuple[int, int, object]]:
    """The contacts of a finger with a ``k``-vertex object: ``(phalanx, index into
    candidate_pairs(k, k_j), Pair)``, phalanx by phalanx.  ``layout`` has one ``(k_j, shared)``
    per phalanx (:func:`profile_layout`): ``k_j`` 0 for the capsule (2 vertices), else its
    profile's vertex count; ``shared`` the vertex that is the joint with the phalanx before (as a
    capsule's vertex 0 is), whose pairs are left to that phalanx, or −1."""
    out = []
    for j, (kj, shared) in enumerate(layout):
        for m, pr in enumerate(candidate_pairs(k, kj or CAPSULE)):
            if pr.owner == "b" and pr.vertex == shared:
                continue
            out.append((j, m, pr))
    return out


def proper_core(design, j: int) -> np.ndarray:
    """Phalanx ``j``'s core (k, 2) [m] in its proper frame: the capsule's link segment, or the
    profile (a cw finger's reflected, ``(u, v) → (u, −v)``, its order reversed to stay
    counter-clockwise)."""
    prof = design.profiles[j] if design.profiles is not None else None
    if prof is None:
        return np.array([[0.0, 0.0], [design.links[j], 0.0]])
    return prof.vertices if design.mirror > 0 else (prof.vertices * [1.0, -1.0])[::-1]


def profile_layout(design) -> tuple:
    """A finger's layout for :func:`finger_pairs`: per phalanx its profile's vertex count (0: the
    capsule) and the vertex at its inboard joint where the phalanx before has one at that joint."""
    out = []
    for j in range(design.n):
        kj = 0 if design.profiles is None or design.profiles[j] is None else design.profiles[j].count
        shared = -1
        if j > 0:
            prev, core = proper_core(design, j - 1), proper_core(design, j)
            at_joint = np.linalg.norm(core, axis=1) <= JOINT_TOL
            if at_joint.any() and (np.linalg.norm(prev - [design.links[j - 1], 0.0], axis=1) <= JOINT_TOL).any():
                shared = int(np.argmax(at_joint))
        out.append((kj, shared))
    return tuple(out)


def object_params(obj: Shape, designs=()) -> np.ndarray:
    """The shapes' block of the model's parameters: the object's core vertices (column-major
    (2, k)) and radius [m], then each profile's core in its phalanx's proper frame (a cw finger's
    profile reflected, ``(u, v) → (u, −v)``, its order reversed to stay counter-clockwise) and
    radius, finger by finger."""
    blocks = [obj.vertices.ravel(), [obj.radius]]
    for d in designs:
        for j, prof in enumerate(d.profiles or ()):
            if prof is not None:
                blocks += [proper_core(d, j).ravel(), [prof.radius]]
    return np.concatenate(blocks)


class ShapedFrictionSystem(FrictionSystem):
    """CasADi model of a hand + free shaped object (``k`` core vertices), fingers ``ns``.

    Unknowns ``z = [q_1, …, q_F, x, y, φ]`` with ``φ`` the object's angle in the palm frame;
    contacts: every finger's pairs (:func:`finger_pairs`), then the palm against each object
    vertex (``C = Σ_f |pairs_f| + k``).  Parameters ``P = [design_1, …, design_F, tendon,
    object (:func:`object_params`), load (2), s_f,prev (C), s_o,prev (C), φ_prev]``: the arc
    coordinates of the posture the slip is measured from, on the finger (along ``t``) and on the
    object (counter-clockwise).  ``φ_prev`` is kept for the circle model's layout.
    """

    def __init__(self, ns: tuple, k: int, layouts: tuple):
        self.ns, self.k = ns, k
        self.layouts = layouts
        self.F = len(ns)
        Nq = self.Nq = int(sum(ns))
        Nz = self.Nz = Nq + 3
        self.offsets = np.r_[0, np.cumsum(ns)].astype(int)
        pairs = [finger_pairs(k, lay) for lay in layouts]
        phal = [self.offsets[f] + j for f, pf in enumerate(pairs) for j, _, _ in pf]
        C = self.C = len(phal) + k
        self.contact_phalanx = np.r_[np.array(phal, int), np.full(k, -1)]
        self.pairs = [pr for pf in pairs for _, _, pr in pf]
        z = ca.SX.sym("z", Nz)
        D = [ca.SX.sym(f"design{f}", design_size(n)) for f, n in enumerate(ns)]
        ft = ca.SX.sym("tendon")
        verts, r_o = ca.SX.sym("object_vertices", 2, k), ca.SX.sym("object_radius")
        profiles = [
            [
                None if kj == 0 else (ca.SX.sym(f"profile{f}_{j}", 2, kj), ca.SX.sym(f"profile_radius{f}_{j}"))
                for j, (kj, _) in enumerate(lay)
            ]
            for f, lay in enumerate(layouts)
        ]
        shapes = [x for pf in profiles for p in pf if p is not None for x in (ca.vec(p[0]), p[1])]
        load = ca.SX.sym("load", 2)
        sf_prev, so_prev, phi_prev = ca.SX.sym("sf_prev", C), ca.SX.sym("so_prev", C), ca.SX.sym("phi_prev")
        P = ca.vertcat(*D, ft, ca.vec(verts), r_o, *shapes, load, sf_prev, so_prev, phi_prev)
        pos, phi = z[Nq : Nq + 2], z[Nq + 2]
        pose_o = ca.vertcat(pos, phi)
        bd_o = boundary(verts, r_o)
        V = 0
        cols = {key: [] for key in ("gap", "sigma_f", "per_f", "sigma_o", "normal", "point", "u", "v", "phi")}
        for f, n in enumerate(ns):
            q = z[self.offsets[f] : self.offsets[f + 1]]
            V = V + potential(q, D[f], ft, n)
            self._finger(cols, q, D[f], n, pairs[f], profiles[f], verts, r_o, pose_o, bd_o)
        # palm: the half-plane y <= 0 against every object vertex, normal +y, tangent +x
        rot = ca.vertcat(ca.horzcat(ca.cos(phi), -ca.sin(phi)), ca.horzcat(ca.sin(phi), ca.cos(phi)))
        for i in range(k):
            p = pos + ca.mtimes(rot, verts[:, i])
            cols["gap"].append(p[1] - r_o)
            cols["sigma_f"].append(p[0])
            cols["per_f"].append(None)
            cols["sigma_o"].append(vertex_arc(bd_o, i, -math.pi / 2 - phi))
            cols["normal"].append(ca.vertcat(0, 1))
            cols["point"].append(ca.vertcat(p[0], 0))
            for key in ("u", "v", "phi"):
                cols[key].append(ca.SX(0))
        s_f, s_o = [], []
        deltas = []
        for c in range(C):
            sig_f, per_f, sig_o = cols["sigma_f"][c], cols["per_f"][c], cols["sigma_o"][c]
            # the finger's coordinate runs along t: minus its counter-clockwise arc (the palm's is x)
            sf = sig_f if per_f is None else -sig_f
            d_f = sf - sf_prev[c] if per_f is None else -arc_change(sig_f, -sf_prev[c], per_f)
            deltas.append(d_f - arc_change(sig_o, so_prev[c], bd_o["perimeter"]))
            s_f.append(sf)
            s_o.append(sig_o)
        Pi = V - ca.dot(load, pos)
        self.geometry_names = ("gap", "delta", "s_f", "s_o", "normal", "point", "u", "v", "phi")
        self.build_step(
            f"shape{k}_" + "_".join("".join(f"{kj}{sh + 1}" for kj, sh in lay) for lay in layouts),
            z,
            P,
            Pi,
            ca.vertcat(*cols["gap"]),
            ca.vertcat(*deltas),
            [
                ca.vertcat(*s_f),
                ca.vertcat(*s_o),
                ca.horzcat(*cols["normal"]),
                ca.horzcat(*cols["point"]),
                ca.vertcat(*cols["u"]),
                ca.vertcat(*cols["v"]),
                ca.vertcat(*cols["phi"]),
            ],
            # compiling the pairs' Jacobian takes minutes, the virtual machine's step a millisecond
            compile=False,
        )

    @staticmethod
    def _finger(cols, q, d, n, pairs, profiles, verts, r_o, pose_o, bd_o) -> None:
        """Append one finger's pairs to ``cols``: gap, arc coordinates, normal, contact point and
        the point in the phalanx frame (u, v, phi) for the independent check.  ``profiles``: per
        phalanx None (the capsule) or its core (in the proper frame) and radius."""
        p = unpack(d, n)
        joints = joint_positions(q, d, n)
        rho = p["pad_radius"]
        angles = absolute_angles(q)
        by_phalanx = {}
        for j in range(n):
            ax, ay = phalanx_axes(angles[j], p["mirror"])
            # the capsule's proper pose: a cw finger's frame is a reflection, its segment is not
            pose_b = ca.vertcat(joints[j], ca.atan2(ax[1], ax[0]))
            if profiles[j] is None:
                core, r_b = ca.horzcat(ca.vertcat(0, 0), ca.vertcat(p["links"][j], 0)), rho
            else:
                core, r_b = profiles[j]
            sc = shape_contacts(verts, r_o, pose_o, core, r_b, pose_b)
            by_phalanx[j] = (sc, boundary(core, r_b), ax, ay, pose_b)
        for j, m, pr in pairs:
            sc, bd_f, ax, ay, pose_b = by_phalanx[j]
            nrm, t = sc["normal"][:, m], sc["t"][m]
            beta_o = ca.atan2(-nrm[1], -nrm[0]) - pose_o[2]  # the object's outward normal is −n
            beta_f = ca.atan2(nrm[1], nrm[0]) - pose_b[2]
            if pr.owner == "a":
                sig_o = vertex_arc(bd_o, pr.vertex, beta_o)
                sig_f = edge_arc(bd_f, pr.edge, t, beta_f)
            else:
                sig_o = edge_arc(bd_o, pr.edge, t, beta_o)
                sig_f = vertex_arc(bd_f, pr.vertex, beta_f)
            pt = sc["point_b"][:, m]
            cols["gap"].append(sc["gap"][m])
            cols["sigma_f"].append(sig_f)
            cols["per_f"].append(bd_f["perimeter"])
            cols["sigma_o"].append(sig_o)
            cols["normal"].append(nrm)
            cols["point"].append(pt)
            cols["u"].append(ca.dot(pt - joints[j], ax))
            cols["v"].append(ca.dot(pt - joints[j], ay))
            cols["phi"].append(ca.atan2(ca.dot(nrm, ay), ca.dot(nrm, ax)))


def shaped_friction_system(ns: tuple, k: int, layouts: tuple | None = None) -> ShapedFrictionSystem:
    """The model of a hand with fingers ``ns`` (their phalanges' ``layouts``, :func:`profile_layout`;
    None: capsules) round an object of ``k`` core vertices, built once per structure."""
    return _shaped_friction_system(ns, k, layouts or tuple(((0, -1),) + ((0, 0),) * (n - 1) for n in ns))


@lru_cache(maxsize=8)
def _shaped_friction_system(ns: tuple, k: int, layouts: tuple) -> ShapedFrictionSystem:
    return ShapedFrictionSystem(ns, k, layouts)


def shaped_check(solver, z, g, lam_c, ftan, nu, load_vec) -> float:
    """Largest equilibrium residual of a step on a shaped object, recomputed independently.

    Eq. 25 per finger from Kane's Jacobian at every loaded contact's material point (several per
    phalanx: the joint torques of the contact forces add, :func:`joint_load_function`), the
    object's force balance and, where it turns freely, its moment balance about its centre
    ``Σ_c (p_c − c) × f_c`` with ``p_c`` the contact point: nothing in it comes from the gap
    gradients the step was solved with.

    Parameters
    ----------
    solver : StepSolver
    z : ndarray (Nz,)
    g : dict
        :meth:`StepSolver.geometry` at ``z``.
    lam_c, ftan : ndarray (C,)
        Normal force (0 where open) and friction force along ``t`` on the object [N].
    nu : ndarray (Nz,)
        Multipliers of the stops and locks (holding torque ``−ν``) [N·m].
    load_vec : ndarray (2,)
        External force on the object [N].

    Returns
    -------
    float
        [N or N·m]
    """
    sys = solver.sys
    cp = sys.contact_phalanx
    loaded = (lam_c != 0) | (ftan != 0)
    res = 0.0
    for f, (d, n) in enumerate(zip(solver.hand.fingers, solver.ns)):
        a, b = sys.offsets[f], sys.offsets[f + 1]
        q, dv, zeros = z[a:b], design_vector(d), np.zeros(n)
        fn = joint_load_function(n)
        hold_free = np.asarray(fn(q, dv, zeros, zeros, zeros, solver.ft)[0]).ravel()
        tau = -hold_free - nu[a:b]
        for c in np.flatnonzero(loaded & (cp >= a) & (cp < b)):
            j = cp[c] - a
            u, v, phi = zeros.copy(), zeros.copy(), zeros.copy()
            u[j], v[j], phi[j] = g["u"][c], g["v"][c], g["phi"][c]
            jr = np.asarray(fn(q, dv, u, v, phi, solver.ft)[1])
            tau = tau + jr[:, 2 * j] * lam_c[c] + jr[:, 2 * j + 1] * d.mirror * ftan[c]
        res = max(res, float(np.max(np.abs(tau))))
    n_ = g["normal"]
    t_ = np.stack([n_[1], -n_[0]])
    fc = n_ * lam_c + t_ * ftan  # (2, C) force of each contact on the object
    res = max(res, float(np.max(np.abs(fc.sum(axis=1) + load_vec))))
    if not solver.fix_phi:
        arm = g["point"] - z[-3:-1, None]
        res = max(res, abs(float(np.sum(arm[0] * fc[1] - arm[1] * fc[0]))))
    return res
