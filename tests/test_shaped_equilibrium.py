"""Equilibria on shaped objects: the circle dispatch pinned to the bit, boxes and polygons solved
and proved (design §2–3)."""

from pathlib import Path

import numpy as np
from conftest import sri_design

from finger_opt.analyses.field import force_field
from finger_opt.model.hand import Hand
from finger_opt.model.shape import circle
from finger_opt.statics.equilibrium import solve_equilibria

PIN = Path(__file__).parent / "data" / "table3_field_circle.npz"


def _table3_field(obj):
    xs, ys = np.linspace(-0.02, 0.10, 15), np.linspace(0.005, 0.12, 15)
    return force_field(Hand((sri_design(),), (np.full(3, np.nan),)), xs, ys, obj, 10.0, progress=False)


def test_table3_circle_field_is_bit_for_bit_the_one_before_shapes():
    """A 15×15 field of the Table 3 finger on a 20 mm circle equals, with ``np.array_equal``, the
    arrays the solver gave before the shaped kernels (written by main at 4b345b4): the circle with
    capsules dispatches to today's kernels, and none of the generalised code changed a bit."""
    ref = np.load(PIN)
    ff = _table3_field(0.02)
    b = ff.forces.batches[0]
    for name, mine in [
        ("q", b.q),
        ("lam", b.lam),
        ("force", ff.forces.force),
        ("converged", b.converged),
        ("residual", b.residual),
        ("hold", b.hold),
        ("palm_force", ff.palm.force),
    ]:
        assert np.array_equal(mine, ref[name], equal_nan=True), name


def test_a_circle_given_as_a_shape_is_todays_circle():
    """The object given as a ``Shape`` (a circle) solves exactly as the row ``[cx, cy, R]``."""
    d = sri_design()
    pts = np.array([[0.05, 0.06], [0.07, 0.03], [0.02, 0.09]])
    rows = solve_equilibria(d, np.c_[pts, np.full(3, 0.02)], 10.0)
    shapes = solve_equilibria(d, [circle(0.02, p) for p in pts], 10.0)
    assert shapes.pairs is None
    for name in ("q", "lam", "force_on_object", "residual"):
        assert np.array_equal(getattr(rows, name), getattr(shapes, name), equal_nan=True)
