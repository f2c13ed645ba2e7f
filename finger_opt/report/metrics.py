"""The list of metrics studies can compute, as ``finger-opt metrics`` prints it."""

from __future__ import annotations


def metrics_table(rows: list[dict]) -> str:
    """One line per metric (name, direction, problem kinds, description) of
    :func:`~finger_opt.objectives.registry.describe`'s rows."""
    w = max(len(r["name"]) for r in rows)
    return "\n".join(f"{r['name']:<{w}}  {r['direction']:<8}  {r['problems']:<18}  {r['description']}" for r in rows)
