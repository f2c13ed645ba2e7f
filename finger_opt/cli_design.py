"""The commands that differentiate a design: ``sensitivity``, ``tolerance`` and ``refine``.

Each parses its arguments, makes one library call (:mod:`finger_opt.studies.sensitivity`,
:mod:`~finger_opt.studies.tolerance`, :mod:`~finger_opt.studies.refine`), prints through
:mod:`finger_opt.report` and returns an exit status.  ``sensitivity`` and ``tolerance`` take a
problem file, or a study file and one of its designs (``--from knee|INDEX``, from its results).
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

from .errors import ConfigError

EPILOG_SENSITIVITY = """Exact derivatives of the metrics (rows) with respect to the problem's numbers (columns),
by implicit differentiation of the equilibria; parameters are key paths of the file in its units
(finger.links_mm[0], tendon_N, object.center_mm[0], ...) or the study parameters beta1, beta2, ...,
tendon_travel_mm, finger_length_mm, phalanx_ratio.  A metric on a kink shows its right/left
derivatives (a/b*); a metric that is not smooth says so.

examples:
  finger-opt sensitivity problems/aukes2014_pinch.yaml
  finger-opt sensitivity problems/aukes2014_study1.yaml --metrics pull_in_N,tip_force_N --params beta1,beta2
  finger-opt sensitivity sweeps/pulley_ratio.yaml --from knee --json
  finger-opt sensitivity problems/aukes2014_pinch.yaml --out results/pinch_sensitivity
"""

EPILOG_TOLERANCE = """First-order worst case (from the exact gradients) and a Monte Carlo distribution (the batch
solver) of the metrics under the file's tolerances: block (± per quantity, in the key's unit or %).

examples:
  finger-opt tolerance sweeps/pulley_ratio.yaml --from knee
  finger-opt tolerance sweeps/pulley_ratio.yaml --from knee --samples 5000 --seed 2 --out results/knee_tolerance
  finger-opt tolerance PROBLEM.yaml --json
"""

EPILOG_REFINE = """Improve one objective of a finished study's design with a constrained local optimiser on exact
gradients, over the study's continuous parameters within its bounds, the other objectives held at
least at the start's values (epsilon-constraints) and the study's constraints met.  Writes
refine.csv (every iterate) and refine.json to the results folder and adds the refined designs to
the report.

examples:
  finger-opt refine sweeps/pulley_ratio.yaml --from knee --objective tip_force_N
  finger-opt refine sweeps/pulley_ratio.yaml --front
"""


@dataclass
class Target:
    """The design a command works on: its problem mapping, and the study it came from (if any)."""

    name: str
    data: dict
    kind: str
    study: object = None
    index: int | None = None
    values: dict | None = None
    tolerances: object = None


def _is_study(data) -> bool:
    return isinstance(data, dict) and "problem" in data and "metrics" in data


def load_target(path: str, which: str | None, results_dir: str) -> Target:
    """A problem file, or a study file's design ``which`` (knee or an index) from its results."""
    from .config.yaml_io import load_yaml
    from .objectives.evaluation import DesignEvaluation
    from .studies.parameters import problem_kind

    raw = load_yaml(path)
    if _is_study(raw):
        from .studies.refine import study_design
        from .studies.spec import parse_study

        st = parse_study(raw, str(path))
        idx, values = study_design(st, Path(results_dir) / st.name, which or "knee")
        return Target(f"{st.name} design {idx}", st.point_problem(values), st.kind, st, idx, values, st.tolerances)
    if which is not None:
        raise ConfigError("--from", "takes a study file (sweeps/*.yaml); this is a problem file")
    kind = problem_kind(raw)
    prob = DesignEvaluation(raw, kind, str(path)).problem          # validated (tolerances too)
    data = {k: v for k, v in raw.items() if k != "tolerances"}
    return Target(prob.name or Path(path).stem, data, kind, tolerances=getattr(prob.spec, "tolerances", None))


def _list(text: str | None) -> list[str] | None:
    return None if text is None else [t.strip() for t in text.split(",") if t.strip()]


