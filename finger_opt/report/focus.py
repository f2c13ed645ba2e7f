"""Views of grasp-focus maps: summary JSON, CSV maps, and plots in the thesis's style."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from ..io import atomic_savefig, atomic_write_json, atomic_write_text
from ..units import M2_TO_MM2, M_TO_MM


def focus_summary(fm, robust=None, best_focus=None) -> dict:
    """``summary.json`` of ``finger-opt focus`` (mm², N, N·m, deg)."""
    g = fm.grasp
    out = {
        "object_radius_mm": g.radius * M_TO_MM,
        "contact_angles_deg": [float(v) for v in np.degrees(g.angles)],
        "friction": g.friction,
        "moment_Nm": g.moment,
        "grasp_force_N": g.grasp_force,
        "c_map": g.c_map,
        "map_points": int(fm.xs.size),
        "map_half_width_mm": float(fm.xs[-1] * M_TO_MM),
        "stable_area_mm2": float(fm.stable.sum() * fm.cell_area * M2_TO_MM2),
    }
    if fm.torque_ratio is not None:
        sas = fm.sas()
        out["rotation_deg"] = [float(v) for v in np.degrees(fm.rotations)]
        out["reachable"] = [[bool(v) for v in row] for row in fm.reachable]
        out["sas_area_mm2"] = [float(a.sum() * fm.cell_area * M2_TO_MM2) for a in sas]
        net = fm.net_sas()
        out["net_sas_area_mm2"] = float(net.sum() * fm.cell_area * M2_TO_MM2)
        out["limiting_joints"] = fm.limiting_joints()
        if best_focus is not None:  # None where the net region is empty
            finite = bool(np.all(np.isfinite(best_focus[0])))
            out["robust_focus_mm"] = [float(v * M_TO_MM) for v in best_focus[0]] if finite else None
            out["clearance_mm"] = float(best_focus[1] * M_TO_MM) if finite else None
    if robust is not None:
        out.update(
            {
                "error_radius_mm": robust.error_radius * M_TO_MM,
                "focus_mm": [float(v * M_TO_MM) for v in robust.centre],
                "max_moment_Nm": robust.moment,
                "max_moment_grasp_force_N": robust.grasp_force,
                "max_moment_limited_by": robust.limiting,
                "best_single_focus_mm": (
                    None if robust.best_point is None else [float(v * M_TO_MM) for v in robust.best_point]
                ),
                "best_single_focus_moment_Nm": (None if robust.best_point is None else robust.best_point_moment),
            }
        )
    return out


def focus_text(name: str, summ: dict) -> str:
    """What ``finger-opt focus`` prints, from :func:`focus_summary`."""
    lines = [f"{name}: c_map = {summ['c_map']:.4f}; stable region {summ['stable_area_mm2']:.1f} mm²"]
    if "net_sas_area_mm2" in summ:
        lines.append(
            "SAS per rotation sample [mm²]: "
            + ", ".join(f"{p:g}°: {a:.1f}" for p, a in zip(summ["rotation_deg"], summ["sas_area_mm2"]))
        )
        rf = summ["robust_focus_mm"]
        lines.append(
            f"net SAS {summ['net_sas_area_mm2']:.1f} mm²; limiting: {', '.join(summ['limiting_joints'][:6]) or 'none'}"
        )
        lines.append(
            "most robust focus "
            + (
                "none (empty net region)"
                if rf is None
                else f"({rf[0]:.2f}, {rf[1]:.2f}) mm, clearance {summ['clearance_mm']:.2f} mm"
            )
        )
    if "max_moment_Nm" in summ:
        lines.append(
            f"robust maximum moment (error disk {summ['error_radius_mm']:g} mm): "
            f"{summ['max_moment_Nm']:.4f} N·m at m_g = {summ['max_moment_grasp_force_N']:.2f} N, "
            f"limited by {summ['max_moment_limited_by']}"
        )
        bf = summ["best_single_focus_mm"]
        if bf is not None:
            lines.append(
                f"best single-point focus ({bf[0]:.2f}, {bf[1]:.2f}) mm: {summ['best_single_focus_moment_Nm']:.4f} N·m"
            )
    return "\n".join(lines)


def focus_frame(fm) -> pd.DataFrame:
    """One row per focus: x_mm, y_mm, code, stable, per rotation sample sas_<deg>, and net_sas."""
    X, Y = np.meshgrid(fm.xs * M_TO_MM, fm.xs * M_TO_MM)
    df = pd.DataFrame({"x_mm": X.ravel(), "y_mm": Y.ravel(), "code": fm.code.ravel(), "stable": fm.stable.ravel()})
    if fm.torque_ratio is not None:
        for phi, s in zip(np.degrees(fm.rotations), fm.sas()):
            df[f"sas_{phi:g}deg"] = s.ravel()
        df["net_sas"] = fm.net_sas().ravel()
    return df


def _short(fm, f: int, j: int) -> str:
    """Line label, 0-based as the thesis's: J{joint}{finger} for torque limits, B{joint}{finger}
    for a tendon finger's brake (or unbraked joint balance), T{finger} for its tendon."""
    return fm.names[f][j] if fm.names else f"J{j}{f}"


