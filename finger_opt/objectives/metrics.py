"""The built-in metrics: each one small function of a :class:`DesignEvaluation`.

Units are in the names (N, mm², N·m, mm³); directions say which way is
better for a designer.  The analyses behind them are documented where they
live (``finger_opt.analyses``); here is only what each number is.
"""

from __future__ import annotations

import numpy as np

from .registry import Infeasible, metric
from ..units import M2_TO_MM2, M3_TO_MM3, M_TO_MM



# ---- hands: pull-in, acquisition, pullout -----------------------------------------------------
@metric("pull_in_N", quantity="pull-in force", unit="N", direction="maximize", kinds=("hand",),
        doc="resultant force into the palm (−F_y) with the object at object.center_mm "
            "(default: on the centre line touching the palm)")
def pull_in(design, arg):
    return -float(design.reference_forces.force[0, 1])


@metric("max_pull_in_N", quantity="largest pull-in force", unit="N", direction="maximize", kinds=("hand",),
        doc="largest pull-in force over the field grid and the pull-in position object.center_mm "
            "(so never below pull_in_N, also where the grid does not hold that position)")
def max_pull_in(design, arg):
    h = design.field.forces
    values = list(-h.force[h.ok, 1])
    try:
        values.append(-float(design.reference_forces.force[0, 1]))
    except Infeasible:
        pass            # no equilibrium at the pull-in position: the field alone
    if not values:
        raise Infeasible("no valid point in the field")
    return float(np.max(values))


@metric("acquisition_area_mm2", quantity="acquisition area", unit="mm²", direction="maximize", kinds=("hand",),
        doc="union of grid cells from which the object is acquired (exact to the grid, refined "
            "along the boundary if acquisition.refine > 0)")
def acquisition_area(design, arg):
    return design.acquisition.area * M2_TO_MM2


@metric("convex_hull_area_mm2", quantity="acquisition hull area", unit="mm²", direction="maximize", kinds=("hand",),
        doc="the paper's measure: convex hull of the acquired start points (an overestimate)")
def hull_area(design, arg):
    return design.acquisition.hull_area * M2_TO_MM2


@metric("tip_force_N", quantity="fingertip force", unit="N", direction="maximize", kinds=("hand", "finger"),
        doc="normal contact force of the distal phalanx at the reference position (smallest over "
            "the fingers of a hand; 0 where the distal phalanx does not touch)")
def tip_force(design, arg):
    if design.kind == "finger":
        eq = design.equilibrium
        n = design.problem.design.n
        return float(sum(c.normal_force for c in eq.contacts if c.phalanx == n))
    hf = design.reference_forces
    return float(min(b.lam[0, -1] if b.active[0, -1] else 0.0 for b in hf.batches))


@metric("contact_force_N", quantity="contact force", unit="N", direction="maximize", kinds=("finger",),
        doc="magnitude of the finger's resultant force on the object at equilibrium")
def contact_force(design, arg):
    return float(np.hypot(*design.equilibrium.force_on_object))


def _pullout(table: dict, angle: float, what: str) -> float:
    """One angle of a pullout table (:attr:`DesignEvaluation.pullout`), or Infeasible with its reason."""
    force, why = table[round(float(angle), 9)]
    if force is None:
        raise Infeasible(f"{what} at {angle:g}°: {why}")
    return force


@metric("pullout_N", quantity="pullout force at {arg}°", unit="N", direction="maximize", kinds=("hand",), arg="pull angle, deg",
        doc="frictionless pullout force along the direction (0° = straight out of the palm); "
            "capped at pullout.max_force_N")
def pullout_at(design, arg):
    return _pullout(design.pullout, arg, "pullout")


@metric("pullout_min_N", quantity="smallest pullout force", unit="N", direction="maximize", kinds=("hand",),
        doc="smallest frictionless pullout force over pullout.angles_deg of the problem")
def pullout_min(design, arg):
    return min(_pullout(design.pullout, a, "pullout") for a in np.degrees(design.problem.angles))


@metric("friction_pullout_N", quantity="frictional pullout force at {arg}°", unit="N", direction="maximize", kinds=("hand",), arg="pull angle, deg",
        doc="quasi-static pullout force with Coulomb friction (the problem's friction: block), loaded "
            "in increments along the direction; 0 where the object does not settle in a grasp")
def friction_pullout_at(design, arg):
    return _pullout(design.frictional_pullout, arg, "frictional pullout")


@metric("friction_pullout_min_N", quantity="smallest frictional pullout force", unit="N", direction="maximize", kinds=("hand",),
        doc="smallest frictional pullout force over pullout.angles_deg of the problem")
def friction_pullout_min(design, arg):
    return min(_pullout(design.frictional_pullout, a, "frictional pullout")
               for a in np.degrees(design.problem.angles))


# ---- brakes -------------------------------------------------------------------------------------
def _required(design) -> np.ndarray:
    """Required brake torque per joint, worst over the fingers [N·m]."""
    reqs = design.brakes
    n = min(len(r.required) for r in reqs)
    return np.max([r.required[:n] for r in reqs], axis=0)


