"""The built-in metrics: each one small function of a :class:`~.evaluation.DesignEvaluation` (``ev``).

Units are in the names (N, mm², N·m, mm³); directions say which way is
better for a designer.  The analyses behind them are documented where they
live (``finger_opt.analyses``); here is only what each number is.
"""

from __future__ import annotations

import numpy as np

from ..units import M2_TO_MM2, M3_TO_MM3, M_TO_MM
from .registry import Infeasible, metric


# ---- hands: pull-in, acquisition, pullout -----------------------------------------------------
@metric(
    "pull_in_N",
    quantity="pull-in force",
    unit="N",
    direction="maximize",
    kinds=("hand",),
    doc="resultant force into the palm (−F_y) with the object at object.center_mm "
    "(default: on the centre line touching the palm)",
)
def pull_in(ev, arg):
    return -float(ev.reference_forces.force[0, 1])


@metric(
    "max_pull_in_N",
    quantity="largest pull-in force",
    unit="N",
    direction="maximize",
    kinds=("hand",),
    doc="largest pull-in force over the field grid and the pull-in position object.center_mm "
    "(so never below pull_in_N, also where the grid does not hold that position)",
)
def max_pull_in(ev, arg):
    h = ev.field.forces
    values = list(-h.force[h.ok, 1])
    try:
        values.append(-float(ev.reference_forces.force[0, 1]))
    except Infeasible:
        pass  # no equilibrium at the pull-in position: the field alone
    if not values:
        raise Infeasible("no valid point in the field")
    return float(np.max(values))


@metric(
    "acquisition_area_mm2",
    quantity="acquisition area",
    unit="mm²",
    direction="maximize",
    kinds=("hand",),
    doc="union of grid cells from which the object is acquired (exact to the grid, refined "
    "along the boundary if acquisition.refine > 0)",
)
def acquisition_area(ev, arg):
    return ev.acquisition.area * M2_TO_MM2


@metric(
    "convex_hull_area_mm2",
    quantity="acquisition hull area",
    unit="mm²",
    direction="maximize",
    kinds=("hand",),
    doc="the paper's measure: convex hull of the acquired start points (an overestimate)",
)
def hull_area(ev, arg):
    return ev.acquisition.hull_area * M2_TO_MM2


@metric(
    "tip_force_N",
    quantity="fingertip force",
    unit="N",
    direction="maximize",
    kinds=("hand", "finger"),
    doc="normal contact force of the distal phalanx at the reference position (smallest over "
    "the fingers of a hand; 0 where the distal phalanx does not touch)",
)
def tip_force(ev, arg):
    return float(min(ev.tip_forces))


@metric(
    "contact_force_N",
    quantity="contact force",
    unit="N",
    direction="maximize",
    kinds=("finger",),
    doc="magnitude of the finger's resultant force on the object at equilibrium",
)
def contact_force(ev, arg):
    return float(np.hypot(*ev.equilibrium.force_on_object))


def _pullout(table: dict, angle: float, what: str) -> float:
    """One angle of a pullout table (:attr:`DesignEvaluation.pullout`), or Infeasible with its reason."""
    force, why = table[round(float(angle), 9)]
    if force is None:
        raise Infeasible(f"{what} at {angle:g}°: {why}")
    return force


@metric(
    "pullout_N",
    quantity="pullout force at {arg}°",
    unit="N",
    direction="maximize",
    kinds=("hand",),
    arg="pull angle, deg",
    doc="frictionless pullout force along the direction (0° = straight out of the palm); capped at pullout.max_force_N",
)
def pullout_at(ev, arg):
    return _pullout(ev.pullout, arg, "pullout")


@metric(
    "pullout_min_N",
    quantity="smallest pullout force",
    unit="N",
    direction="maximize",
    kinds=("hand",),
    doc="smallest frictionless pullout force over pullout.angles_deg of the problem",
)
def pullout_min(ev, arg):
    return min(_pullout(ev.pullout, a, "pullout") for a in np.degrees(ev.problem.angles))


@metric(
    "friction_pullout_N",
    quantity="frictional pullout force at {arg}°",
    unit="N",
    direction="maximize",
    kinds=("hand",),
    arg="pull angle, deg",
    doc="quasi-static pullout force with Coulomb friction (the problem's friction: block), loaded "
    "in increments along the direction; 0 where the object does not settle in a grasp",
)
def friction_pullout_at(ev, arg):
    return _pullout(ev.frictional_pullout, arg, "frictional pullout")


@metric(
    "friction_pullout_min_N",
    quantity="smallest frictional pullout force",
    unit="N",
    direction="maximize",
    kinds=("hand",),
    doc="smallest frictional pullout force over pullout.angles_deg of the problem",
)
def friction_pullout_min(ev, arg):
    return min(_pullout(ev.frictional_pullout, a, "frictional pullout") for a in np.degrees(ev.problem.angles))


