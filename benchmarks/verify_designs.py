"""Random single-finger designs with joints at their stops, verified in MuJoCo (`finger-opt verify`'s check).

Draws designs (2-4 phalanges, ccw and cw, random links, limits, pulleys, springs, object
and tension; seeded), keeps those whose equilibrium has a contact and a joint at a stop,
and compares finger-opt with the exported finger settled in MuJoCo.  Prints the agreement
per kind of stop, every disagreement with its diagnosis, and the time of one finger-opt
equilibrium beside one MuJoCo settle (same machine, same run).

    python benchmarks/verify_designs.py [--designs 200] [--seed 0] [--show 3]
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from finger_opt.model.design import FingerDesign
from finger_opt.report.verify import verify_markdown
from finger_opt.statics.equilibrium import solve_equilibria
from finger_opt.units import DEG_TO_RAD, MM_TO_M
from finger_opt.verify import verify_design


def random_case(rng):
    n = int(rng.integers(2, 5))
    flexion = "ccw" if rng.random() < 0.5 else "cw"
    s = 1.0 if flexion == "ccw" else -1.0
    link, ratio = rng.uniform(25, 60), rng.uniform(0.6, 1.0)
    lower = np.r_[rng.uniform(-10, 20), rng.uniform(-20, 10, n - 1)]
    d = FingerDesign(
        links=np.array([link * ratio**i for i in range(n)]) * MM_TO_M,
        pad_radius=rng.uniform(5, 12) * MM_TO_M,
        joint_limits=np.c_[lower, lower + rng.uniform(60, 120, n)] * DEG_TO_RAD,
        pulley_radii=np.array([rng.uniform(6, 14) * rng.uniform(0.4, 1.0) ** i for i in range(n)]) * MM_TO_M,
        stiffness=rng.uniform(0.03, 0.1, n),
        preload=rng.uniform(-70, -10, n) * DEG_TO_RAD,
        base=[s * rng.uniform(0, 40) * MM_TO_M, 0.0],
        flexion=flexion,
    )
    R = rng.uniform(10, 35) * MM_TO_M
    c = np.array([s * rng.uniform(-40, 30) * MM_TO_M, R + rng.uniform(5, 90) * MM_TO_M])
    return d, c, R, float(rng.uniform(5, 40))


def stop_kinds(bound) -> list[str]:
    n = len(bound)

    def where(j):
        return "proximal" if j == 0 else ("distal" if j == n - 1 else "middle")

    return sorted({f"{where(j)} {'upper' if bound[j] > 0 else 'lower'}" for j in np.flatnonzero(bound)})


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--designs", type=int, default=200, help="designs with a joint at a stop (default 200)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--show", type=int, default=3, help="print the verify table of the first N designs")
    args = ap.parse_args(argv)
    rng = np.random.default_rng(args.seed)
    per_kind: dict[str, list] = {}
    branch, other, shown = [], [], 0
    t_fo = t_mj = 0.0
    done = drawn = 0
    while done < args.designs:
        drawn += 1
        d, c, R, f = random_case(rng)
        t0 = time.perf_counter()
        b = solve_equilibria(d, np.r_[c, R][None], f)
        t_fo += time.perf_counter() - t0
        if not (b.valid[0] and b.converged[0] and b.active[0].any() and (b.bound[0] != 0).any()):
            continue
        done += 1
        t0 = time.perf_counter()
        v = verify_design(d, c, R, f, name=f"design {done}")
        t_mj += time.perf_counter() - t0
        if shown < args.show:
            print(verify_markdown(v) + "\n")
            shown += 1
        rel = v.rows[1].error / max(np.linalg.norm(v.rows[1].finger_opt), 1e-12)
        for k in stop_kinds(b.bound[0]):
            per_kind.setdefault(k, []).append((v.agrees, v.rows[0].error, rel, d.n, d.flexion))
        if not v.agrees:
            diag = {r.diagnosis for r in v.disagreeing()}
            (branch if all(x.endswith("another branch") for x in diag) else other).append(
                (done, d.n, d.flexion, stop_kinds(b.bound[0]), v.rows[0].error, rel)
            )
    print(f"{done} designs with a joint at a stop (of {drawn} drawn), seed {args.seed}:\n")
    print("| stop | designs | agree | max Δq of those agreeing [deg] | max ΔF / F [%] | phalanges | cw |")
    print("|---|---|---|---|---|---|---|")
    for k in sorted(per_kind):
        rows = per_kind[k]
        ok = [r for r in rows if r[0]]
        print(
            f"| {k} | {len(rows)} | {len(ok)} | {max((r[1] for r in ok), default=float('nan')):.4f} | "
            f"{100 * max((r[2] for r in ok), default=float('nan')):.3f} | "
            f"{', '.join(str(n) for n in sorted({r[3] for r in rows}))} | {sum(r[4] == 'cw' for r in rows)} |"
        )
    print(f"\nanother branch (MuJoCo's state an equilibrium of finger-opt's model): {len(branch)}")
    for b in branch:
        print(f"  design {b[0]}: {b[1]} phalanges {b[2]}, {', '.join(b[3])}: Δq {b[4]:.2f}°, ΔF {100 * b[5]:.1f} %")
    print(f"not explained: {len(other)}")
    for b in other:
        print(f"  design {b[0]}: {b[1]} phalanges {b[2]}, {', '.join(b[3])}: Δq {b[4]:.3f}°, ΔF {100 * b[5]:.2f} %")
    print(
        f"\ntime per design: finger-opt {1e3 * t_fo / drawn:.1f} ms per equilibrium (incl. the rejected draws), "
        f"MuJoCo {1e3 * t_mj / done:.0f} ms per verify (export, settle, finger-opt's solve and the check); "
        f"ratio {t_mj / done / (t_fo / drawn):.0f}x (this machine, one run)"
    )


if __name__ == "__main__":
    main()
