"""``finger-opt tolerance``: first-order worst case and Monte Carlo under the file's tolerances."""

from __future__ import annotations

import json

from ..errors import ConfigError
from .base import Command, out_dir
from .design import add_target_arguments, load_target, metrics


class ToleranceCommand(Command):
    name = "tolerance"
    help = "first-order worst case and Monte Carlo under the file's tolerances"
    description = "First-order worst case and Monte Carlo under the file's tolerances."
    epilog = """First-order worst case (from the exact gradients) and a Monte Carlo distribution (the batch
solver) of the metrics under the file's tolerances: block (± per quantity, in the key's unit or %).

examples:
  finger-opt tolerance sweeps/pulley_ratio.yaml --from knee
  finger-opt tolerance sweeps/pulley_ratio.yaml --from knee --samples 5000 --seed 2 --out results/knee_tolerance
  finger-opt tolerance PROBLEM.yaml --json
"""

    def add_arguments(self, parser):
        add_target_arguments(parser)
        parser.add_argument("--samples", type=int, metavar="N", help="Monte Carlo samples (default: the block's)")
        parser.add_argument("--seed", type=int, metavar="S", help="random seed (default: the block's)")

    def run(self, args) -> int:
        from ..report.tolerance import tolerance_table, write_tolerance_outputs
        from ..studies.tolerance import tolerance_analysis

        if args.samples is not None and not 2 <= args.samples <= 1_000_000:
            raise ConfigError("--samples", f"must be from 2 to 1000000, got {args.samples}")
        if args.out:
            out_dir(args.out)
        t = load_target(args.problem, args.from_, args.results_dir)
        if t.tolerances is None:
            raise ConfigError("tolerances", "the file has no tolerances: block (± per quantity; see the README)")
        refs = metrics(t, args.metrics)
        cons = t.study.constraints if t.study is not None else ()
        ta = tolerance_analysis(
            t.data,
            t.kind,
            refs,
            t.tolerances,
            cons,
            args.samples,
            args.seed,
            t.name,
            progress=None if not args.json else False,
        )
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
