"""Compiled evaluation of CasADi Functions, cached on disk.

The solver's kernels (:mod:`finger_opt.statics.kernels`) are SX Functions of a
few thousand operations that are called many times on batches of points.
CasADi's virtual machine evaluates them correctly but much slower than compiled
C (a force field about 20 times slower, a single equilibrium 1.9 instead of
1.1 ms, measured on the 2-core development machine), so :func:`compiled`
generates C with CasADi's own code generator, compiles it once with the
system C compiler and loads it back with :func:`casadi.external`.  The
shared library is cached under ``$FINGER_OPT_CACHE`` (default
``$XDG_CACHE_HOME/finger-opt`` or ``~/.cache/finger-opt``), keyed by a hash
of the generated source, the compiler command and flags and the CasADi
version, so each kernel is compiled once per machine, not once per run; concurrent processes (sweep workers) race safely
because a library is compiled to a private file and renamed into place.

Compilation is an optimisation, never a requirement: with no C compiler, a
failed compilation, or ``FINGER_OPT_COMPILE=0``, :func:`compiled` returns the
Function unchanged (same results, slower) and logs why once.

:func:`batched` serves the solver's hot path.  Calling a Function from Python
converts every input to a CasADi ``DM`` and every output back, which costs
about a microsecond per point and argument block — several times the work of
a small kernel (it was most of a field's time before this loop).  So every
compiled library also carries a plain C loop,
``<name>_batch``, that evaluates a one-input, one-output Function on each row
of a C-contiguous matrix, and :func:`batched` calls that loop through
:mod:`ctypes` directly on numpy buffers: no conversion, no ``map`` to build,
any batch size, and (ctypes releases the GIL) several threads on slices of a
large batch.
"""

from __future__ import annotations

import ctypes
import functools
import hashlib
import json
import logging
import os
import shutil
import subprocess
import tempfile
import threading
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import casadi as ca
import numpy as np

log = logging.getLogger(__name__)

# -O2 runs the solver kernels 15-25 % faster than -O1 and compiles them in
# about 1.3x the time (all kernels of 2-4 phalanges: 10 s against 8 s, once per
# machine).  -fno-semantic-interposition lets the compiler inline CasADi's
# small helpers (casadi_sq, ...) instead of calling them through the PLT, and
# -fno-plt calls libm (fmin, sincos) directly: another 15-25 %.  None of these
# contracts to FMA on the x86-64 baseline, so there the results are bit for
# bit those of plain -O1.
_CFLAGS = ["-O2", "-fPIC", "-shared", "-fno-math-errno", "-fno-semantic-interposition", "-fno-plt"]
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


# Appended to every generated source: evaluate the Function on m rows of a
# C-contiguous matrix (input row k at z + k*zs, output row k at y + k*ys).
_DRIVER = """
#include <stdlib.h>
CASADI_SYMBOL_EXPORT int {name}_batch(long long m, const casadi_real* z, long long zs,
                                      casadi_real* y, long long ys) {{
  casadi_int sz_arg, sz_res, sz_iw, sz_w, k;
  int flag = 0;
  const casadi_real** arg;
  casadi_real** res;
  casadi_int* iw;
  casadi_real* w;
  {name}_work(&sz_arg, &sz_res, &sz_iw, &sz_w);
  arg = (const casadi_real**) malloc((sz_arg + 1) * sizeof(const casadi_real*));
  res = (casadi_real**) malloc((sz_res + 1) * sizeof(casadi_real*));
  iw = (casadi_int*) malloc((sz_iw + 1) * sizeof(casadi_int));
  w = (casadi_real*) malloc((sz_w + 1) * sizeof(casadi_real));
  if (!arg || !res || !iw || !w) flag = 2;
  for (k = 0; k < m && !flag; ++k) {{
    arg[0] = z + k * zs;
    res[0] = y + k * ys;
    if ({name}(arg, res, iw, w, 0)) flag = 1;
  }}
  free(arg); free(res); free(iw); free(w);
  return flag;
}}
"""


_LIBS: dict[int, tuple[ca.Function, Path]] = {}


def _library(fn: ca.Function) -> Path | None:
    """Path of ``fn``'s compiled shared library (built if not cached), or None if that fails."""
    known = _LIBS.get(id(fn))
    if known is not None and known[0] is fn and compile_enabled():
        return known[1]  # generating the source of a large kernel again costs time
    if not compile_enabled():
        _warn_once(
            "disabled",
            "finger-opt: compiled kernels disabled (FINGER_OPT_COMPILE=0 or "
            "no C compiler); using CasADi's virtual machine (slower)",
        )
        return None
    name = fn.name()
    cg = ca.CodeGenerator(name, {"with_header": False, "casadi_real": "double"})
    cg.add(fn)
    source = cg.dump() + _DRIVER.format(name=name)
    lib = c_library(name, source, "using CasADi's virtual machine (slower)")
    if lib is not None:
        _LIBS[id(fn)] = (fn, lib)
    return lib


