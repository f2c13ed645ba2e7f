"""The study report's numbers and words: values as a designer reads them, the tables of its data
model, the recommended designs' cards and their sensitivity tables."""

from __future__ import annotations

import numpy as np
import pandas as pd

from .study_plots import parameter_label

MINUS = "−"
CLASS_WORDS = {
    "pareto": "on the front",
    "dominated": "feasible but dominated",
    "violates": "violate a constraint",
    "duplicate": "repeat an earlier design",
    "other condition": "feasible at another condition",
}


def fmt(v, digits: int = 4) -> str:
    """A number as a designer reads it (``4 significant digits``, Unicode minus); '' for none."""
    if v is None or (isinstance(v, float) and np.isnan(v)):
        return ""
    if isinstance(v, (bool, np.bool_)):
        return "yes" if v else "no"
    if isinstance(v, (int, np.integer)):
        return str(int(v)).replace("-", MINUS)
    if isinstance(v, (float, np.floating)):
        if np.isinf(v):
            return "∞" if v > 0 else MINUS + "∞"
        return f"{v:.{digits}g}".replace("-", MINUS)
    return str(v)


def fmt_param(v) -> str:
    """A parameter value exactly as the study holds it (``0.42``, not ``0.4200``); a search's
    sampled values (``0.6310533872026856``) to 4 significant digits."""
    if isinstance(v, (float, np.floating)):
        if not np.isfinite(v):
            return fmt(v)
        if float(v) == int(v) and abs(v) < 1e15:
            return str(int(v)).replace("-", MINUS)
        r = repr(float(v))
        return r.replace("-", MINUS) if len(r.lstrip("-0.").replace(".", "")) <= 8 else fmt(v)
    return fmt(v)


def signed(v, unit: str) -> str:
    u = f" {unit}" if unit and unit != "1" else ""
    return ("+" if v > 0 else "±" if v == 0 else "") + fmt(v, 3) + u


def cell(v, text=None) -> dict:
    sort = ""
    if isinstance(v, (int, float, np.integer, np.floating)) and not isinstance(v, (bool, np.bool_)):
        sort = "" if np.isnan(float(v)) else repr(float(v))
    return {"text": fmt(v) if text is None else text, "sort": sort}


def table(df: pd.DataFrame, headers: dict | None = None, params=(), cls=None) -> dict:
    """A table of the data model: ``{columns, rows: [{cells: [{text, sort}], cls}]}``."""
    headers = headers or {}
    rows = []
    for i, (_, r) in enumerate(df.iterrows()):
        cells = [cell(r[c], fmt_param(r[c]) if c in params else None) for c in df.columns]
        rows.append({"cells": cells, "cls": "" if cls is None else str(cls.iloc[i])})
    # parameters by their quantity and unit, as the plots name them (the CSV keeps the keys)
    names = {p: parameter_label(p) for p in params} | headers
    return {"columns": [names.get(c, c) for c in df.columns], "rows": rows}


def quantity(label, info, unit=True) -> str:
    i = info.get(label, {})
    u = i.get("unit", "")
    return i.get("quantity", label) + (f" [{u}]" if unit and u and u != "1" else "")


ROLE_WORDS = {"reference": "reference “{}”", "spread": "spread design {}", "least_violation": "least violation ({})"}


def role_words(role: str, info) -> str:
    kind, _, what = role.partition(":")
    if kind == "best":
        return f"best {quantity(what, info, unit=False)}"
    return ROLE_WORDS[kind].format(what) if kind in ROLE_WORDS else role


def standing_text(r, params, info, objectives) -> str:
    name = r["role"].split(":", 1)[1]
    where = f"design {r['index']} of the grid" if r["index"] is not None else "evaluated off the grid"
    vals = ", ".join(f"{p} = {fmt_param(r['values'].get(p))}" for p in params)
    head = f"Reference “{name}” ({vals}; {where})"
    if r["status"] != "ok":
        return f"{head}: no values ({r['status']}); it cannot be placed."
    st = r.get("standing") or {}
    if not r["feasible"]:
        return f"{head}: violates the constraints (violation {fmt(r['violation'])}), so it is off the front."
    if st.get("on_front"):
        return f"{head}: on the front: no feasible design dominates it." + rank_text(r, info)
    best = next(d for d in st["dominated_by"] if d["index"] == st["best_dominator"])
    imp = ", ".join(
        signed(best["improvement"][o], info.get(o, {}).get("unit", "")) + " " + quantity(o, info, unit=False)
        for o, _ in objectives
    )
    n = len(st["dominated_by"])
    return (
        f"{head}: not on the front: dominated by {n} front design{'s' if n > 1 else ''}; "
        f"most clearly by design {best['index']} ({imp})." + rank_text(r, info)
    )


