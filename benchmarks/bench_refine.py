"""Gradient-based refinement against Optuna on the same continuous problem, side by side (issue 18).

The problem is the one ``finger-opt refine sweeps/pulley_ratio.yaml --from knee --objective
tip_force_N`` solves: maximise the fingertip force over the study's continuous parameters (β1, β2)
within its bounds, with the pull-in force held at least at the knee's (the ε-constraint) and the
study's own constraint (pull-in ≥ 0).  In one run, on the same machine:

1. the study's sweep (its 10 × 10 grid, into a temporary folder unless ``--results-dir`` holds it
   already): the knee and the grid's best under the same constraints;
2. the refinement from the knee (:func:`finger_opt.studies.refine.refine`, exact gradients);
3. Optuna with TPE (multivariate) and with the study's own sampler (the one its ``search:``
   settings give: ``auto`` is NSGA-II for its two objectives), single-objective, with the
   constraints as Optuna constraints (``Trial.set_constraint``), ``--trials`` trials each, every trial
   one evaluation of the metrics exactly as a study evaluates a point.

It prints, per method, the best objective reached under the constraints and the number of metric
evaluations (a refinement's evaluation also gives the gradients), the evaluations Optuna needed to
reach the refinement's value (if it did), and the ratio.  The target: the refinement reaches at
least Optuna's best with at least 10× fewer evaluations.

    python benchmarks/bench_refine.py [--trials 300] [--seed 1] [--results-dir DIR]
"""

from __future__ import annotations

import argparse
import tempfile
import time
import warnings
from pathlib import Path

from finger_opt.objectives.evaluation import evaluate
from finger_opt.studies.refine import (
    continuous_space,
    refine,
    study_design,
    study_results,
)
from finger_opt.studies.spec import load_study
from finger_opt.studies.sweep import run_sweep

ROOT = Path(__file__).resolve().parents[1]
OBJECTIVE = "tip_force_N"
SHOWN = {"tpe": "TPE", "nsga2": "NSGA-II", "random": "random", "qmc": "QMC"}


def constraints_of(ref) -> list:
    """``(label, sense, bound)`` of the refinement's constraints (ε and the study's)."""
    return [(lab, sense, bound) for lab, sense, bound, _ in ref.constraints]


def feasible_value(values: dict, cons) -> float | None:
    """The objective where every constraint holds (to the refinement's own 1e-10 of the bound)."""
    v = values.get(OBJECTIVE)
    if v is None:
        return None
    for lab, sense, bound in cons:
        m = values.get(lab)
        tol = 1e-10 * max(abs(bound), 1.0)
        if m is None or (sense == "min" and m < bound - tol) or (sense == "max" and m > bound + tol):
            return None
    return float(v)


def run_optuna(study, params, bounds, cons, sampler_name: str, trials: int, seed: int):
    """Best feasible objective per trial (running best; None before the first feasible one), seconds."""
    import optuna

    optuna.logging.set_verbosity(optuna.logging.WARNING)
    warnings.filterwarnings("ignore", category=optuna.exceptions.ExperimentalWarning)

    if sampler_name == "tpe":
        sampler = optuna.samplers.TPESampler(seed=seed, multivariate=True)
    elif sampler_name == "nsga2":
        pop = study.search_settings.population_size if study.search_settings is not None else None
        sampler = optuna.samplers.NSGAIISampler(seed=seed, **({} if pop is None else {"population_size": pop}))
    elif sampler_name == "random":
        sampler = optuna.samplers.RandomSampler(seed=seed)
    else:
        sampler = optuna.samplers.QMCSampler(seed=seed, scramble=True)
    ost = optuna.create_study(direction="maximize", sampler=sampler)
    best, running = None, []
    t0 = time.perf_counter()
    for _ in range(trials):
        trial = ost.ask()
        values = {p: trial.suggest_float(p, lo, hi) for p, (lo, hi) in zip(params, bounds)}
        res = evaluate(study.point_problem(values), study.kind, study.metrics).values
        for k, (lab, sense, bound) in enumerate(cons):  # feasible where every value is <= 0
            m = res.get(lab)
            trial.set_constraint(f"{k}:{lab}", 1e9 if m is None else (bound - m if sense == "min" else m - bound))
        v = res.get(OBJECTIVE)
        if v is None:
            ost.tell(trial, state=optuna.trial.TrialState.FAIL)
        else:
            ost.tell(trial, float(v))
        fv = feasible_value(res, cons)
        if fv is not None and (best is None or fv > best):
            best = fv
        running.append(best)
    return running, time.perf_counter() - t0


