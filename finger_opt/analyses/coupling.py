"""Which points of a hand's field need finger–finger contact, and their coupled answers (design §6).

Superposition (:func:`~.field.hand_forces`) solves each finger alone against the object, so the
fingers of a hand pass through each other.  That is exact where they never meet.  Where they
might, :func:`couple` re-solves points with the whole hand as one system
(:func:`finger_opt.statics.coupled.solve_hand`):

* ``coupled=False``: superposition everywhere (today's answer);
* ``coupled=None`` (``hand: {coupled: auto}``): if the fingers can reach each other at all
  (:func:`fingers_can_touch`), the points where the superposed fingers pass through each other
  (a finger–finger gap below 0, :func:`superposed_finger_gaps`) are re-solved coupled; every
  other point keeps its superposed answer, bit for bit;
* ``coupled=True``: every valid point of a hand whose fingers can reach each other is solved
  coupled.

:class:`~.field.HandForces` records which method answered each point (``coupled``) and the
superposed force (``superposition_force``).
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from ..model.hand import Hand
from ..model.shape import Shape, circle, gap
from ..statics.coupled import solve_hand
from ..statics.coupled_model import phalanx_shapes, proper_outlines
from ..statics.options import SolverOptions

# Coupled re-solves (about 50 ms each) above which a progress bar is shown.
PROGRESS_POINTS = 20


def _unit_interval(lo: float, hi: float) -> tuple[tuple[float, float], tuple[float, float]]:
    """Ranges of ``cos θ`` and ``sin θ`` over ``θ ∈ [lo, hi]``."""
    pts = [lo, hi] + [k * math.pi / 2 for k in range(math.ceil(lo / (math.pi / 2)), math.floor(hi / (math.pi / 2)) + 1)]
    c = [math.cos(t) for t in pts]
    s = [math.sin(t) for t in pts]
    return (min(c), max(c)), (min(s), max(s))


def swept_boxes(design, locked=None) -> np.ndarray:
    """Axis-aligned boxes, one per phalanx (n, 4) ``[x_min, x_max, y_min, y_max]`` [m], each holding
    every position of that phalanx's capsule over the joint box (the limits; locked joints held).

    Interval arithmetic: phalanx ``j`` points along ``θ_j = Σ_{i≤j} q_i``, whose range is the sum of
    the joints' ranges, so joint ``J_j`` lies in ``base + Σ_{i≤j} ℓ_i box(a(θ_i))``, and the capsule
    in the box of its two joints' boxes grown by the pad radius."""
    lo, hi = design.lower.copy(), design.upper.copy()
    if locked is not None:
        lk = np.asarray(locked, float)
        lo, hi = np.where(np.isnan(lk), lo, lk), np.where(np.isnan(lk), hi, lk)
    th_lo, th_hi = np.cumsum(lo), np.cumsum(hi)
    m = design.mirror
    box = np.array([design.base[0], design.base[0], design.base[1], design.base[1]], float)
    grow = np.array([-1.0, 1.0, -1.0, 1.0])
    out = []
    for j, (v, r) in enumerate(proper_outlines(design)):
        (c0, c1), (s0, s1) = _unit_interval(th_lo[j], th_hi[j])
        cx = sorted((m * c0, m * c1))
        nxt = box + design.links[j] * np.array([cx[0], cx[1], s0, s1])
        if design.profiles is not None and design.profiles[j] is not None:
            # a profile lies within its farthest vertex (and radius) of its inboard joint
            out.append(box + (np.hypot(*v.T).max() + r) * grow)
        else:
            hull = np.array([min(box[0], nxt[0]), max(box[1], nxt[1]), min(box[2], nxt[2]), max(box[3], nxt[3])])
            out.append(hull + design.pad_radius * grow)
        box = nxt
    return np.array(out)


