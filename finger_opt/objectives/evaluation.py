"""Evaluating metrics on one design: the analyses, computed once and shared.

:class:`DesignEvaluation` wraps one problem mapping (a point of a study) and
computes each analysis the first time a metric asks for it — the force field
once for pull-in maximum and acquisition area, one pullout run for every
requested angle.  :func:`evaluate` runs a list of metrics and turns every
failure into data: an invalid design (its problem file does not validate), a
metric without a value (:class:`~finger_opt.objectives.registry.Infeasible`),
an analysis that did not converge
(:class:`~finger_opt.objectives.registry.NotConverged`) or an unexpected
exception become a recorded status and reason, never a crash of the study.
"""

from __future__ import annotations

import math
import time
import traceback
from dataclasses import dataclass, field
from functools import cached_property

import numpy as np

from ..errors import ConfigError
from .registry import Infeasible, MetricRef, NotConverged

# ok; infeasible: the design cannot do it; failed: a solver did not converge (the value is
# unknown, the design may be fine); error: an evaluation raised (a bug or a dead worker process)
STATUSES = ("ok", "infeasible", "failed", "error")


class DesignEvaluation:
    """One design, its problem parsed and its analyses cached.

    Parameters
    ----------
    data : dict
        The problem mapping (user units), as a problem file would hold it.
    kind : {'finger', 'hand', 'focus'}
    source : str
        Where it came from (for messages).
    pullout_angles_deg : iterable of float
        Extra pull directions to include in the one pullout run.
    """

    def __init__(self, data: dict, kind: str, source: str = "<study point>", pullout_angles_deg=()):
        self.data = data
        self.kind = kind
        self.source = source
        self._extra_angles = sorted({round(float(a), 9) for a in pullout_angles_deg})

    # ---- the problem ------------------------------------------------------------------------
    @cached_property
    def problem(self):
        """The validated problem (raises ConfigError for an invalid design)."""
        if self.kind == "hand":
            from ..config.hand import parse_hand_problem
            return parse_hand_problem(self.data, self.source)
        if self.kind == "focus":
            from ..config.focus import parse_focus_problem
            return parse_focus_problem(self.data, self.source)
        from ..config.problem import parse_problem
        return parse_problem(self.data, self.source)

    def _need(self, *kinds):
        if self.kind not in kinds:
            raise Infeasible(f"needs a {' or '.join(kinds)} problem")

    @property
    def designs(self) -> list:
        """The finger designs of the problem."""
        p = self.problem
        if self.kind == "hand":
            return list(p.hand.fingers)
        if self.kind == "finger":
            return [p.design]
        from ..model.design import FingerDesign
        # planar and tendon focus hands hold FingerDesigns; the Utah/MIT hand holds DH chains
        return [f for f in (getattr(p.hand, "fingers", ()) or ()) if isinstance(f, FingerDesign)]

    # ---- finger problems ----------------------------------------------------------------------
    @cached_property
    def equilibrium(self):
        """The finger's equilibrium with the problem's object (finger problems)."""
        eq = self._solve_equilibrium()
        if not eq.converged:
            # an object overlapping the finger is the design's; a solve that did not converge is not
            raise (NotConverged if eq.valid else Infeasible)(f"no equilibrium: {eq.reason}")
        return eq

    def _solve_equilibrium(self):
        """The solve behind :attr:`equilibrium` (a batch of designs seeds it instead: ``studies.tolerance``)."""
        from ..statics.equilibrium import solve_equilibrium

        p = self.problem
        locked = None if np.isnan(p.locked).all() else p.locked
        return solve_equilibrium(p.design, p.object_center, p.object_radius, p.tendon, locked=locked)

    # ---- hand problems ------------------------------------------------------------------------
    @cached_property
    def reference_forces(self):
        """The hand's equilibria with the object at the problem's centre (pull-in position)."""
        hf = self._solve_reference_forces()
        if not hf.ok[0]:
            raise (NotConverged if hf.valid[0] else Infeasible)(
                f"no equilibrium at the pull-in position: {hf.reason[0] or 'invalid position'}")
        return hf

    def _solve_reference_forces(self):
        """The solve behind :attr:`reference_forces`."""
        from ..analyses.field import hand_forces

        p = self.problem
        return hand_forces(p.hand, p.object_center[None], p.object_radius, p.tendon)

    @cached_property
    def field(self):
        from ..analyses.field import force_field

        p = self.problem
        return force_field(p.hand, p.xs, p.ys, p.object_radius, p.tendon, progress=False)

    @cached_property
    def acquisition(self):
        from ..analyses.acquisition import acquisition_region

        p = self.problem
        return acquisition_region(p.hand, self.field, p.goal_half_width, p.goal_gap, p.external_force,
                                  refine=p.refine, exact=p.exact, step=p.step, max_steps=p.max_steps,
                                  goal=p.goal)

    def pullout_angles_deg(self) -> list[float]:
        return sorted(set(self._extra_angles) | {round(float(a), 9) for a in np.degrees(self.problem.angles)})

    @cached_property
    def pullout_run(self):
        """The frictionless pullout run behind :attr:`pullout` (a ``PulloutResult``, angles in
        :meth:`pullout_angles_deg` order)."""
        from ..analyses.pullout import pullout

        p = self.problem
        return pullout(p.hand, p.object_radius, p.tendon, p.object_center, np.radians(self.pullout_angles_deg()),
                       lock_joints=p.lock_joints, max_force=p.max_force, tolerance=p.force_tol)

    @cached_property
    def pullout(self):
        """One frictionless pullout run over every requested angle (the problem's lock joints and limits).

        Angle [deg] → ``(force [N], why)``; force None where the run has no pullout force (the
        object did not settle, no equilibrium at zero load).  A branch that ended, or the
        search limit reached, is a force.
        """
        angles = self.pullout_angles_deg()
        res = self.pullout_run
        ended = ("search limit", "branch ended")
        return {a: (float(f) if not why or any(e in why for e in ended) else None, why)
                for a, f, why in zip(angles, res.force, res.reason)}

    @cached_property
    def frictional_pullout(self):
        """One frictional pullout run over every requested angle (the problem's friction: block);
        the same form as :attr:`pullout`."""
        from ..analyses.friction import START_FAILED, frictional_pullout_problem

        p = self.problem
        if p.friction is None:
            raise Infeasible("needs a friction: block in the hand problem (friction coefficients)")
        angles = self.pullout_angles_deg()
        res = frictional_pullout_problem(p, np.radians(angles))
        table = {}
        for a, f, why in zip(angles, res.force, res.reason):
            table[a] = (None, why) if why.startswith(START_FAILED) else (float(f), why)
        return table

    # ---- brakes -------------------------------------------------------------------------------
    @cached_property
    def brakes(self) -> list:
        """Brake requirements per finger for the problem's grip load (``brakes:`` block)."""
        from ..analyses.brakes import BrakeAnalysisError, LockPostureError, brake_requirements, brakes_for_problem

        p = self.problem
        try:
            if self.kind == "finger":
                return [brakes_for_problem(p, equilibrium=self._lock_equilibrium(0), curve=False)]
            b = p.brakes
            if b is None:
                raise Infeasible("the hand problem has no brakes: block (grip load and brake model)")
            out = []
            for i, d in enumerate(p.hand.fingers):
                req = brake_requirements(d, p.object_center, p.object_radius, p.tendon, gamma=b.gamma,
                                         mu=b.mu, load_cases=b.load_cases, curve=None,
                                         safety_factor=b.safety_factor, model=b.model,
                                         max_outer_diameter=b.max_outer_diameter, max_layers=b.max_layers,
                                         equilibrium=self._lock_equilibrium(i))
                if not req.equilibrium.contacts:
                    raise Infeasible(f"finger {i + 1} does not touch the object at the pull-in position: "
                                     "no grip load for its brakes")
                out.append(req)
            return out
        except LockPostureError as exc:
            # the lock posture's equilibrium: the design's if the object overlaps it, else the solver's
            raise (Infeasible if "overlaps" in str(exc) else NotConverged)(str(exc)) from None
        except BrakeAnalysisError as exc:
            raise Infeasible(str(exc)) from None

    def _lock_equilibrium(self, finger: int):
        """The equilibrium the brakes of ``finger`` lock at, if solved already (None: solve it)."""
        return None

    # ---- focus problems -----------------------------------------------------------------------
    @cached_property
    def focus_map(self):
        from ..analyses.focus import focus_map

        p = self.problem
        return focus_map(p.grasp, p.xs, p.hand, p.rotations)