def c_library(name: str, source: str, fallback: str = "") -> Path | None:
    """Shared library compiled from C ``source`` (cached like the kernels), or None.

    None where compiling is disabled or fails (logged once, with ``fallback``:
    what the caller does instead).
    """
    if not compile_enabled():
        return None
    cc = _compiler()
    key = hashlib.sha256("\n".join([source, cc, *_CFLAGS, ca.__version__]).encode()).hexdigest()[:20]
    lib = cache_dir() / f"{name}_{key}.so"
    if lib.exists():
        return lib
    try:
        lib.parent.mkdir(parents=True, exist_ok=True)
        with tempfile.TemporaryDirectory(dir=lib.parent) as tmp:
            src = Path(tmp) / f"{name}.c"
            src.write_text(source)
            out = Path(tmp) / f"{name}.so"
            subprocess.run(
                [cc, *_CFLAGS, str(src), "-o", str(out), "-lm"], check=True, capture_output=True, text=True, timeout=600
            )
            os.replace(out, lib)
    except (OSError, subprocess.SubprocessError) as exc:
        detail = getattr(exc, "stderr", "") or str(exc)
        _warn_once(name, f"finger-opt: could not compile {name!r} ({detail.strip()[:200]}); {fallback}")
        return None
    return lib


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
    lib = _library(fn)
    if lib is None:
        return fn
    hit = _LOADED.get(str(lib))
    if hit is not None:
        return hit
    try:
        loaded = ca.external(fn.name(), str(lib))
    except RuntimeError as exc:
        _warn_once(
            fn.name(),
            f"finger-opt: could not load kernel {fn.name()!r} ({str(exc)[:200]}); "
            "using CasADi's virtual machine (slower)",
        )
        return fn
    _LOADED[str(lib)] = loaded
    return loaded


# Work a slice of a batch must carry for splitting to pay: handing a slice to a
# pool thread costs tens of microseconds, more than many small kernel calls take.
_MIN_SECONDS_PER_SLICE = 150e-6
# Slices per thread: threads take slices as they become free, so a thread that
# the OS delays (other processes on the core) holds up the call by one slice.
_SLICES_PER_THREAD = 4
_POOL: ThreadPoolExecutor | None = None


class Batched:
    """A compiled one-input, one-output Function evaluated row by row by a C loop.

    ``b(z)`` with ``z`` (m, n_in) returns ``y`` (m, n_out): row ``k`` of ``y`` is
    ``fn`` at row ``k`` of ``z`` (outputs densified).  Bit-for-bit the same
    arithmetic as :func:`compiled` (one library serves both).
    """

    def __init__(self, fn: ca.Function, lib: Path):
        if fn.n_in() != 1 or fn.n_out() != 1:
            raise ValueError("batched() takes a Function of one input and one output")
        self.name = fn.name()
        self.n_in = int(fn.nnz_in(0))
        if self.n_in != fn.numel_in(0):
            raise ValueError("batched() needs a dense input")
        sp = fn.sparsity_out(0)
        self.n_out = int(sp.numel())
        self.nnz_out = int(sp.nnz())
        # Column-major positions of the stored output entries (all, when dense).
        self._rows = None if sp.is_dense() else np.asarray(sp.find(), int)
        self.library = Path(lib)
        self._dll = ctypes.CDLL(str(lib))
        f = getattr(self._dll, f"{self.name}_batch")
        f.restype = ctypes.c_int
        f.argtypes = [ctypes.c_longlong, ctypes.c_void_p, ctypes.c_longlong, ctypes.c_void_p, ctypes.c_longlong]
        self._f = f
        self._row_seconds = None  # measured on the last unsplit call of 16 rows or more

    def _run(self, z: np.ndarray, y: np.ndarray):
        flag = self._f(z.shape[0], z.ctypes.data, self.n_in, y.ctypes.data, self.nnz_out)
        if flag:
            raise RuntimeError(f"compiled kernel {self.name!r} failed (flag {flag})")

    def __call__(self, z: np.ndarray, threads: int = 1) -> np.ndarray:
        global _POOL
        z = np.ascontiguousarray(z, dtype=float)
        m = z.shape[0]
        if z.ndim != 2 or z.shape[1] != self.n_in:
            raise ValueError(f"{self.name}: expected (m, {self.n_in}) input, got {z.shape}")
        y = np.empty((m, self.nnz_out))
        parts = 1
        if threads > 1 and self._row_seconds is not None:
            parts = int(min(_SLICES_PER_THREAD * threads, m * self._row_seconds / _MIN_SECONDS_PER_SLICE))
        if parts <= 1:
            t0 = time.perf_counter()
            self._run(z, y)
            if m >= 16:
                self._row_seconds = (time.perf_counter() - t0) / m
        else:
            helpers = min(threads, parts) - 1
            if _POOL is None or _POOL._max_workers < helpers:
                _POOL = ThreadPoolExecutor(max_workers=helpers, thread_name_prefix="finger-opt")
            # Deal the rows out round-robin: neighbouring rows (neighbouring object
            # positions of a field) cost alike, and the costly ones cluster (where the
            # finger wraps the object), so contiguous slices would leave one thread
            # with most of the work.
            order = np.argsort(np.arange(m) % parts, kind="stable")
            zp, yp = z[order], np.empty_like(y)
            cuts = np.linspace(0, m, parts + 1).astype(int)
            queue = iter(range(parts))
            lock = threading.Lock()

            def work():
                while True:
                    with lock:
                        k = next(queue, None)
                    if k is None:
                        return
                    self._run(zp[cuts[k] : cuts[k + 1]], yp[cuts[k] : cuts[k + 1]])

            futs = [_POOL.submit(work) for _ in range(helpers)]
            work()  # this thread takes slices too
            for f in futs:
                f.result()
            y[order] = yp
        if self._rows is None:
            return y
        out = np.zeros((m, self.n_out))
        out[:, self._rows] = y
        return out


