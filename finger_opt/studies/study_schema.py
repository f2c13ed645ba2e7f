"""The study file's schema (pydantic, strict): grid, search, constraints, report."""

from __future__ import annotations

from typing import Any, Literal, Optional, Union

from pydantic import BaseModel, Field

from ..config.tolerances import TolerancesSpec
from ..config.validate import STRICT

Number = Union[int, float]
# what a study or reference name may hold
NAME_CHARS = r"^[A-Za-z0-9][A-Za-z0-9_.-]*$"


class GridSpec(BaseModel):
    """``parameters[i]`` — one swept parameter: ``values``, or ``start``/``stop``/``count``."""

    model_config = STRICT

    path: str
    values: Optional[list[Number]] = None
    start: Optional[Number] = None
    stop: Optional[Number] = None
    count: Optional[int] = Field(default=None, ge=1, le=100000)
    scale: Literal["linear", "log"] = "linear"


class SearchParameterSpec(BaseModel):
    """``search.parameters[i]`` — a range (float, int, log, step) or categorical ``choices``."""

    model_config = STRICT

    path: str
    low: Optional[Number] = None
    high: Optional[Number] = None
    log: bool = False
    step: Optional[Number] = Field(default=None, gt=0)
    type: Literal["float", "int"] = "float"
    choices: Optional[list[Any]] = Field(default=None, min_length=1)


class ConstraintSpec(BaseModel):
    """``constraints[i]`` — a bound on a metric; Optuna's g ≤ 0 convention inside."""

    model_config = STRICT

    metric: str
    max: Optional[float] = None
    min: Optional[float] = None


class SearchSpec(BaseModel):
    """``search:`` — what the sampler may vary, how, and for how long."""

    model_config = STRICT

    parameters: list[SearchParameterSpec] = Field(min_length=1)
    sampler: Literal["auto", "nsga2", "tpe", "random", "qmc"] = "auto"
    n_trials: int = Field(default=50, ge=1, le=1000000)
    seed: Optional[int] = None
    population_size: Optional[int] = Field(default=None, ge=2)


class ReportSpec(BaseModel):
    """``report:`` — reference designs, spread designs, and whether to draw the recommended designs.

    ``references: {paper: {beta1: 0.7, beta2: 0.42}}`` names designs to compare with the front
    (every parameter of the study, by its path); each is evaluated even when it is not on the
    grid.  ``spread``: how many well-spread front designs to recommend beside the knee and the
    extremes when there are three or more objectives.  ``conditions: {brakes.gamma: 2}`` names
    grid parameters that are conditions (a load), not choices: the front and the
    recommendations are taken among the designs at those values, the tables cover them all.
    """

    model_config = STRICT

    designs: bool = True
    spread: int = Field(default=3, ge=0, le=10)
    references: dict[str, dict[str, Any]] = {}
    conditions: dict[str, Number] = {}


class StudySpec(BaseModel):
    """A sweep / search file."""

    model_config = STRICT

    name: str = Field(pattern=NAME_CHARS, max_length=80)
    problem: str
    description: str = ""
    overrides: dict[str, Any] = {}
    parameters: list[GridSpec] = []
    metrics: list[str] = Field(min_length=1)
    objectives: dict[str, Literal["maximize", "minimize"]] = {}
    constraints: list[ConstraintSpec] = []
    search: Optional[SearchSpec] = None
    report: ReportSpec = ReportSpec()
    tolerances: Optional[TolerancesSpec] = None
