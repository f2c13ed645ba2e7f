"""``finger-opt metrics``: the metrics studies can compute."""

from __future__ import annotations

import json

from .base import Command


class MetricsCommand(Command):
    name = "metrics"
    help = "list the metrics studies can compute"
    description = (
        "The metrics a study file can name (metrics:, objectives:, constraints:): name, the better "
        "direction, the problem kinds they apply to, what they measure."
    )

    def add_arguments(self, parser):
        parser.add_argument("--json", action="store_true")

    def run(self, args) -> int:
        from ..objectives.registry import describe

        rows = describe()
        if args.json:
            print(json.dumps(rows))
        else:
            from ..report.metrics import metrics_table

            print(metrics_table(rows))
        return 0
