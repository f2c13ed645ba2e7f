"""The ``finger-opt verify`` table: finger-opt and MuJoCo side by side (text, Markdown, JSON).

The Markdown is exactly what ``finger-opt verify --markdown`` prints, so a README
block can be regenerated from the command it quotes.
"""

from __future__ import annotations

from dataclasses import asdict

import numpy as np

# Printed decimals per unit: enough to show the tolerance's digit.
_DECIMALS = {"deg": 2, "N": 3, "N·m": 4, "mm": 2}
_HEAD = ("case", "quantity", "finger-opt", "MuJoCo", "difference", "tolerance", "agrees")
_WHAT = {
    "finger": "the finger settled in the exported model (tension ramped slowly from 0, joints overdamped, "
    "object fixed)",
    "field": "field points, the hand settled in the exported model at each (tension ramped slowly from 0, "
    "joints overdamped, object fixed)",
    "pullout": "pullout forces, the exported hand pulled in MuJoCo (load ramped until the object escapes)",
}


def _values(vals, unit: str) -> str:
    if not vals:
        return "—"
    d = _DECIMALS.get(unit, 3)
    return ", ".join(f"{round(v, d) + 0.0:.{d}f}".replace("-", "−") for v in vals)


def _num(x: float) -> str:
    if not np.isfinite(x):
        return "—"
    return "0" if abs(x) < 1e-12 else f"{x:.2g}".replace("e-0", "e−").replace("e-", "e−").replace("-", "−")


def _agrees(r) -> str:
    if r.agrees:
        return "yes"
    from ..verify.verification import BRANCH, SNAP

    if r.cause == BRANCH:
        return "no (another branch)"
    if r.cause == SNAP:
        return "no (ends in a snap)"
    return "no" + (f" ({r.note})" if r.note else "")


def _cells(v) -> list[tuple]:
    return [
        (
            r.case,
            f"{r.quantity} [{r.unit}]",
            _values(r.finger_opt, r.unit),
            _values(r.mujoco, r.unit),
            _num(r.error),
            _num(r.tolerance),
            _agrees(r),
        )
        for r in v.rows
    ]


def _summary(v) -> list[str]:
    s = v.soft
    lines = [
        (
            f"MuJoCo's soft constraints at the settled states: contacts penetrate ≤ {_num(s['penetration_mm'])} "
            f"mm, stops are overshot by ≤ {_num(s['stop_overshoot_deg'])}°, locks are off by ≤ "
            f"{_num(s['lock_error_deg'])}°."
        )
    ]
    lines += list(v.notes)
    for why in dict.fromkeys(r.diagnosis for r in v.rows if r.diagnosis and not r.agrees):
        cases = sorted({r.case for r in v.rows if r.diagnosis == why})
        lines.append(f"{', '.join(cases)}: {why}.")
    bad = v.disagreeing()
    lines.append(f"All {len(v.rows)} rows agree." if not bad else f"{len(bad)} of {len(v.rows)} rows disagree.")
    return lines


def _title(v) -> str:
    return f"{v.problem or 'problem'}: finger-opt against MuJoCo {v.mujoco_version}, {_WHAT[v.kind]}."


def verify_markdown(v) -> str:
    """The comparison as Markdown: a title line, the table, what the soft constraints did, the verdict."""
    lines = [_title(v), "", "| " + " | ".join(_HEAD) + " |", "|" + "---|" * len(_HEAD)]
    for c in _cells(v):
        lines.append("| " + " | ".join(x.replace("|", "\\|") for x in c) + " |")
    return "\n".join(lines + [""] + _summary(v))


def verify_table(v, only_disagreeing: bool = False) -> str:
    """The comparison as an aligned text table (``only_disagreeing``: those rows alone)."""
    cells = [c for c, r in zip(_cells(v), v.rows) if not (only_disagreeing and r.agrees)]
    widths = [max(len(h), *(len(c[i]) for c in cells)) if cells else len(h) for i, h in enumerate(_HEAD)]

    def fmt(row):
        return "  ".join(x.ljust(w) for x, w in zip(row, widths)).rstrip()

    lines = [fmt(_HEAD), fmt(tuple("-" * w for w in widths))] + [fmt(c) for c in cells]
    return "\n".join(lines)


def verify_text(v) -> str:
    """What ``finger-opt verify`` prints: the title, the table, the summary and, when some rows
    disagree, those rows again."""
    out = [_title(v), "", verify_table(v), ""] + _summary(v)
    if not v.agrees:
        out += ["", "disagreeing rows:", verify_table(v, only_disagreeing=True)]
    return "\n".join(out)


def verify_to_dict(v) -> dict:
    """JSON-ready: ``problem, kind, agrees, mujoco_version, rows, soft, tolerances, settings, notes``.

    Each row: ``case, quantity, unit, finger_opt, mujoco`` (lists in the unit), ``difference``,
    ``tolerance``, ``agrees``, ``note``, ``diagnosis``.
    """

    def num(x):
        return None if not np.isfinite(x) else float(x)

    rows = [
        {
            "case": r.case,
            "quantity": r.quantity,
            "unit": r.unit,
            "finger_opt": list(r.finger_opt),
            "mujoco": list(r.mujoco),
            "difference": num(r.error),
            "tolerance": num(r.tolerance),
            "agrees": r.agrees,
            "note": r.note,
            "diagnosis": r.diagnosis,
        }
        for r in v.rows
    ]
    return {
        "problem": v.problem,
        "kind": v.kind,
        "agrees": v.agrees,
        "mujoco_version": v.mujoco_version,
        "rows": rows,
        "soft": {k: float(x) for k, x in v.soft.items()},
        "tolerances": asdict(v.tolerances),
        "settings": asdict(v.settings),
        "notes": list(v.notes),
    }
