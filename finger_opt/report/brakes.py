"""User-facing views of a brake analysis: JSON, the design-review table, CSV and the γ plot."""

from __future__ import annotations

from pathlib import Path

import pandas as pd

from ..analyses.brakes import BrakeRequirements
from ..io import atomic_savefig, atomic_write_text
from ..units import KPA_TO_PA, M_TO_MM, RAD_TO_DEG


def _r(x, nd=9):
    return float(round(float(x), nd))


def contact_labels(coef) -> list[str]:
    """A label per contact of the coefficients: its phalanx (``3``), with a letter where the phalanx
    carries several (a flat pad on a box face: ``3a``, ``3b``, in the equilibrium's order)."""
    phs = [int(p) for p in coef.phalanges]
    out = []
    for k, p in enumerate(phs):
        if phs.count(p) == 1:
            out.append(str(p))
        else:
            out.append(f"{p}{'abcdefghijklmnopqrstuvwxyz'[phs[:k].count(p)]}")
    return out


def brakes_to_dict(res: BrakeRequirements) -> dict:
    """The ``finger-opt brakes --json`` object (mm, deg, N, N·m)."""
    coef = res.coefficients
    eq = res.equilibrium
    n = coef.n
    out = {
        "locked_q_deg": [_r(v * RAD_TO_DEG) for v in coef.q],
        "tendon_N": coef.tendon,
        "residual_Nm": float(eq.residual),
        "contacts": [
            {
                "phalanx": c.phalanx,
                "region": c.region,
                "point_mm": [_r(v * M_TO_MM) for v in c.point],
                "normal": [_r(v, 12) for v in c.normal],
                "normal_force_N": _r(c.normal_force, 12),
            }
            for c in eq.contacts
        ],
        "stops_at_lock": [{1: "upper", -1: "lower"}.get(int(s)) for s in coef.stop],
        "coefficients": [
            {
                "joint": i + 1,
                "constant_Nm": _r(coef.constant[i], 12),
                "contacts": [
                    {
                        "phalanx": int(ph),
                        "normal_Nm": _r(coef.normal[i, k], 12),
                        "tangential_Nm": _r(coef.tangential[i, k], 12),
                    }
                    for k, ph in enumerate(coef.phalanges)
                ],
            }
            for i in range(n)
        ],
        "gamma": res.design_case.case.gamma,
        "mu": res.design_case.case.mu,
        "required_torque_Nm": [_r(v, 12) for v in res.required],
        "governing_case": res.governing,
        "worst_case": [
            {
                "joint": i + 1,
                "case": res.governing[i],
                "torque_Nm": _r(res.worst_torque[i], 12),
                "lambda": [_r(v, 12) for v in res.worst_lambda[i]],
            }
            for i in range(n)
        ],
        "load_cases": [
            {
                "case": r.case.name(),
                "gamma": r.case.gamma,
                "mu": r.case.mu,
                "required_torque_Nm": [_r(v, 12) for v in r.required],
                "lambda": [[_r(v, 12) for v in row] for row in r.lam],
            }
            for r in res.cases
        ],
        "brake_limit_Nm": None if res.limit is None else [float(v) for v in res.limit],
        "holds": None if res.holds is None else [bool(v) for v in res.holds],
        "margin_Nm": None if res.margin is None else [_r(v, 12) for v in res.margin],
        "safety_factor": res.safety_factor,
        "sizing": None,
    }
    if res.sizing is not None:
        out["sizing"] = [
            {
                "joint": i + 1,
                "feasible": s.feasible,
                "design_torque_Nm": _r(s.design_torque, 12),
                "layers": s.layers,
                "outer_diameter_mm": _r(s.outer_diameter * M_TO_MM, 6),
                "inner_diameter_mm": _r(s.inner_diameter * M_TO_MM, 6),
                "holding_torque_Nm": _r(s.holding_torque, 12),
                "margin_Nm": _r(s.margin, 12),
                "stack_height_mm": _r(s.stack_height * M_TO_MM, 6),
                "note": s.note,
            }
            for i, s in enumerate(res.sizing)
        ]
    return out


