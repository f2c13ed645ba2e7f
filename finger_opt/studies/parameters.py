"""Design parameters of a study: problem-file fields by dotted path, and the paper's derived ones.

A *direct* parameter names any numeric field of the base problem file by its
key path, in the file's own user units: ``hand.base_spacing_mm``,
``hand.finger.links_mm[2]``, ``tendon_N``.  Paths are checked against the
problem schema (so a typo fails before any work is done, naming the path) and
against the base file (a list index must exist there).

*Derived* parameters reparameterise the finger design(s) of the base problem
the way the IJRR 2014 studies do:

``beta1``, ``beta2``, ... (``betaK`` = r_{K+1} / r_K)
    Pulley ratios at constant tendon travel (eq. 36): the radii are rescaled
    so that ``s_t = Σ r_i (q_i⁺ − q_i⁻)`` stays at ``tendon_travel_mm``
    (default: the base design's travel).  Ratios not given keep the base
    design's.
``tendon_travel_mm``
    The travel s_t itself; with no ratio given, every radius scales alike.
``phalanx_ratio``
    α = l_{i+1} / l_i (Table 3: 0.7), at constant total finger length.
``finger_length_mm``
    Σ l_i; with no ratio given, the links scale alike.
``finger.distal_pad_flat_mm``
    The distal phalanx's pad as a flat of half-thickness ``t`` [mm] instead of the capsule's
    round: its profile (``profiles[n-1]``) is the rectangle core ``[[0, −t], [L, −t], [L, t],
    [0, t]]`` (``L`` its link) grown by ``ρ − t`` (``ρ = pad_radius_mm``).  The pad keeps the
    capsule's thickness ``2ρ`` (its faces at ``v = ±ρ``) and its joint centres, and ``2t`` of its
    round becomes flat across the link; its ends are rounded by ``ρ − t``, so it is ``2t``
    shorter than the capsule.  ``t = 0`` is the capsule itself, written as no profile (today's
    kernels, to the bit); ``0 ≤ t < ρ``.  Every finger of a hand gets the same pad.

Direct parameters are applied first, then lengths, then pulleys, so the
derived ones see the direct values (e.g. swept joint limits change s_t's
weights).  A derived parameter and a direct one that set the same numbers
(``beta1`` and ``…pulley_radii_mm[0]``) are rejected as a conflict.

Every function here works on the raw problem mapping (user units), so a point
of a study *is* a problem file and can be written out, re-run and hashed.
"""

from __future__ import annotations

import copy
import hashlib
import json
import math
import re
import typing
from dataclasses import dataclass
from typing import Any

from pydantic import BaseModel

from ..config.kinds import KINDS, kind_of
from ..errors import ConfigError, format_path, parse_path
from ..model.pulley import tendon_travel

BETA = re.compile(r"beta([1-9][0-9]*)$")
DERIVED_LENGTH = ("phalanx_ratio", "finger_length_mm")
DERIVED_PULLEY = ("tendon_travel_mm",)
DISTAL_PAD = "finger.distal_pad_flat_mm"
DERIVED_PROFILE = (DISTAL_PAD,)


def problem_kind(data: Any) -> str:
    """``finger``, ``hand`` or ``focus``: which problem file a mapping is (:func:`~finger_opt.config.kinds.kind_of`)."""
    return kind_of(data).name


def schema(kind: str) -> type[BaseModel]:
    """The pydantic model of a problem kind."""
    return KINDS[kind].schema


def is_derived(path: str) -> bool:
    return bool(BETA.match(path)) or path in DERIVED_LENGTH or path in DERIVED_PULLEY or path in DERIVED_PROFILE


def _unwrap(ann):
    """The annotation with Optional removed; lists and unions left for the caller."""
    origin = typing.get_origin(ann)
    if origin is typing.Union:
        args = [a for a in typing.get_args(ann) if a is not type(None)]
        if len(args) == 1:
            return _unwrap(args[0])
    return ann


def _leaf_numeric(ann) -> str | None:
    """'float' / 'int' when a value of this annotation can be a number; None otherwise."""
    ann = _unwrap(ann)
    if ann is float:
        return "float"
    if ann is int:
        return "int"
    if typing.get_origin(ann) is typing.Union:
        kinds = [_leaf_numeric(a) for a in typing.get_args(ann)]
        return "float" if "float" in kinds else ("int" if "int" in kinds else None)
    return None


