"""``finger-opt export-mjcf``: the MuJoCo model of a finger or hand problem and its object."""

from __future__ import annotations

from ..errors import ConfigError
from .base import Command


class ExportMjcfCommand(Command):
    name = "export-mjcf"
    help = "write the MuJoCo model of a finger or hand problem and its object"
    description = "Export a problem file (design, object, friction, locks) to MuJoCo MJCF."
    epilog = """Writes the MuJoCo model of a problem file (finger: or hand: files) and its object,
built with MuJoCo's own model API: capsule phalanges (a phalanx profile as the
mesh of its outline's core), hinge joints with stiff limits, springs
(stiffness, springref = preload) and the file's damping, a fixed
tendon with the pulley radii as coefficients driven by a tendon-force actuator,
locked joints as stiff equality constraints, the brake limits, and per-phalanx
and palm friction from the friction: block.  The object is a prism of its
outline: a circle a cylinder, a box a MuJoCo box, another polygon a mesh,
with the corner radii as the contact pairs' margin.  It is fixed, or with
--free-object translates (and turns, unless friction.object_rotation is fixed).
`finger-opt verify` checks that it settles where finger-opt says.  Needs the sim
extra: pip install 'finger-opt[sim]'.

examples:
  finger-opt export-mjcf problems/aukes2014_pinch.yaml -o pinch.xml
  finger-opt export-mjcf problems/aukes2014_pullout_44mm.yaml -o hand.xml --free-object
"""

    def add_arguments(self, parser):
        parser.add_argument("problem", help="finger or hand problem file (YAML)")
        parser.add_argument("-o", "--output", required=True, metavar="FILE.xml")
        parser.add_argument(
            "--friction",
            type=float,
            metavar="MU",
            help="one friction coefficient for every contact (default: the file's friction: block, else frictionless)",
        )
        parser.add_argument(
            "--free-object",
            action="store_true",
            help="let the object translate (and turn, unless friction.object_rotation is fixed)",
        )
        parser.add_argument(
            "--brakes",
            choices=["locked", "frictionloss"],
            default="locked",
            help="locked joints as equality constraints (default) or as frictionloss = brake limit",
        )
        parser.add_argument(
            "--quasi-static",
            action="store_true",
            help="write the overdamped joint damping `verify` settles with instead of the file's",
        )

    def run(self, args) -> int:
        from pathlib import Path

        from ..config.kinds import exporting_kinds, load_any
        from ..export.geoms import describe
        from ..export.mjcf import load_mujoco, problem_scene, problem_spec
        from ..io import atomic_write_text
        from ..model.friction import FrictionModel

        out = Path(args.output)
        if out.suffix.lower() != ".xml":
            raise ConfigError("-o", f"must end in .xml, got {args.output!r}")
        if out.parent.exists() and not out.parent.is_dir():
            raise ConfigError("-o", f"{out.parent} is a file, not a folder")
        if args.friction is not None and not 0 <= args.friction < float("inf"):
            raise ConfigError("--friction", "must be a number >= 0")
        load_mujoco()
        prob = load_any(args.problem, kinds=exporting_kinds(), command="export-mjcf")
        sc = problem_scene(prob)
        friction = None
        if args.friction is not None:
            rot = sc.friction.rotation if sc.friction is not None else "free"
            friction = FrictionModel.uniform(sc.hand, args.friction, rotation=rot)
        spec = problem_spec(
            prob, free_object=args.free_object, friction=friction, brakes=args.brakes, quasi_static=args.quasi_static
        )
        spec.compile()  # a model MuJoCo cannot load is never written
        out.parent.mkdir(parents=True, exist_ok=True)
        atomic_write_text(out, spec.to_xml())
        print(f"written {out}: {len(sc.fingers)} finger(s), {describe(sc.object)}, tendon {sc.tendon:g} N")
        return 0
