"""Pulling the object out of a settled exported hand in MuJoCo, the load ramped until it escapes.

The load acts through the object's centre and rises continuously (slow against the
settling of the overdamped hand, so the object follows its quasi-static path, snaps
included); once the object has left the fingers the pullout force is bracketed by
holding trial loads, each approached on the same ramp from the state saved below it.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .simulate import Simulation


@dataclass
class PullResult:
    """One simulated pull along a direction.

    Attributes
    ----------
    angle : float
        [rad]
    pullout : float
        Largest load at which the hand still held the object [N] (bracketed to the tolerance).
    reason : str
        Why the pull ended.
    escape_load : float
        Load at which the object was seen to leave the fingers during the continuous ramp [N].
    releases : list of dict
        Brakes that slipped.
    trials : int
        Holds run to bracket the pullout force.
    """

    angle: float
    pullout: float
    reason: str
    escape_load: float = float("nan")
    releases: list = field(default_factory=list)
    trials: int = 0


def pull(sim: Simulation, angle: float, tolerance: float, max_force: float) -> PullResult:
    """Ramp a force along ``angle`` [rad] through the object's centre until the object escapes.

    The load rises continuously at ``settings.load_rate`` (slow against the settling of the
    overdamped hand, so the object follows its quasi-static path, snaps included), with a
    snapshot every ``settings.snapshot_every``.  Once the object has left the fingers, the
    pullout force is bracketed to ``tolerance`` [N]: each trial goes back to the last
    snapshot below its load, ramps on to it and holds it for ``settings.escape_hold``; the
    largest load the hand holds through its hold is the pullout force.  ``sim`` must be at
    rest with the object free; it is left at the start.
    """
    st = sim.settings
    u = np.array([np.sin(angle), np.cos(angle)])
    start = sim.snapshot()
    snaps = [(0.0, start)]
    s, escaped = 0.0, False
    while s < max_force - 1e-12:
        s1 = min(s + st.snapshot_every, max_force)
        if _ramp(sim, s, s1, u):
            escaped = True
            break
        s = s1
        snaps.append((s, sim.snapshot()))
    out = PullResult(float(angle), float(max_force), f"still held at the search limit {max_force:g} N")
    if escaped:
        hi, lo = s1, s
        out.escape_load = float(hi)
        trials = 0
        while lo > 0 and _escapes(sim, snaps, lo, u):  # the ramp outran the path: step back
            hi, lo = lo, max(0.0, lo - st.snapshot_every)
            trials += 1
        while hi - lo > tolerance:
            mid = 0.5 * (lo + hi)
            trials += 1
            if _escapes(sim, snaps, mid, u):
                hi = mid
            else:
                lo = mid
        out.pullout, out.trials = float(lo), trials
        out.reason = "the object leaves the fingers"
    below = max((p for p in snaps if p[0] <= out.pullout), key=lambda p: p[0])
    out.releases = list(below[1][2])
    sim.restore(start)
    return out


def _ramp(sim: Simulation, s0: float, s1: float, u) -> bool:
    """Raise the load from ``s0`` to ``s1`` [N] at the load rate; True once the object has left."""
    st = sim.settings
    steps = max(1, round((s1 - s0) / st.load_rate / st.chunk))
    for k in range(steps):
        a, b = s0 + (s1 - s0) * k / steps, s0 + (s1 - s0) * (k + 1) / steps
        sim.advance(st.chunk, load0=a * u, load1=b * u)
        if sim.escaped():
            return True
    return False


def _escapes(sim: Simulation, snaps, s: float, u) -> bool:
    """From the last snapshot below ``s``, ramp on to ``s`` and hold: does the object leave?"""
    st = sim.settings
    s0, snap = max((p for p in snaps if p[0] <= s), key=lambda p: p[0])
    sim.restore(snap)
    if _ramp(sim, s0, s, u):
        return True
    t_end = sim.d.time + st.escape_hold
    while sim.d.time < t_end:
        sim.advance(st.chunk)
        if sim.escaped():
            return True
        if sim.moving() < st.velocity_tol:
            return False
    return False
