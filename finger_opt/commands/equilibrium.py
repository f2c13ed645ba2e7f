"""``finger-opt equilibrium``: one finger against a fixed object."""

from __future__ import annotations

import json

from .base import Command, check_plot_path


class EquilibriumCommand(Command):
    name = "equilibrium"
    help = "quasi-static finger–object equilibrium"
    description = "Solve the quasi-static equilibrium of a finger against a fixed object."
    epilog = """The problem file gives the finger (mm, deg, N·m), the tendon tension (N) and
the object (mm).  The finger closes from its open posture as the tension rises
from zero; the answer is the equilibrium it settles in, checked by the eq. 25
residual.

example:
  finger-opt equilibrium problems/aukes2014_pinch.yaml --json --plot pinch.png
"""

    def add_arguments(self, parser):
        parser.add_argument("problem", help="problem file (YAML)")
        parser.add_argument("--json", action="store_true", help="print one JSON object instead of a table")
        parser.add_argument("--plot", metavar="FILE.png", help="draw finger, object and contact forces to scale")

    def run(self, args) -> int:
        from ..analyses.equilibrium import equilibrium_for_problem
        from ..config.problem import load_problem
        from ..report.equilibrium import equilibrium_table, equilibrium_to_dict

        if args.plot:
            check_plot_path(args.plot, "--plot")
        prob = load_problem(args.problem)
        eq = equilibrium_for_problem(prob)
        if args.plot:
            from ..report.draw import plot_equilibrium

            plot_equilibrium(eq, prob.design, prob.object, args.plot, title=prob.name)
        if args.json:
            print(json.dumps(equilibrium_to_dict(eq)))
        else:
            print(equilibrium_table(eq, title=f"{prob.name}: equilibrium"))
            if args.plot:
                print(f"\nplot written to {args.plot}")
        return 0 if eq.converged else 1
