"""The report stage of Study I against its 100 evaluations (issue 13).

Times, in one run on the same machine, for ``sweeps/pulley_ratio.yaml``:

1. the evaluations: the 100 designs' analyses in a plain loop (nothing stored), as in
   ``bench_sweep.py``;
2. the decision stage: ``finish_study`` on the sweep's table (constraints, front, knee,
   recommended designs, reference designs, and the drawings' data of the recommended designs:
   it solves their fields; their exact sensitivities and, with the study's ``tolerances:``
   block, their Monte Carlo tolerance analyses), which the sweep runs at its end;
3. the report stage: ``write_report`` (figures, templates, report.md and report.html); it solves
   nothing.  The first call in the process includes importing matplotlib and Jinja2, as a command
   line run does; the others are warm.

The target: the report stage takes less time than the evaluations.  Each measurement is repeated
and interleaved (evaluations, decision, report, evaluations, ...), so machine noise hits all alike;
the best of the repeats is printed, and the cold first report.

    python benchmarks/bench_report.py [--repeat 3]
"""

from __future__ import annotations

import argparse
import shutil
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

sys.path.insert(0, str(ROOT / "benchmarks"))

from bench_sweep import plain_loop as evaluations  # noqa: E402  (the analyses alone, as bench_sweep times them)

from finger_opt.studies.spec import load_study  # noqa: E402
from finger_opt.studies.sweep import run_sweep  # noqa: E402


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--study", default=str(ROOT / "sweeps" / "pulley_ratio.yaml"))
    args = ap.parse_args()
    from finger_opt.studies.finish import VIEWS_DIR, finish_study

    study = load_study(args.study)
    tmp = Path(tempfile.mkdtemp(prefix="bench-report-"))
    try:
        evaluations(study)  # warm: kernels compiled and loaded
        out = run_sweep(study, tmp, progress=False, views=False, restart=True)
        params = [p.path for p in study.parameters]
        grids = {p.path: [float(v) for v in g] for p, g in zip(study.parameters, study.grids)}
        table = out.table.drop(columns=["feasible", "violation", "pareto", "count"])
        evals, decides, reports, cold = [], [], [], None
        for _ in range(args.repeat):
            evals.append(evaluations(study))
            shutil.rmtree(out.folder / VIEWS_DIR, ignore_errors=True)
            t0 = time.perf_counter()
            finish_study(study, out.folder, table, params, grids=grids, progress=False)
            decides.append(time.perf_counter() - t0)
            t0 = time.perf_counter()
            from finger_opt.report.study import write_report

            write_report(out.folder)
            dt = time.perf_counter() - t0
            if cold is None:
                cold = dt
            else:
                reports.append(dt)
        rec = (out.folder / "recommended.csv").read_text().count("\n") - 1
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    ev, de = min(evals), min(decides)
    warm = min(reports) if reports else cold
    n = study.n_points
    print(f"{study.name}: {n} designs, {rec} recommended (best of {args.repeat}; the first report cold)")
    print(f"{'':44}{'total [s]':>10}")
    print(f"{'evaluations (plain loop of the analyses)':44}{ev:>10.2f}")
    print(f"{'decision stage (front, references, views)':44}{de:>10.2f}")
    print(f"{'report stage, first in the process':44}{cold:>10.2f}")
    print(f"{'report stage, warm':44}{warm:>10.2f}")
    print(f"report stage / evaluations (target < 1): cold {cold / ev:.2f}, warm {warm / ev:.2f}")


if __name__ == "__main__":
    main()
