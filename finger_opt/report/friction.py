"""Views of frictional pullout results: summary JSON, CSV tables, trajectory and polar plots.

Plot functions only draw; the numbers come from :mod:`finger_opt.analyses.friction`.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from ..analyses.friction_step import STATES
from ..io import atomic_savefig, atomic_write_json, atomic_write_text
from ..units import M_TO_MM


def run_label(r) -> str:
    """``'μ=0.5, joints 2 locked'``-style label of one run."""
    mu = float(np.max(r.friction.contact_mu()))
    lock = f"joint {','.join(map(str, r.lock_joints))} locked" if r.lock_joints else "joints free"
    return f"μ={mu:g}, {lock}"


def frictional_pullout_to_dict(results) -> dict:
    """Summary of several runs (free/locked × with/without friction) from one settled grasp [mm, N, s]."""
    out = {"start_mm": [float(v * M_TO_MM) for v in results[0].start], "runs": []}
    if results[0].object is not None:
        out["object"] = object_summary(results[0].object)
    for r in results:
        fm = r.friction
        out["runs"].append(
            {
                "label": run_label(r),
                "mu": [[float(v) for v in m] for m in fm.mu],
                "palm_mu": float(fm.palm_mu),
                "object_rotation": fm.rotation,
                "locked_joints": list(r.lock_joints),
                "locked_deg": [[None if not np.isfinite(v) else float(np.degrees(v)) for v in lk] for lk in r.locked],
                "angles_deg": [float(v) for v in np.degrees(r.angles)],
                "pullout_N": [float(v) for v in r.force],
                "reason": list(r.reason),
                "steps": [len(p.steps) for p in r.paths],
                "brake_releases": [p.releases for p in r.paths],
                "snaps_N": [p.snaps for p in r.paths],
                "max_residual": max((max(s.residual for s in p.steps) for p in r.paths), default=None),
                "seconds": float(r.seconds),
            }
        )
    return out


def object_summary(obj) -> dict:
    """The settled object: ``shape`` (``circle`` or ``rounded_polygon``), core ``vertices_mm`` in its
    frame, ``radius_mm``, ``center_mm`` and ``angle_deg`` in the palm frame."""
    return {
        "shape": "circle" if obj.is_circle else "rounded_polygon",
        "vertices_mm": (obj.vertices * M_TO_MM).tolist(),
        "radius_mm": float(obj.radius * M_TO_MM),
        "center_mm": (obj.center * M_TO_MM).tolist(),
        "angle_deg": float(np.degrees(obj.angle)),
    }


def outline(obj, center, angle, arc_points: int = 12) -> np.ndarray:
    """Points (m, 2) [m] round a shape's boundary at the pose ``(center, angle)``: each core
    vertex's corner arc in turn (a sharp corner is its vertex)."""
    from ..model.shape import rotation

    v = obj.vertices
    k = len(v)
    if k == 1:
        ang = np.linspace(0, 2 * np.pi, 4 * arc_points)
        pts = obj.radius * np.c_[np.cos(ang), np.sin(ang)]
    else:
        e = np.roll(v, -1, axis=0) - v if k > 2 else np.array([v[1] - v[0], v[0] - v[1]])
        normal = np.arctan2(-e[:, 0], e[:, 1])  # outward normal of each edge (e turned −90°)
        pts = []
        for i in range(k):
            a0 = normal[i - 1]
            a1 = a0 + (normal[i] - a0) % (2 * np.pi)
            ang = np.linspace(a0, a1, arc_points)
            pts.append(v[i] + obj.radius * np.c_[np.cos(ang), np.sin(ang)])
        pts = np.vstack(pts + [pts[0][:1]])
    return np.asarray(center) + pts @ rotation(angle).T


