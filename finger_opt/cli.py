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
  finger-opt brakes problems/aukes2014_pinch.yaml --gamma 2 --mu 0.5 --out results/brakes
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


EPILOG_BRAKES = """The brakes lock every joint at the equilibrium of the problem file (or at the
angles of --lock-deg, free joints settling first).  Each contact's normal force
is then scaled by gamma and a tangential force lambda*f_n added along the
phalanx surface, lambda in [-mu, mu]; the brakes must hold the change (eq. 25,
the paper's eqs. 30-32).  With a brakes: block in the problem file, the
smallest electrolaminate brake per joint is sized for required torque x safety.

examples:
  finger-opt brakes problems/aukes2014_pinch.yaml
  finger-opt brakes problems/aukes2014_pinch.yaml --gamma 2 --mu 0 --json
  finger-opt brakes problems/aukes2014_pinch.yaml --safety 2 --out results/brakes
"""


def _nonneg(option: str, value, minimum: float = 0.0):
    if value is None:
        return None
    if not (value == value) or value < minimum or value == float("inf"):
        raise ConfigError(option, f"must be a finite number >= {minimum:g}, got {value:g}")
    return value


def _lock_angles(text: str, prob) -> "np.ndarray":
    """``--lock-deg 76,32,free`` → radians with NaN for free joints, checked against the limits."""
    import numpy as np

    parts = [p.strip() for p in text.split(",")]
    n = prob.design.n
    if len(parts) != n:
        raise ConfigError("--lock-deg", f"must have {n} comma-separated values (one per joint), got {len(parts)}")
    out = np.full(n, np.nan)
    for i, p in enumerate(parts):
        if p.lower() in ("free", "-", "nan", ""):
            continue
        try:
            v = float(p)
        except ValueError:
            raise ConfigError(f"--lock-deg[{i}]", f"must be a number or 'free', got {p!r}") from None
        lo, hi = np.degrees(prob.design.joint_limits[i])
        if not (v == v) or not lo - 1e-9 <= v <= hi + 1e-9:
            raise ConfigError(f"--lock-deg[{i}]", f"must lie within the joint limits [{lo:g}, {hi:g}]")
        out[i] = np.radians(v)
    return out


def _cmd_brakes(args) -> int:
    from .analyses.brakes import BrakeAnalysisError, LockPostureError, brakes_for_problem
    from .config.problem import load_problem
    from .report.brakes import brakes_table, brakes_to_dict, write_brake_outputs

    gamma = _nonneg("--gamma", args.gamma)
    mu = _nonneg("--mu", args.mu)
    safety = _nonneg("--safety", args.safety, 1.0)
    if args.out:
        from pathlib import Path
        p = Path(args.out)
        if p.exists() and not p.is_dir():
            raise ConfigError("--out", f"{p} is a file, not a folder")
    prob = load_problem(args.problem)
    locked = _lock_angles(args.lock_deg, prob) if args.lock_deg else None
    try:
        res = brakes_for_problem(prob, gamma=gamma, mu=mu, safety=safety, locked=locked)
    except LockPostureError as exc:
        print(f"finger-opt: brakes: {exc}", file=sys.stderr)
        return 1
    except BrakeAnalysisError as exc:
        raise ConfigError("--lock-deg" if args.lock_deg else "brakes", str(exc)) from None
    written = write_brake_outputs(res, args.out, prob.name or "problem") if args.out else []
    if args.json:
        print(json.dumps(brakes_to_dict(res)))
    else:
        print(brakes_table(res, title=f"{prob.name}: brake torques"))
        for w in written:
            print(f"written {w}")
    return 0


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
    b = sub.add_parser("brakes", help="brake torques for grip loads, and brake sizing",
                       description="Required brake torques of the locked finger under changed "
                                   "contact loads (IJRR 2014 §4.4), and electrolaminate brake sizing.",
                       epilog=EPILOG_BRAKES, formatter_class=argparse.RawDescriptionHelpFormatter)
    b.add_argument("problem", help="problem file (YAML)")
    b.add_argument("--gamma", type=float, metavar="G",
                   help="normal-force scale of the design load (default: brakes.gamma, else 2)")
    b.add_argument("--mu", type=float, metavar="M",
                   help="friction bound |lambda| <= M at every contact (default: brakes.mu, else 0.5)")
    b.add_argument("--safety", type=float, metavar="S",
                   help="safety factor on the required torque for sizing (default: brakes.safety_factor, else 1.5)")
    b.add_argument("--lock-deg", metavar="Q1,Q2,..",
                   help="lock these joints while closing (degrees, 'free' for a free joint); "
                        "default: the file's locked_deg")
    b.add_argument("--json", action="store_true", help="print one JSON object instead of the table")
    b.add_argument("--out", metavar="DIR", help="also write CSV tables and the torque-vs-gamma plot here")
    b.set_defaults(func=_cmd_brakes)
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
