"""Evaluating metrics on one design: the problem parsed once, the analyses computed once and shared.

A :class:`DesignEvaluation` wraps one problem mapping (a point of a study) and computes each analysis
the first time a metric asks for it — the force field once for pull-in maximum and acquisition area,
one pullout run for every requested angle.  There is one class per problem kind
(:data:`EVALUATIONS`), each offering the analyses its kind has; a metric asking a kind for what it
has not gets :class:`~finger_opt.objectives.registry.Infeasible`.  :func:`evaluate` runs a list of
metrics and turns every failure into data: an invalid design (its problem file does not validate), a
metric without a value (``Infeasible``), an analysis that did not converge
(:class:`~finger_opt.objectives.registry.NotConverged`) or an unexpected exception become a recorded
status and reason, never a crash of the study.
"""

from __future__ import annotations

import math
import time
import traceback
from contextlib import contextmanager
from dataclasses import dataclass, field
from functools import cached_property
from typing import ClassVar

from ..config.kinds import KINDS
from ..errors import ConfigError
from .registry import Infeasible, MetricRef, NotConverged

# ok; infeasible: the design cannot do it; failed: a solver did not converge (the value is
# unknown, the design may be fine); error: an evaluation raised (a bug or a dead worker process)
STATUSES = ("ok", "infeasible", "failed", "error")
# metrics whose argument is a pull direction: every one requested goes into the one pullout run
PULL_ANGLE_METRICS = ("pullout_N", "friction_pullout_N")


class _OtherKinds:
    """An analysis of other problem kinds: reading it raises Infeasible naming the kinds that have it."""

    def __set_name__(self, owner, name):
        self.name = name

    def __get__(self, obj, objtype=None):
        if obj is None:
            return self
        kinds = [k for k, cls in EVALUATIONS.items() if not isinstance(getattr(cls, self.name), _OtherKinds)]
        raise Infeasible(f"needs a {' or '.join(kinds)} problem")


class DesignEvaluation:
    """One design of some problem kind, its problem parsed and its analyses cached.

    Make one with :meth:`of`; the subclass is the problem kind's (:data:`EVALUATIONS`).

    Parameters
    ----------
    data : dict
        The problem mapping (user units), as a problem file would hold it.
    source : str
        Where it came from (for messages).
    pullout_angles_deg : iterable of float
        Extra pull directions to include in the one pullout run (hand problems).
    problem : optional
        The mapping already parsed (not parsed again).
    """

    kind: ClassVar[str] = ""

    def __init__(self, data: dict, source: str = "<study point>", pullout_angles_deg=(), problem=None):
        self.data = data
        self.source = source
        self._extra_angles = sorted({round(float(a), 9) for a in pullout_angles_deg})
        # per finger, the equilibrium its brakes lock at where solved already (a batch of sampled
        # designs seeds it: ``studies.montecarlo``); None: the brake analysis solves it
        self.lock_equilibria: list | None = None
        if problem is not None:
            self.__dict__["problem"] = problem

    @staticmethod
    def of(
        data: dict, kind: str, source: str = "<study point>", pullout_angles_deg=(), problem=None
    ) -> DesignEvaluation:
        """The evaluation of a ``kind`` problem mapping."""
        return EVALUATIONS[kind](data, source, pullout_angles_deg, problem)

    @cached_property
    def problem(self):
        """The validated problem (raises ConfigError for an invalid design)."""
        return KINDS[self.kind].parse(self.data, self.source)

    @property
    def designs(self) -> list:
        """The finger designs of the problem."""
        return self.problem.designs

    def lock_equilibrium(self, finger: int):
        """The equilibrium the brakes of ``finger`` lock at, if solved already (None: solve it)."""
        return None if self.lock_equilibria is None else self.lock_equilibria[finger]

    # the analyses of the kinds: a metric asking a design of another kind for one does not apply
    equilibrium_result = _OtherKinds()
    equilibrium = _OtherKinds()
    tip_forces = _OtherKinds()
    brakes = _OtherKinds()
    reference_equilibria = _OtherKinds()
    reference_forces = _OtherKinds()
    finger_equilibria = _OtherKinds()
    field = _OtherKinds()
    acquisition = _OtherKinds()
    pullout = _OtherKinds()
    frictional_pullout = _OtherKinds()
    focus_map = _OtherKinds()
    robust_moment = _OtherKinds()


