"""Values with one-sided directional derivatives: the arithmetic of piecewise-smooth metrics.

A metric built from equilibria is smooth almost everywhere but has kinks: the smallest tip force
over two fingers that tie, the worst brake torque where two friction vertices tie, an absolute
value at zero, an equilibrium whose contact carries no force.  At a kink the derivative does not
exist, yet the two one-sided derivatives along each parameter direction do:

    D₊f(v) = lim_{t↓0} (f(x + t v) − f(x)) / t,      D₋f(v) = lim_{t↓0} (f(x) − f(x − t v)) / t.

:class:`OneSided` carries a value with both, along ``m`` parameter directions, and composes them
by the rules of directional derivatives (sums and products as for derivatives; at a tie of a max
``D₊ = max D₊``, ``D₋ = min D₋``; ``|f|`` at ``f = 0`` gives ``D₊ = |D₊f|``, ``D₋ = −|D₋f|``), so a
metric computed with it knows, per parameter, whether it is differentiable (``D₊ = D₋``: the
derivative) or not (two one-sided derivatives), and why.  NaN marks a derivative that does not
exist even one-sidedly (a degenerate equilibrium), with the reason in ``kinks``.

Each value also knows the *shape* of its directional derivative ``h(v) = D₊f(v)``: linear
(smooth), convex (a maximum of smooth pieces, ``|x|`` of a smooth x, and sums and positive
multiples of them), concave (minima, and the same rules) or neither.  That is what a first-order
worst case over a box needs at a kink (:mod:`finger_opt.studies.tolerance`): a convex ``h`` is
subadditive, so the per-coordinate one-sided derivatives bound it from above, and a concave one
from below.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

# Two values closer than this (relative to their size) tie at a max, a min or |·| at zero.
TIE_RTOL = 1e-9
# One-sided derivatives closer than this (relative) are one derivative.
SAME_RTOL = 1e-7
# The shape of a value's directional derivative (OneSided.shape).
LINEAR, CONVEX, CONCAVE, MIXED = 0, 1, -1, 2


def _join(a, b) -> np.ndarray:
    """The shape of a sum: linear parts take the other's shape, alike shapes stay, others mix."""
    a, b = np.asarray(a), np.asarray(b)
    return np.where(a == LINEAR, b, np.where((b == LINEAR) | (a == b), a, MIXED))


def _flip(c, sign) -> np.ndarray:
    """The shape after multiplying by constants of ``sign``: negatives swap convex and concave."""
    c = np.asarray(c)
    sign = np.broadcast_to(np.sign(np.asarray(sign, float)), c.shape)
    return np.where(sign == 0, LINEAR, np.where((c == MIXED) | (sign > 0), c, -c))


