"""What a report draws of one design, computed in the study stage and stored (``designs/*.npz``).

A report never solves a design: the recommended designs' drawings need equilibria (the hand's
force field around it and its fingers at the pull-in position, the finger at equilibrium, or the
focus map), and those are computed here, once, when the study finishes, and stored as plain
arrays (``numpy.savez`` without pickles, plus a JSON header) that the report only draws.

Views
-----
:class:`HandView`
    A 25 × 25 force field over a window around the whole hand, the fingers open and at the
    pull-in position (joint outlines), the object there.
:class:`FingerView`
    The finger at equilibrium with its contact points and forces.
:class:`FocusView`
    The grasp-force-focus map (codes, torque ratios per rotation sample).
"""

from __future__ import annotations

import dataclasses
import io
import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..io import atomic_write_bytes
from ..units import M_TO_MM

FIELD_POINTS = 25  # per axis of the drawing's field window


@dataclass
class HandView:
    """A hand's force field around it and its fingers at the pull-in position (mm, N)."""

    points_mm: np.ndarray  # (N, 2)
    force_N: np.ndarray  # (N, 2) resultant on the object
    ok: np.ndarray  # (N,) solved
    valid: np.ndarray  # (N,) not overlapping the palm or an open finger
    radius_mm: float
    tendon_N: float
    center_mm: np.ndarray  # (2,) pull-in position
    pad_radius_mm: np.ndarray  # (F,)
    open_mm: list  # per finger (n+1, 2) joint positions, open posture
    reference_mm: list  # per finger (n+1, 2) at the pull-in position, or None (no solution)
    caption: str = ""
    kind: str = "hand"
    outline_object_mm: np.ndarray | None = None  # (K, 2) a shaped object's outline there (radius_mm NaN)


@dataclass
class FingerView:
    """A finger at equilibrium against its object (mm, N, deg)."""

    outline_mm: np.ndarray  # (n+1, 2) at equilibrium (open posture where there is none)
    pad_radius_mm: float
    center_mm: np.ndarray  # (2,)
    radius_mm: float
    contact_points_mm: np.ndarray  # (k, 2)
    contact_forces_N: np.ndarray  # (k, 2) force on the object
    normal_forces_N: np.ndarray  # (k,)
    q_deg: np.ndarray  # (n,)
    converged: bool
    reason: str = ""
    caption: str = ""
    kind: str = "finger"
    outline_object_mm: np.ndarray | None = None  # (K, 2) a shaped object's outline (radius_mm NaN)


@dataclass
class FocusView:
    """A grasp-force-focus map (SI, as :class:`~finger_opt.analyses.focus.FocusMap` holds it)."""

    radius: float
    angles: np.ndarray
    friction: float
    moment: float
    grasp_force: float
    xs: np.ndarray
    code: np.ndarray
    rotations: np.ndarray
    torque_ratio: np.ndarray | None = None
    reachable: np.ndarray | None = None
    names: list = field(default_factory=list)
    caption: str = ""
    kind: str = "focus"

    def focus_map(self):
        """The :class:`FocusMap` to draw (forces left out: a drawing needs none)."""
        from ..analyses.focus import FocusMap
        from ..model.grasp import Grasp

        g = Grasp(self.radius, np.asarray(self.angles), self.friction, self.moment, self.grasp_force)
        P = self.xs.size
        z = np.zeros((P, P, 3))
        return FocusMap(
            g,
            self.xs,
            self.code,
            z,
            z,
            rotations=self.rotations,
            torque_ratio=self.torque_ratio,
            reachable=self.reachable,
            names=[list(n) for n in self.names],
        )


def _outline(design, q) -> np.ndarray:
    from ..model.design import design_vector
    from ..model.finger import finger_functions

    return (
        np.asarray(finger_functions(design.n).joint_positions(np.asarray(q, float), design_vector(design))).T * M_TO_MM
    )


def _object_outline(obj):
    """``(radius [m], outline [mm] or None)``: a circle's radius, or NaN and a shape's drawn outline
    (:func:`~finger_opt.model.finger_object.boundary` of the placed shape)."""
    if obj.is_circle:
        return obj.radius, None
    from ..model.finger_object import boundary

    return float("nan"), boundary(obj.world_vertices(), obj.radius, per_turn=128) * M_TO_MM


