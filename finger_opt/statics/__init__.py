"""Statics: the eq. 25 residual and the quasi-static finger–object equilibrium."""

from .equilibrium import Contact, Equilibrium, SolverOptions, solve_equilibria, solve_equilibrium
from .residual import statics_function

__all__ = ["statics_function", "Contact", "Equilibrium", "SolverOptions", "solve_equilibrium", "solve_equilibria"]