class FingerEvaluation(DesignEvaluation):
    """A finger problem: its equilibrium and its brakes."""

    kind = "finger"

    @cached_property
    def equilibrium_result(self):
        """The finger's equilibrium with the problem's object, converged or not."""
        from ..analyses.equilibrium import equilibrium_for_problem

        return equilibrium_for_problem(self.problem)

    @property
    def equilibrium(self):
        """The converged equilibrium (Infeasible where the object overlaps, NotConverged where the
        solve failed)."""
        eq = self.equilibrium_result
        if not eq.converged:
            # an object overlapping the finger is the design's; a solve that did not converge is not
            raise (NotConverged if eq.valid else Infeasible)(f"no equilibrium: {eq.reason}")
        return eq

    @property
    def finger_equilibria(self) -> list:
        """Per finger its converged equilibrium at the problem's object position (one)."""
        return [self.equilibrium]

    @property
    def tip_forces(self) -> list[float]:
        """Normal force of the distal phalanx on the object [N], per finger (one)."""
        n = self.problem.design.n
        return [float(sum(c.normal_force for c in self.equilibrium.contacts if c.phalanx == n))]

    @cached_property
    def brakes(self) -> list:
        """Brake requirements for the problem's grip load (``brakes:`` block), per finger (one)."""
        from ..analyses.brakes import brakes_for_problem

        with brake_outcomes():  # the metrics need no γ curve
            return [brakes_for_problem(self.problem, equilibrium=self.lock_equilibrium(0), curve=False)]


class HandEvaluation(DesignEvaluation):
    """A hand problem: its equilibria at the pull-in position, field, acquisition, pullouts, brakes."""

    kind = "hand"

    @cached_property
    def reference_equilibria(self):
        """The hand's equilibria with the object at the problem's centre (pull-in position)."""
        from ..analyses.field_analysis import hand_forces_for_problem

        return hand_forces_for_problem(self.problem)

    @property
    def reference_forces(self):
        """:attr:`reference_equilibria` where every finger converged (Infeasible / NotConverged else)."""
        hf = self.reference_equilibria
        if not hf.ok[0]:
            raise (NotConverged if hf.valid[0] else Infeasible)(
                f"no equilibrium at the pull-in position: {hf.reason[0] or 'invalid position'}"
            )
        return hf

    @property
    def finger_equilibria(self) -> list:
        """Per finger its converged equilibrium with the object at the pull-in position."""
        return [b.point_result(0) for b in self.reference_forces.batches]

    @property
    def tip_forces(self) -> list[float]:
        """Normal force of each finger's distal phalanx at the pull-in position [N] (0: no contact)."""
        return [b.lam[0, -1] if b.active[0, -1] else 0.0 for b in self.reference_forces.batches]

    @cached_property
    def field(self):
        from ..analyses.field_analysis import force_field_for_problem

        return force_field_for_problem(self.problem, progress=False)

    @cached_property
    def acquisition(self):
        from ..analyses.field_analysis import acquisition_for_problem

        return acquisition_for_problem(self.problem, self.field)

    def pullout_angles_deg(self) -> list[float]:
        """Every requested pull direction [deg]: the problem's and the metrics'."""
        from ..units import rad_to_deg

        return sorted(set(self._extra_angles) | {round(float(a), 9) for a in rad_to_deg(self.problem.angles)})

    @cached_property
    def pullout_run(self):
        """The frictionless pullout run behind :attr:`pullout` (a ``PulloutResult``, angles in
        :meth:`pullout_angles_deg` order; its paths and outcomes differentiate it)."""
        from ..analyses.pullout import pullout_for_problem
        from ..units import deg_to_rad

        return pullout_for_problem(self.problem, deg_to_rad(self.pullout_angles_deg()))

    @cached_property
    def pullout(self) -> dict:
        """One frictionless pullout run over every requested angle (the problem's lock joints and limits).

        Angle [deg] → ``(force [N], why)``; force None where the run measured no pullout force (the
        object did not settle, no stable equilibrium at zero load, a wedged grasp).  A branch that
        ended, or the search limit reached, is a force.
        """
        angles = self.pullout_angles_deg()
        res = self.pullout_run
        return {
            a: (float(f) if measured else None, why)
            for a, f, why, measured in zip(angles, res.force, res.reason, res.measured)
        }

    @cached_property
    def frictional_pullout(self) -> dict:
        """One frictional pullout run over every requested angle (the problem's friction: block);
        the same form as :attr:`pullout`."""
        from ..analyses.friction import frictional_pullout_for_problem
        from ..units import deg_to_rad

        if self.problem.friction is None:
            raise Infeasible("needs a friction: block in the hand problem (friction coefficients)")
        angles = self.pullout_angles_deg()
        res = frictional_pullout_for_problem(self.problem, deg_to_rad(angles))
        return {
            a: (None if failed else float(f), why)
            for a, f, why, failed in zip(angles, res.force, res.reason, res.start_failed)
        }

    @cached_property
    def brakes(self) -> list:
        """Brake requirements per finger at the pull-in position for the ``brakes:`` block."""
        from ..analyses.brakes import hand_brakes_for_problem

        with brake_outcomes():
            return hand_brakes_for_problem(
                self.problem, [self.lock_equilibrium(i) for i in range(len(self.designs))], curve=False
            )