def fingers_can_touch(hand: Hand) -> bool:
    """Whether any two fingers of ``hand`` can touch over their joint ranges: their reach discs
    (base, total length plus pad radius) meet, and then some two of their phalanges'
    :func:`swept_boxes` overlap.  False proves superposition exact for every object position."""
    F = len(hand)
    for f in range(F):
        for h in range(f + 1, F):
            a, b = hand.fingers[f], hand.fingers[h]
            reach = a.links.sum() + a.pad_radius + b.links.sum() + b.pad_radius
            if np.hypot(*(a.base - b.base)) > reach:
                continue
            ba, bb = swept_boxes(a, hand.locked[f]), swept_boxes(b, hand.locked[h])
            overlap = (
                (ba[:, None, 0] <= bb[None, :, 1])
                & (bb[None, :, 0] <= ba[:, None, 1])
                & (ba[:, None, 2] <= bb[None, :, 3])
                & (bb[None, :, 2] <= ba[:, None, 3])
            )
            if overlap.any():
                return True
    return False


def _segment_distance(p0, p1, q0, q1) -> np.ndarray:
    """Distance between segments ``p0–p1`` and ``q0–q1`` (each (M, 2)), vectorised: 0 where they cross."""

    def point_seg(x, a, b):
        e = b - a
        t = np.clip(np.einsum("ij,ij->i", x - a, e) / np.maximum(np.einsum("ij,ij->i", e, e), 1e-300), 0.0, 1.0)
        return np.hypot(*(x - a - t[:, None] * e).T)

    def cross(u, v):
        return u[:, 0] * v[:, 1] - u[:, 1] * v[:, 0]

    d = np.minimum.reduce([point_seg(p0, q0, q1), point_seg(p1, q0, q1), point_seg(q0, p0, p1), point_seg(q1, p0, p1)])
    r, s = p1 - p0, q1 - q0
    d1, d2 = cross(r, q0 - p0), cross(r, q1 - p0)
    d3, d4 = cross(s, p0 - q0), cross(s, p1 - q0)
    crossing = (d1 * d2 < 0) & (d3 * d4 < 0)
    return np.where(crossing, 0.0, d)


def superposed_finger_gaps(hand: Hand, q: list) -> np.ndarray:
    """The smallest gap between phalanges of different fingers at the postures ``q`` (one (M, n_f)
    array per finger) [m], (M,); NaN where a posture is NaN.  Capsules vectorised: crossing
    cores count as ``−(ρ_f + ρ_h)`` (their exact depth is deeper still: the sign is what
    matters here); profiled phalanges by the exact :func:`finger_gap_after`."""
    M = q[0].shape[0]
    if any(d.profiles is not None for d in hand.fingers):  # profiles: the exact gap, point by point
        out = np.full(M, np.nan)
        for k in range(M):
            qk = [qf[k] for qf in q]
            if not any(np.isnan(v).any() for v in qk):
                out[k] = finger_gap_after(hand, qk)
        return out
    joints = []
    for d, qf in zip(hand.fingers, q):
        th = np.cumsum(qf, axis=1)
        step = d.links[None, :, None] * np.stack([d.mirror * np.cos(th), np.sin(th)], axis=2)
        joints.append(d.base + np.concatenate([np.zeros((M, 1, 2)), np.cumsum(step, axis=1)], axis=1))
    out = np.full(M, np.inf)
    for f in range(len(hand)):
        for h in range(f + 1, len(hand)):
            rad = hand.fingers[f].pad_radius + hand.fingers[h].pad_radius
            for i in range(hand.fingers[f].n):
                for j in range(hand.fingers[h].n):
                    Jf, Jh = joints[f], joints[h]
                    dist = _segment_distance(Jf[:, i], Jf[:, i + 1], Jh[:, j], Jh[:, j + 1])
                    out = np.minimum(out, dist - rad)
    bad = np.zeros(M, bool)
    for qf in q:
        bad |= np.isnan(qf).any(axis=1)
    return np.where(bad, np.nan, out)


