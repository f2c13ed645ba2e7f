"""Views of frictionless pullout results: JSON, CSV, the terminal table and the polar plot of Fig. 17."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from ..io import atomic_savefig, atomic_write_json, atomic_write_text
from ..units import M_TO_MM

if TYPE_CHECKING:  # pandas is imported where a table is made
    import pandas as pd


def pullout_to_dict(results, lock_joints=()) -> dict:
    """``finger-opt pullout --json``: per run (free, then locked) the force per angle."""
    out = {"start_mm": [float(v * M_TO_MM) for v in results[0].start[:2]], "runs": []}
    if _turns(results[0]) is not None:  # a free shaped object: its settled angle
        out["start_angle_deg"] = float(np.degrees(results[0].start[2]))
    for k, r in enumerate(results):
        out["runs"].append(
            {
                "locked_joints": [] if k == 0 else list(lock_joints),
                "angles_deg": [float(v) for v in np.degrees(r.angles)],
                "pullout_N": [float(v) for v in r.force],
                "reason": r.reason,
                "evaluations": int(r.evaluations),
            }
        )
        if _turns(r) is not None:
            out["runs"][-1]["turn_deg"] = [float(v) for v in _turns(r)]
    return out


def _turns(r):
    """A free shaped object's turn from its settled angle at the last equilibrium of each pull [deg]
    (None for a circle, whose paths are ``[s, x, y]``)."""
    if len(r.start) != 3:
        return None
    return np.array([np.degrees(p[-1, 3] - r.start[2]) if len(p) else np.nan for p in r.paths])


def pullout_frame(results) -> pd.DataFrame:
    """``pullout.csv``: one row per run (free, then locked) and angle:
    ``angle_deg, pullout_N, locked, reason``."""
    import pandas as pd

    return pd.concat(
        [
            pd.DataFrame(
                {
                    "angle_deg": np.degrees(r.angles),
                    "pullout_N": r.force,
                    "locked": any(bool(np.isfinite(v).any()) for v in r.locked),
                    "reason": r.reason,
                }
                | ({} if _turns(r) is None else {"turn_deg": _turns(r)})
            )
            for r in results
        ]
    )


def polar_axes(figsize):
    """A figure with polar axes for pullout force against pull angle: 0° up (+y), positive to +x."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig = plt.figure(figsize=figsize)
    ax = fig.add_subplot(projection="polar")
    ax.set_theta_zero_location("N")
    ax.set_theta_direction(-1)  # positive angles lean towards +x, to the right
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


def write_pullout_outputs(results, lock_joints, out_dir, name: str) -> list:
    """``pullout.csv``, ``pullout.json`` and ``pullout.png`` of the frictionless runs."""
    from pathlib import Path

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    files = [out / "pullout.csv", out / "pullout.json", out / "pullout.png"]
    atomic_write_text(files[0], pullout_frame(results).to_csv(index=False))
    atomic_write_json(files[1], pullout_to_dict(results, lock_joints))
    plot_pullout(results, files[2], title=f"{name}: pullout force")
    return files


def pullout_text(results, lock_joints, name: str) -> str:
    """What ``finger-opt pullout`` prints for the frictionless runs: the force per angle, free and locked."""
    from ..analyses.pullout import WEDGED

    lock = list(lock_joints)
    turned = _turns(results[0]) is not None
    lines = [
        f"{name}: frictionless pullout, object settled at "
        f"({results[0].start[0] * M_TO_MM:.1f}, {results[0].start[1] * M_TO_MM:.1f}) mm"
        + (f" turned {np.degrees(results[0].start[2]):.1f}° (free to turn)" if turned else "")
    ]
    head = f"{'angle [deg]':>11} {'free [N]':>10}" + (
        f" {'locked ' + ','.join(map(str, lock)) + ' [N]':>16}" if lock else ""
    )
    if lock and WEDGED in results[1].outcome:
        lines.append("(locked: the wedged grasp's holding capacity before the object moves, a lower bound)")
    lines.append(head + (f" {'turn free [deg]':>16}" if turned else ""))
    for a in range(len(results[0].angles)):
        row = f"{np.degrees(results[0].angles[a]):>11.1f} {results[0].force[a]:>10.3f}"
        if lock:
            row += f" {results[1].force[a]:>16.3f}"
        if turned:  # how far the object turned from its settled angle by the branch's end
            row += f" {_turns(results[0])[a]:>16.2f}"
        lines.append(row)
    return "\n".join(lines)
