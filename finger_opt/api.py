"""The public Python API of finger-opt, in one place.

    >>> from finger_opt.api import load_problem, solve_equilibrium
    >>> prob = load_problem("problems/aukes2014_pinch.yaml")
    >>> eq = solve_equilibrium(prob.design, prob.object_center, prob.object_radius, prob.tendon)
"""

from .config.problem import Problem, load_problem, parse_problem, problem_from_text
from .errors import ConfigError, FingerOptError
from .model.design import FingerDesign, design_vector
from .model.finger import FingerFunctions, finger_functions
from .report.equilibrium import equilibrium_table, equilibrium_to_dict
from .statics.equilibrium import (BatchEquilibrium, Contact, Equilibrium, SolverOptions,
                                  solve_equilibria, solve_equilibrium)
from .statics.potential import solver_functions
from .statics.residual import statics_function

__all__ = [
    "Problem", "load_problem", "parse_problem", "problem_from_text", "ConfigError",
    "FingerOptError", "FingerDesign", "design_vector", "FingerFunctions", "finger_functions",
    "equilibrium_table", "equilibrium_to_dict", "BatchEquilibrium", "Contact", "Equilibrium",
    "SolverOptions", "solve_equilibria", "solve_equilibrium", "solver_functions",
    "statics_function",
]