@metric("brake_torque_Nm", quantity="brake torque, joint {arg}", unit="N·m", direction="minimize", kinds=("finger", "hand"), arg="joint",
        arg_type=int, doc="required brake torque of the joint for the brakes: grip load "
                          "(worst over λ ∈ [−μ, μ] and the fingers)")
def brake_torque(design, arg):
    req = _required(design)
    if not 1 <= arg <= len(req):
        raise Infeasible(f"joint {arg} does not exist (the finger has {len(req)} joints)")
    return float(req[arg - 1])


@metric("brake_torque_total_Nm", quantity="total brake torque", unit="N·m", direction="minimize", kinds=("finger", "hand"),
        doc="sum over the joints of the required brake torque (worst finger)")
def brake_torque_total(design, arg):
    return float(_required(design).sum())


def _sizing(design) -> list:
    out = []
    for i, r in enumerate(design.brakes):
        if r.sizing is None:
            raise Infeasible("brake sizing needs a brakes: block in the problem")
        for j, s in enumerate(r.sizing):
            if not s.feasible:
                raise Infeasible(f"finger {i + 1} joint {j + 1}: no brake within the limits holds "
                                 f"{s.design_torque:.3f} N·m" + (f" ({s.note})" if s.note else ""))
        out.append(r.sizing)
    return out


@metric("brake_volume_mm3", quantity="brake volume", unit="mm³", direction="minimize", kinds=("finger", "hand"),
        doc="total volume of the smallest electrolaminate brakes that hold the grip load "
            "(all joints, all fingers); infeasible when one does not fit its limits")
def brake_volume(design, arg):
    return float(sum(_volume(s) for sizing in _sizing(design) for s in sizing)) * M3_TO_MM3


def _volume(s) -> float:
    """Annular stack volume of one brake [m³]."""
    return float(np.pi / 4 * (s.outer_diameter ** 2 - s.inner_diameter ** 2) * s.stack_height)


@metric("brake_layers_total", quantity="brake layers", unit="1", direction="minimize", kinds=("finger", "hand"),
        doc="total number of brake layers (all joints, all fingers)")
def brake_layers(design, arg):
    return float(sum(s.layers for sizing in _sizing(design) for s in sizing))


# ---- transmission -------------------------------------------------------------------------------
@metric("tendon_travel_mm", quantity="tendon travel", unit="mm", direction="minimize", kinds=("finger", "hand", "focus"),
        doc="eq. 36: s_t = Σ r_i (q_i⁺ − q_i⁻), largest over the fingers")
def tendon_travel(design, arg):
    ds = [d for d in design.designs if hasattr(d, "pulley_radii")]
    if not ds:
        raise Infeasible("the problem's fingers have no pulley radii")
    return max(float(np.dot(d.pulley_radii, d.joint_limits[:, 1] - d.joint_limits[:, 0])) for d in ds) * M_TO_MM


# ---- grasp-force focus --------------------------------------------------------------------------
@metric("stable_area_mm2", quantity="stable area", unit="mm²", direction="maximize", kinds=("focus",),
        doc="area of the stable region (all contacts code 1)")
def stable_area(design, arg):
    fm = design.focus_map
    return float(fm.stable.sum() * fm.cell_area) * M2_TO_MM2


def _needs_fingers(design):
    if design.problem.hand is None:
        raise Infeasible("SAS regions need fingers: in the focus problem")


@metric("sas_area_mm2", quantity="safe-and-stable area", unit="mm²", direction="maximize", kinds=("focus",),
        doc="safe-and-stable area, smallest over the rotation samples")
def sas_area(design, arg):
    _needs_fingers(design)
    fm = design.focus_map
    return float(fm.sas().reshape(fm.sas().shape[0], -1).sum(axis=1).min() * fm.cell_area) * M2_TO_MM2


@metric("net_sas_area_mm2", quantity="net safe-and-stable area", unit="mm²", direction="maximize", kinds=("focus",),
        doc="net safe-and-stable area over the rotation range")
def net_sas_area(design, arg):
    _needs_fingers(design)
    fm = design.focus_map
    return float(fm.net_sas().sum() * fm.cell_area) * M2_TO_MM2


@metric("robust_max_moment_Nm", quantity="robust maximum moment", unit="N·m", direction="maximize", kinds=("focus",),
        doc="largest moment held with the focus anywhere in the error disk over the rotation "
            "range (needs focus.error_radius_mm)")
def robust_max_moment(design, arg):
    from ..analyses.focus import robust_maximum_moment, robust_maximum_moment_search

    p = design.problem
    _needs_fingers(design)
    if p.error_radius is None:
        raise Infeasible("needs focus.error_radius_mm")
    fm = design.focus_map
    if fm.linear:
        return float(robust_maximum_moment(fm, p.error_radius, p.focus).moment)
    mom, _ = robust_maximum_moment_search(p.grasp, p.xs, p.hand, p.rotations, p.error_radius, p.focus)
    return float(mom)