def _child(ann, part):
    """Annotation one step down ``part`` (a key or an index), or None if the schema has no such step."""
    ann = _unwrap(ann)
    if isinstance(part, int):
        options = typing.get_args(ann) if typing.get_origin(ann) is typing.Union else (ann,)
        for a in options:
            if typing.get_origin(a) is list:
                return typing.get_args(a)[0]
        return None
    options = typing.get_args(ann) if typing.get_origin(ann) is typing.Union else (ann,)
    for a in options:
        if isinstance(a, type) and issubclass(a, BaseModel) and part in a.model_fields:
            return a.model_fields[part].annotation
    return None


def _keys(ann) -> list[str]:
    ann = _unwrap(ann)
    options = typing.get_args(ann) if typing.get_origin(ann) is typing.Union else (ann,)
    return [k for a in options if isinstance(a, type) and issubclass(a, BaseModel) for k in a.model_fields]


@dataclass(frozen=True)
class Parameter:
    """One design parameter of a study.

    Attributes
    ----------
    path : str
        Dotted key path, or a derived name (``beta1``, ``phalanx_ratio``, ...).
    kind : {'float', 'int'}
        The number type the problem file wants there.
    base : float or None
        Its value in the base problem (None for a field the base leaves at its default).
    """

    path: str
    kind: str = "float"
    base: float | None = None

    @property
    def derived(self) -> bool:
        return is_derived(self.path)


def check_direct_path(path: str, base: dict, kind: str, where: str, numeric: bool = True) -> Parameter:
    """Validate a direct parameter path against the schema and the base file.

    ``numeric=False`` (categorical search parameters) accepts a field of any type.

    Raises
    ------
    ConfigError
        At ``where`` (the sweep file's key path of this parameter).
    """
    try:
        parts = parse_path(path)
    except ValueError as exc:
        raise ConfigError(where, str(exc)) from None
    ann: Any = schema(kind)
    cur: Any = base
    for k, part in enumerate(parts):
        nxt = _child(ann, part)
        shown = format_path(parts[: k + 1])
        if nxt is None:
            if isinstance(part, int):
                raise ConfigError(where, f"unknown parameter path {path!r}: {format_path(parts[:k])} is not a list")
            keys = _keys(ann)
            hint = f" (keys there: {', '.join(keys)})" if keys else ""
            raise ConfigError(
                where,
                f"unknown parameter path {path!r}: no key {part!r} at "
                f"{format_path(parts[:k]) or 'the top level'}{hint}",
            )
        if cur is not None:
            if isinstance(part, int):
                if not isinstance(cur, list):
                    raise ConfigError(
                        where,
                        f"{format_path(parts[:k])} is a single value in the base problem, "
                        f"not a list; sweep {format_path(parts[:k])!r} itself or write a list there",
                    )
                if part >= len(cur):
                    raise ConfigError(
                        where,
                        f"index {part} is out of range: {format_path(parts[:k])} has "
                        f"{len(cur)} items in the base problem",
                    )
                cur = cur[part]
            else:
                cur = cur.get(part) if isinstance(cur, dict) else None
                if cur is None and k < len(parts) - 1 and isinstance(parts[k + 1], int):
                    raise ConfigError(
                        where, f"{shown} is not set in the base problem; give the list there before sweeping one item"
                    )
        ann = nxt
    num = _leaf_numeric(ann)
    if not numeric:
        return Parameter(
            path, num or "any", None if num is None or isinstance(cur, (list, dict)) or cur is None else float(cur)
        )
    if num is None or isinstance(cur, (list, dict)):
        raise ConfigError(
            where,
            f"{path!r} is not a number in a {kind} problem"
            + (" (it is a list: name one item, e.g. " + path + "[0])" if isinstance(cur, list) else ""),
        )
    return Parameter(path, num, None if cur is None else float(cur))


def finger_paths(base: dict, kind: str) -> list[tuple]:
    """Key paths of every finger design (links, pulleys, limits) in a problem mapping."""
    return KINDS[kind].finger_paths(base)


def get_path(data, parts: tuple):
    """The value at key path ``parts`` of a mapping."""
    for p in parts:
        data = data[p]
    return data


def set_path(data: dict, parts: tuple, value) -> None:
    """Set the value at key path ``parts`` (creating missing mappings on the way)."""
    cur = data
    for p in parts[:-1]:
        if isinstance(p, str) and p not in cur:
            cur[p] = {}
        cur = cur[p]
    cur[parts[-1]] = value