def frictional_pullout_frame(r) -> pd.DataFrame:
    """One run (a ``FrictionalPulloutResult``) as a table, one row per direction:
    ``angle_deg, pullout_N, mu, locked, brake_releases, steps, rotation_deg`` (the object's turn
    from the settled grasp to the last equilibrium), ``reason``."""
    mu = float(np.max(r.friction.contact_mu())) if len(r.friction.mu) else 0.0
    return pd.DataFrame(
        {
            "angle_deg": np.degrees(r.angles),
            "pullout_N": r.force,
            "mu": mu,
            "locked": ",".join(map(str, r.lock_joints)),
            "brake_releases": [len(p.releases) for p in r.paths],
            "steps": [len(p.steps) for p in r.paths],
            "rotation_deg": [float(np.degrees(p.rotations[-1] - p.rotations[0])) for p in r.paths],
            "reason": r.reason,
        }
    )


def contact_names(hand) -> list[str]:
    """``f{i}p{j}`` (finger i, phalanx j, 1-based) for every phalanx of the hand, then ``palm``."""
    return [f"f{f + 1}p{j + 1}" for f, d in enumerate(hand.fingers) for j in range(d.n)] + ["palm"]


def frictional_trajectories_frame(r) -> pd.DataFrame:
    """One run's paths as a table, one row per step of every path: load, object pose and every
    contact's state.

    Columns ``angle_deg, mu, locked, step, load_N, x_mm, y_mm, rotation_deg``; per
    contact ``f{i}p{j}`` (finger i, phalanx j) and ``palm``: ``_state`` (separated,
    stick, slip), ``_normal_N``, ``_tangential_N``, ``_slip_mm``; per joint
    ``q{i}_{j}_deg`` and the stop/brake torque ``hold{i}_{j}_Nm``; ``residual``.
    A shaped object's phalanx or palm can touch at several candidate pairs (a pad flat on a
    face, at its two ends): its forces are their sums, its state and slip the most loaded
    one's, and ``_contacts`` says how many are closed.
    """
    names = contact_names(r.hand)
    mu = float(np.max(r.friction.contact_mu()))
    shaped = r.object is not None and not r.object.is_circle
    rows = []
    for p in r.paths:
        for k, s in enumerate(p.steps):
            row = {
                "angle_deg": float(np.degrees(p.angle)),
                "mu": mu,
                "locked": ",".join(map(str, r.lock_joints)),
                "step": k,
                "load_N": s.load,
                "x_mm": s.z[-3] * M_TO_MM,
                "y_mm": s.z[-2] * M_TO_MM,
                "rotation_deg": float(np.degrees(s.z[-1])),
            }
            per = r.by_phalanx(s)
            for c, nm in enumerate(names):
                row[f"{nm}_state"] = STATES[int(per["state"][c])]
                row[f"{nm}_normal_N"] = per["normal"][c]
                row[f"{nm}_tangential_N"] = per["tangential"][c]
                row[f"{nm}_slip_mm"] = per["slip"][c] * M_TO_MM
                if shaped:
                    row[f"{nm}_contacts"] = per["contacts"][c]
            off = 0
            for f, d in enumerate(r.hand.fingers):
                for j in range(d.n):
                    row[f"q{f + 1}_{j + 1}_deg"] = float(np.degrees(s.z[off + j]))
                    row[f"hold{f + 1}_{j + 1}_Nm"] = float(s.hold[off + j])
                off += d.n
            row["residual"] = s.residual
            rows.append(row)
    return pd.DataFrame(rows)


def pullout_table(results) -> pd.DataFrame:
    """One row per run and angle."""
    return pd.concat([frictional_pullout_frame(r) for r in results], ignore_index=True)


def trajectories_table(results) -> pd.DataFrame:
    """Every step of every path of every run (:func:`frictional_trajectories_frame`)."""
    return pd.concat([frictional_trajectories_frame(r) for r in results], ignore_index=True)


def plot_polar(results, path, title="") -> None:
    """Pullout force against pull angle for every run (polar, as the paper's Fig. 17)."""
    from .pullout import polar_axes

    fig, ax, plt = polar_axes((6.0, 5.2))
    styles = {(False, False): "o--", (False, True): "s--", (True, False): "o-", (True, True): "s-"}
    for r in results:
        key = (not r.friction.frictionless, bool(r.lock_joints))
        ax.plot(r.angles, r.force, styles[key], label=run_label(r))
    lo = min(float(np.degrees(r.angles.min())) for r in results)
    hi = max(float(np.degrees(r.angles.max())) for r in results)
    ax.set_thetamin(lo - 5)
    ax.set_thetamax(hi + 5)
    ax.set_title(title or "pullout force [N]", fontsize=10)
    ax.legend(loc="lower left", fontsize=7, bbox_to_anchor=(-0.1, -0.12))
    fig.tight_layout()
    atomic_savefig(fig, path, dpi=150)
    plt.close(fig)


