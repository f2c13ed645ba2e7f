"""Analyses reduced to one number, for scripts that drive their own optimisation.

The registry's metrics (:mod:`.metrics`) do the same for studies; these take a parsed problem and
return a float with its unit in the docstring.
"""

from __future__ import annotations

import numpy as np

from ..analyses.friction import FrictionalPulloutError


def frictional_pullout_metric(
    problem, angles_deg=None, mu: float | None = None, lock_joints=None, reduce: str = "min"
) -> float:
    """A scalar frictional pullout force for sweeps and searches [N].

    Parameters
    ----------
    problem : HandProblem
        As :func:`~finger_opt.analyses.friction.frictional_pullout_for_problem` (its ``friction:``
        block unless ``mu`` is given).
    angles_deg : sequence of float, optional
        Pull directions [deg] (default: the problem's ``pullout.angles_deg``).
    mu : float, optional
        One friction coefficient for every contact and the palm (object rotation as the
        problem's ``friction:`` block, else free).
    lock_joints : sequence of int, optional
        Default: the problem's ``pullout.lock_joints``.
    reduce : {'min', 'mean'}
        The worst direction (default) or the mean over the directions.

    Returns
    -------
    float
        Pullout force [N], capped at ``pullout.max_force_N``; 0.0 where the object does
        not settle in a grasp (nothing holds it).

    Raises
    ------
    FrictionalPulloutError
        Where the settled grasp has no exact equilibrium to start from (a solver failure,
        never reported as a force).
    """
    if reduce not in ("min", "mean"):
        raise ValueError(f"reduce must be 'min' or 'mean', not {reduce!r}")
    from ..analyses.friction import friction_for_problem, frictional_pullout_for_problem

    fr = None if mu is None else friction_for_problem(problem, mu)
    angles = None if angles_deg is None else np.radians(np.asarray(angles_deg, float))
    r = frictional_pullout_for_problem(problem, angles, fr, lock_joints)
    if r.start_failed.any():
        raise FrictionalPulloutError(r.reason[0])
    return float(np.min(r.force) if reduce == "min" else np.mean(r.force))
