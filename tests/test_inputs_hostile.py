"""Files and arguments a hostile or careless user gives (issue 16, items 1, 2, 8).

Each refused input is one line naming the key path or file, exit status 2, and
nothing written.  The inputs that would exhaust the machine on the old code (an
alias bomb, a 10^10-point grid) run in a subprocess under a memory limit, so a
regression fails the test instead of the machine.
"""

import copy
import resource
import subprocess
import sys

import numpy as np
import pytest
from faults import ROOT, env, one_line

from finger_opt.cli import main
from finger_opt.config.yaml_io import MAX_EXPANDED_NODES, load_yaml, parse_yaml
from finger_opt.errors import ConfigError

PINCH = ROOT / "problems" / "aukes2014_pinch.yaml"


def _limited(mem=3 << 30):
    def pre():
        resource.setrlimit(resource.RLIMIT_AS, (mem, mem))

    return pre


def _cli(*args, timeout=120):
    return subprocess.run(
        [sys.executable, "-m", "finger_opt", *map(str, args)],
        env=env(),
        capture_output=True,
        text=True,
        timeout=timeout,
        preexec_fn=_limited(),
        check=False,
    )


def _bomb(levels: int, width: int = 10) -> str:
    lines = [f"a0: &a0 [{', '.join(['x'] * width)}]"]
    for i in range(1, levels):
        lines.append(f"a{i}: &a{i} [{', '.join([f'*a{i - 1}'] * width)}]")
    return "\n".join(lines) + f"\nname: *a{levels - 1}\n"


# ---- item 1: alias bombs -------------------------------------------------------------------------
@pytest.mark.parametrize("kind", ["problem", "study"])
def test_alias_bomb_refused(tmp_path, kind):
    """Ten nested levels of ten aliases (10^10 leaves): refused with the limit in the message, exit 2
    (the old check walked every expansion and never finished)."""
    f = tmp_path / "bomb.yaml"
    f.write_text(_bomb(10))
    r = _cli("sweep", f, "--results-dir", tmp_path / "r") if kind == "study" else _cli("equilibrium", f)
    assert r.returncode == 2, r.stderr[-2000:]
    assert one_line(r.stderr) == (
        f"finger-opt: {f}: expands to more than {MAX_EXPANDED_NODES} YAML nodes "
        "(nested aliases?); a problem or study file may have at most that many"
    )
    assert not (tmp_path / "r").exists()


def test_alias_expansion_counted_not_walked():
    """The size is counted per node, never by expanding: a bomb is refused, modest reuse is fine,
    and every use of an alias counts its whole node."""
    with pytest.raises(ConfigError, match="expands to more than"):
        parse_yaml(_bomb(30))  # 10^30 leaves
    ok = parse_yaml("base: &b {links_mm: [57, 40, 28]}\nleft: *b\nright: *b\n")
    assert ok["left"] is ok["right"] and ok["left"]["links_mm"] == [57, 40, 28]
    # 5 levels of 10: 10^5 leaves + the lists, over the limit; 4 levels (about 11 000 nodes) are fine
    with pytest.raises(ConfigError, match="expands to more than"):
        parse_yaml(_bomb(5))
    assert len(parse_yaml(_bomb(4))["name"]) == 10


def test_duplicate_keys_still_found_through_aliases():
    with pytest.raises(ConfigError) as e:
        parse_yaml("a: &x {k: 1, k: 2}\nb: *x\nc: *x\n")
    assert e.value.path == "a.k" and "duplicate key (line 1)" in e.value.message


@pytest.mark.parametrize(
    "text,needle",
    [
        ("a: &x [1, *x]\n", "a[1]: recursive YAML alias"),
        ("a: " + "[" * 5000 + "]" * 5000 + "\n", "invalid YAML: nested too deeply"),
    ],
)
def test_recursive_and_deep_yaml(text, needle):
    with pytest.raises(ConfigError) as e:
        parse_yaml(text)
    assert needle in str(e.value)


# ---- item 2: grids too large for a sweep ----------------------------------------------------------
GRID = f"""
name: huge
problem: {PINCH}
parameters:
  - {{path: beta1, start: 0.3, stop: 1.2, count: 100000}}
  - {{path: tendon_N, start: 10, stop: 50, count: 100000}}
metrics: [tendon_travel_mm]
objectives: {{tendon_travel_mm: minimize}}
search:
  parameters:
    - {{path: beta1, low: 0.3, high: 1.2}}
  n_trials: 2
"""


def test_huge_grid_refused_before_anything_is_written(tmp_path):
    """10^5 x 10^5 points: refused at once with the limit and a search offered (the old code built
    10^10 points in a list, died of MemoryError and left study.db behind)."""
    from finger_opt.studies.sweep import MAX_GRID_POINTS

    f = tmp_path / "huge.yaml"
    f.write_text(GRID)
    r = _cli("sweep", f, "--results-dir", tmp_path / "r")
    assert r.returncode == 2, r.stderr[-2000:]
    assert one_line(r.stderr) == (
        f"finger-opt: parameters: the grid has 10000000000 points (100000 x 100000), more than the "
        f"{MAX_GRID_POINTS} a sweep may hold; sample the space with finger-opt search (a search: block) instead"
    )
    assert not (tmp_path / "r").exists()


