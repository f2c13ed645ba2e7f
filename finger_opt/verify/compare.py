"""finger-opt against MuJoCo: the same problem solved by the analyses and settled in the exported model.

Three comparisons, one per kind of answer:

* :func:`verify_design` / :func:`verify_finger` — one finger against a fixed
  object: posture, force on the object and the torques stops and locks hold;
* :func:`verify_field` — a hand: a sample of force-field points, each finger's
  posture and force and the hand's resultant;
* :func:`verify_pullout` — a hand: the pullout force per direction, free and
  with joints locked, with the file's friction, the load ramped until the
  object escapes.

Each returns a :class:`Verification`: rows of the two answers side by side,
each with its difference and the tolerance it must meet, and the largest
effects of MuJoCo's soft constraints.  A disagreeing row carries a diagnosis
where one can be made: MuJoCo's settled finger being an equilibrium of
finger-opt's model too (:mod:`.branch`: the two took different branches), or
finger-opt's pull ending in a snap (whose end depends on how the jump
dissipates energy).
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from ..analyses.field import hand_forces
from ..analyses.friction import frictional_pullout_for_problem
from ..config.kinds import kind_named
from ..errors import NeedsCircle
from ..export.mjcf import hand_spec, load_mujoco, object_shape, problem_scene, quasi_static_damping
from ..model.friction import FrictionModel
from ..model.shape import Shape, circle
from ..statics.equilibrium import solve_equilibria
from ..units import M_TO_MM, RAD_TO_DEG
from .branch import check_posture
from .pull import pull
from .reference import shape_equilibrium
from .simulate import SettleSettings, Simulation
from .verification import BRANCH, SNAP, Row, Tolerances, Verification


def _vector_row(case, quantity, unit, a, b, tol, note="") -> Row:
    a, b = np.atleast_1d(np.asarray(a, float)), np.atleast_1d(np.asarray(b, float))
    err = float(np.max(np.abs(a - b))) if a.size and a.shape == b.shape else float("nan")
    return Row(case, quantity, unit, tuple(a.tolist()), tuple(b.tolist()), err, float(tol), note)


def _force_row(case, quantity, a, b, tol: Tolerances, note="") -> Row:
    a, b = np.asarray(a, float), np.asarray(b, float)
    return Row(
        case,
        quantity,
        "N",
        tuple(a.tolist()),
        tuple(b.tolist()),
        float(np.linalg.norm(a - b)),
        tol.force_rel * float(np.linalg.norm(a)) + tol.force_abs,
        note,
    )


def _soft(states) -> dict:
    states = list(states)
    return {
        "penetration_mm": max((s.penetration for s in states), default=0.0) * M_TO_MM,
        "stop_overshoot_deg": max((s.stop_overshoot for s in states), default=0.0) * RAD_TO_DEG,
        "lock_error_deg": max((s.lock_error for s in states), default=0.0) * RAD_TO_DEG,
    }


def _progress(total: int, desc: str, progress):
    from tqdm import tqdm

    return tqdm(total=total, desc=desc, leave=False, disable=None if progress is None else not progress)


@dataclass(frozen=True)
class _Finger:
    """One finger of a comparison: its design and the object it closes on (SI); ``shape`` on a shaped
    object or with profiles, where another branch is diagnosed by the IPOPT reference of
    :mod:`.reference` started at MuJoCo's posture."""

    design: object
    center: np.ndarray
    radius: float
    tendon: float
    locked: np.ndarray
    shape: Shape | None = None


def _another_branch(fg: _Finger, q, tol: Tolerances) -> str:
    """Why MuJoCo's settled posture ``q`` [rad] is an equilibrium of finger-opt's model too, or ''."""
    if fg.shape is not None:
        ref = shape_equilibrium(fg.design, fg.shape, fg.tendon, fg.locked, start=q)
        off = float(np.degrees(np.max(np.abs(ref.q[0] - q)))) if ref.converged[0] else np.inf
        if off > tol.posture_deg:
            return ""
        return (
            f"MuJoCo's posture is a minimum of finger-opt's model too (IPOPT started there stays within "
            f"{off:.1g}°, eq. 25 residual {ref.residual[0]:.0e} N·m): another branch"
        )
    chk = check_posture(fg.design, fg.center, fg.radius, fg.tendon, q, fg.locked)
    if not chk.is_equilibrium:
        return ""
    return (
        f"MuJoCo's posture is an equilibrium of finger-opt's model too (eq. 25 residual "
        f"{chk.residual:.0e} N·m, contact forces ≥ 0, stops pushing outwards): another branch"
    )


