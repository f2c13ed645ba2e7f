"""The equilibrium of a finger problem (``finger-opt equilibrium``): the finger closing on its object.

The solver is :func:`finger_opt.statics.equilibrium.solve_equilibrium`; this is its entry for a problem
file, which the CLI, the API and the metrics all call.
"""

from __future__ import annotations

from ..statics.equilibrium import Equilibrium, solve_equilibrium


def equilibrium_for_problem(problem) -> Equilibrium:
    """The equilibrium a finger problem describes: its finger closing from the open posture as the
    tendon tension rises to ``tendon_N``, the ``locked_deg`` joints locked, the object fixed.

    Parameters
    ----------
    problem : FingerProblem

    Returns
    -------
    Equilibrium
        Converged or not (``converged``, ``valid`` and ``reason`` say which).
    """
    return solve_equilibrium(
        problem.design, problem.object_center, problem.object_radius, problem.tendon, locked=problem.locked
    )
