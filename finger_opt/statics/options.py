"""The equilibrium solver's tolerances and iteration limits, and the tolerances derived from them."""

from __future__ import annotations

import os
from dataclasses import dataclass, field

import numpy as np


@dataclass(frozen=True)
class SolverOptions:
    """Tolerances and iteration limits of the equilibrium solver (SI units).

    Attributes
    ----------
    kappa : float
        Penalty stiffness of the descent stage [N/m]; penetrations there are
        about force/kappa, removed by the polish.
    max_penalty_penetration : float
        Largest penalty penetration, as a fraction of the shortest link, that
        the polish is trusted to remove.  Where the descent at the final
        tension penetrates deeper (a small finger pulled hard), κ is raised
        tenfold and the descent repeated from there, up to ``kappa_rounds``
        times: with a deep penetration the contacts and stops suggested by the
        penalty solution need not be those of the exact equilibrium.
    kappa_rounds : int
        Also the number of times a point whose polish found no consistent
        active set is retried with a tenfold stiffer penalty.
    free_path_samples : int
        Samples of the contact-free closing path.
    bisection_steps : int
        Bisection steps locating the first contact on that path.
    continuation_steps : int
        Tension increments from first contact to the final tension.
    max_newton : int
        Projected-Newton iterations per increment.
    trust_radius : float
        Largest joint change per Newton iteration [rad]; keeps the descent
        close to the physical (gradient-flow) path.
    newton_block : int
        Descent iterations per compiled kernel call (see :mod:`.kernels`);
        0 (the default) runs the whole descent of a tension level in one call
        that stops each point as soon as it converges.
    line_search_steps : int
        Step lengths 1, 1/2, ..., 2^-(steps-1) tried at once by the line search.
    polish_radius : float
        Largest joint change the exact polish may make to the descent
        solution [rad] (raised to five times the penetration over the
        shortest link where the penalty penetration is larger); a larger one means the active set guessed from the
        penalty solution was wrong, and the point is reported as failed
        rather than accepted from another basin.
    grad_tol : float
        Projected-gradient tolerance of the descent at the final tension [N·m].
    level_grad_tol : float
        The same at intermediate tensions, which only have to keep the finger
        in the right basin [N·m].
    active_gap : float
        Largest gap at which a contact enters the polish's active set [m]; the
        threshold is three times the deepest penalty penetration of the point,
        capped by this.
    max_polish : int
        Active-set corrections in the polish.
    residual_tol, residual_rel_tol : float
        Largest accepted eq. 25 residual: ``residual_tol`` [N·m], or
        ``residual_rel_tol`` times the largest torque in eq. 25 (tendon, spring,
        stop or brake torque of any joint) where that is larger — rounding alone
        leaves a residual of about 1e-16 of that torque, so a fixed tolerance
        would reject stiff springs or high tensions (the tolerance each answer
        was checked against is its ``residual_tol``).
    penetration_tol : float
        Largest accepted penetration [m].
    force_tol : float
        Largest accepted negative normal force or wrong-sign stop torque [N, N·m].
    hessian_tol : float
        Smallest accepted eigenvalue of the reduced Hessian [N·m/rad].
    polish_block : int
        KKT Newton steps per compiled kernel call; the polish allows
        ``polish_calls`` calls per active-set round.
    polish_calls : int
    path_refinements : int
        Times a continuation step whose path would pass through the object is
        halved before the point is reported not converged (see :mod:`.path`).
    record_path : bool
        Keep every problem's checked closing path (``BatchEquilibrium.path``).
    contact_curvature : bool
        Let the descent's Newton model keep the exact curvature also where it is
        convex only together with the penalty of the contacts penetrating at the
        iterate (those contacts then stay closed in the model), instead of falling
        back to the springs' curvature there (on by default).  The fallback
        converges only linearly where the contact curvature makes the exact
        Hessian indefinite along a contact normal; keeping it takes about a third
        fewer descent iterations on wrapping fingers, and on the benchmark grids
        agrees with a ten-times finer continuation at every point, where the
        fallback alone differs from it at a few.  A point whose descent stalls
        with it follows the whole closing path again with the fallback model (not on a
        shaped object, where that rarely helped: it goes on to the polish and the proof);
        ``False`` uses the fallback throughout.
    threads : int
        Threads over which large batches are evaluated (default: the
        machine's cores, at most 8).
    """

    kappa: float = 3e4
    max_penalty_penetration: float = 2e-3
    kappa_rounds: int = 3
    free_path_samples: int = 96
    bisection_steps: int = 5
    continuation_steps: int = 4
    max_newton: int = 60
    trust_radius: float = 0.1
    line_search_steps: int = 12
    polish_radius: float = 0.02
    grad_tol: float = 1e-9
    level_grad_tol: float = 1e-6
    active_gap: float = 1e-4
    max_polish: int = 8
    residual_tol: float = 1e-9
    residual_rel_tol: float = 1e-12
    penetration_tol: float = 1e-9
    force_tol: float = 1e-9
    hessian_tol: float = 1e-9
    newton_block: int = 0
    polish_block: int = 5
    polish_calls: int = 6
    contact_curvature: bool = True
    path_refinements: int = 4
    record_path: bool = False
    threads: int = field(default_factory=lambda: max(1, min(8, os.cpu_count() or 1)))


def torque_scale(q, k, p, r, f, hold=None) -> np.ndarray:
    """The largest torque in eq. 25 of each problem [N·m], shape (N,).

    The largest of the tendon torques ``r f``, the spring torques ``k (q − p)``
    and the stop or brake torques ``hold`` (the contact torques balance them);
    NaN postures count as 0.
    """
    f = np.asarray(f, float).reshape(-1, 1)
    terms = [np.abs(r * f), np.abs(k * (q - p))] + ([] if hold is None else [np.abs(hold)])
    return np.nan_to_num(np.max(np.concatenate(terms, axis=1), axis=1))


def residual_tolerance(opt: SolverOptions, scale) -> np.ndarray:
    """Accepted eq. 25 residual [N·m]: ``residual_tol``, or ``residual_rel_tol`` of the
    largest torque involved (``scale``, see :func:`torque_scale`) where that is larger."""
    return np.maximum(opt.residual_tol, opt.residual_rel_tol * np.asarray(scale, float))