@dataclass
class PointResult:
    """What a study records of one design.

    Attributes
    ----------
    values : dict
        Metric label → value (None where it has none).
    status : {'ok', 'infeasible', 'failed', 'error'}
    reason : str
        Why not ok ('' when ok).
    seconds : float
        Wall time of the evaluation [s].
    """

    values: dict
    status: str
    reason: str = ""
    seconds: float = 0.0
    extra: dict = field(default_factory=dict)

    def to_dict(self) -> dict:
        return {"values": self.values, "status": self.status, "reason": self.reason,
                "seconds": self.seconds}

    @classmethod
    def from_dict(cls, d: dict) -> "PointResult":
        return cls(dict(d["values"]), d["status"], d.get("reason", ""), float(d.get("seconds", 0.0)))


def evaluate(data: dict, kind: str, metrics: list[MetricRef], source: str = "<study point>") -> PointResult:
    """Every metric of ``metrics`` for the design ``data``; failures become status and reason."""
    t0 = time.perf_counter()
    angles = [r.arg for r in metrics if r.metric.name in ("pullout_N", "friction_pullout_N")]
    ev = DesignEvaluation(data, kind, source, pullout_angles_deg=angles)
    values = {r.label: None for r in metrics}
    try:
        ev.problem
    except ConfigError as exc:
        return PointResult(values, "infeasible", f"invalid design: {exc}", time.perf_counter() - t0)
    reasons, status = [], "ok"
    rank = {s: k for k, s in enumerate(STATUSES)}       # the worst status of the metrics is the design's
    for r in metrics:
        try:
            v = r(ev)
            if not math.isfinite(v):
                raise Infeasible(f"not a finite number ({v})")
            values[r.label] = v
        except NotConverged as exc:
            reasons.append(f"{r.label}: {exc}")
            status = max(status, "failed", key=rank.get)
        except Infeasible as exc:
            reasons.append(f"{r.label}: {exc}")
            status = max(status, "infeasible", key=rank.get)
        except Exception as exc:   # a bug, recorded with where it happened; the study goes on
            tb = traceback.extract_tb(exc.__traceback__)[-1]
            reasons.append(f"{r.label}: error {type(exc).__name__}: {exc} "
                           f"({tb.filename.rsplit('/', 1)[-1]}:{tb.lineno})")
            status = "error"
    return PointResult(values, status, "; ".join(reasons), time.perf_counter() - t0)
