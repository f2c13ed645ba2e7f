"""Exceptions that separate a user's mistake and an analysis without an answer from a bug.

A :class:`ConfigError` is raised for anything wrong in a problem file or in
arguments a user typed; the CLI prints ``str(err)`` (one line, naming the key
path) and exits with status 2.  An :class:`AnalysisError` says that an analysis
ran but found no valid answer (exit status 1).  Everything else is a bug and
keeps its traceback.
"""

from __future__ import annotations

import re


class FingerOptError(Exception):
    """Base class of finger-opt's own exceptions."""


class ConfigError(FingerOptError):
    """Invalid user input, reported as ``path: message`` on one line.

    Parameters
    ----------
    path : str
        Key path in the problem file, e.g. ``finger.links_mm[1]``; empty for
        errors about the file as a whole.
    message : str
        What is wrong, phrased as a requirement (``must be > 0``).
    """

    def __init__(self, path: str, message: str):
        self.path = path
        self.message = message
        super().__init__(f"{path}: {message}" if path else message)


class NeedsCircle(ConfigError, TypeError):
    """An analysis that so far works on circular objects only was given another shape.

    A :class:`ConfigError` (one line, exit status 2, at ``object.shape``) for the user who asked, and a
    ``TypeError`` for code that asks a shape for its radius.
    """

    def __init__(self, what: str, count: int):
        super().__init__(
            "object.shape",
            f"{what} works on circular objects only (shape: circle); this object is a {count}-vertex outline",
        )


class NeedsCapsules(ConfigError, TypeError):
    """An analysis that so far works with capsule phalanges only was given a finger with profiles.

    A :class:`ConfigError` at the finger's ``profiles`` (one line, exit status 2).
    """

    def __init__(self, what: str, phalanges, path: str = "finger.profiles"):
        listed = ", ".join(str(int(j)) for j in phalanges)
        super().__init__(path, f"{what} works with capsule phalanges only (no profiles); phalanx {listed} has one")


class AnalysisError(FingerOptError):
    """An analysis ran but found no valid answer (a solve that did not converge); exit status 1."""


def format_path(loc) -> str:
    """Join a location tuple ``('finger', 'links_mm', 1)`` as ``finger.links_mm[1]``."""
    out = ""
    for part in loc:
        if isinstance(part, int):
            out += f"[{part}]"
        else:
            out += ("." if out else "") + str(part)
    return out


_TOKEN = re.compile(r"([A-Za-z_][A-Za-z0-9_]*)((?:\[\d+\])*)")


def parse_path(path: str) -> tuple:
    """``'hand.finger.links_mm[2]'`` → ``('hand', 'finger', 'links_mm', 2)`` (the inverse of
    :func:`format_path`); ValueError if malformed."""
    parts: list = []
    for seg in path.split("."):
        m = _TOKEN.fullmatch(seg)
        if not m:
            raise ValueError(f"malformed path {path!r} (write keys with dots and list items as [i])")
        parts.append(m.group(1))
        parts.extend(int(i) for i in re.findall(r"\[(\d+)\]", m.group(2)))
    return tuple(parts)