def check_derived(path: str, base: dict, kind: str, where: str, direct: list[str]) -> Parameter:
    """Validate a derived parameter: the base problem needs a finger with the fields it rewrites."""
    fps = finger_paths(base, kind)
    if not fps:
        raise ConfigError(
            where,
            f"{path!r} needs a finger design (links_mm, pulley_radii_mm) in the base "
            f"problem; this {kind} problem has none",
        )
    f0 = get_path(base, fps[0])
    n = len(f0.get("links_mm", []))
    if path in DERIVED_PROFILE:
        for d in direct:
            if ".profiles" in d or d.startswith("profiles"):
                raise ConfigError(where, f"{path!r} conflicts with the direct parameter {d!r}: both set profiles")
        values = [distal_pad_flat_mm(get_path(base, fp), where) for fp in fps]
        return Parameter(path, "float", values[0])
    m = BETA.match(path)
    if m and not 1 <= int(m.group(1)) <= n - 1:
        raise ConfigError(
            where,
            f"{path!r}: the finger has {n} phalanges, so pulley ratios are beta1..beta{n - 1}"
            if n > 1
            else f"{path!r}: a one-phalanx finger has no pulley ratio",
        )
    pulley = bool(m) or path in DERIVED_PULLEY
    field = "pulley_radii_mm" if pulley else "links_mm"
    for d in direct:
        if f".{field}" in d or d.startswith(field):
            raise ConfigError(where, f"{path!r} conflicts with the direct parameter {d!r}: both set {field}")
    if pulley:
        value = derived_values(f0)["beta"][int(m.group(1)) - 1] if m else derived_values(f0)["travel_mm"]
    else:
        value = derived_values(f0)[path]
    return Parameter(path, "float", float(value))


def distal_pad_flat_mm(f: dict, where: str) -> float:
    """The distal pad's flat half-thickness ``t`` [mm] of a finger mapping: 0 for the capsule, else
    read back from a profile of :func:`distal_pad_profile`'s form (any other profile is refused)."""
    profiles = f.get("profiles") or []
    n = len(f.get("links_mm", []))
    p = profiles[n - 1] if len(profiles) == n else None
    if p is None:
        return 0.0
    v = [[float(a) for a in row] for row in p.get("vertices_mm", [])]
    t = v[2][1] if len(v) == 4 else float("nan")
    try:
        same = distal_pad_profile(f, t)
    except ConfigError:
        same = None
    if same is None or same != {"vertices_mm": v, "radius_mm": float(p.get("radius_mm", float("nan")))}:
        raise ConfigError(
            where,
            f"{DISTAL_PAD!r} rewrites the distal profile, but the base problem's profiles[{n - 1}] is "
            "another outline than a flat pad; remove it from the base problem",
        )
    return t


def distal_pad_profile(f: dict, t: float) -> dict | None:
    """The distal profile block of a flat pad of half-thickness ``t`` [mm] (None: the capsule, t = 0)."""
    rho = float(f["pad_radius_mm"])
    if not 0.0 <= t < rho:
        raise ConfigError(
            DISTAL_PAD, f"must be >= 0 and < the pad radius {rho:g} mm (the flat's half-thickness), got {t:g}"
        )
    if t == 0.0:
        return None
    L = float(f["links_mm"][-1])
    return {"vertices_mm": [[0.0, -t], [L, -t], [L, t], [0.0, t]], "radius_mm": rho - t}


def _apply_profile(f: dict, t: float) -> None:
    n = len(f["links_mm"])
    profiles = list(f.get("profiles") or [None] * n)
    profiles[n - 1] = distal_pad_profile(f, float(t))
    if any(p is not None for p in profiles):
        f["profiles"] = profiles
    else:
        f.pop("profiles", None)


def _deltas(f: dict) -> list[float]:
    """Joint ranges q⁺ − q⁻ [deg] of a finger mapping."""
    return [float(hi) - float(lo) for lo, hi in f["joint_limits_deg"]]


def derived_values(f: dict) -> dict:
    """The derived parameters of one finger mapping (user units)."""
    links = [float(v) for v in f["links_mm"]]
    radii = [float(v) for v in f["pulley_radii_mm"]]
    d = _deltas(f)
    total = sum(links)
    ratio = sum(links[i + 1] / links[i] for i in range(len(links) - 1)) / (len(links) - 1) if len(links) > 1 else 1.0
    return {
        "beta": [radii[i + 1] / radii[i] for i in range(len(radii) - 1)],
        "travel_mm": tendon_travel(radii, [math.radians(x) for x in d]),
        "phalanx_ratio": ratio,
        "finger_length_mm": total,
    }


