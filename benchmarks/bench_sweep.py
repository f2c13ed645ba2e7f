"""Sweep overhead and Study I wall time (issue 6 §8).

Times, in one run on the same machine:

1. the analyses alone: every grid point of ``sweeps/pulley_ratio.yaml`` evaluated in a plain loop
   (``evaluate(study.point_problem(values), ...)``), nothing stored;
2. the sweep: ``run_sweep`` with the default settings (embedded SQLite store, one worker,
   tables written), without the report; and the same with the analyses replaced by a
   constant result (what the sweep machinery itself costs);
3. the whole command as a user runs it: ``finger-opt sweep sweeps/pulley_ratio.yaml``
   (new process, store, tables, plots and report).

The overhead is (2 − 1) / 1 between separate runs (noisy on a shared machine: ±5 %), and, free of
that noise, within one sweep: its wall time minus the time spent inside the analyses (the per-design
``seconds`` it records), over the latter.  The target is under 10 %.  Study I's target: under 2 minutes.

    python benchmarks/bench_sweep.py [--repeat 3]
"""

from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from finger_opt.objectives.evaluation import evaluate  # noqa: E402
from finger_opt.studies.spec import load_study  # noqa: E402
from finger_opt.studies.sweep import run_sweep  # noqa: E402


def plain_loop(study) -> float:
    t0 = time.perf_counter()
    for _, values in study.points():
        evaluate(study.point_problem(values), study.kind, study.metrics)
    return time.perf_counter() - t0


def sweep(study, root) -> tuple[float, float]:
    """Wall time of the sweep, and the part of it spent inside the analyses (Σ per-design seconds)."""
    t0 = time.perf_counter()
    out = run_sweep(study, root, progress=False, views=False, restart=True)
    return time.perf_counter() - t0, float(out.table["seconds"].sum())


def machinery(study, root, repeat: int) -> float:
    """Wall time of the sweep with the analyses replaced by a constant result (best of ``repeat``).

    What remains is what a sweep adds per design: applying the parameters, hashing the design,
    claiming and storing it, the progress bar, the tables.
    """
    import finger_opt.studies.runner as runner
    from finger_opt.studies import parameters as P

    real = runner.evaluate_payload

    def constant(payload, values):
        data = P.apply(payload["base"], payload["kind"], values, payload.get("base_travel") or None)
        return {
            "values": {m: 1.0 for m in payload["metrics"]},
            "status": "ok",
            "reason": "",
            "seconds": 0.0,
            "hash": P.config_hash(data),
        }

    runner.evaluate_payload = constant
    try:
        times = []
        for _ in range(repeat):
            t0 = time.perf_counter()
            run_sweep(study, root, progress=False, views=False, restart=True)
            times.append(time.perf_counter() - t0)
        return min(times)
    finally:
        runner.evaluate_payload = real


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--study", default=str(ROOT / "sweeps" / "pulley_ratio.yaml"))
    args = ap.parse_args()
    study = load_study(args.study)
    tmp = Path(tempfile.mkdtemp(prefix="bench-sweep-"))
    try:
        plain_loop(study)  # warm: kernels compiled and loaded
        loops, sweeps, inside = [], [], []
        for _ in range(args.repeat):  # interleaved, so machine noise hits both alike
            loops.append(plain_loop(study))
            wall, analyses = sweep(study, tmp)
            sweeps.append(wall)
            inside.append((wall - analyses) / analyses)
        lo, sw = min(loops), min(sweeps)
        mach = machinery(study, tmp / "machinery", args.repeat)
        env = dict(os.environ, PYTHONPATH=str(ROOT))
        t0 = time.perf_counter()
        subprocess.run(
            [sys.executable, "-m", "finger_opt", "sweep", args.study, "--results-dir", str(tmp / "cli"), "--restart"],
            check=True,
            capture_output=True,
            env=env,
        )
        cli = time.perf_counter() - t0
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    n = study.n_points
    print(f"{study.name}: {n} designs, metrics {', '.join(m.label for m in study.metrics)} (best of {args.repeat})")
    print(f"{'':34}{'total [s]':>10}{'per design [ms]':>17}")
    print(f"{'analyses alone (plain loop)':34}{lo:>10.2f}{lo / n * 1e3:>17.1f}")
    print(f"{'sweep (store + tables, 1 worker)':34}{sw:>10.2f}{sw / n * 1e3:>17.1f}")
    print(f"{'finger-opt sweep (all, + report)':34}{cli:>10.2f}{cli / n * 1e3:>17.1f}")
    print(f"{'sweep machinery, analyses no-op':34}{mach:>10.2f}{mach / n * 1e3:>17.1f}")
    print("sweep overhead beyond the analyses (target < 10 %):")
    print(f"  machinery / analyses alone:                 {mach / lo * 100:5.1f} %")
    print(f"  within one sweep (wall − Σ analysis time):  {sorted(inside)[len(inside) // 2] * 100:5.1f} % (median)")
    print(f"  between the separate runs above:            {(sw - lo) / lo * 100:+5.1f} % (machine noise ±15 %)")
    print(f"whole command: {cli:.1f} s for {n} designs (target < 120 s)")


if __name__ == "__main__":
    main()
