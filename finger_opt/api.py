"""The public Python API of finger-opt, in one place: the faces of every layer.

    >>> from finger_opt.api import load_problem, equilibrium_for_problem
    >>> prob = load_problem("problems/aukes2014_pinch.yaml")
    >>> eq = equilibrium_for_problem(prob)      # or solve_equilibrium(prob.design, ...) with explicit inputs

Every analysis has an entry that takes its problem (``*_for_problem``), which the CLI and the
metrics call too; the functions with explicit inputs beside it are what the entries call.
"""

# model: the finger, its transmission, springs, brakes, contacts; hands and scenes
# analyses: each with its entry for a problem (``*_for_problem``)
from .analyses.acquisition import AcquisitionRegion, PullIn, Trajectories, acquisition_region, pull_in
from .analyses.brakes import (
    BrakeAnalysisError,
    BrakeCoefficients,
    BrakeRequirements,
    LoadCaseError,
    LockedJointsError,
    LockPostureError,
    NoGripLoadError,
    ObjectPlacementError,
    brake_coefficients,
    brake_requirements,
    brakes_for_problem,
    hand_brakes_for_problem,
)
from .analyses.equilibrium import equilibrium_for_problem
from .analyses.field import ForceField, HandForces, force_field, hand_forces
from .analyses.field_analysis import (
    FieldAnalysis,
    acquisition_for_problem,
    field_analysis_for_problem,
    force_field_for_problem,
    hand_forces_for_problem,
    pull_in_for_problem,
)
from .analyses.focus import (
    FocusAnalysis,
    FocusMap,
    RobustMoment,
    focus_analysis_for_problem,
    focus_map,
    focus_map_for_problem,
    most_robust_focus,
    robust_maximum_moment,
    robust_maximum_moment_search,
    robust_moment_for_problem,
)
from .analyses.friction import (
    FrictionalPath,
    FrictionalPulloutError,
    FrictionalPulloutResult,
    FrictionOptions,
    StepState,
    frictional_pullout,
    frictional_pullout_for_problem,
    frictional_pullout_problem,
)
from .analyses.pullout import (
    PulloutAnalysis,
    PulloutResult,
    holding_capacity,
    pullout,
    pullout_analysis_for_problem,
    pullout_for_problem,
    settle,
)
from .analyses.settle import SettledGrasp, settled_grasp

# config: problem files, strict, converted to SI; the problem kinds
from .config.focus import FocusProblem, focus_problem_from_text, load_focus_problem
from .config.hand import HandProblem, hand_problem_from_text, load_hand_problem
from .config.kinds import KINDS, ProblemKind, kind_of, load_any, parse_any
from .config.problem import FingerProblem, Problem, load_problem, parse_problem, problem_from_text
from .errors import AnalysisError, ConfigError, FingerOptError

# MuJoCo (the sim extra) is imported only when a model is built
from .export.mjcf import hand_spec, problem_scene, problem_spec
from .model.brake import BrakeSizing, ElectrolaminateModel, size_brake
from .model.design import FingerDesign, design_vector
from .model.finger import FingerFunctions, finger_functions
from .model.focus_hand import FocusHand, PlanarFocusHand, TendonFocusHand
from .model.friction import FrictionModel
from .model.grasp import Grasp
from .model.hand import Hand, opposed_pair
from .model.load import LoadCase
from .model.pulley import tendon_travel
from .model.scene import Scene

# objectives: named metrics of a design
from .objectives import REGISTRY as METRICS
from .objectives import Infeasible, PointResult, evaluate, metric, resolve
from .objectives.scalars import frictional_pullout_metric

# report: tables, JSON, drawings (draws only)
from .report.brakes import brakes_frame, brakes_table, brakes_to_dict, plot_gamma_curve
from .report.equilibrium import equilibrium_table, equilibrium_to_dict
from .report.friction import frictional_pullout_frame, frictional_trajectories_frame
from .report.study import write_report
from .report.verify import verify_markdown, verify_to_dict

# statics: eq. 25 and the equilibrium solver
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

# studies: sweeps, searches, decisions
from .studies.decision import annotate, decide, recommended_frame
from .studies.folder import finish_folder
from .studies.results import pareto_mask, read_table
from .studies.search import run_search
from .studies.spec import Study, load_study, study_from_text
from .studies.sweep import run_sweep
from .verify import Tolerances, Verification, verify_design, verify_problem

__all__ = [
    "AcquisitionRegion",
    "AnalysisError",
    "BatchEquilibrium",
    "BrakeAnalysisError",
    "BrakeCoefficients",
    "BrakeRequirements",
    "BrakeSizing",
    "ConfigError",
    "Contact",
    "ElectrolaminateModel",
    "Equilibrium",
    "FieldAnalysis",
    "FingerDesign",
    "FingerFunctions",
    "FingerOptError",
    "FingerProblem",
    "FocusAnalysis",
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
    "Infeasible",
    "KINDS",
    "LoadCase",
    "LoadCaseError",
    "LockPostureError",
    "LockedJointsError",
    "METRICS",
    "NoGripLoadError",
    "ObjectPlacementError",
    "PlanarFocusHand",
    "PointResult",
    "Problem",
    "ProblemKind",
    "PullIn",
    "PulloutAnalysis",
    "PulloutResult",
    "RobustMoment",
    "Scene",
    "SettledGrasp",
    "SolverOptions",
    "StepState",
    "Study",
    "TendonFocusHand",
    "Tolerances",
    "Trajectories",
    "Verification",
    "acquisition_for_problem",
    "acquisition_region",
    "annotate",
    "brake_coefficients",
    "brake_requirements",
    "brakes_for_problem",
    "brakes_frame",
    "brakes_table",
    "brakes_to_dict",
    "decide",
    "design_vector",
    "equilibrium_for_problem",
    "equilibrium_table",
    "equilibrium_to_dict",
    "evaluate",
    "field_analysis_for_problem",
    "finger_functions",
    "finish_folder",
    "focus_analysis_for_problem",
    "focus_map",
    "focus_map_for_problem",
    "focus_problem_from_text",
    "force_field",
    "force_field_for_problem",
    "frictional_pullout",
    "frictional_pullout_for_problem",
    "frictional_pullout_frame",
    "frictional_pullout_metric",
    "frictional_pullout_problem",
    "frictional_trajectories_frame",
    "hand_brakes_for_problem",
    "hand_forces",
    "hand_forces_for_problem",
    "hand_problem_from_text",
    "hand_spec",
    "holding_capacity",
    "joint_load_function",
    "kind_of",
    "load_any",
    "load_focus_problem",
    "load_hand_problem",
    "load_problem",
    "load_study",
    "metric",
    "most_robust_focus",
    "opposed_pair",
    "pareto_mask",
    "parse_any",
    "parse_problem",
    "plot_gamma_curve",
    "problem_from_text",
    "problem_scene",
    "problem_spec",
    "pull_in",
    "pull_in_for_problem",
    "pullout",
    "pullout_analysis_for_problem",
    "pullout_for_problem",
    "read_table",
    "recommended_frame",
    "resolve",
    "robust_maximum_moment",
    "robust_maximum_moment_search",
    "robust_moment_for_problem",
    "run_search",
    "run_sweep",
    "settle",
    "settled_grasp",
    "size_brake",
    "solve_equilibria",
    "solve_equilibrium",
    "solver_functions",
    "statics_function",
    "study_from_text",
    "tendon_travel",
    "verify_design",
    "verify_markdown",
    "verify_problem",
    "verify_to_dict",
    "write_report",
]
