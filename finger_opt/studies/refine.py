"""Gradient-based refinement of a study's design: a constrained local optimiser on exact gradients.

From a design of a finished sweep or search (its knee, or a row of its table) the refinement
improves one objective over the study's continuous parameters, within the study's bounds (a
grid's range, a search's ``low``/``high``), keeping every other objective at least as good as
the start's (ε-constraints) and meeting the study's constraints:

    maximise (or minimise) f₀(p)   s.t.   f_k(p) ≥ f_k(p_start) (maximised objectives; ≤ for minimised),
                                          the study's constraints,   lo ≤ p ≤ hi.

The optimiser is scipy's SLSQP on the parameters scaled to [0, 1], with the exact gradients of
:mod:`.sensitivity` (each evaluation of a design gives every metric and its gradient at once:
one evaluation, its equilibrium solves counted).  Integer and categorical parameters and the
report's conditions stay at the start's values.  It stops, and says why, where a metric it uses
is not differentiable (two one-sided derivatives: a contact about to open, two fingers tied
along a parameter) or where an accepted step changes an equilibrium's active set (a contact, a
stop: the metric has a kink between the two designs).  The refined design is the best iterate
that meets every constraint.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np

from ..errors import ConfigError
from ..model.design import design_size, design_slices
from ..objectives.evaluation import DesignEvaluation
from ..objectives.gradients import GradientContext, metric_gradient
from ..objectives.registry import Infeasible
from ..statics.sensitivity import output_slices
from .sensitivity import directions
from .spec import Study, _py

# A constraint met to this fraction of its bound is met (the equilibria's own accuracy is ~1e-12).
CONSTRAINT_TOL = 1e-10


class _Stop(Exception):
    """The refinement stops here; ``str`` says why."""


@dataclass
class Point:
    """One evaluated design of the refinement."""

    values: dict                  # the continuous parameters
    metrics: dict                 # every study metric (None without a value)
    gradient: dict                # label → (m,) derivative in the continuous parameters, for those used
    status: str = "ok"
    reason: str = ""
    solves: int = 0
    signature: tuple = ()
    branch: list = field(default_factory=list)
    ev: object = field(default=None, repr=False)


@dataclass
class Refinement:
    """One start design and where the refinement took it."""

    start_index: int
    objective: tuple
    parameters: list
    bounds: list
    fixed: dict
    constraints: list                 # (label, sense, bound, kind: 'epsilon' | 'study')
    iterates: list = field(default_factory=list)   # accepted points, the start first
    evaluations: int = 0
    solves: int = 0
    stop: str = ""
    seconds: float = 0.0
    best: int = 0                     # iterate index of the refined design

    def feasible(self, pt: Point) -> bool:
        """Every constraint met, to the refinement's tolerance (1e-10 of its bound: rounding)."""
        return pt.status == "ok" and violation(pt, self.constraints) <= CONSTRAINT_TOL * len(self.constraints)

    def to_json(self) -> dict:
        it = self.iterates
        return {"start": self.start_index, "objective": list(self.objective), "parameters": self.parameters,
                "bounds": self.bounds, "fixed": self.fixed,
                "constraints": [list(c) for c in self.constraints], "evaluations": self.evaluations,
                "solves": self.solves, "stop": self.stop, "seconds": self.seconds, "iterations": len(it) - 1,
                "start_design": {**it[0].values, **self.fixed, **it[0].metrics},
                "refined": {**it[self.best].values, **self.fixed, **it[self.best].metrics},
                "improvement": _gain(it[0], it[self.best], self.objective)}


def _gain(a: Point, b: Point, objective) -> float | None:
    x, y = a.metrics.get(objective[0]), b.metrics.get(objective[0])
    return None if x is None or y is None else float(y - x)


def violation(pt: Point, constraints) -> float:
    total = 0.0
    for label, sense, bound, _ in constraints:
        v = pt.metrics.get(label)
        if v is None:
            return math.inf
        g = (v - bound) if sense == "max" else (bound - v)
        total += max(0.0, g) / (abs(bound) if bound else 1.0)
    return total