def _finger_rows(case, fg: _Finger, batch, k, st, finger, tol: Tolerances, label="") -> list:
    """Posture, force and stop/lock torques of finger ``finger``: finger-opt's solve ``k`` of
    ``batch`` against MuJoCo's state ``st``."""
    if not batch.converged[k]:
        return [
            Row(
                case,
                f"{label}posture",
                "deg",
                (),
                tuple(np.degrees(st.q[finger]).tolist()),
                np.nan,
                tol.posture_deg,
                f"finger-opt: {batch.reason[k]}",
            )
        ]
    note = "" if st.settled else "MuJoCo did not come to rest"
    rows = [
        _vector_row(
            case, f"{label}posture", "deg", np.degrees(batch.q[k]), np.degrees(st.q[finger]), tol.posture_deg, note
        ),
        _force_row(case, f"{label}force on the object", batch.force_on_object[k], st.finger_force[finger], tol, note),
    ]
    for j in np.flatnonzero(batch.bound[k] != 0):
        a, b = float(batch.hold[k, j]), float(st.hold[finger][j])
        what = "locked" if batch.bound[k, j] == 2 else ("upper stop" if batch.bound[k, j] > 0 else "lower stop")
        rows.append(
            Row(
                case,
                f"{label}joint {j + 1} torque ({what})",
                "N·m",
                (a,),
                (b,),
                abs(a - b),
                tol.torque_rel * abs(a) + tol.torque_abs,
                note,
            )
        )
    if st.settled and not all(r.agrees for r in rows):
        why = _another_branch(fg, st.q[finger], tol)
        if why:
            rows = [r if r.agrees else replace(r, diagnosis=why, cause=BRANCH) for r in rows]
    return rows


# ---- one finger ----------------------------------------------------------------------------------
def verify_design(
    design,
    object_center,
    object_radius: float,
    tendon: float,
    locked=None,
    name: str = "",
    settings: SettleSettings | None = None,
    tolerances: Tolerances | None = None,
) -> Verification:
    """One finger against a fixed object: finger-opt's equilibrium against the settled export.

    On a shaped object (not a circle) or with profiled phalanges finger-opt's answer is the
    equilibrium solver's on the vertex–edge pairs (:mod:`finger_opt.model.finger_object`); the
    IPOPT reference of :mod:`.reference` diagnoses another branch where they disagree.

    Parameters
    ----------
    design : FingerDesign
    object_center : array_like, shape (2,), or Shape
        The circle's centre [m], or the placed object (then ``object_radius`` is None).
    object_radius : float or None
        [m]
    tendon : float
        [N]
    locked : array_like, shape (n,), optional
        Locked angles [rad], NaN free.
    name : str
        The case's label.
    """
    mj = load_mujoco()
    settings, tol = settings or SettleSettings(), tolerances or Tolerances()
    lk = np.full(design.n, np.nan) if locked is None else np.asarray(locked, float)
    obj = object_shape(object_center, object_radius)
    c, notes = obj.world_vertices()[0], []
    if not obj.is_circle or design.profiled:
        batch = solve_equilibria(design, obj, tendon, locked=lk)
        fg = _Finger(design, obj.center, obj.radius, tendon, lk, shape=obj)
        notes.append(
            "finger-opt's answer: the equilibrium solver on the shape's vertex–edge pairs "
            f"({int(batch.iterations[0])} iterations)"
        )
    else:
        batch = solve_equilibria(design, np.r_[c, obj.radius][None], tendon, locked=lk)
        fg = _Finger(design, c, obj.radius, tendon, lk)
    spec = hand_spec(
        [design], obj, None, tendon, locked=[lk], damping=quasi_static_damping([design], settings.damping_ratio)
    )
    sim = Simulation(spec, settings)
    st = sim.state(sim.close())
    rows = _finger_rows(name or "finger", fg, batch, 0, st, 0, tol)
    return Verification(name, "finger", rows, _soft([st]), settings, tol, mj.__version__, notes)


def verify_finger(
    problem, settings: SettleSettings | None = None, tolerances: Tolerances | None = None
) -> Verification:
    """:func:`verify_design` of a finger problem file (its design, object, tension, ``locked_deg``)."""
    return verify_design(
        problem.design,
        problem.object,
        None,
        problem.tendon,
        problem.locked,
        problem.name,
        settings,
        tolerances,
    )


# ---- hand field ----------------------------------------------------------------------------------
def _field_object(obj: Shape):
    """What :func:`hand_forces` takes: a circle's radius (today's kernels), or the shape itself."""
    return obj.radius if obj.is_circle else obj


def field_sample(problem, points: int, seed: int = 0) -> np.ndarray:
    """``points`` object positions of the file's field grid where every finger's solve is valid
    and the hand touches the object (fewer if the grid has fewer), drawn with ``seed`` [m], (P, 2)."""
    X, Y = np.meshgrid(problem.xs, problem.ys, indexing="xy")
    grid = np.c_[X.ravel(), Y.ravel()]
    hf = hand_forces(problem.hand, grid, _field_object(problem.object), problem.tendon)
    pool = np.flatnonzero(hf.ok & (hf.contacts.sum(axis=0) > 0))
    rng = np.random.default_rng(seed)
    pick = np.sort(rng.choice(pool, size=min(points, pool.size), replace=False)) if pool.size else pool
    return grid[pick]


