"""Views of refinements: the command's table and what the study report shows of them (draws only)."""

from __future__ import annotations

from .sensitivity import num


def refine_rows(summaries: list[dict], params: list, objectives: list, cons_labels: list) -> list[list[str]]:
    """Per refinement (``refine.json`` entries): start → refined parameters and metrics, counts, why it stopped."""
    rows = []
    for r in summaries:
        a, b = r["start_design"], r["refined"]
        cells = [str(r["start"])]
        cells += [f"{num(a.get(p), 6)} → {num(b.get(p), 6)}" for p in params]
        cells += [f"{num(a.get(m))} → {num(b.get(m))}" for m in dict.fromkeys([*objectives, *cons_labels])]
        cells += [str(r["evaluations"]), str(r["solves"])]
        rows.append(cells)
    return rows


def refine_table(refinements, study) -> str:
    """The text the ``refine`` command prints."""
    summaries = [r.to_json() for r in refinements]
    objectives = [o for o, _ in study.objectives]
    cons = [c.label for c in study.constraints]
    params = summaries[0]["parameters"] if summaries else []
    heads = ["start", *params, *dict.fromkeys([*objectives, *cons]), "evaluations", "equilibrium solves"]
    rows = [heads] + refine_rows(summaries, params, objectives, cons)
    widths = [max(len(r[k]) for r in rows) + 2 for k in range(len(heads))]
    out = [
        f"refinement of {study.name}: "
        + ", ".join(f"{s['objective'][1]} {s['objective'][0]}" for s in summaries[:1])
        + (
            " with "
            + ", ".join(f"{c[0]} {'≥' if c[1] == 'min' else '≤'} {c[2]:.6g}" for c in summaries[0]["constraints"])
            if summaries and summaries[0]["constraints"]
            else ""
        )
    ]
    out.append("")
    for i, r in enumerate(rows):
        out.append("".join(c.ljust(widths[k]) if k == 0 else c.rjust(widths[k]) for k, c in enumerate(r)).rstrip())
        if i == 0:
            out.append("-" * sum(widths))
    out.append("")
    for s in summaries:
        gain = s["improvement"]
        out.append(
            f"design {s['start']}: {s['iterations']} iterations, {s['evaluations']} evaluations "
            "(each: the objective and constraint metrics with their exact gradients; "
            f"{s['solves']} equilibrium solves in all), "
            f"{s['seconds']:.1f} s; {s['objective'][0]} "
            f"{'+' if gain is not None and gain >= 0 else ''}{num(gain)}; {s['stop']}"
        )
    return "\n".join(out)


__all__ = ["refine_rows", "refine_table"]
