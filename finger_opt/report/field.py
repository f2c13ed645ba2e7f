"""Views of force fields, acquisition regions and pullout: CSV, summary JSON, plots.

Plot functions only draw; the numbers come from :mod:`finger_opt.analyses`.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from ..io import atomic_savefig, atomic_write_json, atomic_write_text
from ..units import M2_TO_MM2, M_TO_MM
from .draw import draw_finger, draw_object


def field_summary(ff, acq, pin, hand=None) -> dict:
    """``summary.json`` of ``finger-opt field`` (mm², N, s); with the ``hand``, also how finger–finger
    contact changed it (:func:`~finger_opt.analyses.coupling.coupling_counts`)."""
    h = ff.forces
    coupling = {}
    if hand is not None:
        from ..analyses.coupling import coupling_counts

        coupling = coupling_counts(h, hand)
    return {
        "n_points": int(h.points.shape[0]),
        "n_valid": int(h.valid.sum()),
        "n_ok": int(h.ok.sum()),
        "n_failed": int((h.valid & ~h.ok).sum()),
        "object_radius_mm": ff.radius * M_TO_MM if ff.object is None else None,
        "tendon_N": ff.tendon,
        "acquisition_area_mm2": acq.area * M2_TO_MM2,
        "acquisition_grid_area_mm2": acq.grid_area * M2_TO_MM2,
        "convex_hull_area_mm2": acq.hull_area * M2_TO_MM2,
        "hull_overestimate": (acq.hull_area / acq.area - 1.0) if acq.area > 0 else None,
        "acquired_points": int(acq.acquired.sum()),
        "goal_half_width_mm": acq.goal[0] * M_TO_MM,
        "goal_gap_mm": acq.goal[1] * M_TO_MM,
        "external_force_N": [float(v) for v in acq.external_force],
        "exact_trajectories": bool(acq.exact),
        "pull_in_N": None if not math.isfinite(pin.force) else pin.force,
        "pull_in_position_mm": [float(v * M_TO_MM) for v in pin.position],
        "pull_in_resultant_N": [float(v) for v in pin.resultant],
        "max_pull_in_N": None if not math.isfinite(pin.max_force) else pin.max_force,
        "max_pull_in_position_mm": (
            None if not math.isfinite(pin.max_force) else [float(v * M_TO_MM) for v in pin.max_position]
        ),
        "solve_seconds": ff.seconds,
        "acquisition_seconds": acq.seconds,
        "us_per_point_per_finger": ff.seconds / max(1, h.points.shape[0] * h.finger_force.shape[0]) * M2_TO_MM2,
        **coupling,
    } | _object_summary(ff, acq)


def _object_summary(ff, acq) -> dict:
    """A shaped object's outline and whether its orientation was held or free, with how far it
    turned (nothing for a circle: today's summary)."""
    if ff.object is None:
        return {}
    o = ff.object
    moment = ff.forces.moment
    out = {
        "object_core_mm": (o.vertices * M_TO_MM).tolist(),
        "object_corner_radius_mm": o.radius * M_TO_MM,
        "object_angle_deg": math.degrees(o.angle),
        "orientation_held": bool(acq.orientation_held),
        "orientation": "free" if acq.orientation_free else "held",
        "max_abs_moment_Nm": float(np.nanmax(np.abs(moment))) if moment is not None and moment.size else None,
    }
    if acq.orientation_free:
        turn = np.degrees(np.abs(acq.trajectories.end_angle - o.angle))
        out["max_turn_deg"] = float(turn.max(initial=0.0))
        acquired = turn[acq.trajectories.acquired]
        out["max_turn_acquired_deg"] = float(acquired.max()) if acquired.size else None
    return out


def field_text(name: str, summ: dict, fingers: int, goal_kind: str) -> str:
    """What ``finger-opt field`` prints: the solve, the pull-in and the acquisition area, from
    :func:`field_summary`."""
    lines = [
        f"{name}: {summ['n_points']} points ({summ['n_valid']} valid, {summ['n_failed']} failed) "
        f"x {fingers} fingers in {summ['solve_seconds']:.2f} s "
        f"({summ['us_per_point_per_finger']:.0f} µs per point per finger)"
    ]
    pi, mx = summ["pull_in_N"], summ["max_pull_in_N"]
    lines.append(
        f"pull-in at ({summ['pull_in_position_mm'][0]:.1f}, {summ['pull_in_position_mm'][1]:.1f}) mm: "
        f"{'n/a' if pi is None else f'{pi:.3f} N'}; maximum over the field "
        + (
            "n/a (no valid point)"
            if mx is None
            else f"{mx:.3f} N at ({summ['max_pull_in_position_mm'][0]:.1f}, "
            f"{summ['max_pull_in_position_mm'][1]:.1f}) mm"
        )
    )
    over = summ["hull_overestimate"]
    lines.append(
        f"acquisition ({goal_kind} goal): {summ['acquisition_area_mm2']:.0f} mm² "
        f"(convex hull {summ['convex_hull_area_mm2']:.0f} mm²"
        + (f", {over * 100:+.0f} %" if over is not None else "")
        + ")"
    )
    if summ.get("coupled_points"):
        mx, mean = summ["coupled_max_change_N"], summ["coupled_mean_change_N"]
        lines.append(
            f"finger–finger contact: {summ['coupled_points']} points solved as one hand, "
            f"{summ['coupled_changed_points']} changed from superposition"
            + ("" if mx is None else f" by up to {mx:.3f} N (mean {mean:.3f} N)")
        )
    if summ.get("superposed_crossing_points"):
        lines.append(
            f"superposition: at {summ['superposed_crossing_points']} points the fingers pass through each "
            "other (hand: {coupled: true} solves the hand as one system)"
        )
    if summ.get("orientation") == "free":
        acquired = summ["max_turn_acquired_deg"]
        lines.append(
            f"object: {len(summ['object_core_mm'])}-vertex outline from {summ['object_angle_deg']:.1f}°, orientation "
            f"free (it turns under the hand's moment, eq. 33 on (x, y, θ) with exact equilibria): turned by up to "
            f"{summ['max_turn_deg']:.1f}°" + ("" if acquired is None else f" ({acquired:.1f}° on the acquired paths)")
        )
    elif summ.get("orientation_held"):
        lines.append(
            f"object: {len(summ['object_core_mm'])}-vertex outline at {summ['object_angle_deg']:.1f}°, orientation "
            f"held (the hand's moment on it, up to {summ['max_abs_moment_Nm']:.4f} N·m, is not integrated; "
            "acquisition.orientation: free turns it)"
        )
    return "\n".join(lines)


def field_csv(ff) -> str:
    """``field.csv``: :meth:`ForceField.frame` as CSV, written without pandas (whose import
    costs a third of a small field command), in the same format as ``frame().to_csv()``."""
    import csv
    import io

    cols = ff.columns()
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(cols)
    for row in zip(*(c.tolist() for c in cols.values())):
        w.writerow(row)
    return buf.getvalue()


def acquisition_csv(acq) -> str:
    """``acquisition.csv`` of a free shaped object: per start point its end, end angle, turn,
    outcome and whether it was acquired (mm, deg)."""
    import csv
    import io

    tr = acq.trajectories
    a0 = acq.field.object.angle
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(["x_mm", "y_mm", "end_x_mm", "end_y_mm", "end_angle_deg", "turn_deg", "outcome", "acquired"])
    for s0, e, th, oc, ok in zip(tr.starts, tr.end, tr.end_angle, tr.outcome, tr.acquired):
        w.writerow([*(s0 * M_TO_MM), *(e * M_TO_MM), math.degrees(th), math.degrees(th - a0), oc, bool(ok)])
    return buf.getvalue()


def _axes(ff, hand, title, figsize=(6.6, 6.6)):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=figsize)
    ax.set_aspect("equal")
    ax.axhspan(-1e3, 0, color="0.85", zorder=0)
    ax.axhline(0, color="0.3", lw=1)
    for d in hand.fingers:
        draw_finger(ax, d, d.open_posture, color="0.6", alpha=0.35)
    ax.set_xlim(ff.xs[0] * M_TO_MM - 10, ff.xs[-1] * M_TO_MM + 10)
    ax.set_ylim(-15, ff.ys[-1] * M_TO_MM + 10)
    ax.set_xlabel("x [mm]")
    ax.set_ylabel("y [mm]")
    ax.set_title(title, fontsize=10)
    return fig, ax, plt


