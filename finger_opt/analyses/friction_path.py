"""The pull along one direction of the frictional pullout: the load raised step by step.

From the settled grasp the load grows in increments (halved on failure down to the tolerance);
brakes whose torque exceeds their limit release; where no equilibrium remains near the last one the
object is followed by minimising movements until it rests again (a *snap*) or leaves the fingers.
The method is in the README ("Frictional pullout"); one increment is :mod:`.friction_step`.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..units import M_TO_MM
from .friction_step import StepSolver, StepState

# How a pull ended (FrictionalPath.outcome)
ENDED = "ended"  # no equilibrium beyond the last load: it is the pullout force
HELD = "held"  # still held at the search limit
STOPPED = "stopped"  # stopped at the requested load


@dataclass
class FrictionalPath:
    """The equilibria of one pull, in order of increasing load.

    Attributes
    ----------
    angle : float
        Pull direction [rad].
    steps : list of StepState
    pullout : float
        Largest load with an equilibrium [N].
    reason : str
        Why the path ended.
    releases : list of dict
        Brakes that slipped: ``{'load_N', 'finger', 'joint', 'torque_Nm', 'limit_Nm'}``
        (finger and joint 1-based); the joint is free from that load on.
    solves : dict
        Counts of how steps were solved: ``predictor``, ``ipopt``, ``failed``, ``snap``.
    snaps : list of float
        Loads [N] at which no equilibrium remained near the last one but the object, moving
        on under the load, came to rest again in the hand (the next step is that rest).
    outcome : str
        How it ended: :data:`ENDED` (no equilibrium beyond the load: the pullout force),
        :data:`HELD` (still held at the search limit) or :data:`STOPPED` (at ``stop_at``).
    """

    angle: float
    steps: list
    pullout: float
    reason: str
    releases: list
    solves: dict
    snaps: list = field(default_factory=list)
    outcome: str = ""

    @property
    def positions(self) -> np.ndarray:
        """Object centre per step [m], shape (K, 2)."""
        return np.array([s.z[-3:-1] for s in self.steps])

    @property
    def rotations(self) -> np.ndarray:
        """Object angle per step [rad], shape (K,)."""
        return np.array([s.z[-1] for s in self.steps])

    @property
    def loads(self) -> np.ndarray:
        return np.array([s.load for s in self.steps])


class FrictionalPull(StepSolver):
    """The pull of a hand's object along any direction, from an exact start at zero load."""

    def snap(self, prev: StepState, s, u, locked, lockval, max_moves: int = 40):
        """Follow the object where no equilibrium is near: minimising movements under load ``s``.

        Each move minimises the incremental energy with dissipation (the IPOPT problem of
        :meth:`step`, normal forces of the last move) with the object confined to ``trust`` of
        the last position — a discrete overdamped motion, as eq. 33 is for the frictionless
        hand.  After each move the exact Coulomb equilibrium is sought from it; the first that
        is found and passes the checks ends the snap.  A move after which no finger touches
        the object, or ``max_moves`` moves, ends the path.

        Returns (StepState or None, why).
        """
        load_vec = s * u
        cur = prev
        lam_bar = np.maximum(prev.normal, 0.0)
        for _ in range(max_moves):
            ref = self.reference(cur.z)
            P = self.params(load_vec, ref)
            z, lam, zeta, nu = self.ipopt(cur, P, self.mu * lam_bar, locked, lockval)
            if not (lam[self.finger_contact] > self.opt.force_tol).any():
                return None, "the object leaves the fingers"
            # the equilibrium is sought relative to the state before this move
            st = self.exact_from_guess(z, lam, zeta, nu, P, ref, locked, lockval, load_vec, s, cur.z)
            if st is not None:
                self.n_solves["snap"] += 1
                return st, ""
            lam_bar = np.maximum(lam, 0.0)
            cur = StepState(
                s,
                z,
                lam_bar,
                np.zeros(self.C),
                np.zeros(self.C),
                np.zeros(self.C, int),
                np.zeros(self.Nz),
                np.zeros(self.Nz, int),
                np.nan,
                np.nan,
                np.zeros(self.C),
                None,
                None,
            )
        return None, f"the object still moves after {max_moves} moves of up to {self.opt.trust * M_TO_MM:g} mm"

    # -- the start and the pull --------------------------------------------------------------------
    def start(self, x0, q_fingers, locked, lockval, angle: float = 0.0):
        """The exact equilibrium at zero load from the settled frictionless grasp.

        ``x0`` (2,) [m], each finger's posture (n_i,) [rad] and the object's angle [rad];
        StepState or None."""
        z0 = np.r_[np.concatenate(q_fingers), x0, angle]
        ref = self.reference(z0)
        g = self.geometry(z0, ref)
        active = (g["gap"] <= 1e-7).astype(float)
        stick = active * (self.mu > 0)
        bmask = locked | (np.abs(z0 - self.lo) <= 1e-9) | (np.abs(z0 - self.hi) <= 1e-9)
        bval = np.where(locked, lockval, z0)
        if self.fix_phi:
            bmask[-1] = True
        masks = (active, stick.astype(float), np.zeros(self.C), bmask.astype(float), bval)
        y0 = np.r_[z0, np.zeros(self.C), np.zeros(self.C), np.zeros(self.Nz)]
        P = self.params(np.zeros(2), ref)
        st = self.solve_active(y0, P, masks, ref, locked, np.zeros(2), 0.0, z0)
        if st is None:
            # the settled state's active set was off (a contact at the tolerance): let IPOPT guess it
            dummy = StepState(
                0.0,
                z0,
                np.zeros(self.C),
                np.zeros(self.C),
                np.zeros(self.C),
                np.zeros(self.C, int),
                np.zeros(self.Nz),
                np.zeros(self.Nz, int),
                0.0,
                0.0,
                g["gap"],
                y0,
                masks,
            )
            st = self.step(dummy, 0.0, np.zeros(2), locked, lockval)
        return st

    def pull(
        self, st0: StepState, angle, locked, lockval, max_force, increment, tolerance, stop_at=None
    ) -> FrictionalPath:
        """Raise the load along ``angle`` [rad] from ``st0`` in steps of ``increment`` [N] (halved
        on failure down to ``tolerance``), releasing brakes that slip and following snaps."""
        u = np.array([np.sin(angle), np.cos(angle)])
        steps = [st0]
        locked = locked.copy()
        releases = []
        snaps = []
        s, ds = 0.0, increment
        reason, outcome = "", ""
        while True:
            if s >= max_force - 1e-12:
                reason, outcome = f"still held at the search limit {max_force:g} N", HELD
                break
            s_try = min(s + ds, max_force)
            st = self.step(steps[-1], s_try, u, locked, lockval)
            if st is not None:
                slipped = np.flatnonzero(locked & (np.abs(st.hold) > self.limit + self.opt.force_tol))
                if slipped.size:
                    for j in slipped:
                        f = int(self.finger_of[j])
                        releases.append(
                            {
                                "load_N": float(s_try),
                                "finger": f + 1,
                                "joint": int(j - self.sys.offsets[f] + 1),
                                "torque_Nm": float(st.hold[j]),
                                "limit_Nm": float(self.limit[j]),
                            }
                        )
                    locked[slipped] = False
                    continue  # the same load again with the brake slipping (joint free)
                steps.append(st)
                s = s_try
                ds = min(increment, 2 * ds)
                if stop_at is not None and s >= stop_at:
                    reason, outcome = "stopped", STOPPED
                    break
            else:
                ds *= 0.5
                if ds < tolerance:
                    # no equilibrium near the last one: the object moves off; follow it to rest if it
                    # comes to rest in the hand (a snap), else it is pulled out
                    st, why = self.snap(steps[-1], s_try, u, locked, lockval)
                    if st is None:
                        reason, outcome = f"no equilibrium beyond this load ({why})", ENDED
                        break
                    snaps.append(float(s_try))
                    steps.append(st)
                    s, ds = s_try, increment
        solves = dict(self.n_solves)
        return FrictionalPath(float(angle), steps, float(s), reason, releases, solves, snaps, outcome)
