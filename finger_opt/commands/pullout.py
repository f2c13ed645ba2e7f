"""``finger-opt pullout``: pullout force per direction, frictionless or with Coulomb friction (§4.6, §6)."""

from __future__ import annotations

import json

from ..errors import ConfigError
from .base import Command, float_list, joint_numbers, nonneg, out_dir


class PulloutCommand(Command):
    name = "pullout"
    help = "pullout force per direction, frictionless or with friction"
    description = (
        "Pullout force of a hand per pull direction (§4.6, §6): frictionless (bisection on the exact "
        "field) or, with --friction, by incremental loading with Coulomb friction."
    )
    epilog = """The object settles in the hand from object.center_mm (default: on the centre
line touching the palm); then a force along each angle (0 = straight out of
the palm, positive towards +x) grows until no equilibrium remains.

With --friction MU (or a problem file with a friction: block) the load grows in
increments along each angle and every step solves the quasi-static problem with
Coulomb friction (stick, slip, separated per contact) from the previous state;
the free and locked hands are pulled with and without friction.

examples:
  finger-opt pullout problems/aukes2014_spacing_33.yaml --angles-deg 0,15,30,45,60
  finger-opt pullout problems/aukes2014_spacing_33.yaml --lock-joints 2 --json
  finger-opt pullout problems/aukes2014_pullout_44mm.yaml --friction 0.5 --locked 2 --out results/pullout44
"""

    def add_arguments(self, parser):
        parser.add_argument("problem", help="hand problem file (YAML, with a hand: block)")
        parser.add_argument(
            "--angles-deg", metavar="A,B,..", help="pull directions (default: the file's pullout.angles_deg)"
        )
        parser.add_argument(
            "--lock-joints",
            "--locked",
            dest="lock_joints",
            metavar="J,..",
            help="also pull with these joints locked at the settled grasp",
        )
        parser.add_argument(
            "--friction",
            type=float,
            metavar="MU",
            help="frictional pullout (incremental, Coulomb μ=MU at every contact and the palm), "
            "with and without friction; default: the file's friction: block if any",
        )
        parser.add_argument(
            "--frictionless",
            action="store_true",
            help="ignore the file's friction: block (the frictionless bisection method)",
        )
        parser.add_argument(
            "--increment",
            type=float,
            metavar="N",
            help="load increment of the frictional pullout (default: pullout.increment_N, else 0.1)",
        )
        parser.add_argument("--json", action="store_true", help="print one JSON object")
        parser.add_argument("--no-plots", action="store_true", help="with --out and friction: skip the plots")
        parser.add_argument(
            "--out",
            metavar="DIR",
            help="also write pullout.csv, pullout.json and a polar plot "
            "(with friction also trajectories.csv and trajectories.png)",
        )

    def run(self, args) -> int:
        import numpy as np

        from ..analyses.pullout import pullout_analysis_for_problem
        from ..config.hand import load_hand_problem

        out = out_dir(args.out) if args.out else None
        hp = load_hand_problem(args.problem)
        angles = np.radians(float_list(args.angles_deg, "--angles-deg")) if args.angles_deg is not None else None
        lock = (
            joint_numbers(float_list(args.lock_joints, "--lock-joints"), "--lock-joints", hp.hand)
            if args.lock_joints is not None
            else None
        )
        mu = args.friction
        if mu is not None and not (mu == mu and 0 <= mu < float("inf")):
            raise ConfigError("--friction", f"must be a finite number >= 0, got {mu:g}")
        increment = nonneg("--increment", args.increment, 1e-6)
        pa = pullout_analysis_for_problem(
            hp,
            angles,
            lock,
            friction=mu,
            frictionless=args.frictionless,
            increment=increment,
            field=out is not None and not args.no_plots,
        )
        if pa.frictional:
            return self._frictional(args, hp, pa, out)
        from ..report.pullout import pullout_text, pullout_to_dict, write_pullout_outputs

        written = write_pullout_outputs(pa.runs, pa.lock_joints, out, hp.name) if out is not None else []
        if args.json:
            print(json.dumps(pullout_to_dict(pa.runs, pa.lock_joints)))
        else:
            print(pullout_text(pa.runs, pa.lock_joints, hp.name))
            if written:
                print("written " + ", ".join(map(str, written)))
        return 0

    @staticmethod
    def _frictional(args, hp, pa, out) -> int:
        import numpy as np

        from ..report.friction import frictional_summary, frictional_text, write_friction_outputs

        data = frictional_summary(pa, hp.name)
        written = []
        if out is not None:
            written = write_friction_outputs(pa, out, hp.name, plots=not args.no_plots)
        if args.json:
            print(json.dumps(data))
            return 0
        print(frictional_text(pa, hp.name, data))
        for w in written:
            print(f"written {w}")
        return 0 if all(np.isfinite(r.force).all() and len(r.paths) for r in pa.runs) else 1
