"""``finger-opt verify``: a design in MuJoCo — finger-opt's answer and the settled export side by side."""

from __future__ import annotations

import json

from ..errors import ConfigError
from .base import Command, float_list, joint_numbers


class VerifyCommand(Command):
    name = "verify"
    help = "check a design in MuJoCo: finger-opt and the settled export side by side"
    description = "Settle the exported model in MuJoCo and compare it with finger-opt."
    epilog = """Settles the exported model in MuJoCo the way the paper settled its fingers
(tension ramped slowly from 0, joints overdamped, object fixed) and prints
finger-opt's answer beside MuJoCo's: for a finger file the posture, the force on
the object and the torques of stops and locks; for a hand file a sample of force-
field points (--points); with --pullout the pullout force per direction, free and
with pullout.lock_joints locked, with the file's friction, the load ramped until
the object escapes.  On a box or polygon object, or with phalanx profiles, a
finger file is compared with an IPOPT reference equilibrium (the potential's
minimum with every vertex-edge pair gap >= 0).  Exit 0 when every row agrees
within its tolerance, 1 when some do not (they are listed).  Needs the sim
extra: pip install 'finger-opt[sim]'.

examples:
  finger-opt verify problems/aukes2014_pinch.yaml
  finger-opt verify problems/aukes2014_spacing_33.yaml --points 12 --json
  finger-opt verify problems/aukes2014_pullout_44mm.yaml --pullout --angles-deg 0,30,60
"""

    def add_arguments(self, parser):
        parser.add_argument("problem", help="finger or hand problem file (YAML)")
        parser.add_argument("--points", type=int, default=12, metavar="N", help="hand files: field points (default 12)")
        parser.add_argument("--seed", type=int, default=0, help="hand files: which field points (default 0)")
        parser.add_argument("--pullout", action="store_true", help="hand files: compare pullout forces instead")
        parser.add_argument(
            "--angles-deg",
            metavar="A,B,..",
            help="with --pullout: pull directions (default: the file's pullout.angles_deg)",
        )
        parser.add_argument(
            "--lock-joints",
            "--locked",
            dest="lock_joints",
            metavar="J,..",
            help="with --pullout: joints locked in the second pull (default: pullout.lock_joints; "
            "'none': the free hand only)",
        )
        out_fmt = parser.add_mutually_exclusive_group()
        out_fmt.add_argument("--json", action="store_true", help="print the table as one JSON object")
        out_fmt.add_argument("--markdown", action="store_true", help="print the table as Markdown")

    def run(self, args) -> int:
        import numpy as np

        from ..config.kinds import KINDS, exporting_kinds, load_any
        from ..export.mjcf import load_mujoco
        from ..report.verify import verify_markdown, verify_text, verify_to_dict
        from ..verify import verify_problem

        load_mujoco()
        if args.points < 1:
            raise ConfigError("--points", f"must be >= 1, got {args.points}")
        prob = load_any(args.problem, kinds=exporting_kinds(), command="verify")
        if (args.pullout or args.angles_deg or args.lock_joints) and "pullout" not in KINDS[prob.kind].analyses:
            raise ConfigError("--pullout", "needs a hand problem file (a hand: block)")
        if (args.angles_deg or args.lock_joints) and not args.pullout:
            raise ConfigError("--angles-deg" if args.angles_deg else "--lock-joints", "goes with --pullout")
        angles = np.radians(float_list(args.angles_deg, "--angles-deg")) if args.angles_deg else None
        lock = None
        if args.lock_joints is not None:
            none = args.lock_joints.strip().lower() in ("", "none")
            lock = (
                [] if none else joint_numbers(float_list(args.lock_joints, "--lock-joints"), "--lock-joints", prob.hand)
            )
        v = verify_problem(
            prob, points=args.points, seed=args.seed, pullout=args.pullout, angles=angles, lock_joints=lock
        )
        if args.json:
            print(json.dumps(verify_to_dict(v)))
        elif args.markdown:
            print(verify_markdown(v))
        else:
            print(verify_text(v))
        return 0 if v.agrees else 1
