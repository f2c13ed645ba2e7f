from pathlib import Path

import numpy as np
import pytest
from hypothesis import settings as _hs

from finger_opt.model.design import FingerDesign
from finger_opt.units import DEG_TO_RAD, MM_TO_M

ROOT = Path(__file__).resolve().parents[1]
MM, DEG = MM_TO_M, DEG_TO_RAD  # the old names, for test_path.py until it is edited


def sri_design(**over) -> FingerDesign:
    """Table 3 of IJRR 2014 in SI, base at (33, 0) mm."""
    kw = dict(
        links=np.array([57, 40, 28]) * MM_TO_M,
        pad_radius=10 * MM_TO_M,
        joint_limits=np.array([[0, 120], [-20, 100], [0, 100]]) * DEG_TO_RAD,
        pulley_radii=np.array([12, 8.4, 3.5]) * MM_TO_M,
        stiffness=0.063,
        preload=np.array([-40, -60, -40]) * DEG_TO_RAD,
        base=[33 * MM_TO_M, 0.0],
    )
    kw.update(over)
    return FingerDesign(**kw)


def design_strategy(**ranges):
    """The property tests' random draw for :func:`random_design`: each key a hypothesis strategy,
    the defaults below, ``ranges`` replacing or adding keys (a strategy, or ``None`` to drop one)."""
    from hypothesis import strategies as st

    keys = {
        "n": st.sampled_from([2, 3, 4]),
        "link": st.floats(20, 70),
        "ratio": st.floats(0.5, 1.0),
        "pad": st.floats(4, 12),
        "r1": st.floats(4, 15),
        "beta": st.floats(0.3, 1.0),
        "k": st.floats(0.02, 0.2),
        "pre": st.floats(-70, -5),
        "f": st.floats(0.5, 50),
        "R": st.floats(5, 60),
        "cx": st.floats(-100, 120),
        "cy": st.floats(0, 200),
    }
    keys.update(ranges)
    return st.fixed_dictionaries({k: v for k, v in keys.items() if v is not None})


def random_design(p: dict):
    """The finger and object ``[cx, cy, R]`` [m] of a property test's draw ``p`` (mm, deg):
    ``n`` phalanges, links ``link·ratio^i``, pulley radii ``r1·beta^i``, one stiffness and
    preload for every joint."""
    n = p["n"]
    d = FingerDesign(
        links=np.array([p["link"] * p["ratio"] ** i for i in range(n)]) * MM_TO_M,
        pad_radius=p["pad"] * MM_TO_M,
        joint_limits=np.array([[0, 120]] + [[-20, 100]] * (n - 1)) * DEG_TO_RAD,
        pulley_radii=np.array([p["r1"] * p["beta"] ** i for i in range(n)]) * MM_TO_M,
        stiffness=p["k"],
        preload=np.full(n, p["pre"]) * DEG_TO_RAD,
        base=[0.033, 0.0],
    )
    return d, np.array([p["cx"] * MM_TO_M, p["cy"] * MM_TO_M, p["R"] * MM_TO_M])


@pytest.fixture
def sri():
    return sri_design()


@pytest.fixture
def root():
    return ROOT


@pytest.fixture(scope="module")
def pg_url():
    """A real PostgreSQL server per test module (tests/pgserver.py; skipped without Debian's package)."""
    import pgserver

    yield from pgserver.server()


# Deterministic property tests: CI must not turn red on a new random draw.  The
# exploratory profile (`--hypothesis-profile explore`) draws afresh and more.
_hs.register_profile("ci", derandomize=True, print_blob=True)
_hs.register_profile("explore", max_examples=500, derandomize=False)
_hs.load_profile("ci")


@pytest.fixture(scope="session")
def readme_check(tmp_path_factory):
    """``python docs/figures.py --check`` in this process, once: (exit status, printed, its work folder).

    The work folder keeps what the README's commands wrote (the bundled studies' results), for the
    tests that check those studies too.
    """
    import contextlib
    import io
    import sys

    sys.path.insert(0, str(ROOT / "docs"))
    import figures
    import readme_figures  # noqa: F401  (registers the figures)
    import readme_figures_analyses  # noqa: F401
    import readme_figures_coupled  # noqa: F401

    work = tmp_path_factory.mktemp("readme")
    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        rc = figures.run_figures(list(figures.FIGURES), write=False, workdir=work)
    return rc, buf.getvalue(), work
