"""``finger-opt focus``: grasp-force-focus maps — stable, safe-and-stable and net regions (Zayas 1992)."""

from __future__ import annotations

import json

from .base import Command, out_dir


class FocusCommand(Command):
    name = "focus"
    help = "grasp-force-focus maps: stable, SAS and net regions"
    description = "Grasp-force-focus constraint sets of a three-contact planar grasp."
    epilog = """Contact codes (1 stable, 2 slipping, 3 separating per contact), the stable
region, and with fingers the safe-and-stable (SAS) region per rotation sample,
the net SAS region over the rotation range and, with error_radius_mm, the robust
maximum moment (Zayas 1992).

examples:
  finger-opt focus problems/zayas1992_robust_50deg.yaml --out results/zayas50
  finger-opt focus problems/sri_focus_brakes.yaml --out results/sri_brakes --json
"""

    def add_arguments(self, parser):
        parser.add_argument("problem", help="focus problem file (YAML, with a focus: block)")
        parser.add_argument(
            "--out", required=True, metavar="DIR", help="write summary.json, focus_map.csv and plots here"
        )
        parser.add_argument("--json", action="store_true", help="print the summary as one JSON object")
        parser.add_argument("--no-plots", action="store_true", help="skip the plots")

    def run(self, args) -> int:
        from ..analyses.focus import focus_analysis_for_problem
        from ..config.focus import load_focus_problem
        from ..report.focus import focus_summary, focus_text, write_focus_outputs

        out = out_dir(args.out)
        fp = load_focus_problem(args.problem)
        fa = focus_analysis_for_problem(fp)
        written = write_focus_outputs(fa.map, out, fp.name, fa.robust, fa.best_focus, plots=not args.no_plots)
        summ = focus_summary(fa.map, fa.robust, fa.best_focus)
        if args.json:
            print(json.dumps(summ))
        else:
            print(focus_text(fp.name, summ))
            for w in written:
                print(f"written {w}")
        return 0
