"""Settling and pulling an exported model in MuJoCo, the way the paper settled its fingers.

The fingers close as the tendon tension is ramped slowly from zero, with the
joints overdamped (:func:`~finger_opt.export.mjcf.quasi_static_damping`), the
object held where the problem puts it; the state is read once nothing moves.
:class:`Simulation` holds the compiled model and its data and reads what the
comparison needs (postures, forces on the object, stop and lock torques, the
soft constraints' penetration and overshoot); pulls are in :mod:`.pull`.

Everything MuJoCo needs is imported lazily (:func:`~finger_opt.export.mjcf.load_mujoco`).
"""

from __future__ import annotations

import re
from dataclasses import dataclass

import numpy as np

from ..export.mjcf import QUASI_STATIC_DAMPING_RATIO, load_mujoco

_LOCK_NAME = re.compile(r"f(\d+)_(?:brake|lock)(\d+)")
_PHALANX_BODY = re.compile(r"f(\d+)_phalanx(\d+)")


@dataclass(frozen=True)
class SettleSettings:
    """How the simulation approximates the quasi-static process (SI).

    Attributes
    ----------
    ramp : float
        Shortest time over which the tendon tension rises from 0 to its value [s].
    ramp_time_constants : float
        ... and at least this many of the slowest joint's time constant, damping over
        stiffness: slow enough that the overdamped fingers follow the quasi-static
        closing path (a faster ramp lets them lag and reach the object elsewhere).
    hold_min, hold_max : float
        Shortest and longest hold after a ramp [s]; a state still moving after
        ``hold_max`` is *not settled* and never compared as an answer.
    chunk : float
        Simulated time between checks [s].
    velocity_tol : float
        At rest: every joint speed below this [rad/s], the object's below this [m/s].
    damping_ratio : float
        Joint damping as a multiple of each joint's critical damping
        (:func:`~finger_opt.export.mjcf.quasi_static_damping`): above 1, overdamped.
    object_damping : float
        Viscous damping of the object's slides [N·s/m] and, times R², of its rotation
        [N·m·s/rad].  Light: in the hand the object is damped through the overdamped
        fingers it touches; out of it, it only has to leave quickly.
    load_rate : float
        How fast a pull's force is ramped [N/s].
    snapshot_every : float
        Load between saved states of a pull's ramp [N].
    escape_hold : float
        How long a trial load is held to see whether the object escapes [s].
    escape_time : float
        The object has left the hand when no finger has touched it for this long [s].
    """

    ramp: float = 1.0
    ramp_time_constants: float = 20.0
    hold_min: float = 0.5
    hold_max: float = 20.0
    chunk: float = 0.01
    velocity_tol: float = 1e-5
    damping_ratio: float = QUASI_STATIC_DAMPING_RATIO
    object_damping: float = 0.1
    load_rate: float = 0.2
    snapshot_every: float = 0.05
    escape_hold: float = 4.0
    escape_time: float = 0.1


@dataclass
class SimState:
    """What the simulation shows at one instant (SI, palm frame).

    Attributes
    ----------
    q : list of ndarray, shape (n_i,)
        Joint angles per finger [rad].
    finger_force : ndarray, shape (F, 2)
        Force of each finger on the object [N].
    palm_force : ndarray, shape (2,)
        Force of the palm on the object [N].
    hold : list of ndarray, shape (n_i,)
        Torque taken by stops and locks per joint, positive resisting flexion [N·m].
    object_pose : ndarray, shape (3,)
        Object centre x, y [m] and rotation [rad].
    penetration : float
        Deepest finger–object or palm–object overlap [m] (MuJoCo's soft contacts).
    stop_overshoot : float
        Largest angle past a joint stop [rad] (soft limits).
    lock_error : float
        Largest angle off a lock [rad] (soft equality constraints).
    contacts : ndarray of int, shape (F,)
        Phalanges of each finger touching the object.
    settled : bool
        Nothing moved at the end of the hold.
    time : float
        Simulated time [s].
    """

    q: list
    finger_force: np.ndarray
    palm_force: np.ndarray
    hold: list
    object_pose: np.ndarray
    penetration: float
    stop_overshoot: float
    lock_error: float
    contacts: np.ndarray
    settled: bool
    time: float

    @property
    def force(self) -> np.ndarray:
        """The hand's resultant force on the object [N], shape (2,)."""
        return self.finger_force.sum(axis=0)