def brakes_table(res: BrakeRequirements, title: str = "") -> str:
    """The plain-text view for a design review."""
    coef = res.coefficients
    n = coef.n
    L = []
    if title:
        L += [title, "=" * len(title)]
    q = ", ".join(f"{v * RAD_TO_DEG:.2f}" for v in coef.q)
    L.append(
        f"brakes locked at q = ({q}) deg, tendon {coef.tendon:g} N, eq. 25 residual {res.equilibrium.residual:.1e} N·m"
    )
    if len(coef.phalanges):
        L.append(
            "contacts: "
            + "; ".join(
                f"phalanx {c.phalanx} ({c.region}) f_n = {c.normal_force:.4f} N" for c in res.equilibrium.contacts
            )
        )
    else:
        L.append("contacts: none — the brakes hold only the tendon–spring imbalance")
    L.append("")
    L.append("coefficients  tau_i = -gamma * sum_k (a_n,ik + lambda_k a_t,ik) + b_i   [N·m]")
    head = f"{'joint':>5} {'b_i':>9}" + "".join(f" {'a_n,' + p:>9} {'a_t,' + p:>9}" for p in contact_labels(coef))
    L.append(head)
    for i in range(n):
        row = f"{i + 1:>5} {coef.constant[i]:>9.4f}"
        for k in range(len(coef.phalanges)):
            row += f" {coef.normal[i, k]:>9.4f} {coef.tangential[i, k]:>9.4f}"
        L.append(row)
    L.append("")
    dc = res.design_case.case
    L.append(
        f"required brake torque: worst case over the load cases (design case gamma = {dc.gamma:g}, "
        f"|lambda| <= {dc.mu:g})"
    )
    hdr = f"{'joint':>5} {'required':>11} {'at lambda':>18}  {'governing case':<28}"
    if res.limit is not None:
        hdr += f" {'limit':>9} {'margin':>10}  holds"
    L.append(hdr)
    for i in range(n):
        lam = "(" + ", ".join(f"{v:+.2f}" for v in res.worst_lambda[i]) + ")"
        row = f"{i + 1:>5} {res.required[i]:>8.4f} Nm {lam:>18}  {res.governing[i]:<28}"
        if res.limit is not None:
            row += f" {res.limit[i]:>6.3f} Nm {res.margin[i]:>+7.4f} Nm  {'yes' if res.holds[i] else 'NO — slips'}"
        L.append(row)
    if len(res.cases) > 1:
        L.append("")
        L.append("per load case [N·m]")
        for r in res.cases:
            L.append(f"  {r.case.name():<40} " + "  ".join(f"{v:.4f}" for v in r.required))
    if res.sizing is not None:
        m = res.model
        L.append("")
        L.append(
            f"electrolaminate brakes (safety factor {res.safety_factor:g}; holding stress "
            f"{m.shear_stress / KPA_TO_PA:.2f} kPa per layer, inner diameter {m.inner_diameter * M_TO_MM:.1f} mm)"
        )
        L.append(
            f"{'joint':>5} {'design':>10} {'layers':>7} {'OD [mm]':>8} {'holds':>10} {'margin':>10} {'stack [mm]':>11}"
        )
        for i, s in enumerate(res.sizing):
            row = (
                f"{i + 1:>5} {s.design_torque:>7.4f} Nm {s.layers:>7d} {s.outer_diameter * M_TO_MM:>8.1f} "
                f"{s.holding_torque:>7.4f} Nm {s.margin:>+7.4f} Nm {s.stack_height * M_TO_MM:>11.2f}"
            )
            if not s.feasible:
                row += f"   NONE FITS: {s.note}"
            L.append(row)
    return "\n".join(L)


def brakes_frame(res: BrakeRequirements) -> pd.DataFrame:
    """One row per joint: coefficients, required torque, limit check and sizing."""
    coef = res.coefficients
    rows = []
    for i in range(coef.n):
        row = {"joint": i + 1, "locked_q_deg": coef.q[i] * RAD_TO_DEG, "constant_Nm": coef.constant[i]}
        for k, ph in enumerate(contact_labels(coef)):
            row[f"normal_Nm_phalanx{ph}"] = coef.normal[i, k]
            row[f"tangential_Nm_phalanx{ph}"] = coef.tangential[i, k]
            row[f"worst_lambda_phalanx{ph}"] = res.worst_lambda[i, k]
        row["required_torque_Nm"] = res.required[i]
        row["governing_case"] = res.governing[i]
        if res.limit is not None:
            row.update(brake_limit_Nm=res.limit[i], margin_Nm=res.margin[i], holds=bool(res.holds[i]))
        if res.sizing is not None:
            s = res.sizing[i]
            row.update(
                design_torque_Nm=s.design_torque,
                feasible=s.feasible,
                layers=s.layers,
                outer_diameter_mm=s.outer_diameter * M_TO_MM,
                inner_diameter_mm=s.inner_diameter * M_TO_MM,
                holding_torque_Nm=s.holding_torque,
                sizing_margin_Nm=s.margin,
                stack_height_mm=s.stack_height * M_TO_MM,
                note=s.note,
            )
        rows.append(row)
    return pd.DataFrame(rows)


def plot_gamma_curve(res: BrakeRequirements, path, title: str = "") -> None:
    """Brake torque versus γ per joint, frictionless line and friction band."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    df = res.curve
    n = res.coefficients.n
    fig, ax = plt.subplots(figsize=(6.4, 4.4))
    colors = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    mu = res.design_case.case.mu
    for i in range(n):
        d = df[df.joint == i + 1]
        c = colors[i % len(colors)]
        ax.fill_between(d.gamma, d.low_Nm, d.high_Nm, color=c, alpha=0.18, lw=0)
        ax.plot(d.gamma, d.torque_Nm, color=c, lw=1.8, label=f"joint {i + 1}")
        if res.limit is not None:
            ax.axhline(res.limit[i], color=c, ls=":", lw=1)
            ax.axhline(-res.limit[i], color=c, ls=":", lw=1)
    g = res.design_case.case.gamma
    ax.axvline(g, color="0.4", ls="--", lw=1)
    ax.axhline(0, color="0.6", lw=0.6)
    ax.set_xlabel("normal-force scale γ")
    ax.set_ylabel("brake torque [N·m]")
    ax.set_title(title or "brake torque of the locked finger")
    ax.legend(
        title=f"line λ = 0, band |λ| ≤ {mu:g}" + (", dotted: limits" if res.limit is not None else ""),
        fontsize=8,
        title_fontsize=8,
    )
    fig.tight_layout()
    atomic_savefig(fig, path, dpi=150)
    plt.close(fig)


def write_brake_outputs(res: BrakeRequirements, out_dir, name: str) -> list[Path]:
    """Write ``<name>_brakes.csv``, ``<name>_brakes_curve.csv`` and ``<name>_brakes.png``."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    paths = [out / f"{name}_brakes.csv", out / f"{name}_brakes_curve.csv", out / f"{name}_brakes.png"]
    atomic_write_text(paths[0], brakes_frame(res).to_csv(index=False))
    atomic_write_text(paths[1], res.curve.to_csv(index=False))
    plot_gamma_curve(res, paths[2], title=f"{name}: brake torque vs γ")
    return paths
