"""Why a brake analysis cannot be set up, by type (the CLI maps each to its exit status)."""

from __future__ import annotations

from ..errors import FingerOptError


class BrakeAnalysisError(FingerOptError, ValueError):
    """The brake analysis cannot be set up; the subclass says why."""


class LockedJointsError(BrakeAnalysisError):
    """The joints locked while closing cannot be: every joint locked (the contact force is
    statically indeterminate), or not one value per joint."""


class LoadCaseError(BrakeAnalysisError):
    """A load case cannot be applied: an extra force on a phalanx without contact.

    ``case`` is its index among the load cases given (the design case ``(gamma, mu)`` not counted).
    """

    def __init__(self, message: str, case: int | None = None):
        super().__init__(message)
        self.case = case


class NoGripLoadError(BrakeAnalysisError):
    """A finger of a hand does not touch the object at the lock posture: there is no grip load."""


class LockPostureError(BrakeAnalysisError):
    """The equilibrium to lock at did not converge (a numerical failure, not a user mistake).

    ``reason`` is the equilibrium's own.
    """

    def __init__(self, message: str, reason: str = ""):
        super().__init__(message)
        self.reason = reason


class ObjectPlacementError(LockPostureError):
    """There is no posture to lock at: the object overlaps the palm or the open finger (the
    problem's mistake, not the solver's)."""