def _hand_view(ev) -> HandView:
    from ..analyses.field import force_field
    from ..model.finger_object import palm_height

    hp = ev.problem
    fingers = hp.hand.fingers
    # a window around the whole hand (the problem's own field may be a small one near the palm)
    reach = max(float(np.abs(d.base[0])) + float(d.links.sum()) * 0.8 for d in fingers)
    obj = hp.object
    R, ring = _object_outline(obj)
    # the lowest row rests the object on the palm (a shape at its angle: its palm height)
    size = R if ring is None else float(np.max(np.hypot(*obj.vertices.T))) + obj.radius  # circumradius
    low = R if ring is None else palm_height(obj)
    xs = np.linspace(-reach, reach, FIELD_POINTS)
    ys = np.linspace(low, max(float(d.links.sum()) for d in fingers) + 1.5 * size, FIELD_POINTS)
    ff = force_field(hp.hand, xs, ys, R if ring is None else obj, hp.tendon, progress=False)
    ref = ev.reference_equilibria
    qs = [b.q[0] if b.converged[0] else None for b in ref.batches]
    h = ff.forces
    return HandView(
        h.points * M_TO_MM,
        h.force,
        h.ok,
        h.valid,
        R * M_TO_MM,
        hp.tendon,
        np.asarray(hp.object_center) * M_TO_MM,
        np.array([d.pad_radius * M_TO_MM for d in fingers]),
        [_outline(d, d.open_posture) for d in fingers],
        [None if q is None or not np.all(np.isfinite(q)) else _outline(d, q) for d, q in zip(fingers, qs)],
        caption=f"force field ({FIELD_POINTS} × {FIELD_POINTS} grid around the hand) and "
        "the fingers at the pull-in position"
        + ("" if ring is None else f" (the object held at {np.degrees(obj.angle):g}°)"),
        outline_object_mm=ring,
    )


def _finger_view(ev) -> FingerView:
    pb = ev.problem
    d = pb.design
    eq = ev.equilibrium_result
    cs = eq.contacts if eq.converged else []
    R, ring = _object_outline(pb.object)
    return FingerView(
        _outline(d, eq.q if eq.converged else d.open_posture),
        d.pad_radius * M_TO_MM,
        np.asarray(pb.object_center) * M_TO_MM,
        R * M_TO_MM,
        np.array([c.point * M_TO_MM for c in cs]).reshape(-1, 2),
        np.array([c.force_on_object for c in cs]).reshape(-1, 2),
        np.array([c.normal_force for c in cs]),
        np.degrees(eq.q),
        bool(eq.converged),
        "" if eq.converged else str(eq.reason),
        caption="the finger at equilibrium with its contact forces",
        outline_object_mm=ring,
    )


def _focus_view(ev) -> FocusView:
    fm = ev.focus_map
    g = fm.grasp
    return FocusView(
        g.radius,
        np.asarray(g.angles),
        g.friction,
        g.moment,
        g.grasp_force,
        fm.xs,
        fm.code,
        fm.rotations,
        fm.torque_ratio,
        fm.reachable,
        [list(n) for n in fm.names],
        caption="the grasp-force-focus map",
    )


_COMPUTE = {"hand": _hand_view, "finger": _finger_view, "focus": _focus_view}


def compute_view(ev):
    """The view of one design (this solves: call it from the study stage).

    ``ev`` is the design's :class:`~finger_opt.objectives.evaluation.DesignEvaluation`: its parsed
    problem and the analyses it already computed (the equilibrium, the hand at the pull-in
    position, the focus map) are reused.
    """
    return _COMPUTE[ev.kind](ev)


_VIEWS = {"hand": HandView, "finger": FingerView, "focus": FocusView}


def save_view(view, path: Path) -> None:
    """Write a view as ``.npz`` (arrays) with a JSON header; no pickles, written atomically."""
    arrays, meta = {}, {}
    for f in dataclasses.fields(view):
        v = getattr(view, f.name)
        if isinstance(v, np.ndarray):
            arrays[f.name] = v
        elif isinstance(v, list) and any(isinstance(x, np.ndarray) for x in v):
            meta[f.name] = {"arrays": len(v), "none": [i for i, x in enumerate(v) if x is None]}
            for i, x in enumerate(v):
                if x is not None:
                    arrays[f"{f.name}.{i}"] = x
        elif isinstance(v, (np.generic,)):
            meta[f.name] = v.item()
        else:
            meta[f.name] = v
    arrays["__meta__"] = np.array(json.dumps(meta))
    buf = io.BytesIO()
    np.savez_compressed(buf, **arrays)
    atomic_write_bytes(Path(path), buf.getvalue())


def load_view(path: Path):
    """The view stored at ``path`` (:func:`save_view`)."""
    with np.load(Path(path), allow_pickle=False) as z:
        meta = json.loads(str(z["__meta__"]))
        cls = _VIEWS[meta["kind"]]
        kw = {}
        for f in dataclasses.fields(cls):
            if f.name in z.files:
                kw[f.name] = z[f.name]
            elif isinstance(meta.get(f.name), dict) and "arrays" in meta[f.name]:
                m = meta[f.name]
                kw[f.name] = [None if i in m["none"] else z[f"{f.name}.{i}"] for i in range(m["arrays"])]
            elif f.name in meta:
                kw[f.name] = meta[f.name]
    return cls(**kw)