def verify_field(
    problem,
    points: int = 12,
    seed: int = 0,
    settings: SettleSettings | None = None,
    tolerances: Tolerances | None = None,
    progress: bool | None = None,
) -> Verification:
    """A hand problem: its force field at a sample of points against the settled exported hand.

    A shaped object is held at its angle at every point (the field's rule), in MuJoCo as in finger-opt.

    Parameters
    ----------
    problem : HandProblem
    points : int
        How many field points (see :func:`field_sample`).
    seed : int
    progress : bool, optional
        A progress bar (default: only on a terminal).
    """
    mj = load_mujoco()
    settings, tol = settings or SettleSettings(), tolerances or Tolerances()
    sc = problem_scene(problem)
    pts = field_sample(problem, points, seed)
    hf = hand_forces(problem.hand, pts, _field_object(problem.object), problem.tendon)
    damping = quasi_static_damping(sc.fingers, settings.damping_ratio)
    rows, states = [], []
    bar = _progress(len(pts), "verify field", progress)
    shaped = not sc.object.is_circle
    for k, x in enumerate(pts):
        placed = sc.object.placed(x, sc.object.angle) if shaped else None
        where = (placed, None) if shaped else (x, sc.object_radius)
        spec = hand_spec(sc.fingers, *where, sc.tendon, locked=sc.locked, damping=damping)
        sim = Simulation(spec, settings)
        st = sim.state(sim.close())
        states.append(st)
        case = f"({x[0] * M_TO_MM + 0.0:.1f}, {x[1] * M_TO_MM + 0.0:.1f}) mm".replace("-", "−")
        for f, batch in enumerate(hf.batches):
            radius = sc.object.radius if shaped else sc.object_radius
            # a profiled finger's other branch is diagnosed on its profile, also against a circle
            on = placed if shaped or not sc.fingers[f].profiled else circle(radius, x)
            fg = _Finger(sc.fingers[f], x, radius, sc.tendon, sc.locked[f], shape=on)
            rows += _finger_rows(case, fg, batch, k, st, f, tol, label=f"finger {f + 1} ")
        rows.append(
            _force_row(
                case,
                "hand force on the object",
                hf.force[k],
                st.force,
                tol,
                "" if st.settled else "MuJoCo did not come to rest",
            )
        )
        bar.update(1)
    bar.close()
    notes = [] if len(pts) >= points else [f"only {len(pts)} points of the field grid touch the object"]
    return Verification(problem.name, "field", rows, _soft(states), settings, tol, mj.__version__, notes)


# ---- pullout -------------------------------------------------------------------------------------
def pullout_simulation(problem, friction: FrictionModel, lock_joints=(), settings: SettleSettings | None = None):
    """The exported hand ready for a pull, started as finger-opt starts one.

    The fingers close on the object held at ``object.center_mm``; released, it settles
    without friction (finger-opt's start: the frictionless settled grasp); then friction
    is switched on and ``lock_joints`` are locked at their settled angles.  The object
    turns too unless ``friction.rotation`` is ``fixed``.

    Returns
    -------
    Simulation
        At rest, brakes that exceed ``brake_limit_Nm`` releasing (as finger-opt's do).
    """
    mj = load_mujoco()
    settings = settings or SettleSettings()
    sc = problem_scene(problem)
    motion = "free" if friction.rotation == "free" else "translate"
    spec = hand_spec(
        sc.fingers,
        sc.object_center,
        sc.object_radius,
        sc.tendon,
        locked=sc.locked,
        friction=friction,
        object_motion=motion,
        damping=quasi_static_damping(sc.fingers, settings.damping_ratio),
        lockable=tuple(lock_joints),
        name="verify_pullout",
    )
    R = sc.object_radius
    for jn, c in (
        ("object_x", settings.object_damping),
        ("object_y", settings.object_damping),
        ("object_rotation", settings.object_damping * R * R),
    ):
        j = spec.joint(jn)
        if j is not None:
            j.damping = [c, 0.0, 0.0]
    spec.add_equality(
        name="object_hold", type=mj.mjtEq.mjEQ_WELD, name1="object", objtype=mj.mjtObj.mjOBJ_BODY, active=True
    )
    sim = Simulation(spec, settings, release_brakes=True)
    sim.close()
    restore = sim.frictionless()
    sim.d.eq_active[mj.mj_name2id(sim.m, mj.mjtObj.mjOBJ_EQUALITY, "object_hold")] = 0
    sim.hold()
    restore()
    if lock_joints:
        sim.lock(lock_joints)
    sim.hold(min_time=0.0)
    return sim


