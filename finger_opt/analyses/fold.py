"""The end of a frictionless pullout branch, located exactly: a fold, or a finger's contact or stop event.

A pull ``s u`` (u = (sin θ, cos θ)) holds the object where ``F(x) + s u = 0``, ``F`` the hand's force
on it (:mod:`.field`).  As ``s`` grows the equilibrium follows a branch; the pullout force is the
largest ``s`` on it (:mod:`.pullout`, by bisection to a tolerance).  On the curve
``C = {x : u⊥·F(x) = 0}``, where the pull is balanced sideways, ``s = −u·F``, and the branch ends
where ``s`` is largest.  Three smooth ways to end:

* a **fold**: the hand's stiffness ``J = ∂F/∂x`` turns singular and ``ds/dl = 0`` (l the arc length
  along C).  With ``w`` the left null vector of ``J``, differentiating ``F(x, p) + s u = 0`` along the
  fold gives ``ds*/dp = − wᵀ ∂F/∂p / (wᵀ u)``;
* the object **lifts off the palm** where the palm's push falls to zero (``F + s u = 0`` with the
  object touching the palm: ``[∂F/∂x_x u] [dx_x; ds] = −(∂F/∂p + ∂F/∂y ∂R/∂p)``);
* an **event**: a finger's contact loses its force (or an open one closes, a stop lets go, a joint
  reaches its stop) and beyond it ``s`` falls: the end is where the event's quantity ``h`` reaches
  zero on C, and ``(x, s)`` solve ``F + s u = 0, h = 0``, so
  ``[J u; ∇h 0] [dx; ds] = −[∂F/∂p; ∂h/∂p]``.  Where several events come at once (the two fingers of a
  symmetric hand), the pull ends at the first of them: the smallest of their ``s``, a kink.

:func:`locate_branch_end` marches from the last equilibrium of the pull along C to whichever comes
first (Newton on ``h``, secant on ``ds/dl``), with the exact ``J`` and event gradients from the fingers'
equilibrium sensitivities; anything else (the object on the palm, a finger that is not smooth
there, no end near) is reported, not differentiated.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..model.hand import Hand
from ..statics.equilibrium import SolverOptions
from ..statics.sensitivity import (
    equilibrium_sensitivity,
    output_slices,
    theta_size,
    theta_slices,
)
from .field import hand_forces

X_TOL = 1e-12  # the end's position is refined to this [m]
MAX_STEPS = 40
MAX_MOVE = 2e-3  # the largest step along the curve [m]
SINGULAR = 1e-4  # J counts as singular at a fold below this ratio of its singular values
EVENT_TOL = 1e-9  # an event this close [m] along the object's motion has happened (within it the
# contact's force is zero to the equilibria's own tolerance: not smooth)


@dataclass
class Event:
    """A quantity of a finger's equilibrium whose zero would change its active set.

    ``finger`` and ``kind`` ('force', 'gap', 'torque', 'room'), ``index`` (phalanx or joint,
    0-based), ``sign`` (+1 or −1: ``h = sign · output``, ≥ 0 on the branch), ``block`` its output block.
    """

    finger: int
    kind: str
    index: int
    block: str
    sign: float
    offset: float = 0.0  # h = sign · (output − offset) (a joint limit)

    def describe(self) -> str:
        what = {
            "force": f"the contact on phalanx {self.index + 1} loses its force",
            "gap": f"phalanx {self.index + 1} touches the object",
            "torque": f"joint {self.index + 1} leaves its stop",
            "room": f"joint {self.index + 1} reaches its stop",
        }[self.kind]
        return f"finger {self.finger + 1}: {what}"


@dataclass
class HandState:
    """The hand at object position x: force, exact Jacobian, the fingers' equilibria and outputs."""

    x: np.ndarray
    force: np.ndarray
    J: np.ndarray
    equilibria: list
    outputs: list  # per finger OneSided outputs along (cx, cy)
    smooth: bool
    why: str = ""


def hand_state(hand: Hand, x, radius: float, tendon: float, options: SolverOptions | None = None) -> HandState:
    """The hand's force at object position x [m] and its exact Jacobian (where smooth)."""
    x = np.asarray(x, float)
    hf = hand_forces(hand, x[None], radius, tendon, options)
    if not hf.ok[0]:
        return HandState(
            x, np.full(2, np.nan), np.full((2, 2), np.nan), [], [], False, hf.reason[0] or "no equilibrium"
        )
    J, eqs, outs, why = np.zeros((2, 2)), [], [], []
    for i, (d, b) in enumerate(zip(hand.fingers, hf.batches)):
        eq = b.point_result(0)
        S = equilibrium_sensitivity(d, eq, x, radius)
        eqs.append(eq)
        if not S.smooth:
            why.append(f"finger {i + 1}: " + "; ".join(S.reasons()))
            outs.append(None)
            continue
        V = np.zeros((theta_size(d.n), 2))
        V[theta_slices(d.n)["object"].start + np.arange(2), np.arange(2)] = 1.0
        o = S.directional(V)
        outs.append(o)
        J += o.plus[output_slices(d.n)["force"]]
    return HandState(x, hf.force[0].copy(), J, eqs, outs, not why, "; ".join(why))