def continuous_space(study: Study) -> tuple[list, list]:
    """The study's continuous parameters and their bounds ``[(lo, hi)]`` (conditions excluded)."""
    cond = set(study.report.conditions)
    params, bounds = [], []
    for p, g in zip(study.parameters, study.grids):
        if p.kind == "float" and p.path not in cond and len(g) > 1:
            params.append(p.path)
            bounds.append((float(np.min(g)), float(np.max(g))))
    for sp in study.search or []:
        if sp.kind == "float" and sp.path not in params and sp.path not in cond:
            params.append(sp.path)
            bounds.append((float(sp.low), float(sp.high)))
    return params, bounds


def equilibrium_solves(ev: DesignEvaluation) -> int:
    """How many finger equilibria the analyses a design's evaluation computed took."""
    done = ev.__dict__
    if "problem" not in done:
        return 0
    F = 1 if ev.kind == "finger" else len(getattr(ev.problem, "hand", ()) or ())
    n = int("equilibrium" in done) + (F if "reference_forces" in done else 0)
    if "field" in done:
        n += F * int(done["field"].forces.points.shape[0])
    if "brakes" in done:
        n += F
    if "pullout_run" in done:
        n += F * int(done["pullout_run"].evaluations)
    return n


def _signature(ev: DesignEvaluation) -> tuple:
    """The active sets of the design's reference equilibria (contacts and stops per finger)."""
    try:
        if ev.kind == "finger":
            eqs = [ev.equilibrium]
        elif ev.kind == "hand":
            eqs = [b.point_result(0) for b in ev.reference_forces.batches]
        else:
            return ()
    except Infeasible:
        return ()
    return tuple((tuple(c.phalanx for c in e.contacts), tuple(e.at_limit)) for e in eqs)


def _describe_change(a: tuple, b: tuple) -> str:
    for i, (x, y) in enumerate(zip(a, b)):
        who = f"finger {i + 1}" if len(a) > 1 else "the finger"
        if x[0] != y[0]:
            return f"{who} touches the object on phalanges {list(y[0]) or 'none'} instead of {list(x[0]) or 'none'}"
        if x[1] != y[1]:
            return f"{who}'s joints at a stop change from {list(x[1])} to {list(y[1])}"
    return "the active set changes"


class _Designs:
    """Evaluations of the study's designs at continuous parameter values (cached, counted).

    Each evaluation gives every study metric, the gradients of the metrics the refinement uses
    and, per finger at the reference position, the equilibrium's contact forces, gaps, stop
    torques and angles with their gradients (the branch constraints of :class:`_Branch`).
    """

    def __init__(self, study: Study, params: list, fixed: dict, used: list):
        self.study, self.params, self.fixed, self.used = study, params, fixed, used
        self.refs = [m for m in study.metrics if m.label in used]
        self.cache: dict = {}
        self.solves = 0

    def __call__(self, values) -> Point:
        key = tuple(float(f"{v:.15g}") for v in values)
        if key in self.cache:
            return self.cache[key]
        vals = dict(zip(self.params, (float(v) for v in values)))
        try:
            data = self.study.point_problem({**self.fixed, **vals})
            ev = DesignEvaluation(data, self.study.kind, "<refinement>")
            ev.problem
        except ConfigError as exc:
            pt = Point(vals, {m.label: None for m in self.study.metrics}, {}, "infeasible", f"invalid design: {exc}")
            self.cache[key] = pt
            return pt
        metrics, why = {}, []
        for m in self.refs:
            try:
                metrics[m.label] = float(m(ev))
            except Infeasible as exc:
                metrics[m.label] = None
                why.append(f"{m.label}: {exc}")
        grad, branch = {}, []
        if all(metrics[u] is not None for u in self.used):
            ctx = GradientContext(ev, directions(data, self.study.kind, self.params))
            for m in self.refs:
                g = metric_gradient(m, ctx)
                ok = g.differentiable()[0]
                grad[m.label] = g.derivative()[0] if ok.all() else (
                    f"{m.label} is not differentiable in {', '.join(p for p, d in zip(self.params, ok) if not d)}"
                    + (f" ({'; '.join(g.kinks)})" if g.kinks else ""))
            branch = _branch_values(ctx)
        pt = Point(vals, metrics, grad, "ok" if not why else "no value", "; ".join(why),
                   equilibrium_solves(ev), _signature(ev), branch, ev)
        self.solves += pt.solves
        self.cache[key] = pt
        return pt

    def complete(self, pt: Point) -> Point:
        """Every other study metric of an iterate too (for the path and the report)."""
        if pt.ev is None:
            return pt
        before = equilibrium_solves(pt.ev)
        for m in self.study.metrics:
            if m.label not in pt.metrics:
                try:
                    pt.metrics[m.label] = float(m(pt.ev))
                except Infeasible:
                    pt.metrics[m.label] = None
        self.solves += equilibrium_solves(pt.ev) - before
        pt.ev = None            # done with its analyses: free them
        return pt