@dataclass(frozen=True)
class OneSided:
    """Values (k,) with right and left derivatives (k, m) along m parameter directions.

    Attributes
    ----------
    value : ndarray, shape (k,)
    plus : ndarray, shape (k, m)
        Right derivatives D₊ (the change per unit step along +direction).
    minus : ndarray, shape (k, m)
        Left derivatives D₋ (the change per unit step coming from −direction).
    kinks : tuple of str
        Why some derivative may not be two-sided here (empty: smooth).
    shape : ndarray of int, shape (k,), optional
        Per value, its directional derivative's shape: ``LINEAR``, ``CONVEX``, ``CONCAVE`` or
        ``MIXED`` (default: linear where differentiable, else mixed).
    """

    value: np.ndarray
    plus: np.ndarray
    minus: np.ndarray
    kinks: tuple = field(default=())
    shape: np.ndarray | None = None

    def __post_init__(self):
        if self.shape is None:
            d = self.differentiable().all(axis=1)
            object.__setattr__(self, "shape", np.where(d, LINEAR, MIXED).astype(int))

    # ---- construction ----------------------------------------------------------------------
    @classmethod
    def linear(cls, value, jacobian, kinks=()) -> OneSided:
        """A differentiable value: ``D₊ = D₋ = jacobian`` (k, m)."""
        v = np.atleast_1d(np.asarray(value, float))
        J = np.asarray(jacobian, float).reshape(v.size, -1)
        return cls(v, J, J.copy(), tuple(kinks))

    @classmethod
    def constant(cls, value, m: int) -> OneSided:
        v = np.atleast_1d(np.asarray(value, float))
        return cls.linear(v, np.zeros((v.size, m)))

    @classmethod
    def undefined(cls, value, m: int, reason: str) -> OneSided:
        """A value whose derivatives do not exist (NaN), and why."""
        v = np.atleast_1d(np.asarray(value, float))
        nan = np.full((v.size, m), np.nan)
        return cls(v, nan, nan.copy(), (reason,), np.full(v.size, MIXED))

    @classmethod
    def concat(cls, parts) -> OneSided:
        parts = list(parts)
        return cls(
            np.concatenate([p.value for p in parts]),
            np.concatenate([p.plus for p in parts]),
            np.concatenate([p.minus for p in parts]),
            _merge(*[p.kinks for p in parts]),
            np.concatenate([p.shape for p in parts]),
        )

    # ---- shape -----------------------------------------------------------------------------
    @property
    def m(self) -> int:
        return self.plus.shape[1]

    def __len__(self) -> int:
        return self.value.size

    def __getitem__(self, idx) -> OneSided:
        idx = np.atleast_1d(np.arange(self.value.size)[idx])
        return OneSided(self.value[idx], self.plus[idx], self.minus[idx], self.kinks, self.shape[idx])

    @property
    def scalar(self) -> float:
        return float(self.value[0])

    # ---- what a reader needs ---------------------------------------------------------------
    def differentiable(self) -> np.ndarray:
        """(k, m) bool: both one-sided derivatives exist and agree (the derivative)."""
        scale = np.maximum(np.abs(self.plus), np.abs(self.minus))
        same = np.abs(self.plus - self.minus) <= SAME_RTOL * scale + 1e-300
        return same & np.isfinite(self.plus) & np.isfinite(self.minus)

    def derivative(self) -> np.ndarray:
        """(k, m): the derivative where it exists, NaN where the one-sided ones differ."""
        return np.where(self.differentiable(), 0.5 * (self.plus + self.minus), np.nan)

    # ---- arithmetic ------------------------------------------------------------------------
    def _other(self, other):
        if isinstance(other, OneSided):
            return other
        return OneSided.constant(np.broadcast_to(np.asarray(other, float), self.value.shape), self.m)

    def __add__(self, other) -> OneSided:
        o = self._other(other)
        return OneSided(
            self.value + o.value,
            self.plus + o.plus,
            self.minus + o.minus,
            _merge(self.kinks, o.kinks),
            _join(self.shape, o.shape),
        )

    __radd__ = __add__

    def __neg__(self) -> OneSided:
        return OneSided(-self.value, -self.plus, -self.minus, self.kinks, _flip(self.shape, -1.0))

    def __sub__(self, other) -> OneSided:
        return self + (-self._other(other))

    def __rsub__(self, other) -> OneSided:
        return self._other(other) - self

    def __mul__(self, other) -> OneSided:
        if not isinstance(other, OneSided):
            c = np.broadcast_to(np.asarray(other, float), self.value.shape)
            return OneSided(
                self.value * c, self.plus * c[:, None], self.minus * c[:, None], self.kinks, _flip(self.shape, c)
            )
        a, b = self, other
        # the product rule holds for one-sided derivatives of locally Lipschitz functions
        return OneSided(
            a.value * b.value,
            a.value[:, None] * b.plus + b.value[:, None] * a.plus,
            a.value[:, None] * b.minus + b.value[:, None] * a.minus,
            _merge(a.kinks, b.kinks),
            # its derivative is a sum: a's value times b's, and b's value times a's
            _join(_flip(b.shape, a.value), _flip(a.shape, b.value)),
        )

    __rmul__ = __mul__

    def sum(self) -> OneSided:
        return OneSided(
            np.array([self.value.sum()]),
            self.plus.sum(axis=0, keepdims=True),
            self.minus.sum(axis=0, keepdims=True),
            self.kinks,
            np.array([_fold(self.shape)]),
        )

    def dot(self, weights) -> OneSided:
        """``Σ_i w_i x_i`` for constant weights (k,)."""
        w = np.asarray(weights, float)
        return OneSided(
            np.array([w @ self.value]),
            (w @ self.plus)[None],
            (w @ self.minus)[None],
            self.kinks,
            np.array([_fold(_flip(self.shape, w))]),
        )

    # ---- kinks -----------------------------------------------------------------------------
    def abs(self, what: str = "|value|") -> OneSided:
        """Elementwise ``|x|``; at ``x = 0`` a kink (``D₊ = |D₊x|``, ``D₋ = −|D₋x|``)."""
        tol = _tol(self.value)
        zero = np.abs(self.value) <= tol
        s = np.sign(self.value)
        plus = np.where(zero[:, None], np.abs(self.plus), s[:, None] * self.plus)
        minus = np.where(zero[:, None], -np.abs(self.minus), s[:, None] * self.minus)
        out = OneSided(np.abs(self.value), plus, minus, self.kinks)
        # a kink is named where it matters along these directions (the one-sided derivatives differ)
        bent = zero & ~out.differentiable().all(axis=1)
        # |x| at zero of a smooth x is convex (linear where it does not bend); of a kinked x, mixed
        shape = np.where(zero, np.where(self.shape == LINEAR, CONVEX, MIXED), _flip(self.shape, s))
        shape = np.where(zero & ~bent & (self.shape == LINEAR), LINEAR, shape)
        return OneSided(out.value, plus, minus, _merge(self.kinks, (f"{what} at zero",) if bent.any() else ()), shape)

    def max(self, what: str = "a maximum") -> OneSided:
        """The largest entry; entries tied with it make a kink (``D₊ = max``, ``D₋ = min`` over them)."""
        return self._extreme(+1, what)

    def min(self, what: str = "a minimum") -> OneSided:
        """The smallest entry; ties make a kink (``D₊ = min``, ``D₋ = max`` over them)."""
        return self._extreme(-1, what)

    def _extreme(self, sense: int, what: str) -> OneSided:
        v = sense * self.value
        top = v.max()
        tied = np.flatnonzero(v >= top - _tol(self.value))
        plus = sense * (sense * self.plus[tied]).max(axis=0)
        minus = sense * (sense * self.minus[tied]).min(axis=0)
        out = OneSided(np.array([sense * top]), plus[None], minus[None], self.kinks)
        bent = tied.size > 1 and not out.differentiable().all()
        # a maximum of convex (or linear) pieces is convex, a minimum of concave ones concave
        kind, pieces = (CONVEX if sense > 0 else CONCAVE), self.shape[tied]
        if not bent:
            shape = _fold(pieces)
        else:
            shape = kind if np.all((pieces == LINEAR) | (pieces == kind)) else MIXED
        return OneSided(
            out.value,
            out.plus,
            out.minus,
            _merge(self.kinks, (f"{what}: {tied.size} values tie",) if bent else ()),
            np.array([shape]),
        )

    def where(self, mask, other: OneSided) -> OneSided:
        """Entry-wise choice: ``self`` where ``mask``, else ``other`` (no kink: the choice is fixed)."""
        mask = np.asarray(mask, bool)
        o = self._other(other)
        return OneSided(
            np.where(mask, self.value, o.value),
            np.where(mask[:, None], self.plus, o.plus),
            np.where(mask[:, None], self.minus, o.minus),
            _merge(self.kinks, o.kinks),
            np.where(mask, self.shape, o.shape),
        )