# ---- brakes -------------------------------------------------------------------------------------
def _required(ev) -> np.ndarray:
    """Required brake torque per joint, worst over the fingers [N·m]."""
    reqs = ev.brakes
    n = min(len(r.required) for r in reqs)
    return np.max([r.required[:n] for r in reqs], axis=0)


@metric(
    "brake_torque_Nm",
    quantity="brake torque, joint {arg}",
    unit="N·m",
    direction="minimize",
    kinds=("finger", "hand"),
    arg="joint",
    arg_type=int,
    doc="required brake torque of the joint for the brakes: grip load (worst over λ ∈ [−μ, μ] and the fingers)",
)
def brake_torque(ev, arg):
    req = _required(ev)
    if not 1 <= arg <= len(req):
        raise Infeasible(f"joint {arg} does not exist (the finger has {len(req)} joints)")
    return float(req[arg - 1])


@metric(
    "brake_torque_total_Nm",
    quantity="total brake torque",
    unit="N·m",
    direction="minimize",
    kinds=("finger", "hand"),
    doc="sum over the joints of the required brake torque (worst finger)",
)
def brake_torque_total(ev, arg):
    return float(_required(ev).sum())


def _sizing(ev) -> list:
    out = []
    for i, r in enumerate(ev.brakes):
        if r.sizing is None:
            raise Infeasible("brake sizing needs a brakes: block in the problem")
        for j, s in enumerate(r.sizing):
            if not s.feasible:
                raise Infeasible(
                    f"finger {i + 1} joint {j + 1}: no brake within the limits holds "
                    f"{s.design_torque:.3f} N·m" + (f" ({s.note})" if s.note else "")
                )
        out.append(r.sizing)
    return out


@metric(
    "brake_volume_mm3",
    quantity="brake volume",
    unit="mm³",
    direction="minimize",
    kinds=("finger", "hand"),
    doc="total volume of the smallest electrolaminate brakes that hold the grip load "
    "(all joints, all fingers); infeasible when one does not fit its limits",
)
def brake_volume(ev, arg):
    return float(sum(_volume(s) for sizing in _sizing(ev) for s in sizing)) * M3_TO_MM3


def _volume(s) -> float:
    """Annular stack volume of one brake [m³]."""
    return float(np.pi / 4 * (s.outer_diameter**2 - s.inner_diameter**2) * s.stack_height)


@metric(
    "brake_layers_total",
    quantity="brake layers",
    unit="1",
    direction="minimize",
    kinds=("finger", "hand"),
    doc="total number of brake layers (all joints, all fingers)",
)
def brake_layers(ev, arg):
    return float(sum(s.layers for sizing in _sizing(ev) for s in sizing))


# ---- transmission -------------------------------------------------------------------------------
@metric(
    "tendon_travel_mm",
    quantity="tendon travel",
    unit="mm",
    direction="minimize",
    kinds=("finger", "hand", "focus"),
    doc="eq. 36: s_t = Σ r_i (q_i⁺ − q_i⁻), largest over the fingers",
)
def tendon_travel(ev, arg):
    from ..model.pulley import tendon_travel

    ds = [d for d in ev.designs if hasattr(d, "pulley_radii")]
    if not ds:
        raise Infeasible("the problem's fingers have no pulley radii")
    return max(float(tendon_travel(d.pulley_radii, d.upper - d.lower)) for d in ds) * M_TO_MM


# ---- grasp-force focus --------------------------------------------------------------------------
@metric(
    "stable_area_mm2",
    quantity="stable area",
    unit="mm²",
    direction="maximize",
    kinds=("focus",),
    doc="area of the stable region (all contacts code 1)",
)
def stable_area(ev, arg):
    fm = ev.focus_map
    return float(fm.stable.sum() * fm.cell_area) * M2_TO_MM2


def _needs_fingers(ev):
    if ev.problem.hand is None:
        raise Infeasible("SAS regions need fingers: in the focus problem")


@metric(
    "sas_area_mm2",
    quantity="safe-and-stable area",
    unit="mm²",
    direction="maximize",
    kinds=("focus",),
    doc="safe-and-stable area, smallest over the rotation samples",
)
def sas_area(ev, arg):
    _needs_fingers(ev)
    fm = ev.focus_map
    return float(fm.sas().reshape(fm.sas().shape[0], -1).sum(axis=1).min() * fm.cell_area) * M2_TO_MM2


@metric(
    "net_sas_area_mm2",
    quantity="net safe-and-stable area",
    unit="mm²",
    direction="maximize",
    kinds=("focus",),
    doc="net safe-and-stable area over the rotation range",
)
def net_sas_area(ev, arg):
    _needs_fingers(ev)
    fm = ev.focus_map
    return float(fm.net_sas().sum() * fm.cell_area) * M2_TO_MM2


@metric(
    "robust_max_moment_Nm",
    quantity="robust maximum moment",
    unit="N·m",
    direction="maximize",
    kinds=("focus",),
    doc="largest moment held with the focus anywhere in the error disk over the rotation "
    "range (needs focus.error_radius_mm)",
)
def robust_max_moment(ev, arg):
    return float(ev.robust_moment.moment)