def events(hand: Hand, st: HandState) -> list[Event]:
    """Every quantity whose zero would change a finger's active set at this state."""
    out = []
    for f, (d, eq) in enumerate(zip(hand.fingers, st.equilibria)):
        active = {c.phalanx - 1 for c in eq.contacts}
        merged = {c.phalanx for c in eq.contacts if c.region == "joint"}
        for j in range(d.n):
            if j in active:
                out.append(Event(f, "force", j, "lam", 1.0))
            elif j not in merged:
                out.append(Event(f, "gap", j, "gap", 1.0))
        for i, side in enumerate(eq.at_limit):
            if eq.locked[i]:
                continue
            if side is not None:
                out.append(Event(f, "torque", i, "tau", 1.0 if side == "upper" else -1.0))
            else:
                out.append(Event(f, "room", i, "q", -1.0, float(d.upper[i])))
                out.append(Event(f, "room", i, "q", 1.0, float(d.lower[i])))
    return out


def event_value(hand: Hand, st: HandState, e: Event, o=None) -> tuple[float, np.ndarray]:
    """``(h, ∂h/∂columns)`` of an event from a finger's outputs ``o`` (default: along (cx, cy))."""
    o = st.outputs[e.finger] if o is None else o
    k = output_slices(hand.fingers[e.finger].n)[e.block].start + e.index
    return e.sign * (o.value[k] - e.offset), e.sign * o.plus[k]


@dataclass
class BranchEnd:
    """Where the pull ends: ``kind`` 'fold' or 'event' (``ok``), ``x``, ``s`` [N], and the state there."""

    ok: bool
    why: str
    kind: str
    x: np.ndarray
    s: float
    state: HandState | None = None
    w: np.ndarray | None = None
    events: list = field(default_factory=list)


def _active(eqs) -> list:
    return [([c.phalanx for c in e.contacts], list(e.at_limit)) for e in eqs]


def locate_branch_end(
    hand: Hand, radius: float, tendon: float, x0, angle: float, options: SolverOptions | None = None
) -> BranchEnd:
    """The end of the pull along ``angle`` [rad] nearest its equilibrium ``x0`` [m] (see the module docstring)."""
    u = np.array([np.sin(angle), np.cos(angle)])
    up = np.array([-u[1], u[0]])

    def state(x):
        return hand_state(hand, x, radius, tendon, options)

    def onto(st):
        for _ in range(8):
            g, grad = up @ st.force, st.J.T @ up
            if not st.smooth or abs(g) <= 1e-13 * max(1.0, np.abs(st.force).max()):
                break
            st = state(st.x - g * grad / (grad @ grad))
        return st

    if np.asarray(x0, float)[1] <= radius * (1 + 1e-9):
        return _lift_off(hand, radius, x0, u, state)
    st = onto(state(x0))
    if not st.smooth:
        return BranchEnd(False, st.why, "", st.x, float("nan"), st)
    base = _active(st.equilibria)
    evs = events(hand, st)
    t_prev = None
    prev = None
    for _ in range(MAX_STEPS):
        grad = st.J.T @ up
        t = np.array([-grad[1], grad[0]]) / np.linalg.norm(grad)
        if t_prev is not None and t @ t_prev < 0:
            t = -t
        phi = -(st.J.T @ u) @ t  # ds/dl
        if t_prev is None and phi < 0:
            t, phi = -t, -phi
        # how far along t each event would happen, and the fold (a secant on ds/dl)
        ahead = []
        for e in evs:
            h, dh = event_value(hand, st, e)
            rate = dh @ t
            if rate < 0:
                ahead.append((h / -rate, e))
        if prev is not None:
            dl = (st.x - prev[0]) @ t
            curv = (phi - prev[1]) / dl if dl != 0 else 0.0
            if curv < 0:
                ahead.append((phi / -curv, None))
        if not ahead:
            step = 1e-3 * radius  # nothing predicted yet: a probe step
        else:
            step, first = min(ahead, key=lambda a: a[0])
            if first is not None:
                if step <= EVENT_TOL:
                    break  # at the event
                # just short of it: the equilibria keep their active sets, and the next
                # Newton step on the event's quantity lands a thousand times closer
                step *= 0.999
        step = float(np.clip(step, -MAX_MOVE, MAX_MOVE))
        if abs(step) <= X_TOL:
            break
        for _halve in range(30):
            nxt = onto(state(st.x + step * t))
            if nxt.smooth and _active(nxt.equilibria) == base:
                break
            step *= 0.5  # past an event already: back off
        else:
            return BranchEnd(False, "the branch cannot be followed to its end", "", st.x, -u @ st.force, st)
        prev, t_prev, st = (st.x, phi), t, nxt
    return _classify(hand, st, evs, u, up)