class Simulation:
    """A compiled exported model and its data, with the readings the comparison needs.

    Parameters
    ----------
    spec : mujoco.MjSpec
        From :func:`~finger_opt.export.mjcf.hand_spec` (its names are relied on).
    settings : SettleSettings
    release_brakes : bool
        A lock whose torque exceeds its finger's ``brake_limit_Nm`` lets go for good, as
        in the frictional pullout; otherwise locks hold whatever the torque (as the
        equilibrium analysis assumes, which reports whether the brake would hold).
    """

    def __init__(self, spec, settings: SettleSettings | None = None, release_brakes: bool = False):
        mj = self.mj = load_mujoco()
        self.settings = settings or SettleSettings()
        self.m = spec.compile()
        self.d = mj.MjData(self.m)
        mj.mj_resetDataKeyframe(self.m, self.d, 0)
        self.tendon = float(self.d.ctrl[0]) if self.m.nu else 0.0
        self.d.ctrl[:] = 0.0
        mj.mj_forward(self.m, self.d)
        m = self.m

        def name(kind, i):
            return mj.mj_id2name(m, kind, i) or ""

        self.n_fingers = m.nu
        self.joints = []  # per finger: joint ids
        for f in range(self.n_fingers):
            ids, j = [], 1
            while (jid := mj.mj_name2id(m, mj.mjtObj.mjOBJ_JOINT, f"f{f}_q{j}")) >= 0:
                ids.append(jid)
                j += 1
            self.joints.append(ids)
        self.object_body = mj.mj_name2id(m, mj.mjtObj.mjOBJ_BODY, "object")
        self.geom_finger = {}  # geom id -> (finger, phalanx), by the body that carries it
        self.object_geoms = set()  # a shape may be several geoms (a stadium)
        for g in range(m.ngeom):
            body = int(m.geom_bodyid[g])
            hit = _PHALANX_BODY.fullmatch(name(mj.mjtObj.mjOBJ_BODY, body))
            if hit:
                self.geom_finger[g] = (int(hit.group(1)), int(hit.group(2)) - 1)
            elif body == self.object_body:
                self.object_geoms.add(g)
        self.palm_geom = mj.mj_name2id(m, mj.mjtObj.mjOBJ_GEOM, "palm")
        self.object_dofs = [
            m.jnt_dofadr[j]
            for j in (mj.mj_name2id(m, mj.mjtObj.mjOBJ_JOINT, n) for n in ("object_x", "object_y", "object_rotation"))
            if j >= 0
        ]
        self.object_qpos = [m.jnt_qposadr[m.dof_jntid[v]] for v in self.object_dofs]
        self.release_brakes = release_brakes
        self.brake_limit = {}  # equality id -> limit [N·m]
        for e in range(m.neq):
            hit = _LOCK_NAME.fullmatch(name(mj.mjtObj.mjOBJ_EQUALITY, e))
            if hit:
                f, j = int(hit.group(1)), int(hit.group(2)) - 1
                nid = mj.mj_name2id(m, mj.mjtObj.mjOBJ_NUMERIC, f"f{f}_brake_limit_Nm")
                if nid >= 0:
                    self.brake_limit[e] = float(m.numeric_data[m.numeric_adr[nid] + j])
        self.releases: list[dict] = []
        self.load = np.zeros(2)
        self.untouched = 0.0  # time since a finger last touched the object [s]

    # -- running ----------------------------------------------------------------------------------
    def advance(
        self, seconds: float, ctrl0: float | None = None, ctrl1: float | None = None, load0=None, load1=None
    ) -> None:
        """Step ``seconds``, ramping the tension and the load linearly in chunks of 10 steps."""
        dt = self.m.opt.timestep
        steps = max(1, round(seconds / dt))
        block = 10
        done = 0
        while done < steps:
            k = min(block, steps - done)
            a = (done + k) / steps
            if ctrl0 is not None:
                self.d.ctrl[:] = ctrl0 + a * (ctrl1 - ctrl0)
            if load0 is not None:
                self.set_load(np.asarray(load0) + a * (np.asarray(load1) - np.asarray(load0)))
            self.mj.mj_step(self.m, self.d, nstep=k)
            done += k
            self._release_brakes()
            self.untouched = 0.0 if self.touching() else self.untouched + k * dt

    def set_load(self, force) -> None:
        """A force [N] (2,) through the object's centre (needs a movable object)."""
        self.load = np.asarray(force, float)
        self.d.xfrc_applied[self.object_body, :2] = self.load

    def moving(self) -> float:
        """Largest speed of any degree of freedom [rad/s or m/s]."""
        return float(np.max(np.abs(self.d.qvel))) if self.m.nv else 0.0

    def hold(self, min_time: float | None = None, max_time: float | None = None) -> bool:
        """Run at constant inputs until at rest (True) or ``max_time`` has passed (False)."""
        st = self.settings
        t_end = self.d.time + (st.hold_max if max_time is None else max_time)
        t_min = self.d.time + (st.hold_min if min_time is None else min_time)
        while self.d.time < t_end:
            self.advance(st.chunk)
            if self.d.time >= t_min and self.moving() < st.velocity_tol:
                return True
        return False

    def close(self, tendon: float | None = None) -> bool:
        """Ramp the tension from 0 to ``tendon`` (default: the model's) over :meth:`ramp_time`
        and hold until at rest; True when settled."""
        f = self.tendon if tendon is None else float(tendon)
        self.advance(self.ramp_time(), float(self.d.ctrl[0]) if self.m.nu else 0.0, f)
        return self.hold()

    def ramp_time(self) -> float:
        """The closing ramp's duration [s] (see :class:`SettleSettings`)."""
        m = self.m
        tau = [
            m.dof_damping[m.jnt_dofadr[j]] / m.jnt_stiffness[j]
            for ids in self.joints
            for j in ids
            if m.jnt_stiffness[j] > 0
        ]
        return max(self.settings.ramp, self.settings.ramp_time_constants * max(tau, default=0.0))

    # -- brakes -----------------------------------------------------------------------------------
    def lock(self, joints, angles=None) -> None:
        """Engage the model's inactive locks ``f{i}_lock{j}`` of ``joints`` (1-based) at the
        current angles (or ``angles``, per finger (n_i,) [rad]); a joint the problem locks
        already (``f{i}_brake{j}``) stays as it is."""
        mj, m = self.mj, self.m
        for f in range(self.n_fingers):
            for j in joints:
                e = mj.mj_name2id(m, mj.mjtObj.mjOBJ_EQUALITY, f"f{f}_lock{j}")
                if e < 0:
                    if mj.mj_name2id(m, mj.mjtObj.mjOBJ_EQUALITY, f"f{f}_brake{j}") >= 0:
                        continue
                    raise ValueError(f"the model has no lock f{f}_lock{j}")
                jid = self.joints[f][j - 1]
                q = self.d.qpos[m.jnt_qposadr[jid]] if angles is None else angles[f][j - 1]
                m.eq_data[e, :5] = [q, 0.0, 0.0, 0.0, 0.0]
                self.d.eq_active[e] = 1
        self.mj.mj_forward(m, self.d)

    def _equality_torque(self) -> dict:
        """Torque of each active joint lock on its joint [N·m], positive flexing."""
        d, mj = self.d, self.mj
        out = {}
        for r in range(d.nefc):
            if d.efc_type[r] == mj.mjtConstraint.mjCNSTR_EQUALITY:
                out[int(d.efc_id[r])] = out.get(int(d.efc_id[r]), 0.0) + float(d.efc_force[r])
        return out

    def _release_brakes(self) -> None:
        """A lock whose torque exceeds its brake limit slips: free from here on (as finger-opt)."""
        if not (self.release_brakes and self.brake_limit):
            return
        for e, tau in self._equality_torque().items():
            lim = self.brake_limit.get(e)
            if lim is not None and self.d.eq_active[e] and abs(tau) > lim:
                self.d.eq_active[e] = 0
                self.releases.append(
                    {
                        "load_N": float(np.linalg.norm(self.load)),
                        "equality": self.mj.mj_id2name(self.m, self.mj.mjtObj.mjOBJ_EQUALITY, e),
                        "torque_Nm": abs(tau),
                        "limit_Nm": lim,
                    }
                )

    # -- friction ---------------------------------------------------------------------------------
    def frictionless(self):
        """Switch every contact's friction off; returns a function that restores it."""
        m = self.m
        saved = (m.pair_friction.copy(), m.pair_dim.copy())
        m.pair_friction[:] = 0.0
        m.pair_dim[:] = 1

        def restore():
            m.pair_friction[:] = saved[0]
            m.pair_dim[:] = saved[1]

        return restore

    # -- reading ----------------------------------------------------------------------------------
    def state(self, settled: bool = True) -> SimState:
        """The readings at the current instant."""
        mj, m, d = self.mj, self.m, self.d
        mj.mj_forward(m, d)
        F = self.n_fingers
        finger_force = np.zeros((F, 2))
        palm = np.zeros(2)
        contacts = np.zeros(F, int)
        touched = [set() for _ in range(F)]
        pen = 0.0
        f6 = np.zeros(6)
        for i in range(d.ncon):
            con = d.contact[i]
            if con.geom1 not in self.object_geoms and con.geom2 not in self.object_geoms:
                continue
            pen = max(pen, float(con.includemargin) - float(con.dist))  # the grown shapes' overlap
            mj.mj_contactForce(m, d, i, f6)
            frame = np.asarray(con.frame).reshape(3, 3)
            f_world = frame.T @ f6[:3]  # on geom2, from geom1
            on_obj = (f_world if con.geom2 in self.object_geoms else -f_world)[:2]
            other = con.geom2 if con.geom1 in self.object_geoms else con.geom1
            if other == self.palm_geom:
                palm += on_obj
            elif other in self.geom_finger:
                f, j = self.geom_finger[other]
                finger_force[f] += on_obj
                touched[f].add(j)
        for f in range(F):
            contacts[f] = len(touched[f])
        q, hold = [], []
        over = 0.0
        limit_tau = {}
        for r in range(d.nefc):
            if d.efc_type[r] == mj.mjtConstraint.mjCNSTR_LIMIT_JOINT:
                jid = int(d.efc_id[r])
                qa = d.qpos[m.jnt_qposadr[jid]]
                lo, hi = m.jnt_range[jid]
                sign = 1.0 if abs(qa - lo) < abs(qa - hi) else -1.0  # lower stop pushes +
                limit_tau[jid] = limit_tau.get(jid, 0.0) - sign * float(d.efc_force[r])
        eq_tau = self._equality_torque()
        lock_of = {
            int(m.eq_obj1id[e]): e for e in range(m.neq) if d.eq_active[e] and m.eq_type[e] == mj.mjtEq.mjEQ_JOINT
        }
        lock_err = 0.0
        for f in range(F):
            qf, hf = [], []
            for jid in self.joints[f]:
                qa = float(d.qpos[m.jnt_qposadr[jid]])
                lo, hi = m.jnt_range[jid]
                over = max(over, lo - qa, qa - hi)
                tau = limit_tau.get(jid, 0.0)
                if jid in lock_of:
                    e = lock_of[jid]
                    tau -= eq_tau.get(e, 0.0)
                    lock_err = max(lock_err, abs(qa - m.eq_data[e, 0]))
                qf.append(qa)
                hf.append(tau)
            q.append(np.array(qf))
            hold.append(np.array(hf))
        pose = np.zeros(3)
        body_pos = d.xpos[self.object_body]
        pose[:2] = body_pos[:2]
        if len(self.object_dofs) == 3:
            pose[2] = d.qpos[self.object_qpos[2]]
        return SimState(
            q, finger_force, palm, hold, pose, pen, max(over, 0.0), lock_err, contacts, settled, float(d.time)
        )

    def touching(self) -> bool:
        """Some finger touches the object now."""
        d = self.d
        for i in range(d.ncon):
            con = d.contact[i]
            if (con.geom1 in self.object_geoms or con.geom2 in self.object_geoms) and (
                con.geom1 in self.geom_finger or con.geom2 in self.geom_finger
            ):
                return True
        return False

    # -- saving -----------------------------------------------------------------------------------
    def snapshot(self):
        """A copy of the data (and the active locks), to go back to."""
        dd = self.mj.MjData(self.m)
        self.mj.mj_copyData(dd, self.m, self.d)
        return dd, self.load.copy(), list(self.releases), self.untouched

    def restore(self, snap) -> None:
        dd, load, releases, self.untouched = snap
        self.mj.mj_copyData(self.d, self.m, dd)
        self.load = load.copy()
        self.releases = list(releases)

    def escaped(self) -> bool:
        """No finger has touched the object for ``settings.escape_time``."""
        return self.untouched >= self.settings.escape_time - 1e-9
