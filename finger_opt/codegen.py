"""Compiled evaluation of CasADi Functions, cached on disk.

The solver's kernels (:mod:`finger_opt.statics.kernels`) are SX Functions of a
few thousand operations that are called many times on batches of points.
CasADi's SX virtual machine evaluates them correctly but about three times slower
than compiled C, so :func:`compiled` generates C with CasADi's own code
generator, compiles it once with the system C compiler and loads it back with
:func:`casadi.external`.  The shared library is cached under
``$FINGER_OPT_CACHE`` (default ``$XDG_CACHE_HOME/finger-opt`` or
``~/.cache/finger-opt``), keyed by a hash of the generated source, the
compiler command and the CasADi version, so each kernel is compiled once per
machine, not once per run; concurrent processes (sweep workers) race safely
because a library is compiled to a private file and renamed into place.

Compilation is an optimisation, never a requirement: with no C compiler, a
failed compilation, or ``FINGER_OPT_COMPILE=0``, :func:`compiled` returns the
Function unchanged (same results, slower) and logs why once.
"""

from __future__ import annotations

import hashlib
import logging
import os
import shutil
import subprocess
import tempfile
from pathlib import Path

import casadi as ca

log = logging.getLogger(__name__)

# -O1 compiles the large unrolled kernels several times faster than -O2/-O3
# and runs them within a few per cent of -O2 (measured on the solver kernels).
_CFLAGS = ["-O1", "-fPIC", "-shared", "-fno-math-errno"]
_LOADED: dict[str, ca.Function] = {}
_WARNED: set[str] = set()


def cache_dir() -> Path:
    """Directory holding the compiled kernels."""
    env = os.environ.get("FINGER_OPT_CACHE")
    if env:
        return Path(env)
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(base) / "finger-opt"


def _compiler() -> str | None:
    cc = os.environ.get("CC") or "cc"
    return shutil.which(cc) or shutil.which("gcc") or shutil.which("clang")


def compile_enabled() -> bool:
    """False when ``FINGER_OPT_COMPILE=0`` or no C compiler is found."""
    return os.environ.get("FINGER_OPT_COMPILE", "1") != "0" and _compiler() is not None


def _warn_once(key: str, msg: str):
    if key not in _WARNED:
        _WARNED.add(key)
        log.warning(msg)


def compiled(fn: ca.Function) -> ca.Function:
    """``fn`` as compiled C (same name, inputs and outputs), or ``fn`` itself if that fails.

    Parameters
    ----------
    fn : casadi.Function
        An SX or MX Function without free variables.

    Returns
    -------
    casadi.Function
        Evaluates exactly like ``fn`` (to floating-point reassociation).
    """
    if not compile_enabled():
        _warn_once("disabled", "finger-opt: compiled kernels disabled (FINGER_OPT_COMPILE=0 or "
                               "no C compiler); using CasADi's virtual machine (slower)")
        return fn
    name = fn.name()
    cg = ca.CodeGenerator(name, {"with_header": False, "casadi_real": "double"})
    cg.add(fn)
    source = cg.dump()
    cc = _compiler()
    key = hashlib.sha256("\n".join([source, cc, *_CFLAGS, ca.__version__]).encode()).hexdigest()[:20]
    lib = cache_dir() / f"{name}_{key}.so"
    hit = _LOADED.get(str(lib))
    if hit is not None:
        return hit
    try:
        if not lib.exists():
            lib.parent.mkdir(parents=True, exist_ok=True)
            with tempfile.TemporaryDirectory(dir=lib.parent) as tmp:
                src = Path(tmp) / f"{name}.c"
                src.write_text(source)
                out = Path(tmp) / f"{name}.so"
                subprocess.run([cc, *_CFLAGS, str(src), "-o", str(out), "-lm"], check=True,
                               capture_output=True, text=True, timeout=600)
                os.replace(out, lib)
        loaded = ca.external(name, str(lib))
    except (OSError, subprocess.SubprocessError, RuntimeError) as exc:
        detail = getattr(exc, "stderr", "") or str(exc)
        _warn_once(name, f"finger-opt: could not compile kernel {name!r} ({detail.strip()[:200]}); "
                         "using CasADi's virtual machine (slower)")
        return fn
    _LOADED[str(lib)] = loaded
    return loaded
