"""Export a finger or hand problem and its object to a MuJoCo model (built with ``mujoco.MjSpec``).

The model is the problem file, set up so that a damped simulation settles
where the quasi-static analyses say:

* the palm plane is x–y with y up (the palm is the half-space y ≤ 0, a plane
  geom with normal +y); gravity is off (the quasi-static analyses have none);
* each phalanx is a body with a hinge about z (about −z for a ``cw`` finger,
  whose chain is turned 180° about z so that its links point along −x at
  q = 0), a capsule of the pad radius along the link, and the joint's limits,
  ``stiffness``, ``springref`` (the spring preload) and damping (the file's,
  or the quasi-static set of :func:`quasi_static_damping`);
* joint limits are stiff (:data:`LIMIT_SOLREF`, :data:`LIMIT_SOLIMP`): MuJoCo's
  default soft limits let a loaded joint sink degrees past its stop;
* the tendon is a ``fixed`` tendon whose coefficients are the pulley radii,
  driven by a ``general`` actuator whose control is the tendon tension [N]
  (``gainprm`` 1): its generalised force is ``r_i · f_t``, eq. 17;
* locked joints (brakes engaged) are stiff ``equality/joint`` constraints
  holding the locked angle, with the brake's limit ``brake_limit_Nm`` kept in
  the model as the numeric ``f{i}_brake_limit_Nm``; with
  ``brakes="frictionloss"`` a braked joint instead gets
  ``frictionloss = brake_limit_Nm`` (a brake that slips above its limit);
* the object is a prism along z whose section is the planar model's shape
  (a circle a cylinder, a box a ``box``, another polygon a ``mesh``; a
  profiled phalanx likewise, see :mod:`.geoms`): welded in place (``fixed``),
  or free to slide in x and y (``translate``), or to slide and turn about z
  (``free``, no rolling resistance);
* contacts are explicit ``pair`` elements, object–phalanx and object–palm, each
  with its own Coulomb coefficient from the ``friction:`` block (frictionless
  without one), stiff (:data:`CONTACT_SOLREF`, :data:`CONTACT_SOLIMP`), and
  with the ``margin`` that grows the geoms' cores by the radii they do not
  carry (:mod:`.geoms`; 0 for circles and capsules);
  phalanges do not collide with the palm, nor with each other (as superposition
  has them) unless the hand is coupled: then every two phalanges of different
  fingers get a frictionless (or the ``friction:`` block's) pair, as
  :mod:`finger_opt.statics.coupled` has them.

What MuJoCo cannot represent exactly — soft contacts, limits and locks, and
regularised friction — is measured by :mod:`finger_opt.verify` and stated in
the README.  ``mujoco`` is imported only when a model is built.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING

import numpy as np

from ..config.kinds import KINDS, exporting_kinds
from ..errors import ConfigError
from ..model.design import FingerDesign
from ..model.scene import Scene
from ..model.shape import Shape, circle
from .geoms import MESH_SKIN, add_object_geoms, add_phalanx_geoms, is_mesh

if TYPE_CHECKING:  # pragma: no cover
    import mujoco

    from ..model.friction import FrictionModel

TIMESTEP = 2e-4  # s; the constraints below are stiff at this step
# Constraint impedance (MuJoCo's soft-constraint model): with an impedance this close
# to 1 the settled overshoot of a loaded stop or lock is below 1e-3 degrees.  The time
# constant is ten steps (2 ms): at two to five steps (MuJoCo accepts two) a stop and a
# light contact on the same chain can chatter without coming to rest.
LIMIT_SOLREF = (10 * TIMESTEP, 1.0)
LIMIT_SOLIMP = (0.9999, 0.9999, 0.001, 0.5, 2.0)
LOCK_SOLREF = LIMIT_SOLREF
LOCK_SOLIMP = LIMIT_SOLIMP
CONTACT_SOLREF = (0.001, 1.0)  # contacts: 1 ms, critically damped
CONTACT_SOLIMP = (0.99, 0.999, 1e-4, 0.5, 2.0)
# Friction: MuJoCo's Coulomb friction is a soft constraint too, and a stuck contact
# under a steady tangential force creeps (about 0.1 mm/s at 1 N here).  The no-slip
# post-solver and a friction impedance ten times the normal one remove the creep.
NOSLIP_ITERATIONS = 20
IMPRATIO = 10.0
PHALANX_MASS = 0.01  # kg; the quasi-static model has no inertia: small, arbitrary
OBJECT_MASS = 0.01  # kg
ARMATURE = 1e-5  # kg·m² per joint (rotor-like inertia, keeps the chain well conditioned)
QUASI_STATIC_DAMPING_RATIO = 2.0  # each joint's damping ≥ 2 × critical for its spring and inertia
OBJECT_MOTIONS = ("fixed", "translate", "free")


class SimulatorNotInstalled(ConfigError):
    """MuJoCo is missing (the ``sim`` extra)."""

    def __init__(self):
        super().__init__("", "MuJoCo is not installed: pip install 'finger-opt[sim]'")


def load_mujoco():
    """The ``mujoco`` module, or :class:`SimulatorNotInstalled` (a one-line user error)."""
    try:
        import mujoco
    except ImportError:
        raise SimulatorNotInstalled() from None
    return mujoco


def _friction_row(mu: float) -> tuple[int, list[float]]:
    """(condim, friction) of a contact pair: frictionless pairs are normal-only (condim 1)."""
    return (1, [0.0, 0.0, 0.0, 0.0, 0.0]) if mu <= 0 else (3, [mu, mu, 0.0, 0.0, 0.0])


def hand_spec(
    fingers: Sequence[FingerDesign],
    object_center,
    object_radius: float,
    tendon: float,
    *,
    locked=None,
    friction: FrictionModel | None = None,
    object_motion: str = "fixed",
    brakes: str = "locked",
    damping=None,
    lockable: Sequence[int] = (),
    name: str = "finger_opt",
    coupled: bool = False,
) -> mujoco.MjSpec:
    """The MuJoCo model of a hand (one or more fingers) and the object, as an ``MjSpec``.

    Parameters
    ----------
    fingers : sequence of FingerDesign
        A design's ``profiles`` (where it has them) become its phalanges' geoms.
    object_center : array_like, shape (2,), or Shape
        The circle's centre [m], or the placed object itself (then
        ``object_radius`` is None).
    object_radius : float or None
        [m]
    tendon : float
        Tendon tension of every finger, the keyframe's control [N].
    locked : sequence of ndarray, shape (n_i,), optional
        Per finger, locked angles [rad] (NaN free).
    friction : FrictionModel, optional
        Coulomb coefficients per finger and phalanx and at the palm (``mu``,
        ``palm_mu``); None = frictionless.
    object_motion : {'fixed', 'translate', 'free'}
        Object welded; sliding in x and y; sliding and turning about z.
    brakes : {'locked', 'frictionloss'}
        Locked joints as equality constraints, or as ``frictionloss = brake_limit``.
    damping : sequence of ndarray, shape (n_i,), optional
        Joint damping per finger [N·m·s/rad]; default: each design's own (the file's).
    lockable : sequence of int
        Joints (1-based) of every finger that get an *inactive* lock
        (``f{i}_lock{j}``), for a simulation that engages brakes later.
    name : str
    coupled : bool
        Phalanges of different fingers collide (:func:`_finger_finger_pairs`), as in the coupled
        hand of :mod:`finger_opt.statics.coupled`; False (default): fingers pass through each
        other, as superposition has them.

    Returns
    -------
    mujoco.MjSpec
        Compile with ``spec.compile()``; ``spec.to_xml()`` gives the MJCF text.
    """
    mj = load_mujoco()
    fingers = list(fingers)
    locked = [np.full(d.n, np.nan) for d in fingers] if locked is None else [np.asarray(v, float) for v in locked]
    damping = [d.damping for d in fingers] if damping is None else [np.asarray(v, float) for v in damping]
    if object_motion not in OBJECT_MOTIONS:
        raise ValueError(f"object_motion must be one of {OBJECT_MOTIONS}, not {object_motion!r}")
    if brakes not in ("locked", "frictionloss"):
        raise ValueError(f"brakes must be 'locked' or 'frictionloss', not {brakes!r}")
    if friction is not None and len(friction.mu) != len(fingers):
        raise ValueError("friction.mu needs one coefficient vector per finger")

    s = mj.MjSpec()
    s.modelname = name
    s.compiler.degree = False
    s.compiler.autolimits = True
    s.option.timestep = TIMESTEP
    s.option.gravity = [0.0, 0.0, 0.0]
    s.option.integrator = mj.mjtIntegrator.mjINT_IMPLICITFAST
    s.option.cone = mj.mjtCone.mjCONE_ELLIPTIC  # exact Coulomb cone (pyramids approximate it)
    s.option.impratio = IMPRATIO
    s.option.noslip_iterations = NOSLIP_ITERATIONS
    world = s.worldbody
    world.add_geom(
        name="palm",
        type=mj.mjtGeom.mjGEOM_PLANE,
        size=[0.3, 0.3, 0.01],
        zaxis=[0.0, 1.0, 0.0],
        contype=0,
        conaffinity=0,
    )

    shape = object_shape(object_center, object_radius)
    c = shape.center
    obj = world.add_body(name="object", pos=[c[0], c[1], 0.0])
    if object_motion != "fixed":
        obj.add_joint(name="object_x", type=mj.mjtJoint.mjJNT_SLIDE, axis=[1.0, 0.0, 0.0])
        obj.add_joint(name="object_y", type=mj.mjtJoint.mjJNT_SLIDE, axis=[0.0, 1.0, 0.0])
    if object_motion == "free":
        obj.add_joint(name="object_rotation", type=mj.mjtJoint.mjJNT_HINGE, axis=[0.0, 0.0, 1.0])
    object_geoms = add_object_geoms(s, obj, shape, OBJECT_MASS)
    skin = MESH_SKIN if is_mesh(shape) else 0.0
    palm_mu = 0.0 if friction is None else float(friction.palm_mu)
    for og in object_geoms:
        _pair(s, "palm", palm_mu, og.name, og.margin)

    phalanx_geoms = [[] for _ in fingers]  # per finger and phalanx: its geoms (export.geoms.Geom)
    for fi, (d, lk, damp) in enumerate(zip(fingers, locked, damping)):
        if lk.shape != (d.n,) or damp.shape != (d.n,):
            raise ValueError(f"finger {fi + 1}: locked and damping need {d.n} values")
        mus = np.zeros(d.n) if friction is None else np.asarray(friction.mu[fi], float)
        cw = d.flexion == "cw"
        axis = [0.0, 0.0, -1.0] if cw else [0.0, 0.0, 1.0]
        tendon_el = s.add_tendon(name=f"f{fi}_tendon")
        parent = world
        for j in range(d.n):
            if j == 0:
                body = parent.add_body(name=f"f{fi}_phalanx{j + 1}", pos=[d.base[0], d.base[1], 0.0])
                if cw:
                    body.quat = [0.0, 0.0, 0.0, 1.0]  # 180° about z
            else:
                body = parent.add_body(name=f"f{fi}_phalanx{j + 1}", pos=[d.links[j - 1], 0.0, 0.0])
            jn = body.add_joint(
                name=f"f{fi}_q{j + 1}",
                type=mj.mjtJoint.mjJNT_HINGE,
                axis=axis,
                range=list(d.joint_limits[j]),
                springref=float(d.preload[j]),
                armature=ARMATURE,
            )
            jn.stiffness = [float(d.stiffness[j]), 0.0, 0.0]
            jn.damping = [float(damp[j]), 0.0, 0.0]
            jn.solref_limit = list(LIMIT_SOLREF)
            jn.solimp_limit = list(LIMIT_SOLIMP)
            if brakes == "frictionloss" and d.brake_limit is not None and np.isfinite(lk[j]):
                jn.frictionloss = float(d.brake_limit[j])
            phalanx_geoms[fi].append(add_phalanx_geoms(s, body, fi, j, d, PHALANX_MASS, skin))
            for pg in phalanx_geoms[fi][j]:
                for og in object_geoms:
                    _pair(s, pg.name, float(mus[j]), og.name, og.margin + pg.margin)
            tendon_el.wrap_joint(f"f{fi}_q{j + 1}", float(d.pulley_radii[j]))
            if brakes == "locked" and np.isfinite(lk[j]):
                _lock(s, mj, f"f{fi}_brake{j + 1}", f"f{fi}_q{j + 1}", float(lk[j]), True)
            elif j + 1 in lockable:
                _lock(s, mj, f"f{fi}_lock{j + 1}", f"f{fi}_q{j + 1}", 0.0, False)
            parent = body
        act = s.add_actuator(name=f"f{fi}_tendon_force", trntype=mj.mjtTrn.mjTRN_TENDON, target=f"f{fi}_tendon")
        act.gainprm[0] = 1.0
        act.ctrlrange = [0.0, max(1000.0, 2 * tendon)]
        if d.brake_limit is not None:
            s.add_numeric(name=f"f{fi}_brake_limit_Nm", data=[float(v) for v in d.brake_limit])
    if coupled:
        _finger_finger_pairs(s, fingers, friction, phalanx_geoms)
    qpos = [] if object_motion == "fixed" else [0.0] * (3 if object_motion == "free" else 2)
    for d, lk in zip(fingers, locked):
        qpos += list(np.where(np.isfinite(lk), lk, d.open_posture))
    s.add_key(name="open", qpos=qpos, ctrl=[float(tendon)] * len(fingers))
    return s


def object_shape(object_center, object_radius) -> Shape:
    """The placed object: ``object_center`` itself where it is a :class:`Shape` (``object_radius``
    None), else the circle of ``object_radius`` about ``object_center`` [m]."""
    if isinstance(object_center, Shape):
        if object_radius is not None:
            raise ValueError("give the object as a Shape or as a centre and a radius, not both")
        return object_center
    return circle(float(object_radius), np.asarray(object_center, float))


def _pair(s, geom: str, mu: float, obj: str = "object", margin: float = 0.0) -> None:
    """The contact pair of ``geom`` with the object's geom ``obj``; ``margin`` [m] grows their cores."""
    condim, fr = _friction_row(mu)
    pair = s.add_pair(
        name=f"object_{geom}" if obj == "object" else f"{obj}_{geom}",
        geomname1=geom,
        geomname2=obj,
        condim=condim,
        friction=fr,
        solref=list(CONTACT_SOLREF),
        solimp=list(CONTACT_SOLIMP),
    )
    if margin > 0:
        pair.margin = float(margin)


