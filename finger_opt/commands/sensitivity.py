"""``finger-opt sensitivity``: exact derivatives of the metrics in the design's numbers."""

from __future__ import annotations

import json

from .base import Command, out_dir
from .design import add_target_arguments, load_target, metrics, names


class SensitivityCommand(Command):
    name = "sensitivity"
    help = "exact derivatives of the metrics in the design's numbers"
    description = "Exact derivatives of the metrics in the design's numbers."
    epilog = """Exact derivatives of the metrics (rows) with respect to the problem's numbers (columns),
by implicit differentiation of the equilibria; parameters are key paths of the file in its units
(finger.links_mm[0], tendon_N, object.center_mm[0], ...) or the study parameters beta1, beta2, ...,
tendon_travel_mm, finger_length_mm, phalanx_ratio.  A metric on a kink shows its right/left
derivatives (a/b*); a metric that is not smooth says so.

examples:
  finger-opt sensitivity problems/aukes2014_pinch.yaml
  finger-opt sensitivity problems/aukes2014_study1.yaml --metrics pull_in_N,tip_force_N --params beta1,beta2
  finger-opt sensitivity sweeps/pulley_ratio.yaml --from knee --json
  finger-opt sensitivity problems/aukes2014_pinch.yaml --out results/pinch_sensitivity
"""

    def add_arguments(self, parser):
        add_target_arguments(parser)
        parser.add_argument(
            "--params", metavar="P,..", help="parameters (default: the study's, or every design quantity of the file)"
        )

    def run(self, args) -> int:
        from ..report.sensitivity import sensitivity_table, write_sensitivity_outputs
        from ..studies.sensitivity import check_parameter, default_parameters, design_sensitivity

        if args.out:
            out_dir(args.out)
        t = load_target(args.problem, args.from_, args.results_dir)
        refs = _metrics(t, args.metrics)
        params = names(args.params)
        if params is None:
            params = t.study.parameter_paths if t.study is not None else default_parameters(t.data, t.kind)
        params = [check_parameter(p, t.data, t.kind, f"--params[{i}]") for i, p in enumerate(params)]
        sens = design_sensitivity(t.data, t.kind, refs, params)
        if args.json:
            print(json.dumps(sens.to_json()))
        else:
            print(
                sensitivity_table(
                    sens, title=f"{t.name}: exact sensitivities (∂ metric / ∂ parameter, in the file's units)"
                )
            )
        if args.out:
            quantities = {r.label: r.quantity for r in refs}
            for w in write_sensitivity_outputs(sens, args.out, t.name, quantities, _widths(t, params)):
                if not args.json:
                    print(f"written {w}")
        return 0 if any(v is not None for v in sens.values.values()) else 1


def _metrics(t, text: str | None) -> list:
    """``--metrics`` resolved, accepting for a finger problem the equilibrium's own rows by the
    names the table and JSON give them (``q_deg[i]``, ``force_on_object_N[x|y]``): a finger's
    table always has them."""
    given = names(text)
    if given is None or t.kind != "finger":
        return metrics(t, text)
    n = len(t.data["finger"]["links_mm"])
    own = {f"q_deg[{i + 1}]" for i in range(n)} | {"force_on_object_N[x]", "force_on_object_N[y]"}
    rest = [m for m in given if m not in own]
    return metrics(t, ",".join(rest)) if rest else []


def _widths(t, params: list) -> dict | None:
    """± of the parameters the target's tolerances name (tornado bars scaled by them)."""
    if t.tolerances is None:
        return None
    from ..studies.tolerance import resolve_tolerances

    tols = {x.path: x.width for x in resolve_tolerances(t.tolerances, t.data, t.kind)}
    return {p: tols[p] for p in params if p in tols} or None