def _branch_values(ctx) -> list:
    """Per finger at the reference position: its active set and ``{lam, gap, tau, q}`` as
    ``(values (n,), derivatives (n, m))`` (NaN derivatives where not differentiable)."""
    out = []
    try:
        ref = ctx.reference()
    except Infeasible:
        return out
    for i, (d, eq, o) in enumerate(ref):
        n, s = d.n, output_slices(d.n)
        D = o.derivative()
        F = ctx.dirs.finger(i)
        k = design_size(n)
        out.append({"active": {c.phalanx - 1 for c in eq.contacts}, "at_limit": list(eq.at_limit),
                    "locked": np.asarray(eq.locked, bool), "lower": (d.lower, F[design_slices(n)["lower"]]),
                    "upper": (d.upper, F[k:k + n]),
                    **{key: (o.value[s[key]], D[s[key]]) for key in ("lam", "gap", "tau", "q")}})
    return out


class _Branch:
    """The start's piece of the metrics as smooth inequalities ``c ≥ 0`` (one per contact and joint).

    On the start's piece: an active contact's force, an open contact's gap, a held joint's stop
    torque (in its stop's sense) and a free joint's room to each limit stay ≥ 0.  Beyond it
    (the contact opened or closed, the joint left or reached its stop) the same constraint is the
    negative of the quantity that then grows from zero (the gap, the force, the room, the torque),
    so each is continuous across the kink and < 0 past it: the refinement stays on the start's
    piece, where the gradients hold, and says which one stops it.
    """

    SCALE = {"lam": 1e-2, "gap": 1e-3, "tau": 1e-3, "q": 1e-2}   # N, m, N·m, rad

    def __init__(self, start: list):
        self.items = []        # (finger, kind, index, side)
        for f, b in enumerate(start):
            n = b["lam"][0].size
            for j in range(n):
                self.items.append((f, "contact", j, j in b["active"]))
            for i in range(n):
                if b["locked"][i]:
                    continue
                side = b["at_limit"][i]
                if side is not None:
                    self.items.append((f, "stop", i, side))
                else:
                    self.items += [(f, "room", i, "lower"), (f, "room", i, "upper")]
        self.fingers = len(start)

    def _one(self, b, kind, i, side):
        lam, gap, tau, q = b["lam"], b["gap"], b["tau"], b["q"]
        S = self.SCALE
        if kind == "contact":
            now = i in b["active"]
            if side:          # active at the start: its force, or minus the gap it opened
                return (lam[0][i] / S["lam"], lam[1][i] / S["lam"]) if now else (-gap[0][i] / S["gap"], -gap[1][i] / S["gap"])
            return (gap[0][i] / S["gap"], gap[1][i] / S["gap"]) if not now else (-lam[0][i] / S["lam"], -lam[1][i] / S["lam"])
        s = 1.0 if side == "upper" else -1.0
        lim = b[side]
        room = (s * (lim[0][i] - q[0][i]) / S["q"], s * (lim[1][i] - q[1][i]) / S["q"])
        torque = (s * tau[0][i] / S["tau"], s * tau[1][i] / S["tau"])
        held = b["at_limit"][i] == side
        if kind == "stop":    # held at the start: its torque in the stop's sense, or minus the room it left
            return torque if held else (-room[0], -room[1])
        return room if not held else (-torque[0], -torque[1])

    def values(self, pt: Point) -> tuple[np.ndarray, np.ndarray]:
        """``(c (k,), dc/dp (k, m))`` at a design (its own equilibria)."""
        if len(pt.branch) != self.fingers:
            raise _Stop(f"no equilibrium to follow at {_where(pt)}")
        vals = [self._one(pt.branch[f], kind, i, side) for f, kind, i, side in self.items]
        return np.array([v for v, _ in vals]), np.array([g for _, g in vals]).reshape(len(vals), -1)

    def describe(self, k: int) -> str:
        f, kind, i, side = self.items[k]
        who = f"finger {f + 1}: " if self.fingers > 1 else ""
        if kind == "contact":
            return f"{who}phalanx {i + 1} " + ("would lose its contact" if side else "would touch the object")
        if kind == "stop":
            return f"{who}joint {i + 1} would leave its {side} stop"
        return f"{who}joint {i + 1} would reach its {side} stop"


