"""Pullout-curve speed: 7 angles for the two-finger hand, free and locked, with and without friction.

Runs ``problems/aukes2014_pullout_44mm.yaml`` (two opposed Table 3 fingers, 44 mm
cylinder, 15 N tendon): the incremental frictional pullout at μ = 0 and at the
file's μ, joints free and middle joints locked, 0°…60° in 10° steps, and, for
reference, the frictionless bisection method of ``analyses/pullout`` on the free
hand.  Prints seconds per curve, the solver's step statistics and the pullout
forces.  The first run of a fresh cache also compiles the C kernels (timed
separately as ``warm-up``).

    python benchmarks/bench_pullout.py [--angles 0,10,20,30,40,50,60] [--no-reference]
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

from finger_opt.analyses.friction import frictional_pullout
from finger_opt.analyses.pullout import pullout
from finger_opt.config.hand import load_hand_problem

ROOT = Path(__file__).resolve().parents[1]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--angles", default="0,10,20,30,40,50,60")
    ap.add_argument("--no-reference", action="store_true", help="skip the frictionless bisection method")
    args = ap.parse_args()
    hp = load_hand_problem(ROOT / "problems" / "aukes2014_pullout_44mm.yaml")
    ang = np.radians([float(a) for a in args.angles.split(",")])
    mu = float(np.max(hp.friction.contact_mu()))
    t = time.perf_counter()
    frictional_pullout(
        hp.hand, hp.object_radius, hp.tendon, hp.object_center, ang[:1], friction=mu, max_force=0.2, progress=False
    )
    print(f"warm-up (kernel build/compile, one short path): {time.perf_counter() - t:.2f} s")
    print(
        f"{len(ang)} angles {np.degrees(ang).round(1).tolist()} deg, {hp.name}, tendon {hp.tendon:g} N, "
        f"increment {hp.increment:g} N, tolerance {hp.force_tol:g} N"
    )
    total = 0.0
    for m in (0.0, mu):
        for lock in ((), tuple(hp.lock_joints)):
            t = time.perf_counter()
            r = frictional_pullout(
                hp.hand,
                hp.object_radius,
                hp.tendon,
                hp.object_center,
                ang,
                friction=m,
                lock_joints=lock,
                max_force=hp.max_force,
                increment=hp.increment,
                tolerance=hp.force_tol,
                progress=False,
            )
            dt = time.perf_counter() - t
            total += dt
            steps = sum(len(p.steps) for p in r.paths)
            sv = r.paths[-1].solves
            res = max(s.residual for p in r.paths for s in p.steps)
            lab = f"mu={m:g} {'locked ' + ','.join(map(str, lock)) if lock else 'free'}"
            print(
                f"{lab:>16}: {dt:6.2f} s  ({steps} equilibria; predictor {sv['predictor']}, "
                f"IPOPT {sv['ipopt']}, failed tries {sv['failed']}; max residual {res:.1e})  "
                f"pullout N: {np.round(r.force, 3).tolist()}"
            )
    print(f"all four curves: {total:.2f} s")
    if not args.no_reference:
        t = time.perf_counter()
        ref = pullout(hp.hand, hp.object_radius, hp.tendon, hp.object_center, ang, tolerance=hp.force_tol)
        print(
            f"frictionless bisection method (analyses/pullout), free: {time.perf_counter() - t:6.2f} s  "
            f"pullout N: {np.round(ref.force, 3).tolist()}"
        )


if __name__ == "__main__":
    main()
