"""The bundled studies on objects of real shapes (issue 19 §4): the box and its flat-pad variant load
to the shapes they describe, the orientation study runs (on a coarse grid) and gives the README's
geometry, and the README's "Objects of real shapes" blocks are among the checked figures."""

from __future__ import annotations

import copy
import sys

import numpy as np
import pytest
from conftest import ROOT

from finger_opt.config.hand import load_hand_problem as load_problem
from finger_opt.config.yaml_io import load_yaml
from finger_opt.studies.spec import load_study, study_from_text
from finger_opt.studies.sweep import run_sweep

BOX = ROOT / "problems" / "box_60x40.yaml"
FLAT = ROOT / "problems" / "box_60x40_flat_pad.yaml"
STUDY = ROOT / "sweeps" / "box_orientation.yaml"


def test_box_problems_load_to_their_shapes():
    box, flat = load_problem(BOX), load_problem(FLAT)
    for p in (box, flat):
        o = p.object
        assert not o.is_circle and len(o.vertices) == 4
        # 60 x 40 mm outer size with 2 mm corners: a 56 x 36 mm core grown by 2 mm
        assert np.allclose(np.ptp(o.vertices, axis=0), [0.056, 0.036]) and o.radius == pytest.approx(0.002)
        assert o.angle == pytest.approx(np.pi / 2)
    assert box.hand.fingers[0].profiles is None
    pad = flat.hand.fingers[0].profiles[2]
    # the flat pad is as thick as the capsule (faces at ±10 mm) and 2t = 10 mm shorter at its ends
    assert pad.radius == pytest.approx(0.005)
    assert np.allclose(np.abs(pad.vertices[:, 1]) + pad.radius, 0.010)
    assert flat.hand.fingers[0].profiles[:2] == (None, None)


def test_box_orientation_study_loads():
    s = load_study(STUDY)
    assert [p.path for p in s.parameters] == ["object.angle_deg"]
    assert [float(v) for v in s.grids[0]] == [0, 15, 30, 45, 60, 75, 90]
    assert {"pull_in_N", "max_pull_in_N", "acquisition_area_mm2"} <= {m.label for m in s.metrics}
    assert s.base["object"]["shape"] == "box" and set(s.references) == {"flat", "upright"}


def test_box_orientation_study_runs_on_a_coarse_grid(tmp_path):
    """Lying flat the 60 mm box is wider than the 46 mm between the proximal pads: no equilibrium on
    the palm; upright its 40 mm side fits and the fingers draw it in."""
    base = copy.deepcopy(load_yaml(BOX))
    base["field"] = {"x_mm": [-60, 60, 9], "y_mm": [0, 150, 11]}
    text = STUDY.read_text().replace("[0, 15, 30, 45, 60, 75, 90]", "[0, 90]")
    out = run_sweep(study_from_text(text, str(STUDY), problem_data=base), tmp_path, progress=False, views=False)
    t = out.table.set_index("object.angle_deg")
    assert t.loc[0.0, "status"] == "infeasible"
    assert "pull_in_N: no equilibrium at the pull-in position" in t.loc[0.0, "reason"]
    assert np.isfinite(t.loc[0.0, "max_pull_in_N"])  # the field's points above the palm still solve
    assert t.loc[90.0, "status"] == "ok" and t.loc[90.0, "pull_in_N"] > 0


def test_readme_blocks_of_shapes_are_checked():
    sys.path.insert(0, str(ROOT / "docs"))
    import figures
    import readme_figures_shapes  # noqa: F401

    readme = (ROOT / "README.md").read_text()
    for name in ("shapes-box-orientation", "shapes-distal-pad"):
        assert name in figures.FIGURES and name in figures.blocks(readme)
    # the slow README check (tests/test_figures.py) registers them too
    assert "import readme_figures_shapes" in (ROOT / "tests" / "conftest.py").read_text()
