"""Problem files: strict YAML loading, typed validation and conversion to SI."""

from .problem import Problem, load_problem, parse_problem
from .yaml_io import load_yaml

__all__ = ["Problem", "load_problem", "parse_problem", "load_yaml"]