def verify_pullout(
    problem,
    angles=None,
    lock_joints=None,
    friction: FrictionModel | None = None,
    settings: SettleSettings | None = None,
    tolerances: Tolerances | None = None,
    progress: bool | None = None,
) -> Verification:
    """A hand problem: the pullout force per direction, finger-opt's incremental analysis against
    the exported hand pulled in MuJoCo, free and with ``lock_joints`` locked.

    Parameters
    ----------
    problem : HandProblem
    angles : array_like, optional
        Pull directions [rad] (default: ``pullout.angles_deg``).
    lock_joints : sequence of int, optional
        Default: ``pullout.lock_joints``; empty: the free hand only.
    friction : FrictionModel, optional
        Default: the file's ``friction:`` block, else frictionless (the object free to turn).
    progress : bool, optional
        A progress bar (default: only on a terminal).
    """
    mj = load_mujoco()
    settings, tol = settings or SettleSettings(), tolerances or Tolerances()
    hand = problem.hand
    angles = problem.angles if angles is None else np.atleast_1d(np.asarray(angles, float))
    lock_joints = problem.lock_joints if lock_joints is None else list(lock_joints)
    fm = friction or problem.friction or FrictionModel.none(hand)
    runs = [()] + ([tuple(lock_joints)] if lock_joints else [])
    mu = ", ".join(f"{v:g}" for v in np.unique(fm.contact_mu()))
    rows, states = [], []
    bar = _progress(len(runs) * (len(angles) + 1), "verify pullout", progress)
    for lj in runs:
        label = ("free" if not lj else "locked " + ",".join(map(str, lj))) + f", μ = {mu}"
        ref = frictional_pullout_for_problem(problem, angles, fm, lj)
        bar.update(1)
        sim = pullout_simulation(problem, fm, lj, settings)
        start = sim.state(sim.moving() < settings.velocity_tol)
        states.append(start)
        rows.append(
            _vector_row(
                label,
                "settled object centre",
                "mm",
                ref.start * M_TO_MM,
                start.object_pose[:2] * M_TO_MM,
                tol.position_mm,
                "" if start.settled else "MuJoCo did not come to rest",
            )
        )
        for a, ang in enumerate(angles):
            res = pull(sim, float(ang), problem.force_tol, problem.max_force)
            f0 = float(ref.force[a])
            note = "" if ref.paths else f"finger-opt: {ref.reason[a]}"
            row = Row(
                f"{label}, {np.degrees(ang):g}°",
                "pullout force",
                "N",
                (f0,),
                (res.pullout,),
                abs(f0 - res.pullout),
                max(tol.pullout_rel * abs(f0), 2 * problem.force_tol),
                note,
            )
            if (
                not row.agrees
                and ref.paths
                and ref.paths[a].snaps
                and abs(ref.paths[a].snaps[-1] - f0) <= problem.force_tol
            ):
                row = replace(
                    row,
                    cause=SNAP,
                    diagnosis="finger-opt's pull ends in a snap: where a jump ends depends on how it dissipates energy",
                )
            rows.append(row)
            bar.update(1)
    bar.close()
    notes = [
        (
            f"friction: μ = {mu}, object rotation {fm.rotation}; finger-opt loads in increments of "
            f"{problem.increment:g} N halved to {problem.force_tol:g} N, MuJoCo ramps the load at "
            f"{settings.load_rate:g} N/s and brackets the escape to {problem.force_tol:g} N"
        )
    ]
    return Verification(problem.name, "pullout", rows, _soft(states), settings, tol, mj.__version__, notes)


def verify_problem(
    problem,
    *,
    points: int = 12,
    seed: int = 0,
    pullout: bool = False,
    angles=None,
    lock_joints=None,
    settings: SettleSettings | None = None,
    tolerances: Tolerances | None = None,
    progress: bool | None = None,
) -> Verification:
    """The comparison a problem file calls for: a finger file its equilibrium; a hand file a
    sample of its force field, or with ``pullout`` its pullout forces."""
    sc = problem_scene(problem)  # a kind MuJoCo cannot simulate fails here, with its name
    if pullout and not sc.object.is_circle:
        raise NeedsCircle("verify --pullout of a hand file (MuJoCo's pull of a free object)", sc.object.count)
    if pullout and "pullout" not in kind_named(problem.kind).analyses:
        raise ValueError("a pullout needs a hand problem (hand: block)")
    if pullout:
        return verify_pullout(problem, angles, lock_joints, settings=settings, tolerances=tolerances, progress=progress)
    compare = {
        "finger": lambda: verify_finger(problem, settings, tolerances),
        "hand": lambda: verify_field(problem, points, seed, settings, tolerances, progress),
    }
    return compare[problem.kind]()
