"""Export a finger (or hand) and its object to a MuJoCo MJCF model.

The model is the planar quasi-static model of finger-opt set up so that a
damped simulation settles where the equilibrium solver says:

* the palm plane is x–y with y up (the palm is the half-space y ≤ 0, a plane
  geom with normal +y); gravity is off (the quasi-static analyses have none);
* each phalanx is a body with a hinge about z (about −z for a ``cw`` finger,
  whose chain is turned 180° about z so that its links point along −x at
  q = 0), a capsule geom of the pad radius along the link, joint limits,
  ``stiffness`` and ``springref`` (the spring preload), and the joint damping
  (at least ``settle_damping`` so that settling is quick);
* the tendon is a ``fixed`` tendon whose coefficients are the pulley radii,
  driven by a ``general`` actuator whose control is the tendon tension [N]
  (``gainprm`` 1): its generalised force is ``r_i · f_t``, eq. 17;
* locked joints (brakes engaged) are ``equality/joint`` constraints holding the
  locked angle; a finger's ``brake_limit_Nm`` is written as the joint's
  ``frictionloss`` when ``brakes="frictionloss"`` (a brake that slips above its
  limit), otherwise only recorded in a comment;
* the object is a cylinder along z (the section is the circle of the planar
  model), fixed in space, or free to slide in x and y with ``free_object``;
* contacts are frictionless by default (``friction`` sets μ) and stiff
  (``solref`` time constant 1 ms, ``solimp`` 0.99), so the penetration at the
  settled state is well under a millimetre; phalanges do not collide with each
  other or with the palm (as in the quasi-static model).
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET

import numpy as np

from ..model.design import FingerDesign


def _f(x) -> str:
    return " ".join(f"{float(v):.9g}" for v in np.atleast_1d(x))


def hand_mjcf(fingers, object_center, object_radius: float, tendon: float, locked=None,
              friction: float = 0.0, free_object: bool = False, brakes: str = "locked",
              settle_damping: float = 0.002, timestep: float = 2e-4, name: str = "finger_opt") -> str:
    """The MJCF XML text of a hand (one or more fingers) and the object.

    Parameters
    ----------
    fingers : sequence of FingerDesign
    object_center : array_like, shape (2,)
        [m]
    object_radius : float
        [m]
    tendon : float
        Tendon tension written as each actuator's initial control [N].
    locked : sequence of ndarray, optional
        Per finger, locked angles [rad] (NaN free).
    friction : float
        Contact friction coefficient (0 = frictionless).
    free_object : bool
        Give the object slide joints in x and y.
    brakes : {'locked', 'frictionloss'}
    settle_damping : float
        Lower bound of every joint's damping [N·m·s/rad].
    timestep : float
        [s]
    """
    fingers = list(fingers)
    locked = [np.full(d.n, np.nan) for d in fingers] if locked is None else list(locked)
    root = ET.Element("mujoco", model=name)
    ET.SubElement(root, "compiler", angle="radian", autolimits="true")
    ET.SubElement(root, "option", timestep=_f(timestep), gravity="0 0 0", integrator="implicitfast")
    default = ET.SubElement(root, "default")
    mu = max(friction, 0.0)
    # condim 1 = frictionless; 3 = sliding friction
    ET.SubElement(default, "geom", solref="0.001 1", solimp="0.99 0.999 0.0001",
                  condim="1" if mu == 0 else "3", friction=f"{mu:.9g} 0.005 0.0001")
    world = ET.SubElement(root, "worldbody")
    ET.SubElement(world, "geom", name="palm", type="plane", size="0.3 0.3 0.01",
                  zaxis="0 1 0", contype="2", conaffinity="2")
    R = float(object_radius)
    c = np.asarray(object_center, float)
    obj_parent = world
    if free_object:
        obj_parent = ET.SubElement(world, "body", name="object", pos=_f([c[0], c[1], 0.0]))
        ET.SubElement(obj_parent, "joint", name="object_x", type="slide", axis="1 0 0", damping="0.5")
        ET.SubElement(obj_parent, "joint", name="object_y", type="slide", axis="0 1 0", damping="0.5")
        pos = "0 0 0"
    else:
        pos = _f([c[0], c[1], 0.0])
    # the object collides with the fingers (bit 1) and the palm (bit 2)
    ET.SubElement(obj_parent, "geom", name="object", type="cylinder", pos=pos, size=_f([R, 0.05]),
                  contype="3", conaffinity="3", mass="0.1", rgba="0.8 0.6 0.2 1")
    tendons = ET.SubElement(root, "tendon")
    actuators = ET.SubElement(root, "actuator")
    equality = ET.SubElement(root, "equality")
    for fi, (d, lk) in enumerate(zip(fingers, locked)):
        parent = world
        cw = d.flexion == "cw"
        axis = "0 0 -1" if cw else "0 0 1"
        base = np.r_[d.base, 0.0]
        fixed = ET.SubElement(tendons, "fixed", name=f"f{fi}_tendon")
        for j in range(d.n):
            attrs = {"name": f"f{fi}_phalanx{j + 1}"}
            if j == 0:
                attrs["pos"] = _f(base)
                if cw:
                    attrs["euler"] = _f([0.0, 0.0, math.pi])
            else:
                attrs["pos"] = _f([d.links[j - 1], 0.0, 0.0])
            body = ET.SubElement(parent, "body", **attrs)
            jattr = dict(name=f"f{fi}_q{j + 1}", type="hinge", axis=axis,
                         range=_f(d.joint_limits[j]), stiffness=_f(d.stiffness[j]),
                         springref=_f(d.preload[j]),
                         damping=_f(max(d.damping[j], settle_damping)), armature="1e-5")
            if d.brake_limit is not None and brakes == "frictionloss" and np.isfinite(lk[j]):
                jattr["frictionloss"] = _f(d.brake_limit[j])
            ET.SubElement(body, "joint", **jattr)
            ET.SubElement(body, "geom", name=f"f{fi}_capsule{j + 1}", type="capsule",
                          fromto=_f([0, 0, 0, d.links[j], 0, 0]), size=_f(d.pad_radius),
                          contype="0", conaffinity="1", mass="0.01", rgba="0.4 0.4 0.45 1")
            ET.SubElement(fixed, "joint", joint=f"f{fi}_q{j + 1}", coef=_f(d.pulley_radii[j]))
            if np.isfinite(lk[j]) and brakes == "locked":
                # stiff, so the brake holds its angle to a small fraction of a degree
                ET.SubElement(equality, "joint", name=f"f{fi}_brake{j + 1}", joint1=f"f{fi}_q{j + 1}",
                              polycoef=_f([lk[j], 0, 0, 0, 0]), solref="0.0005 1",
                              solimp="0.9999 0.99999 0.001")
            parent = body
        ET.SubElement(actuators, "general", name=f"f{fi}_tendon_force", tendon=f"f{fi}_tendon",
                      gainprm="1", ctrlrange="0 1000", ctrllimited="true")
    if any(f.brake_limit is not None for f in fingers) and brakes != "frictionloss":
        root.insert(0, ET.Comment(" brake limits [N m] recorded, not modelled: "
                                  + "; ".join(_f(d.brake_limit) for d in fingers
                                              if d.brake_limit is not None) + " "))
    key = ET.SubElement(root, "keyframe")
    qpos = [] if not free_object else [0.0, 0.0]
    for d, lk in zip(fingers, locked):
        qpos += list(np.where(np.isfinite(lk), lk, d.open_posture))
    ET.SubElement(key, "key", name="open", qpos=_f(qpos), ctrl=_f([tendon] * len(fingers)))
    ET.indent(root)
    return ET.tostring(root, encoding="unicode")


def settle(xml: str, tendon: float, seconds: float = 3.0, ramp: float = 1.0):
    """Simulate the exported model from its open keyframe, ramping the tension from 0 (needs mujoco).

    Returns ``(qpos, contact_force_on_object)``: the joint angles [rad] and the summed normal
    force of all finger–object contacts on the object, palm frame (2,) [N].
    """
    import mujoco

    m = mujoco.MjModel.from_xml_string(xml)
    dd = mujoco.MjData(m)
    mujoco.mj_resetDataKeyframe(m, dd, 0)
    steps = int(seconds / m.opt.timestep)
    for k in range(steps):
        t = k * m.opt.timestep
        dd.ctrl[:] = tendon * min(1.0, t / ramp)
        mujoco.mj_step(m, dd)
    obj = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, "object")
    force = np.zeros(2)
    f6 = np.zeros(6)
    for i in range(dd.ncon):
        con = dd.contact[i]
        if obj not in (con.geom1, con.geom2):
            continue
        other = con.geom2 if con.geom1 == obj else con.geom1
        if m.geom_bodyid[other] == 0:   # the palm
            continue
        mujoco.mj_contactForce(m, dd, i, f6)
        normal = con.frame[:3]           # from geom1 to geom2
        f = f6[0] * normal
        force += (f if con.geom2 == obj else -f)[:2]
    return dd.qpos.copy(), force


__all__ = ["hand_mjcf", "settle", "FingerDesign"]
