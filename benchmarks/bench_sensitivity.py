"""Exact design sensitivities against central finite differences of re-solved designs, side by side.

For the §4.4 pinch (problems/aukes2014_pinch.yaml) and Study I's hand (problems/aukes2014_study1.yaml)
every metric's derivative in the chosen parameters: the exact one (implicit differentiation of the
equilibria, ``finger-opt sensitivity``) beside the central difference of the metric evaluated as a
study evaluates it (the problem file changed by ±h, parsed, solved), the relative difference, and
the time both take for the whole table (the exact table in one call; the differences two
evaluations per parameter).

    python benchmarks/bench_sensitivity.py [--step 1e-6] [--markdown]
"""

from __future__ import annotations

import argparse
import copy
import time
from pathlib import Path

import numpy as np
import yaml

from finger_opt.objectives.evaluation import evaluate
from finger_opt.objectives.registry import resolve
from finger_opt.studies import parameters as P
from finger_opt.studies.sensitivity import design_sensitivity, parameter_value

ROOT = Path(__file__).resolve().parents[1]
CASES = [
    (
        "aukes2014_pinch.yaml",
        "finger",
        ["tip_force_N", "contact_force_N", "brake_torque_Nm[1]", "brake_torque_Nm[3]"],
        [
            "finger.links_mm[0]",
            "finger.links_mm[1]",
            "finger.pad_radius_mm",
            "finger.pulley_radii_mm[0]",
            "finger.pulley_radii_mm[2]",
            "finger.stiffness_Nm_per_rad",
            "finger.preload_deg[1]",
            "tendon_N",
            "object.center_mm[0]",
            "object.radius_mm",
            "beta1",
            "beta2",
        ],
    ),
    (
        "aukes2014_study1.yaml",
        "hand",
        ["pull_in_N", "tip_force_N", "max_pull_in_N"],
        [
            "beta1",
            "beta2",
            "tendon_travel_mm",
            "finger_length_mm",
            "hand.finger.links_mm[0]",
            "hand.finger.pulley_radii_mm[1]",
            "hand.finger.stiffness_Nm_per_rad",
            "hand.base_spacing_mm",
            "tendon_N",
            "object.radius_mm",
            "object.center_mm[0]",
        ],
    ),
]


def moved(data, kind, path, value):
    if P.is_derived(path):
        return P.apply(data, kind, {path: value})
    d = copy.deepcopy(data)
    P.set_path(d, P.parse_path(path), value)
    return d


def fmt(v):
    return "—" if v is None or not np.isfinite(v) else f"{v:+.6g}".replace("-", "−")


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--step", type=float, default=1e-6, help="relative step of the differences")
    ap.add_argument("--markdown", action="store_true", help="print Markdown tables")
    args = ap.parse_args()
    for name, kind, metrics, params in CASES:
        data = yaml.safe_load((ROOT / "problems" / name).read_text())
        refs = [resolve(m, kind, "bench") for m in metrics]
        design_sensitivity(data, kind, refs, params[:1])  # builds the Functions (once per machine)
        t0 = time.perf_counter()
        sens = design_sensitivity(data, kind, refs, params, posture=False)
        t_exact = time.perf_counter() - t0
        t0 = time.perf_counter()
        fd = {}
        for p in params:
            v0 = parameter_value(data, kind, p)
            h = args.step * max(abs(v0), 1.0)
            up, down = (
                evaluate(moved(data, kind, p, v0 + h), kind, refs),
                evaluate(moved(data, kind, p, v0 - h), kind, refs),
            )
            for m in metrics:
                a, b = up.values[m], down.values[m]
                fd[m, p] = np.nan if a is None or b is None else (a - b) / (2 * h)
        t_fd = time.perf_counter() - t0
        print(
            f"\n{name} ({kind}): ∂ metric / ∂ parameter, exact (implicit differentiation) and central "
            f"differences of re-solved designs (step {args.step:g} of the value)"
        )
        head = ["metric", "parameter", "exact", "finite differences", "relative difference"]
        rows = []
        worst = 0.0
        for m in metrics:
            d = sens.derivative(m)
            for j, p in enumerate(params):
                ex, f = d[j], fd[m, p]
                if np.isfinite(ex):
                    rel = abs(ex - f) / max(abs(ex), 1e-12)
                    if abs(ex) > 1e-9:
                        worst = max(worst, rel)
                    rtxt = f"{rel:.1e}" if abs(ex) > 1e-9 else "(zero)"
                    etxt = fmt(ex)
                else:
                    rtxt = "one-sided: " + f"{fmt(sens.plus[m][j])} / {fmt(sens.minus[m][j])}"
                    etxt = "not differentiable"
                rows.append([f"{m} [{sens.units[m]}]", f"{p} [{sens.parameter_units[j]}]", etxt, fmt(f), rtxt])
        if args.markdown:
            print("| " + " | ".join(head) + " |\n|" + "---|" * len(head))
            for r in rows:
                print("| " + " | ".join(r) + " |")
        else:
            w = [max(len(r[k]) for r in rows + [head]) + 2 for k in range(len(head))]
            print("".join(h.ljust(w[k]) for k, h in enumerate(head)))
            for r in rows:
                print("".join(c.ljust(w[k]) for k, c in enumerate(r)))
        print(f"largest relative difference where the derivative exists (and is not 0): {worst:.1e}")
        print(
            f"time for the table of {len(metrics)} metrics × {len(params)} parameters: exact {t_exact:.3f} s, "
            f"finite differences {t_fd:.3f} s ({2 * len(params)} re-solved designs): ratio {t_fd / t_exact:.1f}"
        )


if __name__ == "__main__":
    main()