def plot_trajectories(results, field, path, angles_deg=None, title="") -> None:
    """Object paths under the growing pull, over the frictionless force field (as Fig. 16).

    Parameters
    ----------
    results : list of FrictionalPulloutResult
    field : ForceField or None
        Drawn as arrows (the hand's force on the fixed object, free joints).
    angles_deg : sequence of float, optional
        Directions to draw (default: all).
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.patches import Circle

    from .draw import draw_finger

    fig, ax = plt.subplots(figsize=(6.6, 6.6))
    ax.set_aspect("equal")
    ax.axhspan(-1e3, 0, color="0.85", zorder=0)
    ax.axhline(0, color="0.3", lw=1)
    r0 = results[0]
    hand = r0.hand
    # the settled grasp
    if r0.paths:
        st = r0.paths[0].steps[0]
        off = 0
        for d in hand.fingers:
            draw_finger(ax, d, st.z[off : off + d.n], color="0.55", alpha=0.3)
            off += d.n
    if field is not None:
        h = field.forces
        F = h.force
        mag = np.linalg.norm(F, axis=1)
        ok = h.ok & (mag > 0)
        if ok.any():
            scale = np.percentile(mag[ok], 90)
            ax.quiver(
                h.points[ok, 0] * M_TO_MM,
                h.points[ok, 1] * M_TO_MM,
                F[ok, 0] / scale,
                F[ok, 1] / scale,
                color="0.5",
                angles="xy",
                scale_units="xy",
                scale=1 / 4.0,
                width=0.0025,
                zorder=1,
            )
    colors = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    shaped = r0.object is not None and not r0.object.is_circle
    for k, r in enumerate(results):
        for p in r.paths:
            ang = float(np.degrees(p.angle))
            if angles_deg is not None and not any(abs(ang - a) < 1e-9 for a in angles_deg):
                continue
            xy = p.positions * M_TO_MM
            style = "-" if not r.friction.frictionless else "--"
            ax.plot(
                xy[:, 0],
                xy[:, 1],
                style,
                color=colors[k % len(colors)],
                lw=1.6,
                label=f"{run_label(r)}, {ang:g}°",
                zorder=3,
            )
            ax.plot(xy[-1, 0], xy[-1, 1], "x", color=colors[k % len(colors)], zorder=4)
            if shaped:  # the object at its last equilibrium, turned
                ol = outline(r.object, p.positions[-1], p.rotations[-1]) * M_TO_MM
                ax.plot(ol[:, 0], ol[:, 1], style, color=colors[k % len(colors)], lw=0.8, zorder=2)
    if shaped:
        ol = outline(r0.object, r0.start, r0.object.angle) * M_TO_MM
        ax.plot(ol[:, 0], ol[:, 1], color="k", lw=1, ls=":", zorder=2)
    else:
        ax.add_patch(Circle(r0.start * M_TO_MM, r0.radius * M_TO_MM, fc="none", ec="k", lw=1, ls=":", zorder=2))
    allxy = np.concatenate([p.positions for r in results for p in r.paths] or [np.zeros((1, 2))]) * M_TO_MM
    ax.set_xlim(min(-60, allxy[:, 0].min() - 15), max(60, allxy[:, 0].max() + 15))
    ax.set_ylim(-5, max(110, allxy[:, 1].max() + 30))
    ax.set_xlabel("x [mm]")
    ax.set_ylabel("y [mm]")
    ax.set_title(title or "object paths under the growing pull (x: pulled out)", fontsize=10)
    ax.legend(fontsize=7, loc="upper left")
    fig.tight_layout()
    atomic_savefig(fig, path, dpi=150)
    plt.close(fig)


def frictional_summary(pa, name: str) -> dict:
    """``pullout.json`` (and ``--json``) of the frictional runs of a :class:`PulloutAnalysis`."""
    data = frictional_pullout_to_dict(pa.runs)
    data.update(problem=name, object_radius_mm=pa.runs[0].radius * M_TO_MM, tendon_N=pa.runs[0].tendon)
    if pa.runs[0].object is not None and not pa.runs[0].object.is_circle:
        del data["object_radius_mm"]  # a shape's is in ``object``
    return data


def write_friction_outputs(pa, out_dir, name: str, plots: bool = True) -> list:
    """``pullout.csv``, ``trajectories.csv``, ``pullout.json`` and (with ``plots``) the polar plot and
    the paths over the force field (``pa.field``) of a frictional :class:`PulloutAnalysis`."""
    from pathlib import Path

    out = Path(out_dir)
    results = pa.runs
    out.mkdir(parents=True, exist_ok=True)
    files = [out / "pullout.csv", out / "trajectories.csv", out / "pullout.json"]
    atomic_write_text(files[0], pullout_table(results).to_csv(index=False))
    atomic_write_text(files[1], trajectories_table(results).to_csv(index=False))
    atomic_write_json(files[2], frictional_summary(pa, name))
    if plots:
        plot_polar(results, out / "pullout_polar.png", title=f"{name}: pullout force [N]")
        files.append(out / "pullout_polar.png")
        degs = np.degrees(results[0].angles)
        show = [a for a in (0.0, 30.0) if np.any(np.abs(degs - a) < 1e-9)] or [float(degs[0])]
        plot_trajectories(
            results,
            pa.field,
            out / "trajectories.png",
            angles_deg=show,
            title=f"{name}: object paths at {', '.join(f'{a:g}°' for a in show)}",
        )
        files.append(out / "trajectories.png")
    return files


def frictional_text(pa, name: str, data: dict) -> str:
    """What ``finger-opt pullout`` prints for the frictional runs: force per run and angle, the brakes
    that slipped, time and the largest residual (``data``: :func:`frictional_summary`)."""
    results = pa.runs
    x0 = pa.start
    obj = results[0].object
    shaped = obj is not None and not obj.is_circle
    what = (
        f"object ({obj.count}-vertex outline, corner radius {obj.radius * M_TO_MM:g} mm) settled at "
        f"({x0[0] * M_TO_MM:.1f}, {x0[1] * M_TO_MM:.1f}) mm turned {np.degrees(obj.angle):.1f}°"
        if shaped
        else f"object settled at ({x0[0] * M_TO_MM:.1f}, {x0[1] * M_TO_MM:.1f}) mm"
    )
    lines = [
        f"{name}: frictional pullout (incremental, Coulomb; object rotation {pa.friction.rotation}), "
        f"{what}, tendon {results[0].tendon:g} N"
    ]
    labels = [run_label(r) for r in results]
    lines.append(f"{'angle [deg]':>11} " + " ".join(f"{lb:>24}" for lb in labels))
    for a in range(len(results[0].angles)):
        lines.append(f"{np.degrees(results[0].angles[a]):>11.1f} " + " ".join(f"{r.force[a]:>24.3f}" for r in results))
    if shaped:
        lines.append("the object's turn from the settled grasp to the last equilibrium [deg]:")
        for a in range(len(results[0].angles)):
            turns = [
                np.degrees(r.paths[a].rotations[-1] - r.paths[a].rotations[0]) if r.paths else np.nan for r in results
            ]
            lines.append(f"{np.degrees(results[0].angles[a]):>11.1f} " + " ".join(f"{t:>24.1f}" for t in turns))
    for r in results:
        for p in r.paths:
            for ev in p.releases:
                lines.append(
                    f"{run_label(r)}, {np.degrees(p.angle):g}°: brake of finger {ev['finger']} joint "
                    f"{ev['joint']} slipped at {ev['load_N']:.3f} N ({ev['torque_Nm']:.4f} N·m > "
                    f"{ev['limit_Nm']:g} N·m); the joint is free from there"
                )
    largest = max((m for m in (run["max_residual"] for run in data["runs"]) if m is not None), default=float("nan"))
    lines.append(f"solved in {sum(r.seconds for r in results):.1f} s; largest equilibrium residual {largest:.1e}")
    return "\n".join(lines)
