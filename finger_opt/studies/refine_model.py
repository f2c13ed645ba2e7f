"""The refinement's model of a study's designs: evaluated points and the trust-region SQP.

:class:`DesignPoints` evaluates designs at continuous parameter values — the metrics the
refinement uses, their exact gradients, and the reference equilibria's forces, gaps, stop
torques and angles — and counts evaluations and equilibrium solves; :class:`Branch` turns the
start design's active sets into smooth constraints (the start's piece of the metrics);
:class:`TrustRegionSQP` improves the objective under them.  :mod:`.refine` drives it.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import ClassVar

import numpy as np

from ..errors import ConfigError
from ..model.design import design_size, design_slices
from ..objectives.evaluation import DesignEvaluation
from ..objectives.gradients import GradientContext, metric_gradient
from ..objectives.registry import Infeasible
from ..statics.sensitivity import output_slices
from .sensitivity import directions
from .spec import Study

# A constraint met to this fraction of its bound is met (the equilibria's own accuracy is ~1e-12).
CONSTRAINT_TOL = 1e-10


class RefinementStop(Exception):
    """The refinement stops here; ``str`` says why."""


@dataclass
class Point:
    """One evaluated design of the refinement."""

    values: dict  # the continuous parameters
    metrics: dict  # every study metric (None without a value)
    gradient: dict  # label → (m,) derivative in the continuous parameters, for those used
    status: str = "ok"
    reason: str = ""
    solves: int = 0
    branch: list = field(default_factory=list)
    ev: object = field(default=None, repr=False)


def equilibrium_solves(ev: DesignEvaluation) -> int:
    """How many finger equilibria the analyses a design's evaluation computed took."""
    done = ev.__dict__
    if "problem" not in done:
        return 0
    F = len(getattr(ev.problem, "designs", ()))
    n = int("equilibrium_result" in done) + (F if "reference_equilibria" in done else 0)
    if "field" in done:
        n += F * int(done["field"].forces.points.shape[0])
    if "brakes" in done:
        n += F
    if "pullout_run" in done:
        n += F * int(done["pullout_run"].evaluations)
    return n


class DesignPoints:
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
            ev = DesignEvaluation.of(data, self.study.kind, "<refinement>")
            _ = ev.problem  # parse (an invalid design raises here)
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
                grad[m.label] = (
                    g.derivative()[0]
                    if ok.all()
                    else (
                        f"{m.label} is not differentiable in {', '.join(p for p, d in zip(self.params, ok) if not d)}"
                        + (f" ({'; '.join(g.kinks)})" if g.kinks else "")
                    )
                )
            branch = branch_values(ctx)
        pt = Point(
            vals, metrics, grad, "ok" if not why else "no value", "; ".join(why), equilibrium_solves(ev), branch, ev
        )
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
        pt.ev = None  # done with its analyses: free them
        return pt


def branch_values(ctx) -> list:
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
        out.append(
            {
                "active": {c.phalanx - 1 for c in eq.contacts},
                "at_limit": list(eq.at_limit),
                "locked": np.asarray(eq.locked, bool),
                "lower": (d.lower, F[design_slices(n)["lower"]]),
                "upper": (d.upper, F[k : k + n]),
                **{key: (o.value[s[key]], D[s[key]]) for key in ("lam", "gap", "tau", "q")},
            }
        )
    return out


class Branch:
    """The start's piece of the metrics as smooth inequalities ``c ≥ 0`` (one per contact and joint).

    On the start's piece: an active contact's force, an open contact's gap, a held joint's stop
    torque (in its stop's sense) and a free joint's room to each limit stay ≥ 0.  Beyond it
    (the contact opened or closed, the joint left or reached its stop) the same constraint is the
    negative of the quantity that then grows from zero (the gap, the force, the room, the torque),
    so each is continuous across the kink and < 0 past it: the refinement stays on the start's
    piece, where the gradients hold, and says which one stops it.
    """

    SCALE: ClassVar[dict] = {"lam": 1e-2, "gap": 1e-3, "tau": 1e-3, "q": 1e-2}  # N, m, N·m, rad

    def __init__(self, start: list):
        self.items = []  # (finger, kind, index, side)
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
            if side:  # active at the start: its force, or minus the gap it opened
                return (
                    (lam[0][i] / S["lam"], lam[1][i] / S["lam"])
                    if now
                    else (-gap[0][i] / S["gap"], -gap[1][i] / S["gap"])
                )
            return (
                (gap[0][i] / S["gap"], gap[1][i] / S["gap"])
                if not now
                else (-lam[0][i] / S["lam"], -lam[1][i] / S["lam"])
            )
        s = 1.0 if side == "upper" else -1.0
        lim = b[side]
        room = (s * (lim[0][i] - q[0][i]) / S["q"], s * (lim[1][i] - q[1][i]) / S["q"])
        torque = (s * tau[0][i] / S["tau"], s * tau[1][i] / S["tau"])
        held = b["at_limit"][i] == side
        if kind == "stop":  # held at the start: its torque in the stop's sense, or minus the room it left
            return torque if held else (-room[0], -room[1])
        return room if not held else (-torque[0], -torque[1])

    def values(self, pt: Point) -> tuple[np.ndarray, np.ndarray]:
        """``(c (k,), dc/dp (k, m))`` at a design (its own equilibria)."""
        if len(pt.branch) != self.fingers:
            raise RefinementStop(f"no equilibrium to follow at {where(pt)}")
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


