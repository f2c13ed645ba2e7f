"""Drawings of fingers, objects and contact forces (matplotlib; draw only, never compute)."""

from __future__ import annotations

import numpy as np

from ..model.design import FingerDesign, design_vector
from ..model.finger import finger_functions
from ..model.finger_object import boundary
from ..units import M_TO_MM


def finger_outline(design: FingerDesign, q: np.ndarray) -> np.ndarray:
    """Joint positions of the finger at posture q, shape (n+1, 2) [m]."""
    fns = finger_functions(design.n)
    return np.asarray(fns.joint_positions(q, design_vector(design))).T


def draw_finger(ax, design: FingerDesign, q, *, color="0.35", alpha=0.85, scale=M_TO_MM, label=None):
    """Draw the phalanges of ``design`` at ``q`` onto ``ax`` (in mm by default): capsules, and each
    profiled phalanx's outline (its core grown by its radius) over its capsule's place."""
    q = np.asarray(q, float)
    pts = finger_outline(design, q) * scale
    profiles = design.profiles or (None,) * design.n
    if not any(p is not None for p in profiles):
        return draw_capsules(ax, pts, design.pad_radius * scale, color=color, alpha=alpha, label=label)
    from matplotlib.patches import Polygon

    theta = np.cumsum(q)
    for j, prof in enumerate(profiles):
        if prof is None:
            draw_capsules(
                ax, pts[j : j + 2], design.pad_radius * scale, color=color, alpha=alpha, label=label if j == 0 else None
            )
            continue
        ax_ = np.array([design.mirror * np.cos(theta[j]), np.sin(theta[j])])
        ay_ = np.array([-design.mirror * np.sin(theta[j]), np.cos(theta[j])])
        world = pts[j] / scale + prof.vertices[:, :1] * ax_ + prof.vertices[:, 1:] * ay_
        ring = boundary(world, prof.radius) * scale
        ax.add_patch(Polygon(ring, closed=True, fc=color, ec="none", alpha=alpha, label=label if j == 0 else None))
    ax.plot(pts[:, 0], pts[:, 1], "-o", color="k", lw=1, ms=3)
    return pts


def draw_object(ax, obj, *, scale=M_TO_MM, **style):
    """Draw a placed object (:class:`~finger_opt.model.shape.Shape`) to scale: its true outline (a
    circle, a box, a rounded polygon).  Returns the outline's points (K, 2) in the drawing's units."""
    from matplotlib.patches import Polygon

    ring = boundary(obj.world_vertices(), obj.radius, per_turn=128) * scale
    ax.add_patch(Polygon(ring, closed=True, **style))
    return ring


def draw_capsules(ax, pts, rho, *, color="0.35", alpha=0.85, label=None):
    """Draw a chain of capsules of radius ``rho`` between the joint positions ``pts`` (n+1, 2)."""
    from matplotlib.patches import Circle, Polygon

    pts = np.asarray(pts, float)
    for i in range(len(pts) - 1):
        a, b = pts[i], pts[i + 1]
        d = b - a
        nrm = np.array([-d[1], d[0]]) / max(np.linalg.norm(d), 1e-12) * rho
        poly = Polygon(
            [a + nrm, b + nrm, b - nrm, a - nrm],
            closed=True,
            fc=color,
            ec="none",
            alpha=alpha,
            label=label if i == 0 else None,
        )
        ax.add_patch(poly)
        ax.add_patch(Circle(a, rho, fc=color, ec="none", alpha=alpha))
        ax.add_patch(Circle(b, rho, fc=color, ec="none", alpha=alpha))
    ax.plot(pts[:, 0], pts[:, 1], "-o", color="k", lw=1, ms=3)
    return pts


def plot_equilibrium(eq, design: FingerDesign, obj, path, title=""):
    """Finger, object (its outline: a circle, a box, a polygon), palm and contact forces to scale;
    forces drawn in mm per N."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6.4, 6.4))
    ring = draw_object(ax, obj, fc="tab:orange", ec="k", alpha=0.35, label="object")
    R = 0.5 * float(np.max(ring.max(axis=0) - ring.min(axis=0)))
    q = eq.q if eq.converged else design.open_posture
    pts = draw_finger(ax, design, q, label="finger" if eq.converged else "finger (open; no solution)")
    span = np.concatenate([pts, ring])
    lo, hi = span.min(axis=0) - 25, span.max(axis=0) + 25
    ax.axhspan(min(lo[1], -10), 0, color="0.85", zorder=0)
    ax.text(lo[0] + 3, -6, "palm", fontsize=8, color="0.4")
    if eq.converged and eq.contacts:
        fmax = max(c_.normal_force for c_ in eq.contacts) or 1.0
        arrow_len = 0.5 * R
        for ct in eq.contacts:
            p = ct.point * M_TO_MM
            f = ct.force_on_object / fmax * arrow_len
            ax.annotate("", xy=p + f, xytext=p, arrowprops=dict(arrowstyle="->", color="tab:red", lw=2))
            ax.text(*(p + f), f" {ct.normal_force:.2f} N", color="tab:red", fontsize=9)
    ax.set_xlim(min(lo[0], -10), hi[0])
    ax.set_ylim(min(lo[1], -10), hi[1])
    ax.set_aspect("equal")
    ax.set_xlabel("x [mm]")
    ax.set_ylabel("y [mm]")
    qtxt = ", ".join(f"{v:.1f}°" for v in np.degrees(eq.q)) if eq.converged else eq.reason
    ax.set_title(f"{title}\nq = ({qtxt})" if title else f"q = ({qtxt})", fontsize=10)
    ax.grid(alpha=0.3)
    ax.legend(loc="upper right", fontsize=8)
    fig.tight_layout()
    from ..io import atomic_savefig

    atomic_savefig(fig, path)
    plt.close(fig)