def default_metrics(target: Target) -> list:
    """The study's metrics, or the smooth metrics of the problem kind (brake ones with a brakes: block)."""
    from .objectives.registry import resolve

    if target.study is not None:
        return list(target.study.metrics)
    d = target.data
    if target.kind == "finger":
        n = len(d["finger"]["links_mm"])
        labels = ["tip_force_N", "contact_force_N", "tendon_travel_mm",
                  *[f"brake_torque_Nm[{j}]" for j in range(1, n + 1)], "brake_torque_total_Nm"]
    elif target.kind == "hand":
        labels = ["pull_in_N", "tip_force_N", "max_pull_in_N", "tendon_travel_mm"]
        if d.get("brakes") is not None:
            labels += ["brake_torque_total_Nm"]
    else:
        labels = ["tendon_travel_mm"]
    return [resolve(m, target.kind, "--metrics") for m in labels]


def _metrics(target: Target, text: str | None) -> list:
    from .objectives.registry import resolve

    names = _list(text)
    if names is None:
        return default_metrics(target)
    return [resolve(m, target.kind, f"--metrics[{i}]") for i, m in enumerate(names)]


def cmd_sensitivity(args) -> int:
    from .report.sensitivity import sensitivity_table, write_sensitivity_outputs
    from .studies.sensitivity import (
        check_parameter,
        default_parameters,
        design_sensitivity,
    )

    t = load_target(args.problem, args.from_, args.results_dir)
    refs = _metrics(t, args.metrics)
    params = _list(args.params)
    if params is None:
        params = (t.study.parameter_paths if t.study is not None else default_parameters(t.data, t.kind))
    params = [check_parameter(p, t.data, t.kind, f"--params[{i}]") for i, p in enumerate(params)]
    sens = design_sensitivity(t.data, t.kind, refs, params)
    if args.json:
        print(json.dumps(sens.to_json()))
    else:
        print(sensitivity_table(sens, title=f"{t.name}: exact sensitivities (∂ metric / ∂ parameter, "
                                             "in the file's units)"))
    if args.out:
        widths = _widths(t, params)
        quantities = {r.label: r.quantity for r in refs}
        for w in write_sensitivity_outputs(sens, args.out, t.name, quantities, widths):
            if not args.json:
                print(f"written {w}")
    return 0 if any(v is not None for v in sens.values.values()) else 1


def _widths(t: Target, params: list) -> dict | None:
    """± of the parameters the target's tolerances name (tornado bars scaled by them)."""
    if t.tolerances is None:
        return None
    from .studies.tolerance import resolve_tolerances

    tols = {x.path: x.width for x in resolve_tolerances(t.tolerances, t.data, t.kind)}
    return {p: tols[p] for p in params if p in tols} or None


def cmd_tolerance(args) -> int:
    from .report.tolerance import tolerance_table, write_tolerance_outputs
    from .studies.tolerance import tolerance_analysis

    t = load_target(args.problem, args.from_, args.results_dir)
    if t.tolerances is None:
        raise ConfigError("tolerances", "the file has no tolerances: block (± per quantity; see the README)")
    if args.samples is not None and not 2 <= args.samples <= 1_000_000:
        raise ConfigError("--samples", f"must be from 2 to 1000000, got {args.samples}")
    refs = _metrics(t, args.metrics)
    cons = t.study.constraints if t.study is not None else ()
    ta = tolerance_analysis(t.data, t.kind, refs, t.tolerances, cons, args.samples, args.seed, t.name,
                            progress=None if not args.json else False)
    if args.json:
        print(json.dumps(ta.to_json()))
    else:
        where = "" if t.values is None else " (" + ", ".join(f"{k} = {v:g}" for k, v in t.values.items()) + ")"
        print(tolerance_table(ta, title=f"{t.name}{where}: tolerance analysis"))
    if args.out:
        for w in write_tolerance_outputs(ta, args.out, t.name, {r.label: r.quantity for r in refs}):
            if not args.json:
                print(f"written {w}")
    return 0


