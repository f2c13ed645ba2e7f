"""Strict validation of parsed YAML against a pydantic schema, with one-line key-path errors.

Every schema of a problem or study file is a frozen pydantic model with :data:`STRICT` (unknown keys,
wrong types, NaN and infinities refused); :func:`validate_spec` turns pydantic's first error into one
:class:`~finger_opt.errors.ConfigError` line naming the key path, e.g. ``finger.links_mm[1]: must be > 0``.
"""

from __future__ import annotations

import math
from typing import Any

from pydantic import BaseModel, ConfigDict, ValidationError

from ..errors import ConfigError, format_path

STRICT = ConfigDict(extra="forbid", frozen=True, strict=True, allow_inf_nan=False)
"""The model configuration of every file schema: unknown keys refused, no type coercion, no NaN."""


def validate_spec(model: type[BaseModel], data: Any, source: str = ""):
    """``model`` validated from parsed YAML, or one :class:`ConfigError` naming the key path."""
    if not isinstance(data, dict):
        raise ConfigError("", f"{source or 'problem'}: must be a mapping of keys at the top level")
    try:
        return model.model_validate(data)
    except ValidationError as exc:
        raise _first_error(exc, model) from None


def _message(err: dict) -> str:
    kind, ctx = err["type"], err.get("ctx", {})
    if kind == "greater_than":
        return f"must be > {ctx['gt']:g}"
    if kind == "greater_than_equal":
        return f"must be >= {ctx['ge']:g}"
    if kind == "less_than_equal":
        return f"must be <= {ctx['le']:g}"
    if kind == "extra_forbidden":
        return "unknown key"
    if kind == "missing":
        return "required key is missing"
    if kind == "int_type" and isinstance(err.get("input"), float):
        return _not_whole(err["input"])
    if kind in ("float_type", "int_type", "float_parsing"):
        return f"must be a number, not {type(err.get('input')).__name__}"
    if kind == "finite_number":
        return "must be a finite number"
    if kind == "list_type":
        return f"must be a list, not {type(err.get('input')).__name__}"
    if kind == "too_short":
        exp = ctx.get("min_length")
        return f"must have at least {exp} item{'s' if exp != 1 else ''}, got {ctx.get('actual_length')}"
    if kind == "too_long":
        return f"must have at most {ctx.get('max_length')} items, got {ctx.get('actual_length')}"
    if kind == "literal_error":
        return f"must be one of {ctx.get('expected')}"
    if kind == "string_type":
        return "must be a string"
    if kind in ("model_type", "dict_type", "model_attributes_type"):
        return f"must be a mapping of keys, not {type(err.get('input')).__name__}"
    return err["msg"]


def _not_whole(v: float) -> str:
    """The message for a float where a whole number belongs (``count: 2.5``, ``.nan``, ``.inf``)."""
    if math.isnan(v):
        return "must be a whole number, not NaN"
    if math.isinf(v):
        return f"must be a whole number, not {'-' if v < 0 else ''}infinity"
    if v != int(v):
        return f"must be a whole number, got {v:g}"
    return f"must be a whole number, written without a decimal point (got {v!r})"


def _valid_keys(model: type[BaseModel], loc: tuple) -> list[str] | None:
    """Field names of the model that owns the key at ``loc`` (for 'unknown key' hints)."""
    cur: Any = model
    for part in loc[:-1]:
        if isinstance(cur, type) and issubclass(cur, BaseModel) and isinstance(part, str):
            f = cur.model_fields.get(part)
            if f is None:
                return None
            cur = f.annotation
            # unwrap Optional[...] and list[...]
            for _ in range(3):
                args = getattr(cur, "__args__", None)
                if args and not (isinstance(cur, type) and issubclass(cur, BaseModel)):
                    cands = [a for a in args if isinstance(a, type) and issubclass(a, BaseModel)]
                    cur = cands[0] if cands else args[0]
        elif isinstance(part, int):
            continue
        else:
            return None
    if isinstance(cur, type) and issubclass(cur, BaseModel):
        return list(cur.model_fields)
    return None


def _first_error(exc: ValidationError, model: type[BaseModel], prefix: tuple = ()) -> ConfigError:
    errs = exc.errors(include_url=False)
    # Union members show up as extra location parts ('float', 'list[float]'); keep
    # the most specific error whose location is a real key path.
    def clean(loc):
        return tuple(p for p in loc if isinstance(p, int) or not ("[" in p or p in ("float", "int", "str", "bool")))
    # A number-or-list field reports one error per union member; the one that
    # reaches deepest (an index into the list) is the one the user needs.
    err = max(errs, key=lambda e: len(clean(e["loc"])))
    loc = clean(err["loc"])
    msg = _message(err)
    if err["type"] == "extra_forbidden":
        keys = _valid_keys(model, err["loc"])
        if keys:
            msg += f" (valid keys: {', '.join(keys)})"
    return ConfigError(format_path(prefix + loc), msg)
