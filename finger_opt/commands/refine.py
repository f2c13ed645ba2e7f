"""``finger-opt refine``: improve a finished study's design on exact gradients."""

from __future__ import annotations

import json
from pathlib import Path

from ..errors import ConfigError
from .base import Command


class RefineCommand(Command):
    name = "refine"
    help = "improve a study's design with exact gradients"
    description = "Gradient-based refinement of a finished study's design."
    epilog = """Improve one objective of a finished study's design with a constrained local optimiser on exact
gradients, over the study's continuous parameters within its bounds, the other objectives held at
least at the start's values (epsilon-constraints) and the study's constraints met.  Writes
refine.csv (every iterate) and refine.json to the results folder and adds the refined designs to
the report.

examples:
  finger-opt refine sweeps/pulley_ratio.yaml --from knee --objective tip_force_N
  finger-opt refine sweeps/pulley_ratio.yaml --front
"""

    def add_arguments(self, parser):
        parser.add_argument("study", metavar="STUDY.yaml", help="study file (sweeps/*.yaml) whose results exist")
        parser.add_argument("--from", dest="from_", metavar="knee|INDEX", help="start design (default: knee)")
        parser.add_argument("--front", action="store_true", help="refine every design of the front in turn")
        parser.add_argument("--objective", metavar="M", help="the objective to improve (default: the study's first)")
        parser.add_argument("--max-iter", type=int, default=30, metavar="K", help="iterations per design (default 30)")
        parser.add_argument(
            "--results-dir",
            default="results",
            metavar="DIR",
            help="the study's results are in DIR/<name>/ (default: results)",
        )
        parser.add_argument("--json", action="store_true", help="print one JSON object")
        parser.add_argument("--no-report", action="store_true", help="do not rewrite report.md and report.html")

    def run(self, args) -> int:
        from ..report.refine import refine_table
        from ..studies.refine import refine, study_design, study_results, write_refinements
        from ..studies.spec import load_study

        if args.max_iter < 1:
            raise ConfigError("--max-iter", f"must be >= 1, got {args.max_iter}")
        if args.front and args.from_ is not None:
            raise ConfigError("--front", "give --front or --from, not both")
        st = load_study(args.study)
        folder = Path(args.results_dir) / st.name
        table, dec = study_results(st, folder)
        if args.front:
            starts = [int(i) for i in dec["front"]]
            if not starts:
                raise ConfigError("--front", "the study has no front to refine")
        else:
            starts = [study_design(st, folder, args.from_ or "knee")[0]]
        done = [refine(st, table, i, args.objective, args.max_iter) for i in starts]
        written = write_refinements(folder, st, done)
        if args.json:
            print(json.dumps({"refinements": [r.to_json() for r in done]}, default=float))
        else:
            print(refine_table(done, st))
        if not args.no_report:
            from ..report.study import write_report

            written += write_report(folder)
        if not args.json:
            for w in written:
                print(f"written {w}")
        return 0
