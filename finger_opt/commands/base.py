"""What every ``finger-opt`` command is, and the argument checks several share.

A command is a small class: its name, one-line help, description and examples, ``add_arguments``
(its options) and ``run`` (parse → one library call → print or write through
:mod:`finger_opt.report` → an exit status).  :mod:`finger_opt.cli` keeps the table of commands,
builds the parser from it and maps typed errors to exit statuses.  Commands import the library in
``run`` so that ``finger-opt --help`` and a command's start-up import only what it needs.
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path
from typing import ClassVar

from ..errors import ConfigError

PLOT_SUFFIXES = (".png", ".pdf", ".svg")


class Command:
    """One ``finger-opt`` command.

    Call order: :mod:`finger_opt.cli` creates the subparser with ``help``, ``description`` and
    ``epilog``, calls :meth:`add_arguments` on it, and after parsing calls :meth:`run` with the
    arguments; ``run`` returns the exit status (0 success, 1 no valid answer) or raises a typed
    error (:class:`~finger_opt.errors.ConfigError`: 2).
    """

    name: ClassVar[str]
    help: ClassVar[str]
    description: ClassVar[str] = ""
    epilog: ClassVar[str] = ""

    def add_arguments(self, parser: argparse.ArgumentParser) -> None:
        """Add the command's arguments to its subparser."""

    def run(self, args: argparse.Namespace) -> int:
        """Run the command; the exit status."""
        raise NotImplementedError


def check_plot_path(path: str, option: str) -> None:
    """Reject a plot path matplotlib cannot write before any work is done."""
    p = Path(path)
    if p.suffix.lower() not in PLOT_SUFFIXES:
        raise ConfigError(option, f"must end in one of {', '.join(PLOT_SUFFIXES)}, got {path!r}")
    for parent in p.parents:
        if parent.exists():
            if not parent.is_dir():
                raise ConfigError(option, f"{parent} is a file, not a folder")
            break


def out_dir(path: str, option: str = "--out") -> Path:
    """An output folder that may not exist yet, but is not a file."""
    p = Path(path)
    if p.exists() and not p.is_dir():
        raise ConfigError(option, f"{p} is a file, not a folder")
    return p


def nonneg(option: str, value, minimum: float = 0.0):
    """``value`` (None passes) if it is a finite number >= ``minimum``."""
    if value is None:
        return None
    if not (value == value) or value < minimum or value == float("inf"):
        raise ConfigError(option, f"must be a finite number >= {minimum:g}, got {value:g}")
    return value


def float_list(text: str, option: str) -> list[float]:
    """``'0,15,30'`` → ``[0.0, 15.0, 30.0]``, every item a finite number."""
    if not text.strip():
        raise ConfigError(option, "must list at least one comma-separated number, got an empty string")
    out = []
    for i, p in enumerate(text.split(",")):
        try:
            v = float(p)
        except ValueError:
            raise ConfigError(f"{option}[{i}]", f"must be a number, got {p.strip()!r}") from None
        if not math.isfinite(v):
            raise ConfigError(f"{option}[{i}]", "must be a finite number")
        out.append(v)
    return out


def joint_numbers(values: list[float], option: str, hand) -> list[int]:
    """Joint numbers (1-based) that every finger of ``hand`` has."""
    nmin = min(f.n for f in hand.fingers)
    for i, j in enumerate(values):
        if j != int(j) or not 1 <= j <= nmin:
            raise ConfigError(f"{option}[{i}]", f"must be a whole joint number 1..{nmin}, got {j:g}")
    return [int(j) for j in values]
