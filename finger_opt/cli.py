"""The ``finger-opt`` command line: parse, call the library, print or write.

Exit status: 0 success; 1 the analysis ran but found no valid answer (e.g.
an equilibrium that does not converge, or an invalid object position: the
result is still printed); 2 a user mistake (bad problem file or arguments),
reported on one line of stderr without a traceback.
"""

from __future__ import annotations

import argparse
import json
import sys

from .errors import ConfigError

EPILOG_MAIN = """examples:
  finger-opt equilibrium problems/aukes2014_pinch.yaml
  finger-opt equilibrium problems/aukes2014_pinch.yaml --json
  finger-opt equilibrium problems/aukes2014_pinch.yaml --plot results/pinch.png
"""

EPILOG_EQ = """The problem file gives the finger (mm, deg, N·m), the tendon tension (N) and
the object (mm).  The finger closes from its open posture as the tension rises
from zero; the answer is the equilibrium it settles in, checked by the eq. 25
residual.

example:
  finger-opt equilibrium problems/aukes2014_pinch.yaml --json --plot pinch.png
"""


class _Parser(argparse.ArgumentParser):
    """argparse with one-line errors and exit status 2."""

    def error(self, message):  # noqa: D401
        self.exit(2, f"{self.prog}: {message}\n")


_PLOT_SUFFIXES = (".png", ".pdf", ".svg")


def _check_plot_path(path: str, option: str) -> None:
    """Reject a plot path matplotlib cannot write before any work is done."""
    from pathlib import Path

    p = Path(path)
    if p.suffix.lower() not in _PLOT_SUFFIXES:
        raise ConfigError(option, f"must end in one of {', '.join(_PLOT_SUFFIXES)}, got {path!r}")
    for parent in p.parents:
        if parent.exists():
            if not parent.is_dir():
                raise ConfigError(option, f"{parent} is a file, not a folder")
            break


def _cmd_equilibrium(args) -> int:
    from .config.problem import load_problem
    from .report.equilibrium import equilibrium_table, equilibrium_to_dict
    from .statics.equilibrium import solve_equilibrium

    if args.plot:
        _check_plot_path(args.plot, "--plot")
    prob = load_problem(args.problem)
    eq = solve_equilibrium(prob.design, prob.object_center, prob.object_radius, prob.tendon,
                           locked=prob.locked)
    if args.plot:
        from .report.draw import plot_equilibrium
        plot_equilibrium(eq, prob.design, prob.object_center, prob.object_radius, args.plot,
                         title=prob.name)
    if args.json:
        print(json.dumps(equilibrium_to_dict(eq)))
    else:
        print(equilibrium_table(eq, title=f"{prob.name}: equilibrium"))
        if args.plot:
            print(f"\nplot written to {args.plot}")
    return 0 if eq.converged else 1


def build_parser() -> argparse.ArgumentParser:
    """The argument parser (exposed for documentation and tests)."""
    from . import __version__

    p = _Parser(prog="finger-opt", description="Design underactuated, tendon-driven robot fingers.",
                epilog=EPILOG_MAIN, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--version", action="version", version=f"finger-opt {__version__}")
    sub = p.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    sub.required = True
    e = sub.add_parser("equilibrium", help="quasi-static finger–object equilibrium",
                       description="Solve the quasi-static equilibrium of a finger against a fixed object.",
                       epilog=EPILOG_EQ, formatter_class=argparse.RawDescriptionHelpFormatter)
    e.add_argument("problem", help="problem file (YAML)")
    e.add_argument("--json", action="store_true", help="print one JSON object instead of a table")
    e.add_argument("--plot", metavar="FILE.png", help="draw finger, object and contact forces to scale")
    e.set_defaults(func=_cmd_equilibrium)
    return p


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``finger-opt`` console script."""
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return args.func(args)
    except ConfigError as exc:
        print(f"finger-opt: {exc}", file=sys.stderr)
        return 2
    except OSError as exc:
        print(f"finger-opt: {exc.filename or ''}: {exc.strerror or exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("finger-opt: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