def cmd_refine(args) -> int:
    from .report.refine import refine_table
    from .studies.refine import refine, study_results, write_refinements
    from .studies.spec import load_study

    st = load_study(args.study)
    if args.max_iter < 1:
        raise ConfigError("--max-iter", f"must be >= 1, got {args.max_iter}")
    folder = Path(args.results_dir) / st.name
    table, dec = study_results(st, folder)
    if args.front:
        if args.from_ is not None:
            raise ConfigError("--front", "give --front or --from, not both")
        starts = [int(i) for i in dec["front"]]
        if not starts:
            raise ConfigError("--front", "the study has no front to refine")
    else:
        from .studies.refine import study_design
        starts = [study_design(st, folder, args.from_ or "knee")[0]]
    done = [refine(st, table, i, args.objective, args.max_iter) for i in starts]
    written = write_refinements(folder, st, done)
    if args.json:
        print(json.dumps({"refinements": [r.to_json() for r in done]}, default=float))
    else:
        print(refine_table(done, st))
    if not args.no_report:
        from .report.study import write_report
        written += write_report(folder)
    if not args.json:
        for w in written:
            print(f"written {w}")
    return 0


def add_commands(sub, formatter) -> None:
    """Register the three commands on an argparse subparsers object."""
    for name, fn, helptext, epi in (
            ("sensitivity", cmd_sensitivity, "exact derivatives of the metrics in the design's numbers",
             EPILOG_SENSITIVITY),
            ("tolerance", cmd_tolerance, "first-order worst case and Monte Carlo under the file's tolerances",
             EPILOG_TOLERANCE)):
        sp = sub.add_parser(name, help=helptext, description=helptext[0].upper() + helptext[1:] + ".",
                            epilog=epi, formatter_class=formatter)
        sp.add_argument("problem", metavar="PROBLEM", help="problem file, or a study file with --from")
        sp.add_argument("--from", dest="from_", metavar="knee|INDEX",
                        help="with a study file: its knee or the design of this index (default: knee)")
        sp.add_argument("--results-dir", default="results", metavar="DIR",
                        help="the study's results are in DIR/<name>/ (default: results)")
        sp.add_argument("--metrics", metavar="M,..", help="metrics (default: the study's, or the smooth ones)")
        if name == "sensitivity":
            sp.add_argument("--params", metavar="P,..",
                            help="parameters (default: the study's, or every design quantity of the file)")
        else:
            sp.add_argument("--samples", type=int, metavar="N", help="Monte Carlo samples (default: the block's)")
            sp.add_argument("--seed", type=int, metavar="S", help="random seed (default: the block's)")
        sp.add_argument("--json", action="store_true", help="print one JSON object")
        sp.add_argument("--out", metavar="DIR", help="also write the tables and plots here")
        sp.set_defaults(func=fn)
    rf = sub.add_parser("refine", help="improve a study's design with exact gradients",
                        description="Gradient-based refinement of a finished study's design.",
                        epilog=EPILOG_REFINE, formatter_class=formatter)
    rf.add_argument("study", metavar="STUDY.yaml", help="study file (sweeps/*.yaml) whose results exist")
    rf.add_argument("--from", dest="from_", metavar="knee|INDEX", help="start design (default: knee)")
    rf.add_argument("--front", action="store_true", help="refine every design of the front in turn")
    rf.add_argument("--objective", metavar="M", help="the objective to improve (default: the study's first)")
    rf.add_argument("--max-iter", type=int, default=30, metavar="K", help="iterations per design (default 30)")
    rf.add_argument("--results-dir", default="results", metavar="DIR",
                    help="the study's results are in DIR/<name>/ (default: results)")
    rf.add_argument("--json", action="store_true", help="print one JSON object")
    rf.add_argument("--no-report", action="store_true", help="do not rewrite report.md and report.html")
    rf.set_defaults(func=cmd_refine)


__all__ = ["Target", "add_commands", "cmd_refine", "cmd_sensitivity", "cmd_tolerance", "default_metrics",
           "load_target"]
