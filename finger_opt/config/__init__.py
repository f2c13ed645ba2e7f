"""Problem files: strict YAML loading, typed validation and conversion to SI; the problem kinds."""

from .focus import FocusProblem, load_focus_problem, parse_focus_problem
from .hand import HandProblem, load_hand_problem, parse_hand_problem
from .kinds import KINDS, ProblemKind, kind_of, load_any, parse_any
from .problem import FingerProblem, Problem, load_problem, parse_problem
from .yaml_io import load_yaml

__all__ = [
    "KINDS",
    "FingerProblem",
    "FocusProblem",
    "HandProblem",
    "Problem",
    "ProblemKind",
    "kind_of",
    "load_any",
    "load_focus_problem",
    "load_hand_problem",
    "load_problem",
    "load_yaml",
    "parse_any",
    "parse_focus_problem",
    "parse_hand_problem",
    "parse_problem",
]