def couple(hf, hand: Hand, radius: float, tendon, coupled: bool | None, options: SolverOptions | None = None):
    """``hf`` (superposed :class:`~.field.HandForces`) with the points that need finger–finger
    contact re-solved coupled (see the module docstring for ``coupled``).  Returns a new
    HandForces; its ``batches`` stay the superposed solver's per-finger answers."""
    M = hf.points.shape[0]
    out = replace(
        hf,
        moment=None if hf.moment is None else hf.moment.copy(),
        force=hf.force.copy(),
        finger_force=hf.finger_force.copy(),
        contacts=hf.contacts.copy(),
        ok=hf.ok.copy(),
        reason=list(hf.reason),
        coupled=np.zeros(M, bool),
        superposition_force=hf.force.copy(),
    )
    if coupled is False or len(hand) < 2 or not fingers_can_touch(hand):
        return out
    ften = np.broadcast_to(np.asarray(tendon, float), (M,))
    if coupled is True:
        todo = np.flatnonzero(hf.valid)
    else:
        q = [np.where(b.converged[:, None], b.q, np.nan) for b in hf.batches]
        with np.errstate(invalid="ignore"):
            todo = np.flatnonzero(hf.ok & (superposed_finger_gaps(hand, q) < 0))
    bar = None
    if todo.size > PROGRESS_POINTS:
        from tqdm import tqdm

        bar = tqdm(total=int(todo.size), unit="hand", desc="coupled hands", leave=False, disable=None)
    for k in todo:
        if bar is not None:
            bar.update(1)
        # the object at the point: a circle's radius, or a shape held at its angle
        obj = radius.placed(hf.points[k], radius.angle) if isinstance(radius, Shape) else circle(radius, hf.points[k])
        he = solve_hand(hand, obj, float(ften[k]), options)
        out.coupled[k] = True
        if out.moment is not None:  # (the coupled answer's moment on the object is not computed)
            out.moment[k] = np.nan
        out.ok[k] = he.converged
        out.reason[k] = "" if he.converged else f"coupled: {he.reason}"
        out.finger_force[:, k] = he.finger_force if he.converged else 0.0
        out.force[k] = he.force if he.converged else 0.0
        for f in range(len(hand)):
            out.contacts[f, k] = sum(1 for c in he.contacts if f + 1 in (_finger(c.a), _finger(c.b)))
    if bar is not None:
        bar.close()
    return out


def coupling_counts(hf, hand: Hand) -> dict:
    """How the coupled answers changed a field's points, and how many superposed points still have
    fingers passing through each other (``finger-opt field``'s summary).

    ``coupled_points``: points the coupled hand answered; ``coupled_changed_points`` of them with a
    resultant other than superposition's (by more than 1e-9 N), the largest and mean change
    [N] (``coupled_max_change_N``, ``coupled_mean_change_N``, None without one);
    ``superposed_crossing_points``: points still answered by superposition whose fingers pass
    through each other there (0 where the fingers cannot touch)."""
    co = np.asarray(hf.coupled, bool)
    change = np.linalg.norm(hf.force - hf.superposition_force, axis=1)
    changed = co & hf.ok & (change > 1e-9)
    crossing = 0
    if len(hand) > 1 and fingers_can_touch(hand):
        q = [np.where(b.converged[:, None], b.q, np.nan) for b in hf.batches]
        with np.errstate(invalid="ignore"):
            crossing = int((hf.ok & ~co & (superposed_finger_gaps(hand, q) < 0)).sum())
    return {
        "coupled_points": int(co.sum()),
        "coupled_changed_points": int(changed.sum()),
        "coupled_max_change_N": float(change[changed].max()) if changed.any() else None,
        "coupled_mean_change_N": float(change[changed].mean()) if changed.any() else None,
        "superposed_crossing_points": crossing,
    }


def _finger(body):
    return None if body == "object" else body[0]


def finger_gap_after(hand: Hand, q: list) -> float:
    """The exact smallest gap between two fingers' phalanges at postures ``q`` (one (n_f,) per
    finger) [m] (:func:`finger_opt.model.shape.gap`)."""
    shapes = [phalanx_shapes(d, qf) for d, qf in zip(hand.fingers, q)]
    return min(
        gap(a, b) for f in range(len(shapes)) for h in range(f + 1, len(shapes)) for a in shapes[f] for b in shapes[h]
    )
