"""Tolerance Monte Carlo: the batch solver against a loop of single solves, side by side (issue 18).

Two designs, N samples each (default 2000, the tolerances' own distribution and seed):

* the §4.4 pinch (``problems/aukes2014_pinch.yaml``, one finger) under the tolerances below
  (links ±0.2 mm, the first pulley ±0.05 mm, spring 5 %, preloads ±1°, the object's height
  ±0.5 mm, tendon 2 %), its smooth finger metrics;
* Study I's knee (``sweeps/pulley_ratio.yaml --from knee``, two fingers) under the study's own
  ``tolerances:`` block, the study's metrics (``max_pull_in_N`` needs each sample's force field).

The batch is :func:`finger_opt.studies.montecarlo.evaluate_states` (every sample's equilibria in
one call of the batch solver per finger), what ``finger-opt tolerance`` runs.  The baseline is a
loop over the same samples, each design solved on its own (:func:`sample_evaluation` with nothing
seeded: the metrics' own solves, as a study evaluates a point), on the first ``--loop`` samples
(the whole N with ``--loop N``); its time for N is that rate times N.  The loop's values are
checked against the batch's (they are the same designs).

    python benchmarks/bench_tolerance.py [--samples 2000] [--loop 200] [--results-dir DIR]
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import numpy as np
import yaml

from finger_opt.config.tolerances import TolerancesSpec
from finger_opt.objectives.evaluation import DesignEvaluation
from finger_opt.objectives.registry import Infeasible, resolve
from finger_opt.studies.montecarlo import (
    deviations,
    evaluate_states,
    sample_evaluation,
    sample_problem,
)
from finger_opt.studies.refine import study_design
from finger_opt.studies.spec import load_study
from finger_opt.studies.sweep import run_sweep
from finger_opt.studies.tolerance import coordinates, resolve_tolerances

ROOT = Path(__file__).resolve().parents[1]
PINCH_TOLERANCES = {
    "finger.links_mm": 0.2,
    "finger.pulley_radii_mm[0]": 0.05,
    "finger.stiffness_Nm_per_rad": "5%",
    "finger.preload_deg": 1.0,
    "object.center_mm[1]": 0.5,
    "tendon_N": "2%",
}
PINCH_METRICS = [
    "tip_force_N",
    "contact_force_N",
    "brake_torque_Nm[1]",
    "brake_torque_Nm[2]",
    "brake_torque_Nm[3]",
    "tendon_travel_mm",
]


def knee(results_dir: str | None):
    """Study I's knee: its problem mapping, metrics and tolerances (the sweep run afresh without results)."""
    study = load_study(ROOT / "sweeps" / "pulley_ratio.yaml")
    with tempfile.TemporaryDirectory() as tmp:
        root = Path(results_dir) if results_dir else Path(tmp)
        if not results_dir:
            run_sweep(study, root, progress=False, views=False, restart=True)
        idx, values = study_design(study, root / study.name, "knee")
    label = f"Study I's knee (design {idx}: " + ", ".join(f"{k} = {v:g}" for k, v in values.items()) + ")"
    return label, study.point_problem(values), "hand", list(study.metrics), study.tolerances


def compare(label, data, kind, refs, spec, samples: int, loop: int) -> None:
    tols = resolve_tolerances(spec, data, kind)
    co = coordinates(data, kind, tols)
    dev = deviations(co.widths, samples, spec.distribution, spec.sigmas, spec.seed)
    states = co.dirs.state.vector()[None] + dev @ co.dirs.matrix.T
    problem = DesignEvaluation.of(data, kind).problem
    evaluate_states(problem, kind, states[:2], refs, progress=False)  # the kernels built (once a machine)
    t0 = time.perf_counter()
    batch = evaluate_states(problem, kind, states, refs, progress=False)
    t_batch = time.perf_counter() - t0
    L = min(loop, samples)
    worst = 0.0
    t0 = time.perf_counter()
    for k in range(L):
        sp, _ = sample_problem(problem, kind, co.dirs.state, states[k])
        if sp is None:
            continue
        ev = sample_evaluation(sp, kind)  # nothing seeded: each design solves on its own
        for r in refs:
            try:
                v = float(r(ev))
            except Infeasible:
                v = np.nan
            b = batch.values[r.label][k]
            if np.isfinite(v) or np.isfinite(b):
                worst = max(worst, abs(v - b) / max(abs(b), 1e-12) if np.isfinite(v) and np.isfinite(b) else np.inf)
    t_loop = time.perf_counter() - t0
    per = t_loop / L
    print(
        f"\n{label}: {len(co.names)} toleranced quantities, {samples} samples ({spec.distribution}, seed "
        f"{spec.seed}), metrics {', '.join(r.label for r in refs)}"
    )
    print(
        f"  batch solver (finger-opt tolerance's Monte Carlo): {t_batch:8.2f} s   ({batch.solves} equilibrium "
        f"solves, {1e3 * t_batch / samples:.2f} ms a sample)"
    )
    how = "timed over all of them" if L == samples else f"timed over the first {L}, × {samples / L:g}"
    print(
        f"  loop of single solves:                            {per * samples:8.2f} s   "
        f"({1e3 * per:.2f} ms a sample; {how})"
    )
    print(
        f"  ratio loop / batch: {per * samples / t_batch:.1f}   largest relative difference of the loop's values "
        f"from the batch's: {worst:.1e}"
    )


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--samples", type=int, default=2000)
    ap.add_argument("--loop", type=int, default=200, help="samples the loop is timed over (default 200)")
    ap.add_argument(
        "--results-dir",
        help="Study I's finished sweep is in DIR/pulley_ratio/ (default: swept afresh into a temporary folder)",
    )
    args = ap.parse_args()
    pinch = yaml.safe_load((ROOT / "problems" / "aukes2014_pinch.yaml").read_text())
    compare(
        "aukes2014_pinch.yaml (one finger)",
        pinch,
        "finger",
        [resolve(m, "finger", "bench") for m in PINCH_METRICS],
        TolerancesSpec(quantities=PINCH_TOLERANCES),
        args.samples,
        args.loop,
    )
    label, data, kind, refs, spec = knee(args.results_dir)
    compare(label, data, kind, refs, spec, args.samples, args.loop)


if __name__ == "__main__":
    main()
