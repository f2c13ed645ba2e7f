"""The recommended designs drawn in the palm plane (the study report's design pictures), from the views
the study stored (:mod:`finger_opt.studies.views`)."""

from __future__ import annotations

import numpy as np

from .study_plots import pyplot, save_png


def _draw_hand_view(fig, ax, view, c, R, draw_capsules, Circle):
    P, F, okm = view.points_mm, view.force_N, view.ok.astype(bool)
    mag = np.linalg.norm(F, axis=1)
    t = okm & (mag > 0)
    q = ax.quiver(P[t, 0], P[t, 1], F[t, 0], F[t, 1], mag[t], cmap="viridis", angles="xy", width=0.003)
    cax = fig.add_axes((0.86, 0.2, 0.025, 0.6))
    fig.colorbar(q, cax=cax, label="resultant force on the object [N]")
    bad = view.valid.astype(bool) & ~okm
    if bad.any():
        ax.plot(P[bad, 0], P[bad, 1], "x", color="r", ms=4, label="solve failed")
    for rho, op, rf in zip(view.pad_radius_mm, view.open_mm, view.reference_mm):
        draw_capsules(ax, op, rho, color="0.6", alpha=0.3)
        if rf is not None:
            draw_capsules(ax, rf, rho, color="tab:blue", alpha=0.5)
    _object(ax, view, c, R, Circle, fc="none", ec="tab:blue", ls="--", label="object at the pull-in position")
    ax.set_xlim(P[:, 0].min() - 10, P[:, 0].max() + 10)
    ax.set_ylim(-15, P[:, 1].max() + 10)
    return 0.83


def _object(ax, view, c, R, Circle, **style):
    """The object: a circle, or a shaped object's stored outline (``outline_object_mm``)."""
    ring = getattr(view, "outline_object_mm", None)
    if ring is None:
        ax.add_patch(Circle(c, R, **style))
        return np.vstack([c + R, c - R])
    from matplotlib.patches import Polygon

    ax.add_patch(Polygon(np.asarray(ring), closed=True, **style))
    return np.asarray(ring)


def _draw_finger_view(fig, ax, view, c, R, draw_capsules, Circle):
    span_obj = _object(ax, view, c, R, Circle, fc="tab:orange", ec="k", alpha=0.35, label="object")
    if not np.isfinite(R):  # a shaped object: arrows scaled to its size
        R = 0.5 * float(np.ptp(span_obj, axis=0).max())
    draw_capsules(
        ax, view.outline_mm, view.pad_radius_mm, label="finger" if view.converged else "finger (open: no equilibrium)"
    )
    if len(view.normal_forces_N):
        fmax = max(float(np.max(view.normal_forces_N)), 1e-9)
        for p, f, n in zip(view.contact_points_mm, view.contact_forces_N, view.normal_forces_N):
            tip = p + f / fmax * 0.5 * R
            ax.annotate("", xy=tip, xytext=p, arrowprops=dict(arrowstyle="->", color="tab:red", lw=2))
            ax.text(*tip, f" {n:.2f} N", color="tab:red", fontsize=8)
    span = np.vstack([view.outline_mm, span_obj])
    ax.set_xlim(min(span[:, 0].min() - 20, -10), span[:, 0].max() + 20)
    ax.set_ylim(-12, span[:, 1].max() + 20)
    return 0.97


# the palm-plane drawing of each kind of view; returns the figure's right margin
_DRAW_IN_PALM_PLANE = {"hand": _draw_hand_view, "finger": _draw_finger_view}


def plot_view(view, path, title=""):
    """One design's drawing from its stored view (:mod:`finger_opt.studies.views`)."""
    if view.kind not in _DRAW_IN_PALM_PLANE:  # a focus map has its own drawing
        from .focus import plot_focus

        plot_focus(view.focus_map(), path, title=title)
        return
    plt = pyplot()
    from matplotlib.patches import Circle

    from .draw import draw_capsules

    fig, ax = plt.subplots(figsize=(5.6, 5.2))
    ax.set_aspect("equal")
    ax.axhspan(-1e3, 0, color="0.85", zorder=0)
    ax.axhline(0, color="0.3", lw=1)
    c, R = np.asarray(view.center_mm), float(view.radius_mm)
    right = _DRAW_IN_PALM_PLANE[view.kind](fig, ax, view, c, R, draw_capsules, Circle)
    ax.set_xlabel("x [mm]")
    ax.set_ylabel("y [mm]")
    ax.set_title(title, fontsize=9)
    ax.legend(loc="upper right", fontsize=7)
    fig.subplots_adjust(left=0.13, right=right, bottom=0.1, top=0.88)
    save_png(fig, path)
    plt.close(fig)
