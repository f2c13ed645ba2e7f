"""MuJoCo geoms of rounded convex shapes: each shape's core, with the radius a geom cannot carry left to the pair.

A shape (:class:`~finger_opt.model.shape.Shape`) is a convex core grown by a
radius.  MuJoCo's ``pair`` element holds two geoms at ``dist = margin`` (with
``gap = 0`` a contact is active from ``dist < margin``), so a pair whose
``margin`` is the part of the two radii the geoms do not already have is the
contact of the grown shapes: the same normal, the same line of action, and
the surfaces touching where the planar model says.  The geoms, extruded along
z (the planar model's section is the x–y plane):

==========================  ===============================================  ==================
core                        geom                                             radius carried by
==========================  ===============================================  ==================
point (circle, k = 1)       ``capsule`` along z                              the geom
segment, object (stadium)   ``box`` (half-height r) and two ``cylinder`` s   the geoms
segment, phalanx (capsule)  ``capsule`` along the segment (today's phalanx)  the geom
rectangle, object (box)     ``box`` of the core's half-sizes                 the pair margin
other polygon, or profile   ``mesh``: the core's prism (2k vertices)         the pair margin
==========================  ===============================================  ==================

Meshes are built with MuJoCo's own model API (``MjSpec.add_mesh``); MuJoCo
takes their convex hull, which is the prism.  That mesh–capsule, mesh–mesh,
mesh–box and mesh–plane contacts honour the pair margin is tested
(``tests/test_mjcf.py``): a MuJoCo release that stopped would fail there.

Against a mesh object, a capsule phalanx carries :data:`MESH_SKIN` of its
radius in the margin instead of the geom (the grown shape is the same): a
capsule *touching* a sharp mesh vertex (core distance 0) gets the normal of
one of the vertex's faces from MuJoCo 4.0.1's multi-contact search while it
lies within a few degrees of that face, and chatters between the two
without coming to rest; held off at a core distance of 0.1 mm or more the
normal is the exact one (tested).  Circles and boxes keep today's geoms.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..model.shape import Shape, rotation

OBJECT_LENGTH = 0.1  # m, the object's extent along z
PROFILE_LENGTH = OBJECT_LENGTH / 2  # m, a profiled phalanx's prism along z: inside the object's extent
# Two edge vectors of a rectangle: opposite ones cancel, adjacent ones are normal, to this
# fraction of the outline's size (the tolerance ``model.shape`` repeats vertices within).
RECTANGLE_TOL = 1e-9
MESH_SKIN = 1e-3  # m, of a capsule's radius the margin carries against a mesh object (at most half)
OBJECT_RGBA = [0.8, 0.6, 0.2, 1.0]
PHALANX_RGBA = [0.4, 0.4, 0.45, 1.0]


@dataclass(frozen=True)
class Geom:
    """A geom of the export and the radius its pairs must add as margin [m]."""

    name: str
    margin: float


def _quat_z(angle: float) -> list:
    """Quaternion ``(w, x, y, z)`` of a turn by ``angle`` [rad] about z."""
    return [math.cos(angle / 2), 0.0, 0.0, math.sin(angle / 2)]


def rectangle(vertices: np.ndarray):
    """``(centre (2,), angle, half-sizes (2,))`` of a rectangular core (k, 2) [m, rad], else None."""
    v = np.asarray(vertices, float)
    if len(v) != 4:
        return None
    e = np.roll(v, -1, axis=0) - v
    size = float(np.max(np.hypot(*e.T)))
    tol = RECTANGLE_TOL * size
    if np.hypot(*(e[0] + e[2])) > tol or np.hypot(*(e[1] + e[3])) > tol or abs(e[0] @ e[1]) > tol * size:
        return None
    half = 0.5 * np.hypot(*e[:2].T)
    return v.mean(axis=0), math.atan2(e[0, 1], e[0, 0]), half


def add_prism_mesh(spec, name: str, vertices: np.ndarray, length: float) -> str:
    """A mesh of the prism over the core ``vertices`` (k, 2) [m], ``length`` along z; its name."""
    z = length / 2
    pts = [c for zz in (-z, z) for x, y in vertices for c in (float(x), float(y), zz)]
    spec.add_mesh(name=name, uservert=pts)
    return name


def add_object_geoms(spec, body, shape: Shape, mass: float) -> list[Geom]:
    """The object's geoms on ``body`` (at the shape's centre, unturned: the geoms carry its angle).

    The one the pairs address first is named ``object`` (a stadium adds
    ``object_end1``, ``object_end2``).
    """
    import mujoco as mj

    T = mj.mjtGeom
    v = shape.vertices @ rotation(shape.angle).T  # the core in the body frame
    r, h = shape.radius, OBJECT_LENGTH / 2
    common = {"contype": 0, "conaffinity": 0, "rgba": OBJECT_RGBA}
    if shape.count == 1:
        g = body.add_geom(name="object", type=T.mjGEOM_CAPSULE, size=[r, h, 0.0], mass=mass, **common)
        if np.any(v[0] != 0):
            g.pos = [float(v[0, 0]), float(v[0, 1]), 0.0]
        return [Geom("object", 0.0)]
    if shape.count == 2:  # a stadium: a box between two cylinders, all of radius r
        mid, e = v.mean(axis=0), v[1] - v[0]
        body.add_geom(
            name="object",
            type=T.mjGEOM_BOX,
            size=[float(np.hypot(*e)) / 2, r, h],
            pos=[float(mid[0]), float(mid[1]), 0.0],
            quat=_quat_z(math.atan2(e[1], e[0])),
            mass=mass / 3,
            **common,
        )
        for i, p in enumerate(v):
            body.add_geom(
                name=f"object_end{i + 1}",
                type=T.mjGEOM_CYLINDER,
                size=[r, h, 0.0],
                pos=[float(p[0]), float(p[1]), 0.0],
                mass=mass / 3,
                **common,
            )
        return [Geom("object", 0.0), Geom("object_end1", 0.0), Geom("object_end2", 0.0)]
    rect = rectangle(v)
    if rect is not None:
        c, ang, half = rect
        body.add_geom(
            name="object",
            type=T.mjGEOM_BOX,
            size=[float(half[0]), float(half[1]), h],
            pos=[float(c[0]), float(c[1]), 0.0],
            quat=_quat_z(ang),
            mass=mass,
            **common,
        )
    else:
        mesh = add_prism_mesh(spec, "object_core", v, OBJECT_LENGTH)
        body.add_geom(name="object", type=T.mjGEOM_MESH, meshname=mesh, mass=mass, **common)
    return [Geom("object", r)]


def describe(shape: Shape) -> str:
    """The object in a few words, as the export writes it (mm, deg)."""
    mm = 1e3
    if shape.is_circle:
        return f"object radius {shape.radius * mm:g} mm"
    rect = rectangle(shape.vertices)
    r = f", corner radius {shape.radius * mm:g} mm" if shape.radius > 0 else ", sharp"
    turn = f", turned {math.degrees(shape.angle):g}°" if shape.angle else ""
    if rect is not None:
        w, h = (2 * rect[2] + 2 * shape.radius) * mm
        return f"object box {w:g} × {h:g} mm{r}{turn} (a MuJoCo box)"
    if shape.count == 2:
        return f"object stadium of radius {shape.radius * mm:g} mm{turn} (a MuJoCo box and two cylinders)"
    return f"object {shape.count}-vertex polygon{r}{turn} (a MuJoCo mesh)"


def profile_in_body(profile: Shape, flexion: str) -> np.ndarray:
    """A phalanx profile's core (k, 2) in the exported phalanx body's frame [m].

    The body's x axis is the phalanx's ``a_x``; its y axis is ``a_y`` for a
    ``ccw`` finger and ``−a_y`` for a ``cw`` one (whose chain is turned 180°
    about z and hinged about −z), so a ``cw`` profile is reflected,
    ``(u, v) → (u, −v)`` (docs/design/shapes.md §0).
    """
    return profile.vertices * (np.array([1.0, -1.0]) if flexion == "cw" else 1.0)


def is_mesh(shape: Shape) -> bool:
    """The object's export is a ``mesh`` (a polygon core that is not a rectangle)."""
    return shape.count >= 3 and rectangle(shape.vertices) is None