def _finger_finger_pairs(s, fingers: Sequence[FingerDesign], friction: FrictionModel | None, geoms) -> None:
    """A contact ``pair`` between every phalanx of finger i and every phalanx of a later finger k:
    ``f{i}_f{k}_capsule{j}_{l}``, as stiff as the object's, with the smaller of the two phalanges'
    Coulomb coefficients (frictionless without a ``friction:`` block), between their geoms
    (``geoms[i][j]``, :class:`~.geoms.Geom`) with the margin of the radii the geoms do not carry."""
    for i, di in enumerate(fingers):
        for k in range(i + 1, len(fingers)):
            for j in range(di.n):
                for l in range(fingers[k].n):  # noqa: E741
                    mu = 0.0 if friction is None else min(float(friction.mu[i][j]), float(friction.mu[k][l]))
                    condim, fr = _friction_row(mu)
                    for ga in geoms[i][j]:
                        for gb in geoms[k][l]:
                            pair = s.add_pair(
                                name=f"f{i}_f{k}_capsule{j + 1}_{l + 1}",
                                geomname1=ga.name,
                                geomname2=gb.name,
                                condim=condim,
                                friction=fr,
                                solref=list(CONTACT_SOLREF),
                                solimp=list(CONTACT_SOLIMP),
                            )
                            if ga.margin + gb.margin > 0:
                                pair.margin = float(ga.margin + gb.margin)


