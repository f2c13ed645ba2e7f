"""The public Python API of finger-opt, in one place.

    >>> from finger_opt.api import load_problem, solve_equilibrium
    >>> prob = load_problem("problems/aukes2014_pinch.yaml")
    >>> eq = solve_equilibrium(prob.design, prob.object_center, prob.object_radius, prob.tendon)
"""

from .analyses.acquisition import (
                              AcquisitionRegion,
                              PullIn,
                              Trajectories,
                              acquisition_region,
                              pull_in,
)
from .analyses.brakes import (
                              BrakeAnalysisError,
                              BrakeCoefficients,
                              BrakeRequirements,
                              brake_coefficients,
                              brake_requirements,
                              brakes_for_problem,
)
from .analyses.field import ForceField, HandForces, force_field, hand_forces
from .analyses.focus import (
                              FocusMap,
                              focus_map,
                              most_robust_focus,
                              robust_maximum_moment,
                              robust_maximum_moment_search,
)
from .analyses.friction import (
                              FrictionalPath,
                              FrictionalPulloutError,
                              FrictionalPulloutResult,
                              FrictionOptions,
                              StepState,
                              frictional_pullout,
                              frictional_pullout_metric,
                              frictional_pullout_problem,
)
from .analyses.pullout import PulloutResult, holding_capacity, pullout, settle
from .config.focus import FocusProblem, focus_problem_from_text, load_focus_problem
from .config.hand import HandProblem, hand_problem_from_text, load_hand_problem
from .config.problem import FingerProblem, Problem, load_problem, parse_problem, problem_from_text
from .errors import ConfigError, FingerOptError
from .model.brake import BrakeSizing, ElectrolaminateModel, size_brake
from .model.design import FingerDesign, design_vector
from .model.finger import FingerFunctions, finger_functions
from .model.focus_hand import FocusHand, PlanarFocusHand, TendonFocusHand
from .model.friction import FrictionModel
from .model.grasp import Grasp
from .model.hand import Hand, opposed_pair
from .model.load import LoadCase
from .report.brakes import brakes_frame, brakes_table, brakes_to_dict, plot_gamma_curve
from .report.equilibrium import equilibrium_table, equilibrium_to_dict
from .statics.equilibrium import (
                              BatchEquilibrium,
                              Contact,
                              Equilibrium,
                              SolverOptions,
                              solve_equilibria,
                              solve_equilibrium,
)
from .statics.potential import solver_functions
from .statics.residual import joint_load_function, statics_function
from .objectives import REGISTRY as METRICS, Infeasible, PointResult, evaluate, metric, resolve
from .studies.decision import annotate, decide, recommended_frame
from .studies.finish import finish_folder
from .studies.results import pareto_mask, read_table
from .studies.search import run_search
from .studies.spec import Study, load_study, study_from_text
from .studies.sweep import run_sweep
from .report.study import write_report
# MuJoCo (the sim extra) is imported only when a model is built
from .export.mjcf import hand_spec, problem_spec
from .report.verify import verify_markdown, verify_to_dict
from .verify import Tolerances, Verification, verify_design, verify_problem

__all__ = [
    "AcquisitionRegion",
    "BatchEquilibrium",
    "BrakeAnalysisError",
    "BrakeCoefficients",
    "BrakeRequirements",
    "BrakeSizing",
    "ConfigError",
    "Contact",
    "ElectrolaminateModel",
    "Equilibrium",
    "FingerDesign",
    "FingerFunctions",
    "FingerProblem",
    "FingerOptError",
    "FocusHand",
    "FocusMap",
    "FocusProblem",
    "ForceField",
    "FrictionModel",
    "FrictionOptions",
    "FrictionalPath",
    "FrictionalPulloutError",
    "FrictionalPulloutResult",
    "Grasp",
    "Hand",
    "HandForces",
    "HandProblem",
    "LoadCase",
    "PlanarFocusHand",
    "Problem",
    "PullIn",
    "PulloutResult",
    "SolverOptions",
    "StepState",
    "TendonFocusHand",
    "Trajectories",
    "acquisition_region",
    "brake_coefficients",
    "brake_requirements",
    "brakes_for_problem",
    "brakes_frame",
    "brakes_table",
    "brakes_to_dict",
    "design_vector",
    "equilibrium_table",
    "equilibrium_to_dict",
    "finger_functions",
    "focus_map",
    "focus_problem_from_text",
    "force_field",
    "frictional_pullout",
    "frictional_pullout_metric",
    "frictional_pullout_problem",
    "hand_forces",
    "hand_problem_from_text",
    "holding_capacity",
    "joint_load_function",
    "load_focus_problem",
    "load_hand_problem",
    "load_problem",
    "most_robust_focus",
    "opposed_pair",
    "parse_problem",
    "plot_gamma_curve",
    "problem_from_text",
    "pull_in",
    "pullout",
    "robust_maximum_moment",
    "robust_maximum_moment_search",
    "settle",
    "size_brake",
    "solve_equilibria",
    "solve_equilibrium",
    "solver_functions",
    "statics_function",
    "METRICS",
    "Infeasible",
    "PointResult",
    "evaluate",
    "metric",
    "resolve",
    "pareto_mask",
    "read_table",
    "annotate",
    "decide",
    "recommended_frame",
    "finish_folder",
    "run_search",
    "Study",
    "load_study",
    "study_from_text",
    "run_sweep",
    "write_report",
    "hand_spec",
    "problem_spec",
    "Tolerances",
    "Verification",
    "verify_design",
    "verify_markdown",
    "verify_problem",
    "verify_to_dict",
]
