"""Monte Carlo over a design's tolerances: sampled designs solved in batches.

Each sample moves the tolerance coordinates (:mod:`.tolerance`) by a random deviation and so the
problem's SI state along their directions — exactly, because the conversion from the file's
numbers to SI is affine (:mod:`.sensitivity`).  The sampled fingers are solved together in one
call of the batch solver (:func:`~finger_opt.statics.equilibrium.solve_equilibria`: one design
per row) per finger, at the reference object position, and for metrics that need it over the
field grid as well; each sample's metrics are then the registry's own functions, run on a
:func:`sample_evaluation` that holds the sample's problem and its batch's equilibria (so a
Monte Carlo value is what a study would record for that design, not a re-implementation).
"""

from __future__ import annotations

import dataclasses
import time
from collections import Counter
from dataclasses import dataclass, field

import numpy as np

from ..analyses.field import CHUNK, ForceField, combine, concat
from ..model.hand import Hand
from ..objectives.evaluation import DesignEvaluation
from ..objectives.registry import Infeasible, MetricRef
from ..objectives.state import design_from_state, problem_state
from ..statics.equilibrium import solve_equilibria

# metrics whose value needs the force field of every sample (the rest use the reference equilibria)
FIELD_METRICS = ("max_pull_in_N",)


def sample_evaluation(problem, kind: str, equilibrium=None, reference=None, forces=None, lock=None) -> DesignEvaluation:
    """A sampled design's evaluation, seeded with what its batch solved (the rest it solves itself).

    Parameters
    ----------
    problem : FingerProblem or HandProblem
        The sample's problem (SI), built from its state.
    kind : {'finger', 'hand'}
    equilibrium : Equilibrium, optional
        Finger problems: the sample's equilibrium.
    reference : HandForces, optional
        Hand problems: the sample's equilibria at the pull-in position.
    forces : ForceField, optional
        Hand problems: its force field (for the metrics that need one).
    lock : list of Equilibrium, optional
        Per finger, the equilibrium its brakes lock at (None: solved when a metric asks).
    """
    ev = DesignEvaluation.of({}, kind, "<Monte Carlo sample>", problem=problem)
    # the evaluation's cached analyses, set to the batch's (the metrics read them as they would
    # read their own solves)
    seeds = {"equilibrium_result": equilibrium, "reference_equilibria": reference, "field": forces}
    ev.__dict__.update({k: v for k, v in seeds.items() if v is not None})
    ev.lock_equilibria = lock
    return ev


@dataclass
class SampleValues:
    """Metric values of sampled designs.

    Attributes
    ----------
    values : dict
        Metric label → (N,) values (NaN where the sample has none).
    reasons : dict
        Metric label → Counter of why samples had no value.
    solves : int
        Equilibrium solves (finger × object position) in the batches.
    seconds : float
    """

    values: dict
    reasons: dict
    solves: int = 0
    seconds: float = 0.0
    invalid: Counter = field(default_factory=Counter)


def deviations(widths, count: int, distribution: str, sigmas: float, seed: int) -> np.ndarray:
    """(count, k) random deviations: uniform over ±widths, or normal with ±width = ``sigmas`` σ."""
    rng = np.random.default_rng(seed)
    w = np.asarray(widths, float)
    if distribution == "normal":
        return rng.normal(0.0, 1.0, (count, w.size)) * (w / sigmas)
    return rng.uniform(-1.0, 1.0, (count, w.size)) * w


def sample_problem(p, kind: str, state, row: np.ndarray):
    """The problem of one state row, or ``(None, why)``."""
    fs = state.finger_slices()
    sh = state.shared_slices()
    center = row[sh["center"]]
    radius = float(row[sh["radius"]])
    if not radius > 0:
        return None, "the object radius is not positive"
    common = {
        "object": dataclasses.replace(p.object, radius=radius, center=center.copy()),
        "tendon": float(row[sh["tendon"]]),
    }
    if not common["tendon"] >= 0:
        return None, "the tendon tension is negative"
    if p.brakes is not None and state.loads.size:
        loads = row[sh["loads"]]
        cases = [
            dataclasses.replace(c, gamma=float(loads[2 + 2 * k]), mu=float(loads[3 + 2 * k]))
            for k, c in enumerate(p.brakes.load_cases)
        ]
        common["brakes"] = dataclasses.replace(p.brakes, gamma=float(loads[0]), mu=float(loads[1]), load_cases=cases)
    if kind == "finger":
        d, lk, why = design_from_state(p.design, row[fs[0]], p.locked)
        return (None, why) if why else (dataclasses.replace(p, design=d, locked=lk, **common), "")
    fingers, locks = [], []
    for i, (d0, lk0) in enumerate(zip(p.hand.fingers, p.hand.locked)):
        d, lk, why = design_from_state(d0, row[fs[i]], lk0)
        if why:
            return None, f"finger {i + 1}: {why}"
        fingers.append(d)
        locks.append(lk)
    return dataclasses.replace(p, hand=Hand(tuple(fingers), tuple(locks)), **common), ""


