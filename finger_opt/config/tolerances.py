"""The ``tolerances:`` block of problem and study files: ± per quantity, absolute or in %.

```yaml
tolerances:
  distribution: uniform            # uniform over ± (default) or normal with ± = `sigmas` standard deviations
  sigmas: 3                        # normal only (default 3: 99.7 % of the parts within ±)
  samples: 2000                    # Monte Carlo samples (finger-opt tolerance --samples overrides)
  seed: 1
  quantities:                      # key path (of the problem file) → ± in the key's unit, or "N%"
    hand.finger.links_mm: 0.2      # a list: every item, each independently
    hand.finger.pulley_radii_mm[0]: 0.05
    hand.finger.stiffness_Nm_per_rad: 10%
```

Validated like every other key: the block's own keys strictly, and every quantity's key path
against the problem it belongs to (it must name a number, or a list of numbers, there); one line
naming the key path on any mistake.  Which quantities the analysis can vary (the design
quantities: :func:`finger_opt.studies.sensitivity.differentiable`) is checked where it runs.
"""

from __future__ import annotations

import re
from typing import Literal

from pydantic import BaseModel, Field

from ..errors import ConfigError, parse_path

_STRICT_CFG = {"extra": "forbid", "frozen": True, "strict": True, "allow_inf_nan": False}
_PERCENT = re.compile(r"\s*((?:\d+(?:\.\d*)?|\.\d+)(?:[eE][+-]?\d+)?)\s*%\s*$")


class TolerancesSpec(BaseModel):
    """``tolerances:`` — the ± of each quantity and how the Monte Carlo samples them."""

    model_config = _STRICT_CFG

    distribution: Literal["uniform", "normal"] = "uniform"
    sigmas: float = Field(default=3.0, gt=0)
    samples: int = Field(default=2000, ge=2, le=1_000_000)
    seed: int = 0
    quantities: dict[str, float | str] = Field(min_length=1)


def plus_minus(value, nominal: float, where: str) -> tuple[float, bool]:
    """``(± in the key's unit, given in %)`` of one quantity's tolerance at ``nominal``."""
    if isinstance(value, str):
        m = _PERCENT.fullmatch(value)
        if m is None:
            raise ConfigError(
                where, f"must be a number (in the key's unit) or a percentage such as '10%', got {value!r}"
            )
        if nominal == 0:
            raise ConfigError(where, "a percentage of 0 is 0: give the tolerance in the key's unit")
        return abs(nominal) * float(m.group(1)) / 100.0, True
    if not value >= 0:
        raise ConfigError(where, f"must be >= 0, got {value:g}")
    return float(value), False


def _leaf(obj, parts: tuple):
    cur = obj
    for k, p in enumerate(parts):
        if isinstance(p, int):
            if not isinstance(cur, (list, tuple)):
                return None, f"{'.'.join(map(str, parts[:k])) or 'it'} is not a list"
            if p >= len(cur):
                return None, f"index {p} is out of range (the list has {len(cur)} items)"
            cur = cur[p]
        elif isinstance(cur, BaseModel):
            if p not in type(cur).model_fields:
                keys = ", ".join(type(cur).model_fields)
                return None, f"no key {p!r} there (keys: {keys})"
            cur = getattr(cur, p)
        else:
            return None, f"no key {p!r} there"
        if cur is None:
            return None, "is not set in the problem file"
    return cur, ""


def _numbers(v) -> bool:
    if isinstance(v, bool):
        return False
    if isinstance(v, (int, float)):
        return True
    return isinstance(v, (list, tuple)) and bool(v) and all(_numbers(x) for x in v)


def check_tolerance_paths(spec: BaseModel, tolerances: TolerancesSpec | None, where: str = "tolerances") -> None:
    """Every quantity's key path names a number (or a list of numbers) of the validated ``spec``.

    Raises
    ------
    ConfigError
        At ``tolerances.quantities.<path>``.
    """
    if tolerances is None:
        return
    for key in tolerances.quantities:
        at = f"{where}.quantities.{key}"
        try:
            parts = parse_path(key)
        except ValueError as exc:
            raise ConfigError(at, str(exc)) from None
        if parts[0] == "tolerances":
            raise ConfigError(at, "a tolerance of the tolerances block itself")
        value, why = _leaf(spec, parts)
        if why:
            raise ConfigError(at, why)
        if not _numbers(value):
            raise ConfigError(at, f"must name a number or a list of numbers, not {type(value).__name__}")
        for nominal in _flat(value):
            plus_minus(tolerances.quantities[key], nominal, at)


def split_tolerances(problem_data):
    """``(the problem mapping without its tolerances: block, the block or None)``.

    A base problem's tolerances belong to the analysis of its designs, not to a study's points:
    they are kept beside it (a point's problem, and its hash, are the same with or without them).
    """
    if not isinstance(problem_data, dict) or problem_data.get("tolerances") is None:
        return problem_data, None
    return {k: v for k, v in problem_data.items() if k != "tolerances"}, problem_data["tolerances"]


def with_tolerances(problem_data: dict, tolerances: TolerancesSpec | None) -> dict:
    """The problem mapping with ``tolerances`` as its block (unchanged for None): what
    :func:`split_tolerances` took off, as validated."""
    return problem_data if tolerances is None else {**problem_data, "tolerances": tolerances.model_dump(mode="json")}


def study_tolerances(study_block: TolerancesSpec | None, base_spec: BaseModel) -> TolerancesSpec | None:
    """A study's tolerances: its own block (checked against the base problem's keys), else the base
    problem's (``base_spec``, the validated base problem file)."""
    if study_block is not None:
        check_tolerance_paths(base_spec, study_block)
        return study_block
    return getattr(base_spec, "tolerances", None)


def _flat(v) -> list:
    return [x for item in v for x in _flat(item)] if isinstance(v, (list, tuple)) else [float(v)]


def tolerance_validator(self):
    """A pydantic ``model_validator(mode="after")`` of a problem spec with a ``tolerances`` field."""
    check_tolerance_paths(self, self.tolerances)
    return self


__all__ = [
    "TolerancesSpec",
    "check_tolerance_paths",
    "plus_minus",
    "split_tolerances",
    "study_tolerances",
    "tolerance_validator",
    "with_tolerances",
]