def _lock(s, mj, name: str, joint: str, angle: float, active: bool) -> None:
    eq = s.add_equality(name=name, type=mj.mjtEq.mjEQ_JOINT, name1=joint, active=active)
    eq.objtype = mj.mjtObj.mjOBJ_JOINT
    eq.data[:5] = [angle, 0.0, 0.0, 0.0, 0.0]
    eq.solref = list(LOCK_SOLREF)
    eq.solimp = list(LOCK_SOLIMP)


def quasi_static_damping(fingers: Sequence[FingerDesign], ratio: float = QUASI_STATIC_DAMPING_RATIO) -> list:
    """Joint damping that makes the exported fingers settle without ringing [N·m·s/rad].

    Each joint gets the larger of its design's damping and ``ratio`` times the
    critical damping ``2 √(k_j I_j)`` of its spring with the inertia ``I_j`` the
    exported model gives it (the joint's diagonal of the mass matrix at the open
    posture, the joints outboard of it moving with it).  The answer of a
    quasi-static analysis does not depend on the damping; the path to it does,
    and an overdamped chain follows the quasi-static closing path when the
    tension is ramped slowly.

    Returns
    -------
    list of ndarray, shape (n_i,)
    """
    mj = load_mujoco()
    m = hand_spec(fingers, [0.0, 10.0], 1e-3, 0.0).compile()
    d = mj.MjData(m)
    mj.mj_resetDataKeyframe(m, d, 0)
    mj.mj_forward(m, d)
    M = np.zeros((m.nv, m.nv))
    mj.mj_fullM(m, d, M)
    out, off = [], 0
    for f in fingers:
        inertia = np.diag(M)[off : off + f.n]
        out.append(np.maximum(f.damping, ratio * 2.0 * np.sqrt(f.stiffness * inertia)))
        off += f.n
    return out