def sampler_of(study) -> str:
    """The sampler the study's own search settings name (``auto``, also for a sweep's study: NSGA-II
    for several objectives, as :func:`finger_opt.studies.search.make_sampler` chooses)."""
    name = study.search_settings.sampler if study.search_settings is not None else "auto"
    if name == "auto":
        name = "nsga2" if len(study.objectives) > 1 else "tpe"
    return name


def fmt(v) -> str:
    return "—" if v is None else f"{v:.4f}"


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--study", default=str(ROOT / "sweeps" / "pulley_ratio.yaml"))
    ap.add_argument("--trials", type=int, default=300, help="Optuna trials per sampler (default 300)")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument(
        "--results-dir",
        help="the study's finished results are in DIR/<name>/ (default: swept afresh into a temporary folder)",
    )
    args = ap.parse_args()
    study = load_study(args.study)
    with tempfile.TemporaryDirectory() as tmp:
        root = Path(args.results_dir) if args.results_dir else Path(tmp)
        t0 = time.perf_counter()
        if not args.results_dir:
            run_sweep(study, root, progress=False, views=False, restart=True)
        t_sweep = time.perf_counter() - t0
        folder = root / study.name
        table, _ = study_results(study, folder)
        knee, _ = study_design(study, folder, "knee")
        ref = refine(study, table, knee, OBJECTIVE)
    params, bounds = continuous_space(study)
    cons = constraints_of(ref)
    start, best = ref.iterates[0], ref.iterates[ref.best]
    grid = [feasible_value(dict(r), cons) for _, r in table.iterrows()]
    grid_best = max((g for g in grid if g is not None), default=None)

    print(
        f"{study.name}: maximise {OBJECTIVE} over {', '.join(params)} within "
        + ", ".join(f"[{lo:g}, {hi:g}]" for lo, hi in bounds)
        + " subject to "
        + ", ".join(f"{lab} {'≥' if s == 'min' else '≤'} {b:.6g}" for lab, s, b in cons)
        + f" (the ε-constraint at the knee, design {knee})"
    )
    print(
        f"the knee: {OBJECTIVE} = {start.metrics[OBJECTIVE]:.4f} N at "
        + ", ".join(f"{p} = {start.values[p]:g}" for p in params)
    )
    rows = [
        ("sweep (the study's grid)", grid_best, len(table), t_sweep if not args.results_dir else None, None),
        ("refine from the knee (exact gradients)", best.metrics[OBJECTIVE], ref.evaluations, ref.seconds, None),
    ]
    target = best.metrics[OBJECTIVE]
    ratios = []
    for name in dict.fromkeys(["tpe", sampler_of(study)]):
        running, secs = run_optuna(study, params, bounds, cons, name, args.trials, args.seed)
        reach = next((k + 1 for k, b in enumerate(running) if b is not None and b >= target - 1e-9), None)
        at_same = running[min(ref.evaluations, len(running)) - 1]
        rows.append(
            (
                f"Optuna {SHOWN.get(name, name)}" + (" (the study's own sampler)" if name == sampler_of(study) else ""),
                running[-1],
                args.trials,
                secs,
                (reach, at_same),
            )
        )
        ratios.append((name, running[-1], reach))
    print()
    head = f"{'method':<48}{'best ' + OBJECTIVE + ' [N]':>20}{'evaluations':>13}{'seconds':>9}   notes"
    print(head)
    print("-" * len(head))
    for name, val, n, secs, extra in rows:
        note = ""
        if extra is not None:
            reach, at_same = extra
            note = f"best after {ref.evaluations} trials {fmt(at_same)}; reached the refinement's value " + (
                f"at trial {reach}" if reach else f"in none of {n} trials"
            )
        st = "—" if secs is None else f"{secs:.1f}"
        print(f"{name:<48}{fmt(val):>20}{n:>13}{st:>9}   {note}")
    print(
        f"\nthe refinement: {len(ref.iterates) - 1} iterations, {ref.evaluations} evaluations "
        f"({ref.solves} equilibrium solves), {ref.stop}"
    )
    for name, val, reach in ratios:
        ok = val is None or target >= val - 1e-9
        n = reach if reach is not None else args.trials
        print(
            f"vs Optuna {SHOWN.get(name, name)}: the refinement {'reaches' if ok else 'does NOT reach'} Optuna's best "
            f"({fmt(target)} vs {fmt(val)} N) with {n / ref.evaluations:.1f}× fewer evaluations"
            + ("" if reach is not None else f" (at least: Optuna never reached it in {args.trials})")
        )


if __name__ == "__main__":
    main()