def refine(study: Study, table, start: int, objective: str | None = None, max_iter: int = 30) -> Refinement:
    """Refine design ``start`` (a row index of the study's results ``table``).

    Parameters
    ----------
    study : Study
    table : DataFrame
        The study's results (``results.parquet``).
    start : int
        The start design's index.
    objective : str, optional
        The objective to improve (default: the study's first); the others become ε-constraints.
    max_iter : int
        Iterations (accepted or rejected steps).
    """
    t0 = time.perf_counter()
    labels = [o[0] for o in study.objectives]
    obj = objective or labels[0]
    if obj not in labels:
        raise ConfigError("--objective", f"must be one of the study's objectives ({', '.join(labels)}), got {obj!r}")
    direction = dict(study.objectives)[obj]
    params, bounds = continuous_space(study)
    if not params:
        raise ConfigError("parameters", "the study has no continuous parameter to refine")
    rows = table[table["index"] == start]
    if rows.empty:
        raise ConfigError("--from", f"design {start} is not in the study's results")
    row = rows.iloc[0]
    fixed = {p: _py(row[p]) for p in study.parameter_paths if p not in params}
    x0 = np.array([float(row[p]) for p in params])
    cons = [(lab, "min" if d == "maximize" else "max", None, "epsilon") for lab, d in study.objectives if lab != obj]
    cons += [(c.label, c.sense, c.bound, "study") for c in study.constraints]
    designs = _Designs(study, params, fixed, list(dict.fromkeys([obj] + [c[0] for c in cons])))
    p0 = designs(x0)
    if p0.status != "ok":
        raise ConfigError("--from", f"design {start} has no value to start from ({p0.reason})")
    cons = [(lab, sense, p0.metrics[lab] if bound is None else bound, kind) for lab, sense, bound, kind in cons]
    out = Refinement(start, (obj, direction), params, [list(b) for b in bounds], fixed, cons, [p0])
    lo, hi = np.array([b[0] for b in bounds]), np.array([b[1] for b in bounds])
    problem = _Scaled(designs, lo, hi, obj, 1.0 if direction == "maximize" else -1.0, cons, p0)
    try:
        out.stop = problem.solve((x0 - lo) / problem.span, max_iter, out.iterates)
    except _Stop as exc:
        out.stop = f"stopped: {exc}"
    for pt in out.iterates:
        designs.complete(pt)
    out.evaluations = len(designs.cache)
    out.solves = designs.solves
    feas = [k for k, pt in enumerate(out.iterates) if out.feasible(pt)]
    if feas:
        out.best = max(feas, key=lambda k: problem.sign * out.iterates[k].metrics[obj])
    out.seconds = time.perf_counter() - t0
    return out


