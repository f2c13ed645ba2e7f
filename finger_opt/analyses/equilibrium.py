"""The equilibrium of a finger problem (``finger-opt equilibrium``): the finger closing on its object.

The solver is :func:`finger_opt.statics.equilibrium.solve_equilibrium`; this is its entry for a problem
file, which the CLI, the API and the metrics all call, and for a :class:`~finger_opt.model.scene.Scene`
(each finger alone against the scene's fixed object, which the MuJoCo agreement checks).  The object
may be any shape the problem file describes (a circle, a box, a rounded polygon) and the phalanges
capsules or profiles: the solver dispatches on them (a circle with capsules runs today's kernels).
"""

from __future__ import annotations

from ..statics.equilibrium import Equilibrium, SolverOptions, solve_equilibrium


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
    return solve_equilibrium(problem.design, problem.object, None, problem.tendon, locked=problem.locked)


def scene_equilibria(scene, options: SolverOptions | None = None) -> list[Equilibrium]:
    """Each finger of a scene closing alone on the scene's fixed object (superposition).

    Parameters
    ----------
    scene : Scene
        Its ``object`` is a placed :class:`~finger_opt.model.shape.Shape` of any outline; each
        finger's ``profiles`` are honoured.
    options : SolverOptions, optional

    Returns
    -------
    list of Equilibrium
        One per finger, in order; ``contacts`` carry the candidate ``pair`` on a shaped object.
    """
    return [
        solve_equilibrium(d, scene.object, None, scene.tendon, locked=lk, options=options)
        for d, lk in zip(scene.fingers, scene.locked)
    ]
