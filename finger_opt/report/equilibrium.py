"""User-facing views of an equilibrium: JSON in user units and a readable table."""

from __future__ import annotations

import numpy as np

from ..statics.equilibrium import Equilibrium, SolverOptions
from ..units import M_TO_MM, RAD_TO_DEG


def _r(x, nd=9):
    return float(round(float(x), nd))


def equilibrium_to_dict(eq: Equilibrium) -> dict:
    """The CLI's JSON object: mm, deg, N, N·m; shapes as in the README."""
    out = {
        "converged": bool(eq.converged),
        "valid": bool(eq.valid),
        "reason": eq.reason,
        "tendon_N": eq.tendon,
        "residual_tol_Nm": float(eq.residual_tol),
    }
    if not eq.converged:
        out.update(
            {
                "q_deg": None,
                "residual_Nm": None,
                "contacts": [],
                "force_on_object_N": None,
                "joint_limit_torque_Nm": None,
            }
        )
        return out
    out.update(
        {
            "q_deg": [_r(v * RAD_TO_DEG) for v in eq.q],
            "residual_Nm": float(eq.residual),
            "contacts": [
                {
                    "phalanx": c.phalanx,
                    "region": c.region,
                    "point_mm": [_r(v * M_TO_MM) for v in c.point],
                    "u_mm": _r(c.u * M_TO_MM),
                    "v_mm": _r(c.v * M_TO_MM),
                    "normal": [_r(v, 12) for v in c.normal],
                    "normal_force_N": _r(c.normal_force, 12),
                    "force_on_object_N": [_r(v, 12) for v in c.force_on_object],
                }
                for c in eq.contacts
            ],
            "force_on_object_N": [_r(v, 12) for v in eq.force_on_object],
            "joint_limit_torque_Nm": [_r(v, 12) for v in eq.joint_limit_torque],
            "at_limit": eq.at_limit,
            "locked": [bool(v) for v in eq.locked],
            "brake_torque_Nm": [_r(v, 12) for v in eq.brake_torque],
            "brake_holds": None if eq.brake_holds is None else [bool(v) for v in eq.brake_holds],
            "min_gap_mm": _r(eq.min_gap * M_TO_MM),
            "min_reduced_hessian_eig_Nm_per_rad": (
                None if not np.isfinite(eq.min_reduced_eig) else _r(eq.min_reduced_eig, 12)
            ),
        }
    )
    return out


def equilibrium_table(eq: Equilibrium, title: str = "") -> str:
    """A plain-text summary for the terminal."""
    lines = []
    if title:
        lines += [title, "=" * len(title)]
    if not eq.converged:
        state = "invalid position" if not eq.valid else "NOT CONVERGED"
        lines.append(f"{state}: {eq.reason}")
        return "\n".join(lines)
    lines.append(f"tendon tension      {eq.tendon:.3f} N")
    o = SolverOptions()  # the rule's constants, as the command solves with them
    lines.append(
        f"eq. 25 residual     {eq.residual:.2e} N·m (tolerance {eq.residual_tol:.1e} N·m: the larger of "
        f"{o.residual_tol:g} N·m and {o.residual_rel_tol:g} of the largest torque involved)"
    )
    lines.append("")
    lines.append(f"{'joint':>5} {'q [deg]':>10} {'stop':>7} {'stop torque':>12} {'locked':>7} {'brake torque':>13}")
    for i, qv in enumerate(eq.q):
        stop = eq.at_limit[i] or "-"
        lines.append(
            f"{i + 1:>5} {qv * RAD_TO_DEG:>10.3f} {stop:>7} {eq.joint_limit_torque[i]:>10.4f} Nm"
            f" {'yes' if eq.locked[i] else 'no':>7} {eq.brake_torque[i]:>11.4f} Nm"
        )
    lines.append("")
    if eq.contacts:
        lines.append(
            f"{'phalanx':>7} {'region':>12} {'point [mm]':>18} {'u, v [mm]':>16} {'normal force':>13} "
            f"{'force on object [N]':>22}"
        )
        for c in eq.contacts:
            p = f"({c.point[0] * M_TO_MM:.2f}, {c.point[1] * M_TO_MM:.2f})"
            uv = f"({c.u * M_TO_MM:.2f}, {c.v * M_TO_MM:.2f})"
            f = f"({c.force_on_object[0]:.4f}, {c.force_on_object[1]:.4f})"
            lines.append(f"{c.phalanx:>7} {c.region:>12} {p:>18} {uv:>16} {c.normal_force:>11.4f} N {f:>22}")
    else:
        lines.append("no contact with the object")
    F = eq.force_on_object
    lines.append("")
    lines.append(f"resultant force on object  ({F[0]:.4f}, {F[1]:.4f}) N   |F| = {np.hypot(*F):.4f} N")
    return "\n".join(lines)
