"""Views of pullout results: JSON and the polar plot of Fig. 17."""

from __future__ import annotations

import numpy as np

from ..io import atomic_savefig
from ..units import M_TO_MM


def pullout_to_dict(results, lock_joints=()) -> dict:
    """``finger-opt pullout --json``: per run (free, then locked) the force per angle."""
    out = {"start_mm": [float(v * M_TO_MM) for v in results[0].start], "runs": []}
    for k, r in enumerate(results):
        out["runs"].append({
            "locked_joints": [] if k == 0 else list(lock_joints),
            "angles_deg": [float(v) for v in np.degrees(r.angles)],
            "pullout_N": [float(v) for v in r.force],
            "reason": r.reason,
            "evaluations": int(r.evaluations),
        })
    return out


def polar_axes(figsize):
    """A figure with polar axes for pullout force against pull angle: 0° up (+y), positive to +x."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig = plt.figure(figsize=figsize)
    ax = fig.add_subplot(projection="polar")
    ax.set_theta_zero_location("N")
    ax.set_theta_direction(-1)   # positive angles lean towards +x, to the right
    return fig, ax, plt


def plot_pullout(results, path, title="") -> None:
    """Pullout force against pull angle, free and locked (polar, as the paper's Fig. 17)."""
    fig, ax, plt = polar_axes((5.6, 5.0))
    for k, r in enumerate(results):
        label = "joints free" if k == 0 else "joints locked"
        ax.plot(r.angles, r.force, "o-", label=label)
    ax.set_thetamin(float(np.degrees(min(r.angles.min() for r in results))) - 5)
    ax.set_thetamax(float(np.degrees(max(r.angles.max() for r in results))) + 5)
    ax.set_title(title or "pullout force [N]", fontsize=10)
    ax.legend(loc="lower left", fontsize=8)
    fig.tight_layout()
    atomic_savefig(fig, path, dpi=150)
    plt.close(fig)