def plot_focus(fm, path, sample: int | None = None, title: str = "") -> None:
    """Code regions, the stable region, torque-limit lines (J{joint}{finger}), SAS or net SAS shaded,
    the object and the contacts — in the body frame, as the thesis's maps."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.patches import Circle

    g = fm.grasp
    xs = fm.xs * M_TO_MM
    fig, ax = plt.subplots(figsize=(6.4, 6.0))
    codes = np.unique(fm.code)
    lut = {c: i for i, c in enumerate(codes)}
    idx = np.vectorize(lut.get)(fm.code)
    ax.pcolormesh(xs, xs, idx, cmap="tab20", alpha=0.28, shading="nearest")
    ax.contour(xs, xs, fm.stable.astype(float), levels=[0.5], colors="k", linewidths=1.4)
    if fm.torque_ratio is not None:
        region = fm.net_sas() if sample is None else fm.sas()[sample]
        ax.contourf(xs, xs, region.astype(float), levels=[0.5, 1.5], colors=["tab:green"], alpha=0.45)
        samples = range(fm.rotations.size) if sample is None else [sample]
        st = fm.stable
        labelled = set()
        for r_i in samples:
            for f in range(fm.torque_ratio.shape[1]):
                for j in range(fm.torque_ratio.shape[2]):
                    rat = fm.torque_ratio[r_i, f, j]
                    inside = np.where(st, rat, np.nan)
                    if not np.isfinite(inside).any() or np.nanmax(inside) <= 1 or np.nanmin(inside) > 1:
                        continue
                    cs = ax.contour(xs, xs, inside, levels=[1.0], colors="tab:red", linewidths=0.8)
                    label = _short(fm, f, j)
                    if label not in labelled:  # one label per limit line
                        labelled.add(label)
                        ax.clabel(cs, fmt={1.0: label}, fontsize=7)
    circ = Circle((0, 0), g.radius * M_TO_MM, fill=False, color="0.2", lw=1.2)
    ax.add_patch(circ)
    h = 0.08 * min(abs(xs[0]), g.radius * M_TO_MM)  # the centre cross-hair
    ax.plot([-h, h], [0, 0], "k-", lw=0.6)
    ax.plot([0, 0], [-h, h], "k-", lw=0.6)
    for j, p in enumerate(g.contact_points() * M_TO_MM):
        ax.plot(*p, "ko", ms=5)
        ax.annotate(f"C{j}", p, textcoords="offset points", xytext=(5, 5), fontsize=8)
    # the whole section when the map covers it, else the map (the contacts lie outside it)
    lim = g.radius * M_TO_MM * 1.05 if abs(xs[0]) >= 0.6 * g.radius * M_TO_MM else abs(xs[0]) * 1.02
    ax.set_xlim(-lim, lim)
    ax.set_ylim(-lim, lim)
    ax.set_aspect("equal")
    ax.set_xlabel("x_g [mm] (body frame)")
    ax.set_ylabel("y_g [mm]")
    what = (
        "net SAS over " + f"{np.degrees(fm.rotations.max() - fm.rotations.min()):g}° of rotation"
        if sample is None and fm.torque_ratio is not None
        else (f"SAS at phi_b = {np.degrees(fm.rotations[sample]):g}°" if sample is not None else "stable region")
    )
    ax.set_title(
        title or f"M = {g.moment:g} N·m, m_g = {g.grasp_force:g} N, mu = {g.friction:g}, c_map = {g.c_map:.4f}: {what}",
        fontsize=9,
    )
    fig.tight_layout()
    atomic_savefig(fig, path, dpi=150)
    plt.close(fig)


def write_focus_outputs(fm, out_dir, name: str, robust=None, best_focus=None, plots=True) -> list[Path]:
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    paths = [out / "summary.json", out / "focus_map.csv"]
    atomic_write_json(paths[0], {"name": name, **focus_summary(fm, robust, best_focus)})
    atomic_write_text(paths[1], focus_frame(fm).to_csv(index=False))
    if plots:
        paths.append(out / "focus.png")
        plot_focus(fm, paths[-1])
        if fm.torque_ratio is not None and fm.rotations.size > 1:
            for r_i in (0, fm.rotations.size - 1):
                p = out / f"sas_{np.degrees(fm.rotations[r_i]):g}deg.png"
                plot_focus(fm, p, sample=r_i)
                paths.append(p)
    return paths
