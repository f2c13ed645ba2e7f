"""Single-equilibrium speed: finger-opt's solver against a per-point IPOPT baseline.

Both solve the same problem (the bundled §4.4 pinch and a few object
positions around it) after their models are built; IPOPT starts from the
open posture with tight tolerances.  Prints ms per solve, the ratio, and
checks that both find the same posture.

    python benchmarks/bench_equilibrium.py [--repeat 50]
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from baseline import ipopt_solver  # noqa: E402

from finger_opt.config.problem import load_problem
from finger_opt.model.design import design_vector
from finger_opt.statics.equilibrium import solve_equilibrium

ROOT = Path(__file__).resolve().parents[1]


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--repeat", type=int, default=30)
    args = ap.parse_args()
    prob = load_problem(ROOT / "problems" / "aukes2014_pinch.yaml")
    d = prob.design
    centres = [prob.object_center + np.array(off) * 1e-3 for off in [(0, 0), (-5, 0), (5, -5), (0, 10)]]
    S = ipopt_solver(d.n)
    dv = design_vector(d)
    # warm-up (builds and caches every Function)
    for c in centres:
        solve_equilibrium(d, c, prob.object_radius, prob.tendon)
    rows = []
    for c in centres:
        t0 = time.perf_counter()
        for _ in range(args.repeat):
            eq = solve_equilibrium(d, c, prob.object_radius, prob.tendon)
        t_fo = (time.perf_counter() - t0) / args.repeat
        p = np.r_[dv, c, prob.object_radius, prob.tendon]
        t0 = time.perf_counter()
        for _ in range(args.repeat):
            sol = S(x0=d.open_posture, p=p, lbx=d.lower, ubx=d.upper, lbg=0, ubg=np.inf)
        t_ip = (time.perf_counter() - t0) / args.repeat
        q_ip = np.asarray(sol["x"]).ravel()
        dq = np.max(np.abs(q_ip - eq.q)) if eq.converged else np.nan
        rows.append((c * 1e3, t_fo * 1e3, t_ip * 1e3, t_ip / t_fo, dq, S.stats()["success"]))
    print(
        f"single equilibrium, {d.n}-phalanx finger, object radius {prob.object_radius * 1e3:.0f} mm, "
        f"tendon {prob.tendon:g} N, {args.repeat} repeats"
    )
    print(f"{'object centre [mm]':>20} {'finger-opt [ms]':>16} {'IPOPT [ms]':>11} {'ratio':>7} {'max|dq| [rad]':>14}")
    for c, a, b, r, dq, ok in rows:
        note = "" if ok else "  (IPOPT failed)"
        print(f"{'(%.0f, %.0f)' % tuple(c):>20} {a:>16.2f} {b:>11.2f} {r:>7.2f} {dq:>14.1e}{note}")
    a = np.mean([r[1] for r in rows])
    b = np.mean([r[2] for r in rows])
    print(f"{'mean':>20} {a:>16.2f} {b:>11.2f} {b / a:>7.2f}")


if __name__ == "__main__":
    main()