def rank_text(r, info) -> str:
    rk = r.get("ranks") or {}
    out = ""
    if rk:
        out = (
            " Rank among the feasible designs: "
            + ", ".join(
                f"{v[0]} of {v[1]} in {quantity(o, info, unit=False)}" for o, v in rk.items() if v[0] is not None
            )
            + "."
        )
    tr = r.get("trade") or {}
    if tr and any(v != 0 for v in tr.values()):
        out += (
            " Against the knee: "
            + ", ".join(
                f"{signed(v, info.get(o, {}).get('unit', ''))} {quantity(o, info, unit=False)}" for o, v in tr.items()
            )
            + "."
        )
    return out


def design_cards(recs, params, metrics, objectives, info, grid: bool) -> list[dict]:
    """One card per recommended design (roles that name the same design share it)."""
    cards, by_key = [], {}
    for r in recs:
        key = f"design_{r['index']}" if r["index"] is not None else f"reference_{r['role'].split(':', 1)[1]}"
        if key in by_key:
            by_key[key]["roles"].append(role_words(r["role"], info))
            continue
        title = f"Design {r['index']}" if r["index"] is not None else f"Reference “{r['role'].split(':', 1)[1]}”"
        c = {
            "key": key,
            "title": title,
            "roles": [role_words(r["role"], info)],
            "params": ", ".join(f"{p} = {fmt_param(r['values'].get(p))}" for p in params),
            "status": r["status"],
            "feasible": r["feasible"],
            "violation": fmt(r["violation"]),
            "drawing": None,
            "drawing_note": "",
        }
        rows = []
        for mm in metrics:
            rk = (r.get("ranks") or {}).get(mm)
            rows.append(
                {
                    "cells": [
                        {"text": quantity(mm, info), "sort": ""},
                        cell(r["values"].get(mm)),
                        {
                            "text": "" if not rk or rk[0] is None else f"{rk[0]} of {rk[1]}",
                            "sort": "" if not rk or rk[0] is None else str(rk[0]),
                        },
                    ],
                    "cls": "",
                }
            )
        c["metrics"] = {"columns": ["metric", "value", "rank among feasible designs"], "rows": rows}
        tr = r.get("trade") or {}
        c["trade"] = (
            ""
            if not tr or r["role"] == "knee"
            else ", ".join(
                f"{signed(v, info.get(o, {}).get('unit', ''))} {quantity(o, info, unit=False)}" for o, v in tr.items()
            )
        )
        c["sensitivity"] = sensitivity_table(r.get("sensitivity") or {}, metrics, info) if grid else None
        by_key[key] = c
        cards.append(c)
    for c in cards:
        c["heading"] = f"{c['title']} — {', '.join(c['roles'])}"
    return cards


def sensitivity_table(sens: dict, metrics, info):
    if not sens:
        return None
    rows = []
    for p, sides in sens.items():
        for side in ("down", "up"):
            s = sides.get(side)
            if s is None:
                continue
            step = float(f"{s['step']:.12g}") if isinstance(s["step"], float) else s["step"]
            cells = [
                {"text": f"{p} → {fmt_param(s['value'])} ({'+' if step > 0 else ''}{fmt_param(step)})", "sort": ""},
                {"text": f"{s['index']}", "sort": str(s["index"])},
            ]
            for mm in metrics:
                d = s["delta"].get(mm)
                cells.append(
                    {"text": s["status"] if d is None else signed(d, ""), "sort": "" if d is None else repr(float(d))}
                )
            rows.append({"cells": cells, "cls": ""})
    return {"columns": ["neighbour", "design", *[f"Δ {quantity(mm, info)}" for mm in metrics]], "rows": rows}