class TrustRegionSQP:
    """The refinement on parameters scaled to [0, 1]: a trust-region SQP with an ℓ1 merit function.

    Each iteration solves the quadratic model (damped BFGS of the Lagrangian, exact gradients)
    under the linearised constraints — the ε-constraints, the study's, and the start's piece
    (:class:`_Branch`) — the bounds and the trust region, by CasADi's qrqp, and accepts the step where
    the merit ``f + ν Σ max(0, −c)`` falls by a fair part of what the model predicts (with one
    second-order correction onto a curved constraint first).  SLSQP or trust-constr alone on the
    whole problem take their first step across a kink of Study I's metrics, or wander off along
    the barrier, which is why the outer iteration is written here.
    """

    TRUST = 0.05  # first trust radius, in the scaled box
    XTOL = 1e-7  # smallest step [scaled]

    def __init__(self, designs, lo, hi, obj, sign, cons, p0):
        self.designs, self.lo, self.obj, self.sign, self.cons = designs, lo, obj, sign, cons
        self.span = np.where(hi > lo, hi - lo, 1.0)
        self.f_scale = max(abs(p0.metrics[obj]), 1e-9)
        # each constraint in units of its bound (of the start's value where the bound is 0)
        self.c_scale = [max(abs(b), abs(p0.metrics[lab] or 0.0), 1e-9) for lab, _, b, _ in cons]
        self.branch = Branch(p0.branch)
        self._solver = None

    def point(self, z) -> Point:
        return self.designs(self.lo + np.clip(z, 0.0, 1.0) * self.span)

    def _grad(self, pt: Point, label: str) -> np.ndarray:
        g = pt.gradient.get(label)
        if g is None or isinstance(g, str):
            raise RefinementStop(f"at {where(pt)}, {g or f'{label} has no gradient'}")
        return g * self.span

    def usable(self, pt) -> bool:
        return pt.status == "ok" and all(
            pt.metrics.get(lab) is not None for lab in [self.obj, *(c[0] for c in self.cons)]
        )

    def model(self, pt):
        """``f, ∇f`` (minimised, scaled) and ``c, ∇c`` (≥ 0 where met) of every constraint."""
        f = -self.sign * pt.metrics[self.obj] / self.f_scale
        g = -self.sign * self._grad(pt, self.obj) / self.f_scale
        c = [
            (1.0 if s == "min" else -1.0) * (pt.metrics[lab] - b) / cs
            for (lab, s, b, _), cs in zip(self.cons, self.c_scale)
        ]
        A = [
            (1.0 if s == "min" else -1.0) * self._grad(pt, lab) / cs
            for (lab, s, b, _), cs in zip(self.cons, self.c_scale)
        ]
        bc, bA = self.branch.values(pt)
        if not np.isfinite(bA).all():
            raise RefinementStop(
                f"an equilibrium is not differentiable at {where(pt)} (a contact or stop without force)"
            )
        return f, g, np.r_[np.array(c), bc], np.vstack([np.array(A).reshape(len(c), -1), bA * self.span])

    @staticmethod
    def _viol(c) -> float:
        return float(np.sum(np.maximum(0.0, -c)))

    def _qp(self, z, g, B, c, A, trust):
        """The step of the quadratic model under the linearised constraints, the bounds and the trust
        region, and the constraints' multipliers (≥ 0), by CasADi's active-set QP solver (qrqp).
        Each constraint row is scaled to a unit gradient (the forces' and gaps' rows differ by
        orders of magnitude); where the linearisation cannot be met within the region, the step
        that violates it least."""

        norm = np.maximum(np.linalg.norm(A, axis=1), 1e-300)
        An, cn = A / norm[:, None], c / norm
        # the same constraint twice (a symmetric hand's two fingers, an ε-constraint and a study
        # constraint on one metric) makes the active set singular: keep one of each
        _, first = np.unique(np.round(np.c_[An, cn], 10), axis=0, return_index=True)
        keep = np.sort(first)
        mult = np.zeros(len(c))
        # the quasi-Newton model kept positive definite (eigenvalues ≥ 1e-8 of the largest): a
        # nearly singular one (curvature learnt along a constraint only) stalls the QP solver
        w, V = np.linalg.eigh(0.5 * (B + B.T))
        Bpd = (V * np.maximum(w, 1e-8 * max(float(w.max()), 1e-12))) @ V.T
        d, m, ok = self._qp_unique(z, g, Bpd, cn[keep], An[keep], trust)
        if not ok:  # retry with the model's curvature forgotten
            d, m, ok = self._qp_unique(z, g, np.eye(z.size) * max(float(w.max()), 1e-12), cn[keep], An[keep], trust)
        if not ok:
            d, m = self._restore(z, cn[keep], An[keep], trust)
        mult[keep] = m / norm[keep]
        return d, mult

    def _qp_unique(self, z, g, B, c, A, trust):
        import casadi as ca

        key = (z.size, len(c))
        if self._solver is None or self._solver[0] != key:
            sp = {"h": ca.Sparsity.dense(z.size, z.size), "a": ca.Sparsity.dense(len(c), z.size)}
            self._solver = (
                key,
                ca.conic(
                    "refine_qp",
                    "qrqp",
                    sp,
                    {"print_iter": False, "print_header": False, "print_info": False, "error_on_fail": False},
                ),
            )
        S = self._solver[1]
        lo, hi = np.maximum(-z, -trust), np.minimum(1.0 - z, trust)
        r = S(h=B, g=g, a=A, lba=-c, uba=np.full(len(c), np.inf), lbx=lo, ubx=hi)
        if not S.stats()["success"]:
            return np.zeros_like(z), np.zeros(len(c)), False
        d = np.clip(np.asarray(r["x"]).ravel(), lo, hi)
        return d, np.maximum(-np.asarray(r["lam_a"]).ravel(), 0.0), True

    def _restore(self, z, c, A, trust):
        """The step that violates the linearised constraints least (a QP in the step and slacks s ≥ 0)."""
        import casadi as ca

        lo, hi = np.maximum(-z, -trust), np.minimum(1.0 - z, trust)
        m, n = len(c), z.size
        sp = {"h": ca.Sparsity.dense(n + m, n + m), "a": ca.Sparsity.dense(m, n + m)}
        R = ca.conic(
            "refine_restore",
            "qrqp",
            sp,
            {"print_iter": False, "print_header": False, "print_info": False, "error_on_fail": False},
        )
        H = np.diag(np.r_[np.full(n, 1e-9), np.ones(m)])
        r = R(
            h=H,
            g=np.zeros(n + m),
            a=np.c_[A, np.eye(m)],
            lba=-c,
            uba=np.full(m, np.inf),
            lbx=np.r_[lo, np.zeros(m)],
            ubx=np.r_[hi, np.full(m, np.inf)],
        )
        return np.clip(np.asarray(r["x"]).ravel()[:n], lo, hi), np.zeros(m)

    def solve(self, z, max_iter: int, iterates: list) -> str:
        pt = self.point(z)
        f, g, c, A = self.model(pt)
        B = np.eye(z.size) * max(float(np.abs(g).max()), 1e-12) / self.TRUST
        trust, nu, mult, short = self.TRUST, 1.0, np.zeros(len(c)), 0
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
            theta = 1.0 if s_ @ y >= 0.2 * sBs else 0.8 * sBs / (sBs - s_ @ y)  # Powell's damping
            r = theta * y + (1 - theta) * Bs
            if sBs > 0 and s_ @ r > 0:
                B = B - np.outer(Bs, Bs) / sBs + np.outer(r, r) / (s_ @ r)
            actual = (f + nu * self._viol(c)) - (f1 + nu * self._viol(c1))
            if actual > 0.75 * predicted and np.abs(d).max() >= 0.99 * trust:
                trust = min(2 * trust, 0.5)
            # steps far inside the trust region, again and again: the model's curvature is too
            # large (learnt near a kink); start it afresh at the gradient's scale
            short = short + 1 if np.abs(d).max() < 0.01 * trust else 0
            if short >= 3:
                B, short = np.eye(z.size) * max(float(np.abs(g1).max()), 1e-12) / trust, 0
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
        return (
            ""
            if not at
            else (
                " at a kink of the metrics, where "
                + " and ".join(self.branch.describe(k) for k in at)
                + " (beyond it the gradients change)"
            )
        )

    def _converged(self, c, mult) -> str:
        kink = self._at_kink(c, mult)
        return (
            "converged" + kink
            if kink
            else "converged: no step of the quadratic model improves the objective within the constraints"
        )


def where(pt: Point) -> str:
    return ", ".join(f"{k} = {v:.6g}" for k, v in pt.values.items())


__all__ = [
    "CONSTRAINT_TOL",
    "Branch",
    "DesignPoints",
    "Point",
    "RefinementStop",
    "TrustRegionSQP",
    "branch_values",
    "equilibrium_solves",
    "where",
]