class FocusEvaluation(DesignEvaluation):
    """A grasp-focus problem: its focus map and robust maximum moment."""

    kind = "focus"

    @cached_property
    def focus_map(self):
        from ..analyses.focus import focus_map_for_problem

        return focus_map_for_problem(self.problem)

    @cached_property
    def robust_moment(self):
        """The robust maximum moment (Infeasible without fingers or ``focus.error_radius_mm``)."""
        from ..analyses.focus import robust_moment_for_problem

        p = self.problem
        if p.hand is None:
            raise Infeasible("SAS regions need fingers: in the focus problem")
        if p.error_radius is None:
            raise Infeasible("needs focus.error_radius_mm")
        return robust_moment_for_problem(p, self.focus_map)


EVALUATIONS: dict[str, type[DesignEvaluation]] = {
    cls.kind: cls for cls in (FingerEvaluation, HandEvaluation, FocusEvaluation)
}
"""Problem kind → its :class:`DesignEvaluation` (one per kind of :data:`finger_opt.config.kinds.KINDS`)."""


@contextmanager
def brake_outcomes():
    """The brake analysis's typed errors as metric outcomes: an object overlapping the finger, a
    load case that cannot be applied or no grip load are the design's (Infeasible); a lock posture
    that did not converge is the solver's (NotConverged)."""
    from ..analyses.brakes import BrakeAnalysisError, LockPostureError, ObjectPlacementError

    try:
        yield
    except ObjectPlacementError as exc:
        raise Infeasible(str(exc)) from None
    except LockPostureError as exc:
        raise NotConverged(str(exc)) from None
    except BrakeAnalysisError as exc:
        raise Infeasible(str(exc)) from None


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
        return {"values": self.values, "status": self.status, "reason": self.reason, "seconds": self.seconds}

    @classmethod
    def from_dict(cls, d: dict) -> PointResult:
        return cls(dict(d["values"]), d["status"], d.get("reason", ""), float(d.get("seconds", 0.0)))


def evaluation_for(
    data: dict, kind: str, metrics: list[MetricRef], source: str = "<study point>", problem=None
) -> DesignEvaluation:
    """The evaluation of ``data`` that computes ``metrics`` (every requested pull angle in one run)."""
    angles = [r.arg for r in metrics if r.metric.name in PULL_ANGLE_METRICS]
    return DesignEvaluation.of(data, kind, source, pullout_angles_deg=angles, problem=problem)


def evaluate(
    data: dict,
    kind: str,
    metrics: list[MetricRef],
    source: str = "<study point>",
    evaluation: DesignEvaluation | None = None,
) -> PointResult:
    """Every metric of ``metrics`` for the design ``data``; failures become status and reason.

    ``evaluation`` (of the same ``data``, from :func:`evaluation_for`) is used instead of a new one,
    so that its analyses serve the caller afterwards.
    """
    t0 = time.perf_counter()
    ev = evaluation if evaluation is not None else evaluation_for(data, kind, metrics, source)
    values = {r.label: None for r in metrics}
    try:
        _ = ev.problem  # parsed first: an invalid design has no metric at all
    except ConfigError as exc:
        return PointResult(values, "infeasible", f"invalid design: {exc}", time.perf_counter() - t0)
    reasons, status = [], "ok"
    rank = {s: k for k, s in enumerate(STATUSES)}  # the worst status of the metrics is the design's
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
        except Exception as exc:  # a bug, recorded with where it happened; the study goes on
            tb = traceback.extract_tb(exc.__traceback__)[-1]
            reasons.append(
                f"{r.label}: error {type(exc).__name__}: {exc} ({tb.filename.rsplit('/', 1)[-1]}:{tb.lineno})"
            )
            status = "error"
    return PointResult(values, status, "; ".join(reasons), time.perf_counter() - t0)