def add_phalanx_geoms(spec, body, finger: int, j: int, design, mass: float, skin: float = 0.0) -> list[Geom]:
    """The geom of phalanx ``j`` (0-based) of finger ``finger`` on ``body``.

    Without a profile it is today's capsule ``f{finger}_capsule{j+1}`` along
    the link; a profile ``f{finger}_profile{j+1}`` is a capsule (a segment
    core), a capsule along z (a point core) or the core's prism mesh.  A
    capsule leaves ``skin`` of its radius (at most half of it) to the margin.
    """
    import mujoco as mj

    T = mj.mjtGeom
    common = {"mass": mass, "contype": 0, "conaffinity": 0, "rgba": PHALANX_RGBA}
    prof = None if design.profiles is None else design.profiles[j]
    if prof is None:
        name, sk = f"f{finger}_capsule{j + 1}", min(skin, design.pad_radius / 2)
        body.add_geom(
            name=name,
            type=T.mjGEOM_CAPSULE,
            fromto=[0.0, 0.0, 0.0, float(design.links[j]), 0.0, 0.0],
            size=[design.pad_radius - sk, 0.0, 0.0],
            **common,
        )
        return [Geom(name, sk)]
    name, v, r = f"f{finger}_profile{j + 1}", profile_in_body(prof, design.flexion), prof.radius
    if prof.count <= 2:
        a, b = (v[0], v[0]) if prof.count == 1 else (v[0], v[1])
        z, sk = (PROFILE_LENGTH / 2 if prof.count == 1 else 0.0), min(skin, r / 2)
        fromto = [float(a[0]), float(a[1]), -z, float(b[0]), float(b[1]), z]
        body.add_geom(name=name, type=T.mjGEOM_CAPSULE, fromto=fromto, size=[r - sk, 0.0, 0.0], **common)
        return [Geom(name, sk)]
    mesh = add_prism_mesh(spec, f"{name}_core", v, PROFILE_LENGTH)
    body.add_geom(name=name, type=T.mjGEOM_MESH, meshname=mesh, **common)
    return [Geom(name, r)]


__all__ = [
    "MESH_SKIN",
    "OBJECT_LENGTH",
    "PROFILE_LENGTH",
    "Geom",
    "add_object_geoms",
    "add_phalanx_geoms",
    "add_prism_mesh",
    "describe",
    "is_mesh",
    "profile_in_body",
    "rectangle",
]
