"""Exact gradients of the registry's smooth metrics, through the equilibria's sensitivities.

Every registry metric says whether it is smooth in the design (:data:`SMOOTHNESS`); a smooth one
has a gradient here, computed from the analyses its value came from (the same
:class:`~finger_opt.objectives.evaluation.DesignEvaluation`, never a re-solve) and the implicit
derivatives of their equilibria (:mod:`finger_opt.statics.sensitivity`).  Gradients come as
:class:`~finger_opt.statics.onesided.OneSided` values along the parameter directions of a
:class:`~.state.Directions`: a metric that is smooth in general can still sit on a kink (two
fingers' tip forces tie in a symmetric hand, a contact carries no force), and there it has two
one-sided derivatives instead of one, and says why.

:func:`metric_gradient` is the entry; :func:`equilibrium_outputs` gives a finger problem's
posture and force on the object with their derivatives (the sensitivity table's extra rows).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..statics.onesided import OneSided, maximum, minimum
from ..statics.sensitivity import equilibrium_sensitivity, output_slices
from ..units import M_TO_MM
from .registry import REGISTRY, Infeasible, MetricRef
from .state import Directions


@dataclass(frozen=True)
class Smoothness:
    """Whether a metric is smooth in the design, and where it is not (or why never)."""

    smooth: bool
    note: str


_EQ = (
    "differentiable where each finger keeps its contacts and stops and none carries zero force "
    "(there: one-sided derivatives)"
)
SMOOTHNESS: dict[str, Smoothness] = {
    "pull_in_N": Smoothness(True, "sum over the fingers; " + _EQ),
    "max_pull_in_N": Smoothness(
        True,
        "largest of the pull-in forces at the grid points and the pull-in "
        "position: one-sided where two points tie; " + _EQ,
    ),
    "acquisition_area_mm2": Smoothness(
        False, "counts grid cells whose trajectories reach the goal: piecewise constant in the design"
    ),
    "convex_hull_area_mm2": Smoothness(False, "hull of acquired grid points: piecewise constant"),
    "tip_force_N": Smoothness(
        True,
        "smallest over a hand's fingers: one-sided where fingers tie (a "
        "symmetric hand, along an asymmetric change); " + _EQ,
    ),
    "contact_force_N": Smoothness(True, "|F|: one-sided where F = 0; " + _EQ),
    "pullout_N": Smoothness(
        True,
        "where the branch ends smoothly: a fold of the object's equilibrium, "
        "a finger's contact losing its force or a stop event, or the object "
        "lifting off the palm (the end's conditions differentiated: "
        "analyses.fold); not with joints locked along the pull, nor where "
        "the end cannot be located; one-sided where events tie",
    ),
    "pullout_min_N": Smoothness(True, "smallest over the angles of pullout_N (one-sided where two tie)"),
    "friction_pullout_N": Smoothness(
        False, "stick–slip transitions and load increments along a path-dependent pull: not smooth"
    ),
    "friction_pullout_min_N": Smoothness(False, "as friction_pullout_N"),
    "brake_torque_Nm": Smoothness(
        True,
        "worst over friction vertices and load cases at the locked "
        "posture: one-sided where two tie, a stop takes over or the "
        "torque is zero; " + _EQ,
    ),
    "brake_torque_total_Nm": Smoothness(True, "sum of brake_torque_Nm"),
    "brake_volume_mm3": Smoothness(
        False, "whole layers and outer diameters in steps of brakes.diameter_step_mm: piecewise constant"
    ),
    "brake_layers_total": Smoothness(False, "whole numbers"),
    "tendon_travel_mm": Smoothness(
        True, "eq. 36 is linear in the radii and limits; largest over the fingers (one-sided where fingers tie)"
    ),
    "stable_area_mm2": Smoothness(False, "counts map cells: piecewise constant"),
    "sas_area_mm2": Smoothness(False, "counts map cells: piecewise constant"),
    "net_sas_area_mm2": Smoothness(False, "counts map cells: piecewise constant"),
    "robust_max_moment_Nm": Smoothness(False, "extremes over the map's samples and the error disk"),
}


class GradientContext:
    """One design's evaluation with parameter directions, its sensitivities computed once.

    Parameters
    ----------
    ev : DesignEvaluation
        The design whose metrics are differentiated (its analyses are reused).
    dirs : Directions
        The parameter directions in its state.
    """

    def __init__(self, ev, dirs: Directions):
        self.ev, self.dirs = ev, dirs
        self._cache: dict = {}

    @property
    def m(self) -> int:
        return self.dirs.m

    def outputs(self, finger: int, design, eq, center, radius: float, center_moves: bool, key=None) -> OneSided:
        """An equilibrium's outputs (:func:`~finger_opt.statics.sensitivity.output_slices`) along
        the directions."""
        key = (finger, center_moves, key if key is not None else tuple(np.round(center, 12)))
        if key not in self._cache:
            S = equilibrium_sensitivity(design, eq, center, radius)
            V = self.dirs.theta(finger, design.n, eq.at_limit, eq.locked, center_moves)
            self._cache[key] = S.directional(V)
        return self._cache[key]

    def reference(self) -> list[tuple]:
        """Per finger ``(design, equilibrium, outputs)`` at the reference object position."""
        if "reference" in self._cache:
            return self._cache["reference"]
        ev, p = self.ev, self.ev.problem
        eqs = ev.finger_equilibria  # Infeasible for a kind without them (a focus problem)
        out = [
            (d, eq, self.outputs(i, d, eq, p.object_center, p.object_radius, True))
            for i, (d, eq) in enumerate(zip(p.designs, eqs))
        ]
        self._cache["reference"] = out
        return out


def _part(o: OneSided, n: int, name: str) -> OneSided:
    return o[output_slices(n)[name]]


# ---- the gradients ------------------------------------------------------------------------------
def _pull_in(ctx: GradientContext, arg) -> OneSided:
    return -_sum([_part(o, d.n, "force")[1] for d, _, o in ctx.reference()], ctx.m)


def _sum(parts, m: int) -> OneSided:
    total = OneSided.constant(0.0, m)
    for p in parts:
        total = total + p
    return total


def _tip_force(ctx: GradientContext, arg) -> OneSided:
    tips = [_part(o, d.n, "lam")[d.n - 1] for d, _, o in ctx.reference()]
    return tips[0] if len(tips) == 1 else minimum(tips, "the smallest tip force over the fingers")


def _contact_force(ctx: GradientContext, arg) -> OneSided:
    d, _, o = ctx.reference()[0]
    F = _part(o, d.n, "force")
    return norm(F, "the contact force")


def norm(v: OneSided, what: str) -> OneSided:
    """``|v|`` of a 2-vector with one-sided derivatives (a kink at v = 0)."""
    r = float(np.hypot(*v.value))
    if r > 1e-12 * max(1.0, float(np.abs(v.value).max())):
        u = v.value / r
        return OneSided(np.array([r]), (u @ v.plus)[None], (u @ v.minus)[None], v.kinks)
    return OneSided(
        np.array([r]),
        np.linalg.norm(v.plus, axis=0)[None],
        -np.linalg.norm(v.minus, axis=0)[None],
        v.kinks + (f"{what} is zero",),
    )


def _max_pull_in(ctx: GradientContext, arg) -> OneSided:
    ev, p = ctx.ev, ctx.ev.problem
    h = ev.field.forces
    values = list(-h.force[h.ok, 1])
    points = [("grid", k) for k in np.flatnonzero(h.ok)]
    try:
        values.append(-float(ev.reference_forces.force[0, 1]))
        points.append(("reference", 0))
    except Infeasible:
        pass
    if not values:
        raise Infeasible("no valid point in the field")
    values = np.array(values)
    top = values.max()
    tied = [points[k] for k in np.flatnonzero(values >= top - 1e-9 * max(1.0, abs(top)))]
    parts = []
    for where, k in tied:
        if where == "reference":
            parts.append(_pull_in(ctx, None))
            continue
        c = h.points[k]
        fs = [
            _part(ctx.outputs(i, d, b.point_result(k), c, p.object_radius, False, key=("grid", k)), d.n, "force")[1]
            for i, (d, b) in enumerate(zip(p.hand.fingers, h.batches))
        ]
        parts.append(-_sum(fs, ctx.m))
    return maximum(parts, "the largest pull-in force over the field")


def _tendon_travel(ctx: GradientContext, arg) -> OneSided:
    from ..model.design import design_slices

    dirs, out = ctx.dirs, []
    for i, d in enumerate(ctx.ev.designs):
        n, F = d.n, dirs.finger(i)
        s = design_slices(n)
        D = F.shape[0] - 2 * n
        dr, dlo, dhi = F[s["pulley_radii"]], F[s["lower"]], F[D : D + n]
        span = d.upper - d.lower
        grad = span @ dr + d.pulley_radii @ (dhi - dlo)
        out.append(OneSided.linear(float(d.pulley_radii @ span) * M_TO_MM, grad[None] * M_TO_MM))
    if not out:
        raise Infeasible("the problem's fingers have no pulley radii")
    return out[0] if len(out) == 1 else maximum(out, "the largest tendon travel over the fingers")


# ---- brakes (eqs. 30–32 at the locked posture, differentiated through) --------------------------
def _required(ctx: GradientContext) -> list[OneSided]:
    """Required brake torque per joint, worst over the fingers, with derivatives (n,)."""
    if "brakes" in ctx._cache:
        return ctx._cache["brakes"]
    ev, p, dirs = ctx.ev, ctx.ev.problem, ctx.dirs
    loads = dirs.shared("loads")
    per_finger = []
    designs = p.designs
    for i, (d, req) in enumerate(zip(designs, ev.brakes)):
        o = ctx.outputs(i, d, req.equilibrium, p.object_center, p.object_radius, True, key="brakes")
        per_finger.append(_finger_required(d, req, o, loads, ctx.m))
    n = min(len(r) for r in per_finger)
    out = [
        maximum([r[j] for r in per_finger], f"the worst finger at joint {j + 1}")
        if len(per_finger) > 1
        else per_finger[0][j]
        for j in range(n)
    ]
    ctx._cache["brakes"] = out
    return out


def _finger_required(d, req, o: OneSided, loads: np.ndarray, m: int) -> list[OneSided]:
    n = d.n
    s = output_slices(n)
    b = o[s["hold_free"]]
    JR = o[s["JR"]]  # column-major (n, 2n)
    lam = o[s["lam"]]
    nrm = o[s["normal"]]  # column-major (2, n)
    coef = req.coefficients
    ks = [int(k) - 1 for k in coef.phalanges]

    def col(i, c):
        return JR[i + n * c]

    cases = req.cases
    # the grip loads: γ, μ of the design case and of each load case, as the state orders them
    gm = [
        (
            OneSided.linear(c.case.gamma, loads[2 * k][None] if loads.size else np.zeros((1, m))),
            OneSided.linear(c.case.mu, loads[2 * k + 1][None] if loads.size else np.zeros((1, m))),
        )
        for k, c in enumerate(cases)
    ]
    out = []
    for i in range(n):
        worst = []
        for (gamma, mu), c in zip(gm, cases):
            an = _sum([col(i, 2 * k) * lam[k] for k in ks], m)
            spread = _sum(
                [(col(i, 2 * k + 1) * lam[k]).abs(f"the tangential coefficient a_t of joint {i + 1}") for k in ks], m
            )
            extra = OneSided.constant(0.0, m)
            for ph, f in c.case.extra_forces.items():
                k = ph - 1
                f = np.asarray(f, float)
                nk = nrm[2 * k : 2 * k + 2]
                fn = nk.dot(f)
                ft = nk.dot(d.mirror * np.array([-f[1], f[0]]))  # t = mirror (n_y, −n_x): t·f
                extra = extra + col(i, 2 * k) * fn + col(i, 2 * k + 1) * ft
            center = b[i] - gamma * an - extra
            width = gamma * mu * spread
            hi, lo = _brake(center + width, coef.stop[i]), _brake(center - width, coef.stop[i])
            worst.append(
                maximum(
                    [hi.abs(f"the brake torque of joint {i + 1}"), lo.abs(f"the brake torque of joint {i + 1}")],
                    f"the worst friction vertex at joint {i + 1}",
                )
            )
        out.append(maximum(worst, f"the governing load case at joint {i + 1}") if len(worst) > 1 else worst[0])
    return out


def _brake(tau: OneSided, stop: int) -> OneSided:
    """The part of holding torque τ the brake carries, a stop taking its own (see analyses.brakes)."""
    if stop == 0:
        return tau
    zero = OneSided.constant(0.0, tau.m)
    pair = OneSided.concat([tau, zero])
    return pair.min("a stop taking over the torque") if stop > 0 else pair.max("a stop taking over the torque")


def _brake_torque(ctx: GradientContext, arg) -> OneSided:
    req = _required(ctx)
    if not 1 <= arg <= len(req):
        raise Infeasible(f"joint {arg} does not exist (the finger has {len(req)} joints)")
    return req[arg - 1]


def _brake_torque_total(ctx: GradientContext, arg) -> OneSided:
    return _sum(_required(ctx), ctx.m)


def _pullout(ctx: GradientContext, arg) -> OneSided:
    return pullout_fold_gradient(ctx, float(arg))


def _pullout_min(ctx: GradientContext, arg) -> OneSided:
    angles = np.degrees(ctx.ev.problem.angles)
    return minimum([pullout_fold_gradient(ctx, float(a)) for a in angles], "the smallest pullout force")


def pullout_fold_gradient(ctx: GradientContext, angle: float) -> OneSided:
    """The frictionless pullout force along ``angle`` [deg] with its derivatives, where its branch
    ends smoothly (a fold, or a finger's contact or stop event: :mod:`finger_opt.analyses.fold`)."""
    from ..analyses.fold import end_derivatives, event_value, locate_branch_end
    from ..analyses.pullout import ENDED, HELD

    ev, p = ctx.ev, ctx.ev.problem
    key = round(float(angle), 9)
    force, why = ev.pullout[key]
    if force is None:
        raise Infeasible(f"pullout at {angle:g}°: {why}")
    if p.lock_joints:
        raise Infeasible(
            "not smooth here: the pull locks joints at their settled angles, which move "
            "with the design along the settling path"
        )
    run = ev.pullout_run
    a = ev.pullout_angles_deg().index(key)
    if run.outcome[a] == HELD:
        return OneSided.constant(force, ctx.m)  # held beyond the limit: the limit itself
    if run.outcome[a] != ENDED:
        raise Infeasible(f"not smooth here: {why}")
    end = locate_branch_end(run.hand, p.object_radius, p.tendon, run.paths[a][-1][1:], np.radians(angle))
    if not end.ok:
        return OneSided.undefined(force, ctx.m, f"the pull at {angle:g}° does not end smoothly: {end.why}")
    outs = [
        ctx.outputs(i, d, eq, end.x, p.object_radius, False, key=("pull end", key))
        for i, (d, eq) in enumerate(zip(run.hand.fingers, end.state.equilibria))
    ]
    dF = sum(o.plus[output_slices(d.n)["force"]] for o, d in zip(outs, run.hand.fingers))
    dh = [event_value(run.hand, end.state, e, outs[e.finger])[1] for e in end.events]
    grads = end_derivatives(run.hand, end, np.radians(angle), dF, dh, ctx.dirs.shared("radius"))
    cands = [OneSided.linear(force, g[None]) for g in grads]
    return cands[0] if len(cands) == 1 else minimum(cands, f"the first of {len(cands)} events ending the pull")


GRADIENTS = {
    "pull_in_N": _pull_in,
    "max_pull_in_N": _max_pull_in,
    "tip_force_N": _tip_force,
    "contact_force_N": _contact_force,
    "tendon_travel_mm": _tendon_travel,
    "brake_torque_Nm": _brake_torque,
    "brake_torque_total_Nm": _brake_torque_total,
    "pullout_N": _pullout,
    "pullout_min_N": _pullout_min,
}


def metric_gradient(ref: MetricRef, ctx: GradientContext) -> OneSided:
    """The metric's value with its derivatives along the directions of ``ctx``.

    Raises
    ------
    Infeasible
        The metric has no value (as its evaluation would), or is not smooth (the reason says
        why: :data:`SMOOTHNESS`).
    """
    name = ref.metric.name
    sm = SMOOTHNESS.get(name)
    if sm is None or not sm.smooth or name not in GRADIENTS:
        raise Infeasible(f"not smooth: {sm.note if sm else 'no gradient is known for it'}")
    return GRADIENTS[name](ctx, ref.arg)


def equilibrium_outputs(ctx: GradientContext) -> dict[str, OneSided]:
    """A finger problem's posture ``q_deg[i]`` [deg] and ``force_on_object_N[x|y]`` [N] with
    derivatives (the equilibrium's own rows of a sensitivity table)."""
    d, _, o = ctx.reference()[0]
    q = _part(o, d.n, "q")
    F = _part(o, d.n, "force")
    out = {f"q_deg[{i + 1}]": q[i] * np.degrees(1.0) for i in range(d.n)}
    out["force_on_object_N[x]"] = F[0]
    out["force_on_object_N[y]"] = F[1]
    return out


def _check_registry() -> None:
    """Every registered metric states its smoothness; every smooth one has a gradient."""
    missing = [k for k in REGISTRY if k not in SMOOTHNESS]
    if missing:
        raise RuntimeError(f"metrics without a smoothness entry: {missing}")
    no_grad = [k for k, s in SMOOTHNESS.items() if s.smooth and k not in GRADIENTS]
    if no_grad:
        raise RuntimeError(f"smooth metrics without a gradient: {no_grad}")


__all__ = [
    "GRADIENTS",
    "SMOOTHNESS",
    "GradientContext",
    "Smoothness",
    "equilibrium_outputs",
    "metric_gradient",
    "norm",
]