class _Scaled:
    """The refinement on parameters scaled to [0, 1]: a trust-region SQP with an ℓ1 merit function.

    Each iteration solves the quadratic model (damped BFGS of the Lagrangian, exact gradients)
    under the linearised constraints — the ε-constraints, the study's, and the start's piece
    (:class:`_Branch`) — the bounds and the trust region, with SLSQP, and accepts the step where
    the merit ``f + ν Σ max(0, −c)`` falls by a fair part of what the model predicts (with one
    second-order correction onto a curved constraint first).  SLSQP or trust-constr alone on the
    whole problem take their first step across a kink of Study I's metrics, or wander off along
    the barrier, which is why the outer iteration is written here.
    """

    TRUST = 0.05          # first trust radius, in the scaled box
    XTOL = 1e-7           # smallest step [scaled]

    def __init__(self, designs, lo, hi, obj, sign, cons, p0):
        self.designs, self.lo, self.obj, self.sign, self.cons = designs, lo, obj, sign, cons
        self.span = np.where(hi > lo, hi - lo, 1.0)
        self.f_scale = max(abs(p0.metrics[obj]), 1e-9)
        # each constraint in units of its bound (of the start's value where the bound is 0)
        self.c_scale = [max(abs(b), abs(p0.metrics[lab] or 0.0), 1e-9) for lab, _, b, _ in cons]
        self.branch = _Branch(p0.branch)

    def point(self, z) -> Point:
        return self.designs(self.lo + np.clip(z, 0.0, 1.0) * self.span)

    def _grad(self, pt: Point, label: str) -> np.ndarray:
        g = pt.gradient.get(label)
        if g is None or isinstance(g, str):
            raise _Stop(f"at {_where(pt)}, {g or f'{label} has no gradient'}")
        return g * self.span

    def usable(self, pt) -> bool:
        return pt.status == "ok" and all(pt.metrics.get(lab) is not None for lab in [self.obj, *(c[0] for c in self.cons)])

    def model(self, pt):
        """``f, ∇f`` (minimised, scaled) and ``c, ∇c`` (≥ 0 where met) of every constraint."""
        f = -self.sign * pt.metrics[self.obj] / self.f_scale
        g = -self.sign * self._grad(pt, self.obj) / self.f_scale
        c = [(1.0 if s == "min" else -1.0) * (pt.metrics[lab] - b) / cs
             for (lab, s, b, _), cs in zip(self.cons, self.c_scale)]
        A = [(1.0 if s == "min" else -1.0) * self._grad(pt, lab) / cs
             for (lab, s, b, _), cs in zip(self.cons, self.c_scale)]
        bc, bA = self.branch.values(pt)
        if not np.isfinite(bA).all():
            raise _Stop(f"an equilibrium is not differentiable at {_where(pt)} (a contact or stop without force)")
        return f, g, np.r_[np.array(c), bc], np.vstack([np.array(A).reshape(len(c), -1), bA * self.span])

    @staticmethod
    def _viol(c) -> float:
        return float(np.sum(np.maximum(0.0, -c)))

    def _qp(self, z, g, B, c, A, trust):
        from scipy.optimize import minimize

        lo, hi = np.maximum(-z, -trust), np.minimum(1.0 - z, trust)
        box = list(zip(lo, hi))
        r = minimize(lambda d: g @ d + 0.5 * d @ B @ d, np.zeros_like(z), jac=lambda d: g + B @ d,
                     method="SLSQP", bounds=box, constraints=[{"type": "ineq", "fun": lambda d: c + A @ d,
                                                               "jac": lambda d: A}],
                     options={"maxiter": 200, "ftol": 1e-15})
        d = np.clip(r.x, lo, hi)
        if self._viol(c + A @ d) > self._viol(c) + 1e-12:
            # the linearised constraints cannot be met within the region: the least violation
            r = minimize(lambda d: 0.5 * np.sum(np.minimum(0.0, c + A @ d) ** 2), np.zeros_like(z),
                         jac=lambda d: A.T @ np.minimum(0.0, c + A @ d), method="SLSQP", bounds=box)
            d = np.clip(r.x, lo, hi)
        mult = np.asarray(getattr(r, "multipliers", np.zeros(len(c))), float).ravel()
        return d, (mult if mult.size == len(c) else np.zeros(len(c)))

    def solve(self, z, max_iter: int, iterates: list) -> str:
        pt = self.point(z)
        f, g, c, A = self.model(pt)
        B = np.eye(z.size) * max(float(np.abs(g).max()), 1e-12) / self.TRUST
        trust, nu, mult = self.TRUST, 1.0, np.zeros(len(c))
        for _k in range(max_iter):
            d, mult = self._qp(z, g, B, c, A, trust)
            nu = max(nu, 1.1 * float(np.abs(mult).max(initial=0.0)) + 1e-3)
            predicted = -(g @ d + 0.5 * d @ B @ d) + nu * (self._viol(c) - self._viol(c + A @ d))
            if np.abs(d).max() < self.XTOL or predicted <= 1e-12:
                return self._converged(c, mult)
            trial = self.point(z + d)
            ok, step = self._accepts(trial, f, c, nu, predicted)
            if not ok and self.usable(trial):
                trial, d = self._correct(z, d, A, trial, trust)
                ok, step = self._accepts(trial, f, c, nu, predicted)
            if not ok:
                trust = np.abs(d).max() / 4
                if trust < self.XTOL:
                    return "stopped: the trust region collapsed (no step improves the merit function)"
                continue
            f1, g1, c1, A1 = step
            s_, y = d, (g1 - A1.T @ mult) - (g - A.T @ mult)
            Bs = B @ s_
            sBs = s_ @ Bs
            theta = 1.0 if s_ @ y >= 0.2 * sBs else 0.8 * sBs / (sBs - s_ @ y)    # Powell's damping
            r = theta * y + (1 - theta) * Bs
            if sBs > 0 and s_ @ r > 0:
                B = B - np.outer(Bs, Bs) / sBs + np.outer(r, r) / (s_ @ r)
            actual = (f + nu * self._viol(c)) - (f1 + nu * self._viol(c1))
            if actual > 0.75 * predicted and np.abs(d).max() >= 0.99 * trust:
                trust = min(2 * trust, 0.5)
            z, pt, f, g, c, A = z + d, trial, f1, g1, c1, A1
            iterates.append(pt)
        return f"stopped: {max_iter} iterations" + self._at_kink(c, mult)

    def _accepts(self, trial, f, c, nu, predicted):
        if not self.usable(trial):
            return False, None
        step = self.model(trial)
        actual = (f + nu * self._viol(c)) - (step[0] + nu * self._viol(step[2]))
        return actual >= 1e-4 * predicted, step

    def _correct(self, z, d, A, trial, trust) -> tuple[Point, np.ndarray]:
        """A second-order correction: the step moved back onto the constraints it violates (their
        linearisation's least-norm move), so that a curved constraint does not reject it."""
        c = self.model(trial)[2]
        bad = c < -CONSTRAINT_TOL
        if not bad.any():
            return trial, d
        d2 = np.clip(d - np.linalg.lstsq(A[bad], c[bad], rcond=None)[0], -z, 1.0 - z)
        if np.abs(d2).max() > 1.5 * trust:
            return trial, d
        return self.point(z + d2), d2

    def _at_kink(self, c, mult) -> str:
        k0 = len(self.cons)
        at = [k for k in range(len(c) - k0) if c[k0 + k] <= 1e-6 and mult[k0 + k] > 1e-9]
        return "" if not at else (" at a kink of the metrics, where " +
                                  " and ".join(self.branch.describe(k) for k in at) +
                                  " (beyond it the gradients change)")

    def _converged(self, c, mult) -> str:
        kink = self._at_kink(c, mult)
        return ("converged" + kink if kink else
                "converged: no step of the quadratic model improves the objective within the constraints")


def _where(pt: Point) -> str:
    return ", ".join(f"{k} = {v:.6g}" for k, v in pt.values.items())


def refine_front(study: Study, table, front: list[int], objective: str | None = None,
                 max_iter: int = 30) -> list[Refinement]:
    """:func:`refine` from every design of the front in turn."""
    return [refine(study, table, i, objective, max_iter) for i in front]


__all__ = ["Point", "Refinement", "continuous_space", "equilibrium_solves", "refine", "refine_front", "violation"]