def plot_field(ff, hand, path, title="", reference=None) -> None:
    """Quiver of the resultant force over the grid, fingers open (grey) and at ``reference``.

    ``reference``: (object centre (2,) [m], list of per-finger postures) drawn in colour.
    """
    fig, ax, plt = _axes(ff, hand, title or "resultant force on the object")
    h = ff.forces
    P = h.points * M_TO_MM
    ok = h.ok
    F = h.force
    mag = np.linalg.norm(F, axis=1)
    touching = ok & (mag > 0)
    q = ax.quiver(
        P[touching, 0],
        P[touching, 1],
        F[touching, 0],
        F[touching, 1],
        mag[touching],
        cmap="viridis",
        angles="xy",
        pivot="tail",
        width=0.003,
    )
    ax.plot(P[ok & ~touching, 0], P[ok & ~touching, 1], ".", color="0.6", ms=2, label="no contact")
    ax.plot(P[h.valid & ~ok, 0], P[h.valid & ~ok, 1], "x", color="r", ms=4, label="solve failed")
    fig.colorbar(q, ax=ax, shrink=0.7, label="|F| [N]")
    if reference is not None:
        c, qs = reference
        for d, qq in zip(hand.fingers, qs):
            if qq is not None and np.all(np.isfinite(qq)):
                draw_finger(ax, d, qq, color="tab:blue", alpha=0.5)
        if ff.object is None:
            from matplotlib.patches import Circle

            ax.add_patch(Circle(np.asarray(c) * M_TO_MM, ff.radius * M_TO_MM, fc="none", ec="tab:blue", ls="--"))
        else:  # the object's own outline at its held angle
            draw_object(ax, ff.object.placed(c, ff.object.angle), fc="none", ec="tab:blue", ls="--")
    ax.legend(loc="upper right", fontsize=7)
    fig.tight_layout()
    atomic_savefig(fig, path, dpi=150)
    plt.close(fig)