def test_grid_inserted_lazily_in_batches(tmp_path):
    """The store takes the points from a lazy iterable, a batch at a time, each batch committed before
    the next is drawn: the grid never has to be in memory."""
    from finger_opt.studies import storage
    from finger_opt.studies.storage import BATCH, PointStore

    store = PointStore(f"sqlite:///{tmp_path / 's.db'}", "lazy", "h", {})
    n = 3 * BATCH + 7
    seen = []

    def points():
        for i in range(n):
            if i % BATCH == 0:
                seen.append((i, store.n_points()))  # what the store holds when point i is drawn
            yield i, f"h{i}", {"x": i}

    assert store.add_points(points(), expected=n) == n
    assert seen == [(k * BATCH, k * BATCH) for k in range(4)]
    # a rerun that finds every point stored draws none of them
    assert store.add_points((_ for _ in iter(lambda: pytest.fail("drawn"), None)), expected=n) == 0
    store.close()
    assert storage.BATCH == BATCH


# ---- item 8: small ones -----------------------------------------------------------------------------
@pytest.mark.parametrize(
    "args,needle",
    [
        (
            ["pullout", ROOT / "problems" / "aukes2014_spacing_33.yaml", "--angles-deg", ""],
            "finger-opt: --angles-deg: must list at least one comma-separated number, got an empty string",
        ),
        (
            ["pullout", ROOT / "problems" / "aukes2014_spacing_33.yaml", "--angles-deg", " "],
            "finger-opt: --angles-deg: must list at least one comma-separated number, got an empty string",
        ),
        (
            ["pullout", ROOT / "problems" / "aukes2014_spacing_33.yaml", "--lock-joints", ""],
            "finger-opt: --lock-joints: must list at least one comma-separated number, got an empty string",
        ),
        (
            ["brakes", PINCH, "--lock-deg", ""],
            "finger-opt: --lock-deg: must have 3 comma-separated values (one per joint), got 1",
        ),
    ],
)
def test_empty_option_values(capsys, args, needle):
    """An empty list option is an error, not a silent fallback to the file's values."""
    assert main([str(a) for a in args]) == 2
    assert one_line(capsys.readouterr().err) == needle


COUNT = f"""
name: counts
problem: {PINCH}
parameters:
  - {{path: beta1, start: 0.3, stop: 1.2, count: COUNT}}
metrics: [tendon_travel_mm]
"""


@pytest.mark.parametrize(
    "count,message",
    [
        (".nan", "must be a whole number, not NaN"),
        (".inf", "must be a whole number, not infinity"),
        ("-.inf", "must be a whole number, not -infinity"),
        ("2.5", "must be a whole number, got 2.5"),
        ("10.0", "must be a whole number, written as one (e.g. 10), not as a float (got 10.0)"),
        ("ten", "must be a number, not str"),
    ],
)
def test_grid_count_messages(tmp_path, capsys, count, message):
    f = tmp_path / "c.yaml"
    f.write_text(COUNT.replace("COUNT", count))
    assert main(["sweep", str(f), "--results-dir", str(tmp_path / "r")]) == 2
    assert one_line(capsys.readouterr().err) == f"finger-opt: parameters[0].count: {message}"


def test_problem_that_is_a_directory(tmp_path, capsys):
    f = tmp_path / "d.yaml"
    f.write_text(COUNT.replace("COUNT", "3").replace(str(PINCH), str(tmp_path)))
    assert main(["sweep", str(f), "--results-dir", str(tmp_path / "r")]) == 2
    assert one_line(capsys.readouterr().err) == f"finger-opt: problem: {tmp_path} is a directory, not a problem file"
    assert main(["equilibrium", str(tmp_path)]) == 2
    assert one_line(capsys.readouterr().err) == f"finger-opt: {tmp_path}: cannot read: it is a directory, not a file"


def test_yaml_12_floats(tmp_path):
    """5.7e1 and 1e3 are numbers (YAML 1.2), as PyYAML's YAML 1.1 alone would read them as strings."""
    assert parse_yaml("a: 5.7e1\nb: 1e3\nc: -2E-3\nd: 1.0e+3\ne: 57\nf: 1e\ng: 0x1F\n") == {
        "a": 57.0,
        "b": 1000.0,
        "c": -0.002,
        "d": 1000.0,
        "e": 57,
        "f": "1e",
        "g": 31,
    }
    from finger_opt.config.problem import parse_problem

    data = copy.deepcopy(load_yaml(PINCH))
    text = PINCH.read_text().replace("links_mm: [57, 40, 28]", "links_mm: [5.7e1, 4e1, 2.8e1]")
    assert "5.7e1" in text
    f = tmp_path / "p.yaml"
    f.write_text(text)
    assert np.allclose(parse_problem(load_yaml(f)).design.links, parse_problem(data).design.links)