def problem_scene(problem) -> Scene:
    """The hand, object, tension and friction of a finger or hand problem (SI).

    Raises
    ------
    ConfigError
        For a problem kind MuJoCo cannot simulate (a grasp-focus file).
    """
    kind = KINDS[problem.kind]
    if not kind.exports:
        takes = " or ".join(KINDS[k].describe() for k in exporting_kinds())
        raise ConfigError("problem", f"{kind.describe()} has no MuJoCo model; export and verify take {takes}")
    return problem.scene()


def problem_spec(
    problem,
    *,
    free_object: bool = False,
    friction: FrictionModel | None = None,
    brakes: str = "locked",
    quasi_static: bool = False,
) -> mujoco.MjSpec:
    """:func:`hand_spec` of a problem file, as the file says.

    Parameters
    ----------
    problem : FingerProblem or HandProblem
    free_object : bool
        Let the object move: it translates, and turns too unless the file's
        ``friction.object_rotation`` is ``fixed``.  Default: welded in place.
    friction : FrictionModel, optional
        Instead of the file's ``friction:`` block.
    brakes : {'locked', 'frictionloss'}
    quasi_static : bool
        Write :func:`quasi_static_damping` instead of the file's damping.
    """
    sc = problem_scene(problem)
    fr = sc.friction if friction is None else friction
    rotation = "free" if fr is None else fr.rotation
    motion = "fixed" if not free_object else ("free" if rotation == "free" else "translate")
    damping = quasi_static_damping(sc.fingers) if quasi_static else None
    return hand_spec(
        sc.fingers,
        sc.object,
        None,
        sc.tendon,
        locked=sc.locked,
        friction=fr,
        object_motion=motion,
        brakes=brakes,
        damping=damping,
        name=_model_name(sc.name),
        coupled=getattr(problem, "coupled", None) is True,
    )


def _model_name(name: str) -> str:
    return "".join(ch if ch.isalnum() or ch in "_-" else "_" for ch in name) or "finger_opt"


def hand_mjcf(*args, **kwargs) -> str:
    """The MJCF XML text of :func:`hand_spec` (same arguments)."""
    return hand_spec(*args, **kwargs).to_xml()


__all__ = [
    "ARMATURE",
    "CONTACT_SOLIMP",
    "CONTACT_SOLREF",
    "LIMIT_SOLIMP",
    "LIMIT_SOLREF",
    "OBJECT_MOTIONS",
    "QUASI_STATIC_DAMPING_RATIO",
    "TIMESTEP",
    "SimulatorNotInstalled",
    "hand_mjcf",
    "hand_spec",
    "load_mujoco",
    "object_shape",
    "problem_scene",
    "problem_spec",
    "quasi_static_damping",
]
