"""Grasp-focus map speed: the vectorised map against a per-point loop, side by side.

The case is the thesis's: the semi-symmetric grasp of a 27.46 mm cylinder by
the Utah/MIT hand (three four-joint fingers), a 201 × 201 focus grid and 21
rotation samples.  The baseline evaluates each focus on its own as the
thesis's program does — particular and internal forces, contact codes and the
twelve joint torques per rotation sample — timed on a random subset of foci
and scaled to the grid.  Both use the same joint angles; the script checks
that both give the same code and SAS membership on the subset.

    python benchmarks/bench_focus.py [--points 201] [--rotations 21] [--sample 400]
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from finger_opt.analyses.focus import focus_map
from finger_opt.model import utah_mit as U
from finger_opt.model.focus_hand import FocusHand
from finger_opt.model.grasp import Grasp, contact_codes, focus_grid, internal_forces, particular_forces


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--points", type=int, default=201)
    ap.add_argument("--rotations", type=int, default=21)
    ap.add_argument("--sample", type=int, default=400)
    args = ap.parse_args()
    psi = np.radians([90, -50, -130])
    g = Grasp(U.RADIUS, psi, 0.59, 1.2, 89.33)
    c, xb, yb = U.cylinder_frame(U.D3["retracted_finger"], U.D4["retracted"])
    hand = FocusHand(U.fingers(), c, xb, yb)
    xs = focus_grid(U.RADIUS, 0.3, args.points)
    rot = np.radians(np.linspace(50, -50, args.rotations))
    focus_map(g, xs[:5], hand, rot[:2])  # build the CasADi Functions once
    t0 = time.perf_counter()
    fm = focus_map(g, xs, hand, rot)
    t_vec = time.perf_counter() - t0
    sas = fm.sas()
    # baseline: per point, as the thesis's program
    t0 = time.perf_counter()
    maps = [hand.torque_maps(g, phi)[0] for phi in rot]
    t_setup = time.perf_counter() - t0
    rng = np.random.default_rng(0)
    pts = rng.integers(0, args.points, (args.sample, 2))
    XE = particular_forces(psi, g.moment, g.radius)
    mismatch = 0
    t0 = time.perf_counter()
    for iy, ix in pts:
        Xi, Zi = internal_forces(psi, [xs[ix]], [xs[iy]], g.grasp_force, g.radius)
        X, Z = Xi[0] + XE, Zi[0]
        code = contact_codes(X[None], Z[None], g.friction)[0]
        code = 100 * code[0] + 10 * code[1] + code[2]
        ok_r = []
        for r_i in range(rot.size):
            ok = code == 111
            for f in range(3):
                tau = maps[r_i][f] @ np.array([X[f], Z[f]])
                ok &= bool(np.all(np.abs(tau) <= hand.fingers[f].torque_limits))
            ok_r.append(ok)
        if code != fm.code[iy, ix] or ok_r != list(sas[:, iy, ix]):
            mismatch += 1
    t_loop = (time.perf_counter() - t0) / args.sample * args.points**2 + t_setup
    n = args.points**2
    print(f"focus map: {args.points}² foci x {args.rotations} rotation samples x 3 fingers (4 joints each)")
    print(f"{'':>22} {'seconds':>10} {'µs per focus':>13}")
    print(f"{'finger-opt (vector)':>22} {t_vec:>10.3f} {t_vec / n * 1e6:>13.2f}")
    print(f"{'per-point loop':>22} {t_loop:>10.3f} {t_loop / n * 1e6:>13.2f}   (from {args.sample} foci)")
    print(f"{'ratio':>22} {t_loop / t_vec:>10.1f}")
    print(f"agreement on the sampled foci: {args.sample - mismatch}/{args.sample}")


if __name__ == "__main__":
    main()