def tendon_travel_mm(f: dict) -> float:
    """Eq. 36: s_t = Σ r_i (q_i⁺ − q_i⁻) of a finger mapping [mm]."""
    return derived_values(f)["travel_mm"]


def geometric_links(ratio, total, n: int) -> list:
    """Links ``l_i = total · α^i / Σ_j α^j`` (i = 0 … n−1): the phalanx ratio at a total length.

    Plain arithmetic, so it serves floats and CasADi symbols alike (exact derivatives of the
    study's map, :mod:`.sensitivity`).
    """
    w = [ratio**i for i in range(n)]
    total_w = sum(w)
    return [total * wi / total_w for wi in w]


def radii_at_travel(betas, travel, deltas_rad) -> list:
    """Radii ``r_i = r_1 Π_{k<i} β_k`` with ``r_1`` fixing ``s_t = Σ r_i Δ_i`` (eq. 36).

    ``deltas_rad``: the joint ranges q⁺ − q⁻ [rad]; floats or CasADi symbols alike.
    """
    shape = [1.0]
    for b in betas:
        shape.append(shape[-1] * b)
    r1 = travel / tendon_travel(shape, deltas_rad)
    return [r1 * s for s in shape]


def _apply_lengths(f: dict, values: dict) -> None:
    links = [float(v) for v in f["links_mm"]]
    n = len(links)
    if "phalanx_ratio" in values:
        a = float(values["phalanx_ratio"])
        total = float(values.get("finger_length_mm", sum(links)))
        if not a > 0:
            raise ConfigError("phalanx_ratio", f"must be > 0, got {a:g}")
        f["links_mm"] = geometric_links(a, total, n)
    elif "finger_length_mm" in values:
        s = float(values["finger_length_mm"]) / sum(links)
        f["links_mm"] = [v * s for v in links]


def _apply_pulleys(f: dict, values: dict, base_travel: float) -> None:
    radii = [float(v) for v in f["pulley_radii_mm"]]
    n = len(radii)
    beta = [radii[i + 1] / radii[i] for i in range(n - 1)]
    for k in range(n - 1):
        if f"beta{k + 1}" in values:
            beta[k] = float(values[f"beta{k + 1}"])
            if not beta[k] > 0:
                raise ConfigError(f"beta{k + 1}", f"must be > 0, got {beta[k]:g}")
    travel = float(values.get("tendon_travel_mm", base_travel))
    deltas = [math.radians(x) for x in _deltas(f)]
    if not sum(deltas) > 0:
        raise ConfigError("tendon_travel_mm", "the joint ranges are zero: the tendon travel fixes no radius")
    f["pulley_radii_mm"] = radii_at_travel(beta, travel, deltas)


def apply(base: dict, kind: str, values: dict, base_travel: list[float] | None = None) -> dict:
    """The problem mapping with ``values`` (path → number) applied; ``base`` is not changed.

    Parameters
    ----------
    base : dict
        The base problem mapping (user units).
    kind : str
        Its kind (:func:`problem_kind`).
    values : dict
        Parameter path → value, direct and derived.
    base_travel : list of float, optional
        Tendon travel [mm] per finger design to hold constant (default: each
        finger's travel in ``base``).
    """
    data = copy.deepcopy(base)
    derived = {k: v for k, v in values.items() if is_derived(k)}
    for path, v in values.items():
        if not is_derived(path):
            set_path(data, parse_path(path), v)
    if derived:
        for i, fp in enumerate(finger_paths(data, kind)):
            f = get_path(data, fp)
            travel = base_travel[i] if base_travel is not None else tendon_travel_mm(get_path(base, fp))
            _apply_lengths(f, derived)
            if DISTAL_PAD in derived:
                _apply_profile(f, derived[DISTAL_PAD])
            if any(BETA.match(k) for k in derived) or "tendon_travel_mm" in derived:
                _apply_pulleys(f, derived, travel)
    return data


def config_hash(data: Any) -> str:
    """A stable short hash of a mapping (sorted-key JSON, floats as repr)."""
    text = json.dumps(data, sort_keys=True, separators=(",", ":"), default=str)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


__all__ = [
    "Parameter",
    "apply",
    "check_direct_path",
    "check_derived",
    "config_hash",
    "derived_values",
    "distal_pad_profile",
    "finger_paths",
    "geometric_links",
    "get_path",
    "is_derived",
    "parse_path",
    "problem_kind",
    "radii_at_travel",
    "schema",
    "set_path",
    "tendon_travel_mm",
]