_BATCHED: dict[str, Batched] = {}


def batched(fn: ca.Function) -> Batched | None:
    """``fn`` compiled with a C batch loop (see :class:`Batched`), or None where compiling
    is disabled or fails (callers then fall back to :func:`compiled` and ``map``)."""
    lib = _library(fn)
    if lib is None:
        return None
    hit = _BATCHED.get(str(lib))
    if hit is None:
        try:
            hit = _BATCHED[str(lib)] = Batched(fn, lib)
        except (OSError, AttributeError) as exc:
            _warn_once(
                fn.name() + "_batch",
                f"finger-opt: could not load batch loop of {fn.name()!r} ({exc}); using CasADi's map (slower)",
            )
            return None
    return hit


# ---- kernels kept across processes ----------------------------------------------------------
@functools.cache
def _package_sources() -> str:
    """Hash of every source file of the package (and the versions its kernels depend on)."""
    h = hashlib.sha256()
    root = Path(__file__).resolve().parent
    for f in sorted(root.rglob("*.py")):
        h.update(str(f.relative_to(root)).encode())
        h.update(f.read_bytes())
    cc = _compiler() or ""
    h.update("\n".join([cc, *_CFLAGS, ca.__version__, np.__version__]).encode())
    return h.hexdigest()


class _Manifest:
    """One builder product's manifest file (JSON), read and written atomically."""

    def __init__(self, path: Path):
        self.path = path

    def load(self) -> dict | None:
        try:
            info = json.loads(self.path.read_text())
        except (OSError, ValueError):
            return None
        return info if Path(info.get("library", "")).exists() else None

    def save(self, info: dict) -> None:
        try:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            fd, tmp = tempfile.mkstemp(dir=self.path.parent, suffix=".tmp")
            with os.fdopen(fd, "w") as fh:
                json.dump(info, fh)
            os.replace(tmp, self.path)
        except OSError:
            pass  # an optimisation only: the next process builds the kernel again


def stored_manifest(builder: str, args: tuple, kwargs: dict) -> _Manifest | None:
    """The manifest of ``builder(*args, **kwargs)``'s compiled kernel (see
    :func:`finger_opt.statics.kernels.stored`), or None where compiling is disabled."""
    if not compile_enabled():
        return None
    key = hashlib.sha256(repr((builder, args, sorted(kwargs.items()), _package_sources())).encode())
    return _Manifest(cache_dir() / f"manifest_{key.hexdigest()[:24]}.json")


def load_library_function(name: str, lib: str):
    """``(compiled Function, Batched)`` of the Function ``name`` in the library ``lib``
    (built by :func:`compiled`), or ``(None, None)`` where it cannot be loaded."""
    path = str(lib)
    try:
        fn = _LOADED.get(path) or ca.external(name, path)
        _LOADED[path] = fn
        hit = _BATCHED.get(path)
        if hit is None:
            hit = _BATCHED[path] = Batched(fn, Path(path))
    except (RuntimeError, OSError, AttributeError):
        return None, None
    _LIBS[id(fn)] = (fn, Path(path))
    return fn, hit


def library_of(fn: ca.Function) -> Path | None:
    """The library a Function returned by :func:`compiled` was loaded from (None if not)."""
    for path, loaded in _LOADED.items():
        if loaded is fn:
            return Path(path)
    return None
