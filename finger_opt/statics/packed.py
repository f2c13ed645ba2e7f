"""A compiled kernel taking one stacked input column and returning one stacked output column,
kept across processes (:func:`stored`)."""

from __future__ import annotations

from functools import wraps

import casadi as ca
import numpy as np

from ..codegen import batched, compiled, library_of, load_library_function, stored_manifest


class Packed:
    """A Function with all inputs stacked into one column and all outputs into another.

    CasADi's Python call costs tens of microseconds per argument (conversion
    to and from ``DM``), more than a compiled kernel's work, so kernels take
    and return one matrix each: column ``k`` of the input is problem ``k``'s
    inputs stacked in order, and likewise for the outputs.

    Attributes
    ----------
    fn : casadi.Function
        ``fn(z) -> y`` with ``z`` (sum of input sizes, 1), compiled if possible.
    batch : codegen.Batched or None
        The same compiled code as a C loop over the rows of a numpy matrix
        (:func:`finger_opt.codegen.batched`); None without a compiler.
    in_sizes, out_shapes : list
        Number of rows of each input; shape of each output.
    """

    def __init__(
        self, fn: ca.Function, scalars: tuple[str, ...] = (), matrices: tuple[str, ...] = (), compile: bool = True
    ):
        ins = [ca.SX.sym(fn.name_in(i), fn.size_in(i)) for i in range(fn.n_in())]
        outs = fn(*ins)
        outs = outs if isinstance(outs, (list, tuple)) else [outs]
        self.in_sizes = [int(x.numel()) for x in ins]
        self.out_shapes = [tuple(o.shape) for o in outs]
        # With one phalanx a scalar, a vector and a matrix all look 1×1; the names say which.
        self.scalar = [fn.name_out(i) in scalars for i in range(fn.n_out())]
        self.matrix = [fn.name_out(i) in matrices or shape[1] > 1 for i, shape in enumerate(self.out_shapes)]
        z = ca.vertcat(*[ca.vec(x) for x in ins])
        y = ca.vertcat(*[ca.vec(o) for o in outs])
        packed = ca.Function(fn.name(), [z], [y], ["z"], ["y"])
        self.fn = compiled(packed) if compile else packed
        self.batch = batched(packed) if compile else None

    @classmethod
    def of_parts(cls, fn, batch, in_sizes, out_shapes, scalar, matrix) -> Packed:
        """A Packed from its parts (a library loaded by :func:`stored`, or :meth:`stacked`)."""
        res = cls.__new__(cls)
        res.in_sizes = list(in_sizes)
        res.out_shapes = [tuple(s) for s in out_shapes]
        res.scalar, res.matrix = list(scalar), list(matrix)
        res.fn, res.batch = fn, batch
        return res

    @classmethod
    def stacked(cls, fn: ca.Function, in_sizes, out_shapes, scalar) -> Packed:
        """A Function that already takes its inputs stacked (rows ``in_sizes``; the loops built on the
        MX level), compiled; its outputs (vectors or scalars, ``scalar``) stacked in ``out_shapes``."""
        return cls.of_parts(compiled(fn), batched(fn), in_sizes, out_shapes, scalar, [False] * len(out_shapes))

    def split(self, y: np.ndarray) -> list[np.ndarray]:
        """Outputs from the stacked output ``y`` (rows, m): scalars (m,), vectors (m, rows),
        matrices (m, rows, cols)."""
        out, r = [], 0
        m = y.shape[1]
        for (rows, cols), scalar, matrix in zip(self.out_shapes, self.scalar, self.matrix):
            block = y[r : r + rows * cols]
            r += rows * cols
            if scalar:
                out.append(block[0])
            elif not matrix:
                out.append(block.T)
            else:  # vec() is column-major: element (i, j) sits at row j*rows + i
                out.append(block.reshape(cols, rows, m).transpose(2, 1, 0))
        return out


def stored(builder):
    """Keep a kernel builder's product across processes, not only within one.

    Building a kernel's symbolic graph and generating its C source (to find its
    compiled library) costs 5–60 ms per kernel, 0.13 s for the kernels of a
    force field — in every process, although the library is compiled once per
    machine.  So the first build also writes a small manifest (library path and
    the :class:`Packed` layout) keyed by the builder, its arguments and a hash of
    every source file of the package (:func:`finger_opt.codegen.stored_manifest`);
    a later process with the same sources loads the library straight from it.
    Any change to the package's sources, CasADi, numpy, the compiler or its flags
    is another key: a stale manifest cannot be read.  Without compiling, or with
    ``compile=False``, the builder runs as before.
    """

    @wraps(builder)
    def wrapper(*args, **kwargs):
        if not kwargs.get("compile", True):
            return builder(*args, **kwargs)
        store = stored_manifest(f"{builder.__module__}.{builder.__qualname__}", args, kwargs)
        if store is None:
            return builder(*args, **kwargs)
        info = store.load()
        if info is not None:
            fn, batch = load_library_function(info["name"], info["library"])
            if fn is not None and batch is not None:
                return Packed.of_parts(fn, batch, info["in_sizes"], info["out_shapes"], info["scalar"], info["matrix"])
        res = builder(*args, **kwargs)
        lib = library_of(res.fn)
        if lib is not None and res.batch is not None:
            store.save(
                {
                    "name": res.fn.name(),
                    "library": str(lib),
                    "in_sizes": res.in_sizes,
                    "out_shapes": [list(s) for s in res.out_shapes],
                    "scalar": res.scalar,
                    "matrix": res.matrix,
                }
            )
        return res

    return wrapper
