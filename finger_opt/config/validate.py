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
        raise _first_error(exc, model, data=data) from None


def _type_name(err: dict) -> str:
    return type(err.get("input")).__name__


def _length(err: dict, ctx: dict) -> str:
    if err["type"] == "too_long":
        return f"must have at most {ctx.get('max_length')} items, got {ctx.get('actual_length')}"
    exp = ctx.get("min_length")
    return f"must have at least {exp} item{'s' if exp != 1 else ''}, got {ctx.get('actual_length')}"


def _number(err: dict, ctx: dict) -> str:
    if err["type"] == "int_type" and isinstance(err.get("input"), float):
        return _not_whole(err["input"])
    return f"must be a number, not {_type_name(err)}"


# pydantic's error types → the one-line message (err, ctx) -> str; any other: pydantic's own text
_MESSAGES = {
    "greater_than": lambda err, ctx: f"must be > {ctx['gt']:g}",
    "greater_than_equal": lambda err, ctx: f"must be >= {ctx['ge']:g}",
    "less_than_equal": lambda err, ctx: f"must be <= {ctx['le']:g}",
    "extra_forbidden": lambda err, ctx: "unknown key",
    "missing": lambda err, ctx: "required key is missing",
    "int_type": _number,
    "float_type": _number,
    "float_parsing": _number,
    "finite_number": lambda err, ctx: "must be a finite number",
    "list_type": lambda err, ctx: f"must be a list, not {_type_name(err)}",
    "too_short": _length,
    "too_long": _length,
    "literal_error": lambda err, ctx: f"must be one of {ctx.get('expected')}",
    "string_type": lambda err, ctx: "must be a string",
    **dict.fromkeys(
        ("model_type", "dict_type", "model_attributes_type"),
        lambda err, ctx: f"must be a mapping of keys, not {_type_name(err)}",
    ),
}


def _message(err: dict) -> str:
    rule = _MESSAGES.get(err["type"])
    return err["msg"] if rule is None else rule(err, err.get("ctx", {}))


def _not_whole(v: float) -> str:
    """The message for a float where a whole number belongs (``count: 2.5``, ``.nan``, ``.inf``)."""
    if math.isnan(v):
        return "must be a whole number, not NaN"
    if math.isinf(v):
        return f"must be a whole number, not {'-' if v < 0 else ''}infinity"
    if v != int(v):
        return f"must be a whole number, got {v:g}"
    return f"must be a whole number, written as one (e.g. {int(v)}), not as a float (got {v!r})"


def _valid_keys(model: type[BaseModel], loc: tuple, data: Any = None) -> list[str] | None:
    """Field names of the model that owns the key at ``loc`` (for 'unknown key' hints).

    A schema whose keys depend on the block's own contents (the object's ``shape``) narrows them with
    a ``valid_keys(block)`` classmethod; ``data`` is the parsed file it is looked up in.
    """
    cur: Any = model
    block = data
    for part in loc[:-1]:
        try:
            block = block[part]
        except (KeyError, IndexError, TypeError):
            block = None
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
        narrow = getattr(cur, "valid_keys", None)
        return list(narrow(block) if narrow is not None and isinstance(block, dict) else cur.model_fields)
    return None


def _first_error(exc: ValidationError, model: type[BaseModel], prefix: tuple = (), data: Any = None) -> ConfigError:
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
        keys = _valid_keys(model, err["loc"], data)
        if keys:
            msg += f" (valid keys: {', '.join(keys)})"
    return ConfigError(format_path(prefix + loc), msg)
