"""``finger-opt field``: force field, acquisition region and pull-in of a hand (IJRR 2014 §4.5)."""

from __future__ import annotations

from ..errors import ConfigError
from .base import Command, out_dir


class FieldCommand(Command):
    name = "field"
    help = "force field, acquisition region and pull-in of a hand"
    description = (
        "Force field of a hand over a grid of object positions, quasi-static trajectories, "
        "acquisition region and pull-in."
    )
    epilog = """Solves every finger of the hand at every grid point (object fixed), sums the
forces, integrates the quasi-static object trajectories (eq. 33) and measures
the acquisition region and the pull-in force.

examples:
  finger-opt field problems/aukes2014_spacing_33.yaml --out results/spacing33
  finger-opt field problems/aukes2014_spacing_60.yaml --out results/spacing60 --goal grasp
"""

    def add_arguments(self, parser):
        parser.add_argument("problem", help="hand problem file (YAML, with a hand: block)")
        parser.add_argument("--out", required=True, metavar="DIR", help="write field.csv, summary.json and plots here")
        parser.add_argument("--no-plots", action="store_true", help="skip the plots")
        parser.add_argument(
            "--goal",
            choices=["palm", "grasp"],
            help="acquired = at rest against the palm (default) or in any stable grasp",
        )
        parser.add_argument("--refine", type=int, metavar="K", help="boundary refinement levels (default: the file's)")
        parser.add_argument("--exact", action="store_true", help="trajectories from exact equilibria (slow)")

    def run(self, args) -> int:
        from ..analyses.field_analysis import field_analysis_for_problem
        from ..config.hand import load_hand_problem
        from ..report.field import field_summary, field_text, write_field_outputs

        out = out_dir(args.out)
        if args.refine is not None and not 0 <= args.refine <= 4:
            raise ConfigError("--refine", f"must be a whole number from 0 to 4, got {args.refine}")
        hp = load_hand_problem(args.problem)
        fa = field_analysis_for_problem(hp, goal=args.goal, refine=args.refine, exact=args.exact)
        written = write_field_outputs(
            fa.field, fa.acquisition, fa.pull_in, hp.hand, out, hp.name, plots=not args.no_plots
        )
        summary = field_summary(fa.field, fa.acquisition, fa.pull_in, hp.hand)
        print(field_text(hp.name, summary, len(hp.hand), fa.acquisition.goal_kind))
        for w in written:
            print(f"written {w}")
        return 0
