"""The differentiable state of a problem in SI units, and directions in it.

Every smooth metric depends on a design through a few SI quantities: each finger's design vector
(:func:`~finger_opt.model.design.design_vector`), its upper limits and lock angles, the object,
the tendon tension and the grip loads of the brake analysis.  :class:`ProblemState` collects them
from a validated problem; a *direction* is the derivative of that state with respect to some
design parameters (``m`` columns, one per parameter, built by
:mod:`finger_opt.studies.sensitivity` from key paths).  The metric gradients
(:mod:`.gradients`) turn a direction into the θ-direction of each equilibrium
(:func:`~finger_opt.statics.sensitivity.theta_slices`) with :meth:`Directions.theta`.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..errors import NeedsCircle
from ..model.design import design_size, design_slices


@dataclass(frozen=True)
class ProblemState:
    """The SI quantities smooth metrics depend on (see the module docstring).

    Attributes
    ----------
    fingers : list of ndarray
        Per finger ``[design vector (5n + 4), upper limits (n), lock angles (n, 0 where free)]``.
    center : ndarray, shape (2,)
        The reference object position [m] (finger problems: the object; hands: the pull-in position).
    radius : float
        [m]
    tendon : float
        [N]
    loads : ndarray
        ``[γ, μ, then γ, μ of each load case]`` of the brake analysis (empty without one).
    """

    fingers: list
    center: np.ndarray
    radius: float
    tendon: float
    loads: np.ndarray = field(default_factory=lambda: np.zeros(0))

    def vector(self) -> np.ndarray:
        return np.concatenate([*self.fingers, self.center, [self.radius, self.tendon], self.loads])

    def finger_slices(self) -> list[slice]:
        out, k = [], 0
        for f in self.fingers:
            out.append(slice(k, k + f.size))
            k += f.size
        return out

    def shared_slices(self) -> dict[str, slice | int]:
        k = sum(f.size for f in self.fingers)
        return {
            "center": slice(k, k + 2),
            "radius": k + 2,
            "tendon": k + 3,
            "loads": slice(k + 4, k + 4 + self.loads.size),
        }


def finger_state(design, locked) -> np.ndarray:
    """``[design vector, upper limits, lock angles]`` of one finger (SI)."""
    from ..model.design import design_vector

    lk = np.asarray(locked, float)
    return np.concatenate([design_vector(design), design.upper, np.nan_to_num(lk)])


def problem_state(problem, kind: str) -> ProblemState:
    """The state of a validated finger, hand or focus problem."""
    if hasattr(problem, "locks"):  # a finger or a hand: its fingers against one object
        if not problem.object.is_circle:  # the state holds a circle's centre and radius
            raise NeedsCircle(
                "the state of exact derivatives and Monte Carlo samples (sensitivity, tolerance, refine)",
                problem.object.count,
            )
        fingers = [finger_state(d, lk) for d, lk in zip(problem.designs, problem.locks)]
        center, radius, tendon = problem.object_center, problem.object_radius, problem.tendon
    else:  # a grasp-focus hand: its tendon fingers, no object position
        from ..model.design import FingerDesign

        hand = problem.hand
        ds = [f for f in (getattr(hand, "fingers", ()) or ()) if isinstance(f, FingerDesign)]
        fingers = [finger_state(d, np.full(d.n, np.nan)) for d in ds]
        center, radius, tendon = np.zeros(2), float(problem.grasp.radius), 0.0
    b = getattr(problem, "brakes", None)
    loads = np.zeros(0)
    if b is not None:
        loads = np.array([b.gamma, b.mu, *[x for c in b.load_cases for x in (c.gamma, c.mu)]], float)
    return ProblemState(fingers, np.asarray(center, float).copy(), float(radius), float(tendon), loads)


@dataclass
class Directions:
    """The derivative of a problem's state along ``m`` parameter directions.

    Attributes
    ----------
    state : ProblemState
        The state at the design.
    matrix : ndarray, shape (len(state.vector()), m)
        ``d state / d parameter``, one column per parameter.
    names : list of str
        The parameters.
    """

    state: ProblemState
    matrix: np.ndarray
    names: list

    @property
    def m(self) -> int:
        return self.matrix.shape[1]

    def finger(self, i: int) -> np.ndarray:
        """Rows of finger i: ``(5n + 4 + 2n, m)``."""
        return self.matrix[self.state.finger_slices()[i]]

    def shared(self, name: str) -> np.ndarray:
        """Rows of a shared quantity (``center`` (2, m), ``radius``, ``tendon`` (m,), ``loads``)."""
        return self.matrix[self.state.shared_slices()[name]]

    def theta(self, i: int, n: int, at_limit, locked, center_moves: bool = True) -> np.ndarray:
        """The θ-direction (6n + 8, m) of finger i's equilibrium with the given held joints.

        ``at_limit`` per joint 'lower', 'upper' or None and ``locked`` (n,) bool say which angle
        a held joint follows: its lower limit (a slice of the design vector), its upper limit or
        its lock angle.  ``center_moves``: the object sits at the reference position (else at a
        fixed point of a grid: only its radius moves).
        """
        F = self.finger(i)
        D = design_size(n)
        dv, upper, lock = F[:D], F[D : D + n], F[D + n : D + 2 * n]
        lower = dv[design_slices(n)["lower"]]
        at = np.array([a if a is not None else "" for a in at_limit])
        lk = np.asarray(locked, bool)
        held = np.where(
            lk[:, None], lock, np.where((at == "upper")[:, None], upper, np.where((at == "lower")[:, None], lower, 0.0))
        )
        center = self.shared("center") if center_moves else np.zeros((2, self.m))
        return np.vstack([dv, center, self.shared("radius")[None], self.shared("tendon")[None], held])


def design_from_state(template, row: np.ndarray, template_locked) -> tuple:
    """``(design, locked, why)`` of one finger's state row: the inverse of :func:`finger_state`.

    ``why`` is '' for a design the problem files accept, else what is wrong with it (a
    non-positive length, radius or stiffness, a lower limit above the upper one, a lock angle
    outside the limits); the design is then None.
    """
    n = template.n
    s = design_slices(n)
    D = design_size(n)
    dv, upper, lock = row[:D], row[D : D + n], row[D + n : D + 2 * n]
    lower = dv[s["lower"]]
    locked = np.where(np.isfinite(np.asarray(template_locked, float)), lock, np.nan)
    checks = (
        ("a link length", dv[s["links"]] > 0),
        ("a pulley radius", dv[s["pulley_radii"]] > 0),
        ("a stiffness", dv[s["stiffness"]] > 0),
        ("the pad radius", np.array([dv[s["pad_radius"]] > 0])),
    )
    for what, ok in checks:
        if not ok.all():
            return None, locked, f"{what} is not positive"
    if (lower > upper).any():
        return None, locked, "a lower joint limit is above the upper one"
    lk = np.isfinite(locked)
    if (lk & ((locked < lower - 1e-12) | (locked > upper + 1e-12))).any():
        return None, locked, "a lock angle is outside its joint limits"
    d = template.with_(
        links=dv[s["links"]],
        pulley_radii=dv[s["pulley_radii"]],
        stiffness=dv[s["stiffness"]],
        preload=dv[s["preload"]],
        joint_limits=np.c_[lower, upper],
        pad_radius=float(dv[s["pad_radius"]]),
        base=np.array([dv[s["base_x"]], dv[s["base_y"]]]),
    )
    return d, locked, ""


__all__ = ["Directions", "ProblemState", "design_from_state", "finger_state", "problem_state"]
