"""``finger-opt brakes``: brake torques for grip loads, and brake sizing (IJRR 2014 §4.4)."""

from __future__ import annotations

import json

from ..errors import AnalysisError, ConfigError
from .base import Command, nonneg, out_dir


def lock_angles(text: str, design):
    """``--lock-deg 76,32,free`` → radians with NaN for free joints, checked against the limits."""
    import numpy as np

    parts = [p.strip() for p in text.split(",")]
    n = design.n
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
        lo, hi = np.degrees(design.joint_limits[i])
        if not (v == v) or not lo - 1e-9 <= v <= hi + 1e-9:
            raise ConfigError(f"--lock-deg[{i}]", f"must lie within the joint limits [{lo:g}, {hi:g}]")
        out[i] = np.radians(v)
    return out


class BrakesCommand(Command):
    name = "brakes"
    help = "brake torques for grip loads, and brake sizing"
    description = (
        "Required brake torques of the locked finger under changed contact loads (IJRR 2014 §4.4), "
        "and electrolaminate brake sizing."
    )
    epilog = """The brakes lock every joint at the equilibrium of the problem file (or at the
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

    def add_arguments(self, parser):
        parser.add_argument("problem", help="problem file (YAML)")
        parser.add_argument(
            "--gamma",
            type=float,
            metavar="G",
            help="normal-force scale of the design load (default: brakes.gamma, else 2)",
        )
        parser.add_argument(
            "--mu",
            type=float,
            metavar="M",
            help="friction bound |lambda| <= M at every contact (default: brakes.mu, else 0.5)",
        )
        parser.add_argument(
            "--safety",
            type=float,
            metavar="S",
            help="safety factor on the required torque for sizing (default: brakes.safety_factor, else 1.5)",
        )
        parser.add_argument(
            "--lock-deg",
            metavar="Q1,Q2,..",
            help="lock these joints while closing (degrees, 'free' for a free joint); default: the file's locked_deg",
        )
        parser.add_argument("--json", action="store_true", help="print one JSON object instead of the table")
        parser.add_argument("--out", metavar="DIR", help="also write CSV tables and the torque-vs-gamma plot here")

    def run(self, args) -> int:
        from ..analyses.brakes import (
            LoadCaseError,
            LockedJointsError,
            LockPostureError,
            ObjectPlacementError,
            brakes_for_problem,
        )
        from ..config.problem import load_problem
        from ..report.brakes import brakes_table, brakes_to_dict, write_brake_outputs

        gamma = nonneg("--gamma", args.gamma)
        mu = nonneg("--mu", args.mu)
        safety = nonneg("--safety", args.safety, 1.0)
        if args.out:
            out_dir(args.out)
        prob = load_problem(args.problem)
        locked = lock_angles(args.lock_deg, prob.design) if args.lock_deg is not None else None
        try:
            res = brakes_for_problem(prob, gamma=gamma, mu=mu, safety=safety, locked=locked)
        except ObjectPlacementError as exc:  # the object cannot be where the file puts it
            raise ConfigError("object.center_mm", exc.reason) from None
        except LockPostureError as exc:
            raise AnalysisError(f"brakes: {exc}") from None
        except LockedJointsError as exc:
            raise ConfigError("--lock-deg" if args.lock_deg else "locked_deg", str(exc)) from None
        except LoadCaseError as exc:
            raise ConfigError(f"brakes.load_cases[{exc.case}]", str(exc)) from None
        written = write_brake_outputs(res, args.out, prob.name or "problem") if args.out else []
        if args.json:
            print(json.dumps(brakes_to_dict(res)))
        else:
            print(brakes_table(res, title=f"{prob.name}: brake torques"))
            for w in written:
                print(f"written {w}")
        return 0
