"""Coupled-hand speed: finger-opt's coupled solve against superposition and a whole-hand IPOPT baseline.

The points are those of the bundled Study II field (33 mm spacing, on a coarser grid) where the
superposed fingers pass through each other: the points ``hand: {coupled: auto}`` re-solves.  Each
is timed three ways, side by side: superposition (both fingers alone against the object, the
answer auto replaces), :func:`finger_opt.statics.coupled.solve_hand` (the closing path of the
whole hand, proven), and IPOPT on the same constrained minimum (every candidate pair's gap ≥ 0,
the joint limits as bounds) from the open posture.  IPOPT finds *a* local minimum, not
necessarily the one the hand closes into; the table counts where it agrees with the coupled
answer.  Prints ms per point and the ratios.

First, the whole field of the problem file as ``finger-opt field`` computes it, timed twice side by
side: superposed (``coupled=False``) and ``auto`` (``coupled=None``: superposition, then the points
where superposed fingers cross re-solved as one hand), with the ratio of their wall times (the
issue's target for ``auto``: at most 10).

    python benchmarks/bench_coupled.py [--grid 15] [--no-field]
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import casadi as ca
import numpy as np

from finger_opt.analyses.coupling import superposed_finger_gaps
from finger_opt.analyses.field import force_field, hand_forces
from finger_opt.config.hand import load_hand_problem
from finger_opt.statics.coupled import solve_hand
from finger_opt.statics.coupled_model import hand_functions, layout, stacked_designs, stacked_outlines

ROOT = Path(__file__).resolve().parents[1]


def ipopt_hand(hand, obj) -> tuple[ca.Function, list]:
    """IPOPT on min Σ V_f s.t. every candidate pair's gap ≥ 0 (the coupled model's own gaps)."""
    layouts = tuple(layout(d) for d in hand.fingers)
    fn = hand_functions(layouts, obj.count)["hand_value"]
    z = ca.SX.sym("z", sum(d.n for d in hand.fingers))
    p = ca.SX.sym("p", 3)  # object centre x, y and the tension
    pose = ca.vertcat(p[0], p[1], 0)
    V, g = fn(z, stacked_designs(hand.fingers), stacked_outlines(hand.fingers), obj.vertices.T, obj.radius, pose, p[2])
    opts = {"ipopt.print_level": 0, "print_time": False, "ipopt.tol": 1e-12, "ipopt.sb": "yes"}
    return ca.nlpsol("hand", "ipopt", {"x": z, "p": p, "f": V, "g": g}, opts), int(g.numel())


def field_rows(prob) -> None:
    """The file's field superposed and auto, side by side (each once after a warm-up of both)."""
    hand = prob.hand

    def run(coupled):
        t0 = time.perf_counter()
        ff = force_field(hand, prob.xs, prob.ys, prob.object_radius, prob.tendon, progress=False, coupled=coupled)
        return time.perf_counter() - t0, ff

    # warm-up: the kernels of both methods built (and compiled, once per machine)
    hand_forces(hand, np.array([[0.0, 0.1]]), prob.object_radius, prob.tendon, coupled=True)
    t_sup, sup = run(False)
    t_auto, auto = run(None)
    h = auto.forces
    changed = int(h.coupled.sum())
    diff = np.linalg.norm(h.force - h.superposition_force, axis=1)[h.coupled & h.ok]
    print(
        f"field of {prob.xs.size}×{prob.ys.size} points ({int(sup.forces.ok.sum())} valid): "
        f"auto re-solved {changed} coupled, largest change {diff.max(initial=0.0):.3g} N"
    )
    print(f"{'field':>34} {'wall s':>9} {'ratio to superposed':>20}")
    print(f"{'superposed (coupled: false)':>34} {t_sup:9.2f} {1.0:20.1f}")
    print(f"{'auto (coupled: auto)':>34} {t_auto:9.2f} {t_auto / t_sup:20.1f}")
    print(f"{'auto, per re-solved point':>34} {(t_auto - t_sup) / max(changed, 1) * 1e3:8.1f}ms")


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--grid", type=int, default=15, help="grid points per axis over the file's field")
    ap.add_argument("--no-field", action="store_true", help="skip the whole-field rows")
    args = ap.parse_args()
    prob = load_hand_problem(ROOT / "problems" / "aukes2014_spacing_33.yaml")
    if not args.no_field:
        field_rows(prob)
    hand = prob.hand
    X, Y = np.meshgrid(np.linspace(prob.xs[0], prob.xs[-1], args.grid), np.linspace(prob.ys[0], prob.ys[-1], args.grid))
    grid = np.c_[X.ravel(), Y.ravel()]
    sup = hand_forces(hand, grid, prob.object_radius, prob.tendon)
    q = [np.where(b.converged[:, None], b.q, np.nan) for b in sup.batches]
    with np.errstate(invalid="ignore"):
        pts = grid[sup.ok & (superposed_finger_gaps(hand, q) < 0)]
    obj = prob.object
    S, _ = ipopt_hand(hand, obj)
    lo = np.concatenate([d.lower for d in hand.fingers])
    hi = np.concatenate([d.upper for d in hand.fingers])
    z0 = np.concatenate([d.open_posture for d in hand.fingers])
    solve_hand(hand, obj.placed(pts[0], 0.0), prob.tendon)  # warm-up: builds the Functions
    t_sup = t_cpl = t_ip = 0.0
    converged = agree = 0
    for x in pts:
        t0 = time.perf_counter()
        hand_forces(hand, x[None], prob.object_radius, prob.tendon)
        t1 = time.perf_counter()
        he = solve_hand(hand, obj.placed(x, 0.0), prob.tendon)
        t2 = time.perf_counter()
        sol = S(x0=z0, p=np.r_[x, prob.tendon], lbx=lo, ubx=hi, lbg=0, ubg=np.inf)
        t3 = time.perf_counter()
        t_sup, t_cpl, t_ip = t_sup + t1 - t0, t_cpl + t2 - t1, t_ip + t3 - t2
        if he.converged:
            converged += 1
            agree += bool(np.max(np.abs(np.asarray(sol["x"]).ravel() - np.concatenate(he.q))) < 1e-6)
    m = len(pts)
    print(
        f"coupled hands: {m} points of a {args.grid}² Study II grid where superposed fingers cross; "
        f"{converged} converged, IPOPT's minimum is the coupled answer at {agree}"
    )
    print(f"{'method':>34} {'ms per point':>13} {'ratio to coupled':>17}")
    for name, t in (("superposition (2 fingers)", t_sup), ("coupled (solve_hand)", t_cpl), ("IPOPT, whole hand", t_ip)):
        print(f"{name:>34} {t / m * 1e3:13.1f} {t / t_cpl:17.3f}")
    print("(shared machine: rerun on a quiet one for the numbers to quote)")


if __name__ == "__main__":
    main()
