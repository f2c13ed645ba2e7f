"""The commands on a box: ``finger-opt equilibrium`` and ``finger-opt field`` end to end, the box drawn
as a box, and the analyses that still need a circle refusing it in one line."""

import csv
import json

import numpy as np
import pytest
from conftest import ROOT

from finger_opt.cli import main
from finger_opt.model.shape import box, circle

BOX = """object:
  shape: box
  size_mm: [40, 40]
  center_mm: [5, 90]
  angle_deg: 20
"""


def _finger_problem(tmp_path):
    text = (ROOT / "problems" / "aukes2014_pinch.yaml").read_text()
    text = text.replace("object:\n  radius_mm: 20\n  center_mm: [0, 90]\n", BOX)
    assert "shape: box" in text
    path = tmp_path / "box.yaml"
    path.write_text(text)
    return path


def _hand_problem(tmp_path):
    text = (ROOT / "problems" / "aukes2014_spacing_33.yaml").read_text()
    text = text.replace(
        "object:\n  radius_mm: 45\n",
        "object:\n  shape: box\n  size_mm: [50, 40]\n  corner_radius_mm: 2\n  angle_deg: 15\n",
    )
    text = text.replace("x_mm: [-60, 60, 41]", "x_mm: [-60, 60, 9]").replace("y_mm: [0, 150, 41]", "y_mm: [0, 150, 9]")
    assert "shape: box" in text and "9]" in text
    path = tmp_path / "box_hand.yaml"
    path.write_text(text)
    return path


def test_equilibrium_command_on_a_box(tmp_path, capsys):
    """``finger-opt equilibrium`` on a finger problem with a box: converged, its contacts on the box
    (a fingertip end cap and a pad on its faces and corner), the plot written."""
    path = _finger_problem(tmp_path)
    png = tmp_path / "box.png"
    assert main(["equilibrium", str(path), "--json", "--plot", str(png)]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["converged"] and out["contacts"]
    assert png.stat().st_size > 0
    assert main(["equilibrium", str(path)]) == 0
    assert "resultant force on object" in capsys.readouterr().out


def test_the_drawn_object_is_its_outline_not_a_circle():
    """A sharp box is drawn through its four corners (a closed outline with nothing else); a circle as
    points at its radius."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from finger_opt.report.draw import draw_object

    fig, ax = plt.subplots()
    b = box([0.04, 0.02], 0.0, [0.01, 0.05], np.radians(20))
    ring = draw_object(ax, b, scale=1.0, fc="none")
    np.testing.assert_allclose(ring[:-1], b.world_vertices(), atol=1e-15)
    c = circle(0.02, [0.0, 0.05])
    ring = draw_object(ax, c, scale=1.0, fc="none")
    np.testing.assert_allclose(np.hypot(*(ring - c.center).T), 0.02, atol=1e-15)
    plt.close(fig)


def test_field_command_on_a_box(tmp_path, capsys):
    """``finger-opt field`` on a hand problem with a box: the table of the field with the hand's
    moment on the box (``mz_Nm``), the summary saying the orientation was held, the plots."""
    path = _hand_problem(tmp_path)
    out_dir = tmp_path / "out"
    assert main(["field", str(path), "--out", str(out_dir)]) == 0
    text = capsys.readouterr().out
    assert "orientation held" in text
    rows = list(csv.DictReader((out_dir / "field.csv").open()))
    assert len(rows) == 81 and "mz_Nm" in rows[0]
    ok = [r for r in rows if r["status"] == "ok"]
    assert ok and any(abs(float(r["mz_Nm"])) > 1e-6 for r in ok)  # a box feels a moment
    summary = json.loads((out_dir / "summary.json").read_text())
    assert summary["orientation_held"] and summary["object_radius_mm"] is None
    assert len(summary["object_core_mm"]) == 4
    assert (out_dir / "field.png").exists() and (out_dir / "acquisition.png").exists()


@pytest.mark.parametrize("command", [["sensitivity"]])
def test_analyses_that_need_a_circle_refuse_a_box_in_one_line(tmp_path, capsys, command):
    """An analysis not yet extended to shapes refuses a box: exit status 2 and one line at
    ``object.shape``, never a box treated as a circle."""
    path = _finger_problem(tmp_path)
    assert main([*command, str(path)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "object.shape" in err[0]


def test_a_box_rests_on_the_palm_at_its_palm_height_and_the_acquisition_says_orientation_held():
    """The palm line of a turned box is the height of its centre when its lowest corner touches the
    palm; the field's palm row is solved there and the acquisition slides along it, orientation held."""
    from conftest import sri_design

    from finger_opt.analyses.acquisition import acquisition_region
    from finger_opt.analyses.field import force_field
    from finger_opt.model.finger_object import palm_clearance, palm_height
    from finger_opt.model.hand import Hand
    from finger_opt.model.shape import box as make_box

    b = make_box([0.05, 0.03], 0.002, [0.0, 0.0], np.radians(25))
    h = palm_height(b)
    lowest = b.placed([0.0, h], b.angle).world_vertices()[:, 1].min() - b.radius
    assert abs(lowest) <= 1e-15
    from finger_opt.model.finger_object import layout_of, object_vector

    row = object_vector(b.placed([0.0, h], b.angle))[None]
    assert abs(palm_clearance(row, layout_of(3, b))[0]) <= 1e-15
    d = sri_design()
    hand = Hand((d, d.mirrored()), (np.full(3, np.nan), np.full(3, np.nan)))
    ff = force_field(hand, np.linspace(-0.05, 0.05, 7), np.linspace(0.0, 0.12, 7), b, 25.0, progress=False)
    assert np.all(ff.palm.points[:, 1] == h) and ff.palm_height == h and np.isnan(ff.radius)
    acq = acquisition_region(hand, ff, 0.005, 0.001, np.zeros(2))
    assert acq.orientation_held
    assert np.all(acq.trajectories.end[:, 1] >= h - 1e-12)