def _lift_off(hand, radius, x0, u, state) -> BranchEnd:
    """A pull that ends with the object on the palm: where the palm's push reaches zero, ``F + s u = 0``
    with the object touching the palm (Newton in its position along the palm and the pull)."""
    x = np.array([float(x0[0]), radius])
    st = state(x)
    s = float(-u @ st.force)
    for _ in range(30):
        if not st.smooth:
            return BranchEnd(False, st.why, "", st.x, s, st)
        r = st.force + s * u
        if np.abs(r).max() <= 1e-12 * max(1.0, np.abs(st.force).max()):
            break
        K = np.c_[st.J[:, 0], u]
        dx, ds = np.linalg.solve(K, -r)
        x, s = x + np.array([np.clip(dx, -MAX_MOVE, MAX_MOVE), 0.0]), s + ds
        st = state(x)
    else:
        return BranchEnd(False, "the object does not lift off the palm near the end of the pull", "", x, s, st)
    base = _active(state(np.array([float(x0[0]), radius])).equilibria)
    if _active(st.equilibria) != base:
        return BranchEnd(False, "a finger changes its contacts or stops before the object lifts off", "", x, s, st)
    return BranchEnd(True, "", "palm", st.x, s, st)


def _classify(hand, st, evs, u, up) -> BranchEnd:
    s = float(-u @ st.force)
    if st.x[1] <= 0:
        return BranchEnd(False, "the object reaches the palm", "", st.x, s, st)
    grad = st.J.T @ up
    t = np.array([-grad[1], grad[0]]) / np.linalg.norm(grad)
    phi = -(st.J.T @ u) @ t
    if phi < 0:
        t, phi = -t, -phi
    hit, dist = [], []
    for e in evs:
        h, dh = event_value(hand, st, e)
        if abs(h) <= EVENT_TOL * np.linalg.norm(dh) + 1e-12:  # within EVENT_TOL of it
            hit.append(e)
            dist.append(h / -(dh @ t) if dh @ t < 0 else 0.0)
    sv = np.linalg.svd(st.J, compute_uv=False)
    if hit:
        # the last sub-nanometre to the event, to first order (the pull grows at φ along the curve)
        return BranchEnd(True, "", "event", st.x, s + phi * min(dist), st, events=hit)
    if sv[-1] <= SINGULAR * sv[0]:
        return BranchEnd(True, "", "fold", st.x, s, st, w=np.linalg.svd(st.J)[0][:, -1])
    return BranchEnd(
        False, f"no end of the branch near the last equilibrium (σ_min/σ_max = {sv[-1] / sv[0]:.1e})", "", st.x, s, st
    )


def end_derivatives(
    hand: Hand, end: BranchEnd, angle: float, dF_dp: np.ndarray, dh_dp: list, dR_dp: np.ndarray
) -> list[np.ndarray]:
    """ds*/dp (m,) per way the branch ends: the fold's, or each simultaneous event's.

    ``dF_dp`` (2, m): the hand's force derivatives at the end with the object held; ``dh_dp``: per
    event of ``end.events``, its quantity's derivative (m,), object held; ``dR_dp`` (m,) the object
    radius's (where the object lies on the palm, its position moves with it).
    """
    u = np.array([np.sin(angle), np.cos(angle)])
    if end.kind == "fold":
        return [-(end.w @ dF_dp) / (end.w @ u)]
    if end.kind == "palm":  # the object stays on the palm, y = R: its position moves with the radius
        K = np.c_[end.state.J[:, 0], u]
        return [np.linalg.solve(K, -(dF_dp + np.outer(end.state.J[:, 1], dR_dp)))[1]]
    out = []
    for e, hp in zip(end.events, dh_dp):
        gx = event_value(hand, end.state, e)[1]
        K = np.array([[*end.state.J[0], u[0]], [*end.state.J[1], u[1]], [*gx, 0.0]])
        out.append(np.linalg.solve(K, -np.vstack([dF_dp, np.asarray(hp)[None]]))[2])
    return out


__all__ = [
    "BranchEnd",
    "Event",
    "HandState",
    "end_derivatives",
    "event_value",
    "events",
    "hand_state",
    "locate_branch_end",
]
