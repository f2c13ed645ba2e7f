"""The ``finger-opt`` command line: a table of commands, the parser built from it, and exit statuses.

Each command is a small class in :mod:`finger_opt.commands` (parse, one library call, print or
write through :mod:`finger_opt.report`); a new command is one module and one entry in
:data:`COMMANDS`.

Exit status: 0 success; 1 the analysis ran but found no valid answer (e.g.
an equilibrium that does not converge, or an invalid object position: the
result is still printed); 2 a user mistake (bad problem file or arguments) or
an unusable storage or disk (unreachable, damaged, full), reported on one line
of stderr without a traceback; 128 + N a sweep or search stopped by signal N
(130 Ctrl-C, 143 SIGTERM, 129 SIGHUP) after handing its points back.
"""

from __future__ import annotations

import argparse
import sys

from .commands.base import Command
from .commands.brakes import BrakesCommand
from .commands.equilibrium import EquilibriumCommand
from .commands.export_mjcf import ExportMjcfCommand
from .commands.field import FieldCommand
from .commands.focus import FocusCommand
from .commands.metrics import MetricsCommand
from .commands.pullout import PulloutCommand
from .commands.refine import RefineCommand
from .commands.report import ReportCommand
from .commands.sensitivity import SensitivityCommand
from .commands.study import SearchCommand, SweepCommand
from .commands.tolerance import ToleranceCommand
from .commands.verify import VerifyCommand
from .errors import AnalysisError, ConfigError

COMMANDS: dict[str, type[Command]] = {
    cls.name: cls
    for cls in (
        EquilibriumCommand,
        BrakesCommand,
        FieldCommand,
        PulloutCommand,
        FocusCommand,
        ExportMjcfCommand,
        VerifyCommand,
        SweepCommand,
        SearchCommand,
        ReportCommand,
        SensitivityCommand,
        ToleranceCommand,
        RefineCommand,
        MetricsCommand,
    )
}
"""Command name → its class, in the order ``finger-opt --help`` lists them."""

EPILOG_MAIN = """examples:
  finger-opt equilibrium problems/aukes2014_pinch.yaml
  finger-opt equilibrium problems/aukes2014_pinch.yaml --json
  finger-opt equilibrium problems/aukes2014_pinch.yaml --plot results/pinch.png
  finger-opt brakes problems/aukes2014_pinch.yaml --gamma 2 --mu 0.5 --out results/brakes
  finger-opt field problems/aukes2014_spacing_33.yaml --out results/spacing33
  finger-opt pullout problems/aukes2014_spacing_33.yaml --angles-deg 0,15,30,45,60
  finger-opt focus problems/zayas1992_robust_50deg.yaml --out results/zayas50
  finger-opt export-mjcf problems/aukes2014_pinch.yaml -o results/pinch.xml
  finger-opt verify problems/aukes2014_pinch.yaml
  finger-opt sweep sweeps/pulley_ratio.yaml
  finger-opt search sweeps/search_hand.yaml --workers 2
  finger-opt report results/pulley_ratio
  finger-opt sensitivity problems/aukes2014_pinch.yaml
  finger-opt tolerance sweeps/pulley_ratio.yaml --from knee
  finger-opt refine sweeps/pulley_ratio.yaml --from knee --objective tip_force_N
  finger-opt metrics
"""

EXIT_STATUS: tuple[tuple[type[BaseException], int], ...] = (
    (ConfigError, 2),  # a user's mistake, or a storage or disk that cannot be used
    (OSError, 2),  # a file that cannot be written (disk full, no permission)
    (AnalysisError, 1),  # the analysis ran but found no valid answer
)
"""Typed errors → exit status, the first that matches; each is reported on one line of stderr."""


class _Parser(argparse.ArgumentParser):
    """argparse with one-line errors and exit status 2."""

    def error(self, message):
        self.exit(2, f"{self.prog}: {message}\n")


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of every command in :data:`COMMANDS` (exposed for documentation and tests)."""
    from . import __version__

    p = _Parser(
        prog="finger-opt",
        description="Design underactuated, tendon-driven robot fingers.",
        epilog=EPILOG_MAIN,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("--version", action="version", version=f"finger-opt {__version__}")
    sub = p.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    sub.required = True
    for name, cls in COMMANDS.items():
        command = cls()
        sp = sub.add_parser(
            name,
            help=cls.help,
            description=cls.description or None,
            epilog=cls.epilog or None,
            formatter_class=argparse.RawDescriptionHelpFormatter,
        )
        command.add_arguments(sp)
        sp.set_defaults(command_object=command)
    return p


def _message(exc: BaseException) -> str:
    """The one line a typed error is reported as."""
    if isinstance(exc, OSError) and not isinstance(exc, ConfigError):
        where = f"{exc.filename}: " if exc.filename else ""
        return f"{where}{exc.strerror or exc}"
    return str(exc)


def _log_notices() -> None:
    """The library's notices (a store rebuilt or moved aside) as ``finger-opt: …`` lines on stderr."""
    import logging

    class Stderr(logging.Handler):
        def emit(self, record):
            print(f"finger-opt: {record.getMessage()}", file=sys.stderr)  # sys.stderr now, not at set-up

    lg = logging.getLogger("finger_opt")
    if not any(type(h).__name__ == "Stderr" for h in lg.handlers):
        lg.addHandler(Stderr())
        lg.setLevel(logging.WARNING)
        lg.propagate = False


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``finger-opt`` console script."""
    args = build_parser().parse_args(argv)
    _log_notices()
    try:
        return args.command_object.run(args)
    except tuple(t for t, _ in EXIT_STATUS) as exc:
        print(f"finger-opt: {_message(exc)}", file=sys.stderr)
        return next(code for t, code in EXIT_STATUS if isinstance(exc, t))
    except KeyboardInterrupt:
        print("finger-opt: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