def plot_acquisition(acq, hand, path, title="") -> None:
    """Trajectories, acquired cells shaded, the convex hull outlined, the goal marked."""
    from matplotlib.patches import Rectangle

    ff = acq.field
    fig, ax, plt = _axes(ff, hand, title or "acquisition region")
    tr = acq.trajectories
    from ..analyses.acquisition import drawn

    pick = drawn(len(tr.paths))  # the trajectories whose whole path was kept
    for i in pick:
        p = tr.paths[i] * M_TO_MM
        ax.plot(p[:, 0], p[:, 1], "-", color="tab:red" if tr.acquired[i] else "0.55", lw=0.6, alpha=0.7)
    for cx, cy, w, hgt, a in acq.cells:
        if a:
            ax.add_patch(
                Rectangle(
                    ((cx - w / 2) * M_TO_MM, (cy - hgt / 2) * M_TO_MM),
                    w * M_TO_MM,
                    hgt * M_TO_MM,
                    fc="gold",
                    ec="none",
                    alpha=0.55,
                )
            )
    if len(acq.hull):
        hv = np.vstack([acq.hull, acq.hull[:1]]) * M_TO_MM
        ax.plot(hv[:, 0], hv[:, 1], "--", color="darkorange", lw=1.2, label="convex hull (paper)")
    if getattr(acq, "goal_kind", "palm") == "grasp":
        # the goal is any stable grasp: mark where the acquired paths come to rest, not the palm
        ends = tr.end[tr.acquired] * M_TO_MM if len(tr.paths) else np.zeros((0, 2))
        ax.plot(
            ends[:, 0],
            ends[:, 1],
            "o",
            color="tab:green",
            ms=4,
            zorder=4,
            label="goal: at rest in a grasp (end points)",
        )
    else:
        hw, gap = acq.goal
        R = ff.palm_height
        ax.add_patch(
            Rectangle(
                (-hw * M_TO_MM, R * M_TO_MM),
                2 * hw * M_TO_MM,
                gap * M_TO_MM,
                fc="tab:green",
                ec="tab:green",
                alpha=0.8,
                label="goal: object centre against the palm",
            )
        )
    if tr.turned:  # a free shaped object: its outline where some of the paths end, turned
        ends = pick[:: max(1, len(pick) // 12)]
        for k, i in enumerate(ends):
            o = ff.object.placed(tr.end[i], tr.end_angle[i])
            label = "object at rest (turned)" if k == 0 else None
            draw_object(ax, o, fc="none", ec="tab:purple", lw=0.7, alpha=0.8, label=label)
    ax.plot([], [], "-", color="tab:red", label="acquired trajectory")
    ax.plot([], [], "-", color="0.55", label="other trajectory")
    ax.add_patch(Rectangle((0, 0), 0, 0, fc="gold", alpha=0.55, label=f"acquired: {acq.area * M2_TO_MM2:.0f} mm²"))
    ax.legend(loc="upper right", fontsize=7)
    fig.tight_layout()
    atomic_savefig(fig, path, dpi=150)
    plt.close(fig)


def write_field_outputs(ff, acq, pin, hand, out_dir, name: str, plots: bool = True) -> list[Path]:
    """``field.csv``, ``summary.json`` and (optionally) ``field.png``, ``acquisition.png``."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    paths = [out / "field.csv", out / "summary.json"]
    atomic_write_text(paths[0], field_csv(ff))
    summary = {"name": name, **field_summary(ff, acq, pin, hand)}
    atomic_write_json(paths[1], summary)
    if acq.orientation_free:  # where each path of the turning object ended, and how far it turned
        paths.append(out / "acquisition.csv")
        atomic_write_text(paths[-1], acquisition_csv(acq))
    if plots:
        ref_q = [b.q[0] if b.converged[0] else None for b in pin.forces.batches]
        plot_field(
            ff,
            hand,
            out / "field.png",
            title=f"{name}: resultant force, {ff.tendon:g} N tendon",
            reference=(pin.position, ref_q),
        )
        plot_acquisition(acq, hand, out / "acquisition.png", title=f"{name}: acquisition")
        paths += [out / "field.png", out / "acquisition.png"]
    return paths