def _solve(designs, objs, tendons, locked, bar) -> object:
    """One batch per chunk of rows (each row its own design), concatenated."""
    parts = []
    for a in range(0, len(designs), CHUNK):
        b = min(len(designs), a + CHUNK)
        parts.append(solve_equilibria(designs[a:b], objs[a:b], tendons[a:b], locked=locked[a:b]))
        if bar is not None:
            bar.update(b - a)
    return concat(parts)


def evaluate_states(
    problem, kind: str, states: np.ndarray, metrics: list[MetricRef], progress: bool | None = None
) -> SampleValues:
    """Every metric of the designs whose SI states are the rows of ``states`` (N, len(state)).

    The equilibria are solved in batches (one per finger); brake metrics lock at them; metrics
    needing a force field get every sample's field in the same batches.
    """
    t0 = time.perf_counter()
    state = problem_state(problem, kind)
    N = states.shape[0]
    built, why = [], Counter()
    for k in range(N):
        sp, reason = sample_problem(problem, kind, state, states[k])
        built.append(sp)
        if sp is None:
            why[f"invalid design: {reason}"] += 1
    ok = np.array([b is not None for b in built])
    idx = np.flatnonzero(ok)
    fingers = [built[k].designs for k in idx]
    locks = [built[k].locks for k in idx]
    F = len(fingers[0]) if idx.size else 0
    objs = np.array([[*built[k].object_center, built[k].object_radius] for k in idx]).reshape(-1, 3)
    tens = np.array([built[k].tendon for k in idx])
    need_field = kind == "hand" and any(m.metric.name in FIELD_METRICS for m in metrics)
    grid = None
    if need_field:
        X, Y = np.meshgrid(problem.xs, problem.ys)
        grid = np.c_[X.ravel(), Y.ravel()]
    G = 0 if grid is None else grid.shape[0]
    total = idx.size * F * (1 + G)
    bar = None
    if progress or (progress is None and total > 4000):
        from tqdm import tqdm

        bar = tqdm(total=total, unit="solve", desc="Monte Carlo", leave=False, disable=None)
    try:
        batches = [
            _solve([f[i] for f in fingers], objs, tens, np.array([lk[i] for lk in locks]).reshape(idx.size, -1), bar)
            for i in range(F)
        ]
        fields = None
        if need_field:
            fb = []
            for i in range(F):
                ds = [f[i] for f in fingers for _ in range(G)]
                o = np.c_[np.tile(grid, (idx.size, 1)), np.repeat(objs[:, 2], G)]
                lk = np.repeat(np.array([lk[i] for lk in locks]).reshape(idx.size, -1), G, axis=0)
                fb.append(_solve(ds, o, np.repeat(tens, G), lk, bar))
            fields = combine(fb, np.tile(grid, (idx.size, 1)))
    finally:
        if bar is not None:
            bar.close()
    values = {m.label: np.full(N, np.nan) for m in metrics}
    reasons = {m.label: Counter() for m in metrics}
    hf = combine(batches, objs[:, :2]) if kind == "hand" and idx.size else None
    no_locks = kind == "hand" and all(np.isnan(np.asarray(lk, float)).all() for lk in problem.hand.locked)
    for j, k in enumerate(idx):
        if kind == "finger":
            eq = batches[0].point_result(j)
            ev = sample_evaluation(built[k], kind, equilibrium=eq, lock=[eq])
        else:
            ref = hf.rows([j])
            forces = None
            if fields is not None:
                rows = np.arange(j * G, (j + 1) * G)
                forces = ForceField(
                    problem.xs, problem.ys, built[k].object_radius, built[k].tendon, fields.rows(rows), 0.0
                )
            lock = [b.point_result(0) for b in ref.batches] if no_locks else None
            ev = sample_evaluation(built[k], kind, reference=ref, forces=forces, lock=lock)
        for m in metrics:
            try:
                values[m.label][k] = float(m(ev))
            except Infeasible as exc:
                reasons[m.label][str(exc)] += 1
    for m in metrics:
        reasons[m.label].update(why)
    return SampleValues(values, reasons, int(total), time.perf_counter() - t0, why)


__all__ = ["FIELD_METRICS", "SampleValues", "deviations", "evaluate_states", "sample_evaluation", "sample_problem"]
