"""The kinds of problem file, in one registry: how each is recognised, parsed and walked, what it feeds.

A problem file is one of three kinds, told apart by its top-level key:

========  ==========  =========================================================================
kind      key         analyses (``finger-opt`` commands) that take it
========  ==========  =========================================================================
finger    ``finger:`` equilibrium, brakes, export-mjcf, verify
hand      ``hand:``   field, pullout, export-mjcf, verify
focus     ``focus:``  focus
========  ==========  =========================================================================

Every kind's metrics declare it (:mod:`finger_opt.objectives.registry`); a study's kind is its base
problem's.  Everything that depends on the kind asks here (or asks the parsed problem, whose class
names its ``kind``), so a later kind is one more entry.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable

from pydantic import BaseModel

from ..errors import ConfigError
from .focus import FocusProblemSpec, parse_focus_problem
from .hand import HandProblemSpec, parse_hand_problem
from .problem import ProblemSpec, parse_problem
from .yaml_io import load_yaml


def _finger_paths(data: dict) -> list[tuple]:
    return [("finger",)]


def _hand_finger_paths(data: dict) -> list[tuple]:
    out = []
    h = data.get("hand") or {}
    if isinstance(h.get("finger"), dict):
        out.append(("hand", "finger"))
    for i, f in enumerate(h.get("fingers") or []):
        if isinstance(f, dict) and isinstance(f.get("finger"), dict):
            out.append(("hand", "fingers", i, "finger"))
    return out


def _focus_finger_paths(data: dict) -> list[tuple]:
    fs = data.get("fingers") or {}
    return [
        ("fingers", key, "finger")
        for key in ("planar", "tendon")
        if isinstance(fs.get(key), dict) and isinstance(fs[key].get("finger"), dict)
    ]


@dataclass(frozen=True)
class ProblemKind:
    """One kind of problem file.

    Attributes
    ----------
    name : str
        ``finger``, ``hand`` or ``focus``: what metrics and studies call it.
    key : str
        The top-level key that marks a file of this kind.
    schema : type of pydantic.BaseModel
        The file's schema (user units); study parameter paths are checked against it.
    parse : callable
        ``parse(data, source) -> problem`` (SI), raising :class:`ConfigError` with the key path.
    finger_paths : callable
        ``finger_paths(data) -> [key path, ...]``: where the finger designs sit in a mapping of this
        kind (for the derived parameters: pulley ratios, phalanx ratio, ...).
    analyses : tuple of str
        The analyses (``finger-opt`` commands) that take it.
    exports : bool
        Whether it describes a scene that MuJoCo can simulate (``problem.scene()``).
    """

    name: str
    key: str
    schema: type[BaseModel]
    parse: Callable[[Any, str], Any]
    finger_paths: Callable[[dict], list]
    analyses: tuple
    exports: bool

    def describe(self) -> str:
        """``a hand problem file (hand:)``."""
        return f"a {self.name} problem file ({self.key}:)"


KINDS: dict[str, ProblemKind] = {
    k.name: k
    for k in (
        ProblemKind(
            "finger",
            "finger",
            ProblemSpec,
            parse_problem,
            _finger_paths,
            ("equilibrium", "brakes", "export-mjcf", "verify"),
            exports=True,
        ),
        ProblemKind(
            "hand",
            "hand",
            HandProblemSpec,
            parse_hand_problem,
            _hand_finger_paths,
            ("field", "pullout", "export-mjcf", "verify"),
            exports=True,
        ),
        ProblemKind(
            "focus", "focus", FocusProblemSpec, parse_focus_problem, _focus_finger_paths, ("focus",), exports=False
        ),
    )
}
"""Kind name → :class:`ProblemKind`."""

_DETECTION_ORDER = ("hand", "focus", "finger")


def kind_of(data: Any) -> ProblemKind:
    """The kind of a parsed problem mapping, by its top-level key.

    A mapping with several kinds' keys is taken for the first of hand, focus, finger (its other key
    is then reported as unknown by that kind's schema).

    Raises
    ------
    ConfigError
        A mapping with none of the kinds' keys (or not a mapping).
    """
    if isinstance(data, dict):
        for name in _DETECTION_ORDER:
            if KINDS[name].key in data:
                return KINDS[name]
    names = [f"{k.name} ({k.key}:)" for k in KINDS.values()]
    raise ConfigError("problem", f"must be a {', '.join(names[:-1])} or {names[-1]} problem file")


def kind_named(name: str) -> ProblemKind:
    """The kind called ``name``; ValueError listing the kinds otherwise."""
    try:
        return KINDS[name]
    except KeyError:
        raise ValueError(f"unknown problem kind {name!r} (kinds: {', '.join(KINDS)})") from None


def parse_any(data: Any, source: str = "", kinds: tuple | None = None, command: str = ""):
    """A problem of whichever kind ``data`` is, parsed and converted to SI.

    Parameters
    ----------
    kinds : tuple of str, optional
        The kinds the caller takes; a file of another kind fails with one line saying which it
        is and which ``command`` takes.
    """
    kind = kind_of(data)
    if kinds is not None and kind.name not in kinds:
        wanted = " or ".join(KINDS[k].describe() for k in kinds)
        raise ConfigError(
            "",
            f"{source or 'problem'}: {command + ' takes ' if command else 'needs '}{wanted}; this is {kind.describe()}",
        )
    return kind.parse(data, source)


def load_any(path: str | Path, kinds: tuple | None = None, command: str = ""):
    """Read a problem file of any kind (or of one of ``kinds``), see :func:`parse_any`."""
    return parse_any(load_yaml(path), str(path), kinds, command)


def exporting_kinds() -> tuple:
    """The kinds with a scene MuJoCo can simulate."""
    return tuple(k.name for k in KINDS.values() if k.exports)


__all__ = ["KINDS", "ProblemKind", "exporting_kinds", "kind_named", "kind_of", "load_any", "parse_any"]
