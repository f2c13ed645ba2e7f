"""What ``finger-opt sensitivity``, ``tolerance`` and ``refine`` share: the design they work on.

A command takes a problem file, or a study file and one of its designs (``--from knee|INDEX``,
from the study's finished results); :func:`load_target` resolves either into a :class:`Target`.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from ..errors import ConfigError


@dataclass
class Target:
    """The design a command works on: its problem mapping, and the study it came from (if any)."""

    name: str
    data: dict
    kind: str
    study: object = None
    index: int | None = None
    values: dict | None = None
    tolerances: object = None


def _is_study(data) -> bool:
    return isinstance(data, dict) and "problem" in data and "metrics" in data


def load_target(path: str, which: str | None, results_dir: str) -> Target:
    """A problem file, or a study file's design ``which`` (knee or an index) from its results."""
    from ..config.kinds import KINDS
    from ..config.yaml_io import load_yaml
    from ..studies.parameters import problem_kind

    raw = load_yaml(path)
    if _is_study(raw):
        from ..studies.refine import study_design
        from ..studies.spec import parse_study

        st = parse_study(raw, str(path))
        idx, values = study_design(st, Path(results_dir) / st.name, which or "knee")
        return Target(f"{st.name} design {idx}", st.point_problem(values), st.kind, st, idx, values, st.tolerances)
    if which is not None:
        raise ConfigError("--from", "takes a study file (sweeps/*.yaml); this is a problem file")
    kind = problem_kind(raw)
    prob = KINDS[kind].parse(raw, str(path))  # validated (tolerances too)
    data = {k: v for k, v in raw.items() if k != "tolerances"}
    return Target(prob.name or Path(path).stem, data, kind, tolerances=getattr(prob.spec, "tolerances", None))


def names(text: str | None) -> list[str] | None:
    """``'a,b'`` → ``['a', 'b']`` (None passes)."""
    return None if text is None else [t.strip() for t in text.split(",") if t.strip()]


def default_metrics(target: Target) -> list:
    """The study's metrics, or the smooth metrics of the problem kind (brake ones with a brakes: block)."""
    from ..objectives.registry import resolve

    if target.study is not None:
        return list(target.study.metrics)
    d = target.data
    if target.kind == "finger":
        n = len(d["finger"]["links_mm"])
        labels = [
            "tip_force_N",
            "contact_force_N",
            "tendon_travel_mm",
            *[f"brake_torque_Nm[{j}]" for j in range(1, n + 1)],
            "brake_torque_total_Nm",
        ]
    elif target.kind == "hand":
        labels = ["pull_in_N", "tip_force_N", "max_pull_in_N", "tendon_travel_mm"]
        if d.get("brakes") is not None:
            labels += ["brake_torque_total_Nm"]
    else:
        labels = ["tendon_travel_mm"]
    return [resolve(m, target.kind, "--metrics") for m in labels]


def metrics(target: Target, text: str | None) -> list:
    """``--metrics`` resolved for the target (default: :func:`default_metrics`)."""
    from ..objectives.registry import resolve

    given = names(text)
    if given is None:
        return default_metrics(target)
    return [resolve(m, target.kind, f"--metrics[{i}]") for i, m in enumerate(given)]


def add_target_arguments(parser) -> None:
    """PROBLEM, ``--from``, ``--results-dir``, ``--metrics``, ``--json``, ``--out``."""
    parser.add_argument("problem", metavar="PROBLEM", help="problem file, or a study file with --from")
    parser.add_argument(
        "--from",
        dest="from_",
        metavar="knee|INDEX",
        help="with a study file: its knee or the design of this index (default: knee)",
    )
    parser.add_argument(
        "--results-dir",
        default="results",
        metavar="DIR",
        help="the study's results are in DIR/<name>/ (default: results)",
    )
    parser.add_argument("--metrics", metavar="M,..", help="metrics (default: the study's, or the smooth ones)")
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    parser.add_argument("--out", metavar="DIR", help="also write the tables and plots here")


__all__ = ["Target", "add_target_arguments", "default_metrics", "load_target", "metrics", "names"]