def _fold(shapes) -> int:
    """The shape of a sum of values of these shapes."""
    out = np.array(LINEAR)
    for c in np.asarray(shapes).ravel():
        out = _join(out, c)
    return int(out)


def _tol(values) -> float:
    return TIE_RTOL * max(1.0, float(np.max(np.abs(values)))) if np.size(values) else 0.0


def _merge(*groups) -> tuple:
    out = []
    for g in groups:
        for k in g:
            if k not in out:
                out.append(k)
    return tuple(out)


def maximum(parts, what: str = "a maximum") -> OneSided:
    """The largest of scalar :class:`OneSided` values (the kinks of the tied ones only)."""
    return _pick(list(parts), +1, what)


def minimum(parts, what: str = "a minimum") -> OneSided:
    """The smallest of scalar :class:`OneSided` values (the kinks of the tied ones only)."""
    return _pick(list(parts), -1, what)


def _pick(parts: list, sense: int, what: str) -> OneSided:
    values = np.array([p.scalar for p in parts])
    v = sense * values
    tied = np.flatnonzero(v >= v.max() - _tol(values))
    out = OneSided.concat([parts[k] for k in tied])._extreme(sense, what)
    return out


__all__ = ["CONCAVE", "CONVEX", "LINEAR", "MIXED", "SAME_RTOL", "TIE_RTOL", "OneSided", "maximum", "minimum"]
