"""Several workers on one PostgreSQL storage: exactly once, nothing lost, SIGKILL and Ctrl-C survived.

A real server is started from Debian's postgresql package (``tests/pgserver.py``:
``initdb`` + ``pg_ctl`` in a temporary folder, a Unix socket, no TCP); the tests
are skipped when the package is not installed.  ``.ci/run`` installs it.
"""

import os
import signal
import subprocess
import sys
import time

import pytest
from conftest import ROOT

psycopg = pytest.importorskip("psycopg")


# each point solves a small hand field and its trajectories (~0.3 s), so a worker can be killed mid-sweep
STUDY = """
name: {name}
problem: {problem}
overrides:
  field.x_mm: [-40, 40, 9]
  field.y_mm: [45, 125, 9]
parameters:
  - {{path: hand.base_spacing_mm, values: [25, 30, 33, 36, 40, 45]}}
  - {{path: tendon_N, values: [20, 25, 30]}}
metrics: [pull_in_N, max_pull_in_N, tip_force_N, acquisition_area_mm2]
objectives: {{max_pull_in_N: maximize, tip_force_N: maximize}}
report: {{designs: false}}
"""


def _study_file(tmp_path, name):
    f = tmp_path / f"{name}.yaml"
    f.write_text(STUDY.format(name=name, problem=ROOT / "problems" / "aukes2014_hand_search.yaml"))
    return f


def _env():
    env = dict(os.environ)
    env["PYTHONPATH"] = str(ROOT) + os.pathsep + env.get("PYTHONPATH", "")
    return env


def _worker(f, url, out, *extra):
    return subprocess.Popen(
        [
            sys.executable,
            "-m",
            "finger_opt",
            "sweep",
            str(f),
            "--storage",
            url,
            "--results-dir",
            str(out),
            "--no-report",
            *extra,
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        env=_env(),
        text=True,
    )


def _points(url, name):
    conn = psycopg.connect(url)
    try:
        cur = conn.cursor()
        cur.execute("select idx, status, attempts, worker from finger_opt_points where study=%s order by idx", (name,))
        return cur.fetchall()
    finally:
        conn.close()


def test_two_workers_exactly_once(tmp_path, pg_url):
    f = _study_file(tmp_path, "pg_two")
    procs = [_worker(f, pg_url, tmp_path / f"m{k}") for k in range(2)]
    outs = [p.communicate(timeout=600) for p in procs]
    assert all(p.returncode == 0 for p in procs), outs
    rows = _points(pg_url, "pg_two")
    assert len(rows) == 18
    assert all(r[1] == "done" for r in rows)
    # the guarantee: every point evaluated exactly once, by one of the two coordinators (how the
    # points split between them depends on which starts first, and is not asserted)
    assert all(r[2] == 1 for r in rows), "a point was claimed twice"
    assert {int(r[3].split(":")[1]) for r in rows} <= {p.pid for p in procs}
    # a worker ends only when the whole sweep is done, so every machine writes the complete table
    import pandas as pd

    tables = [pd.read_csv(tmp_path / f"m{k}" / "pg_two" / "results.csv") for k in range(2)]
    assert all(len(t) == 18 and t["index"].is_unique for t in tables)
    cols = [c for c in tables[0].columns if c not in ("seconds", "worker")]
    pd.testing.assert_frame_equal(tables[0][cols], tables[1][cols])


def test_sigkill_leaves_nothing_stuck(tmp_path, pg_url):
    f = _study_file(tmp_path, "pg_kill")
    p = _worker(f, pg_url, tmp_path / "a", "--stale-after", "3")
    deadline = time.time() + 300
    while time.time() < deadline:
        time.sleep(0.3)
        try:
            rows = _points(pg_url, "pg_kill")
        except Exception:  # noqa: BLE001 — tables not created yet
            continue
        if sum(r[1] == "done" for r in rows) >= 2 and any(r[1] == "running" for r in rows):
            break
    p.send_signal(signal.SIGKILL)
    p.wait()
    rows = _points(pg_url, "pg_kill")
    done_before = {r[0] for r in rows if r[1] == "done"}
    stuck = [r[0] for r in rows if r[1] == "running"]
    assert done_before and stuck, rows
    # a second worker takes over once the dead worker's heartbeat is stale, and finishes the sweep
    q = _worker(f, pg_url, tmp_path / "b", "--stale-after", "3")
    out, err = q.communicate(timeout=600)
    assert q.returncode == 0, err
    rows = _points(pg_url, "pg_kill")
    assert len(rows) == 18 and all(r[1] == "done" for r in rows)
    # completed points were not redone; only the killed worker's running point(s) were taken again
    assert all(r[2] == 1 for r in rows if r[0] in done_before)
    assert all(r[2] == 2 for r in rows if r[0] in stuck)


def test_ctrl_c_stops_cleanly_and_resumes(tmp_path, pg_url):
    f = _study_file(tmp_path, "pg_int")
    p = _worker(f, pg_url, tmp_path / "a")
    deadline = time.time() + 300
    while time.time() < deadline:
        time.sleep(0.3)
        try:
            if sum(r[1] == "done" for r in _points(pg_url, "pg_int")) >= 2:
                break
        except Exception:  # noqa: BLE001
            continue
    p.send_signal(signal.SIGINT)
    out, err = p.communicate(timeout=120)
    assert p.returncode == 130, err
    assert "rerun the same command to continue" in err
    rows = _points(pg_url, "pg_int")
    assert not any(r[1] == "running" for r in rows), "Ctrl-C must hand running points back"
    q = _worker(f, pg_url, tmp_path / "a")
    q.communicate(timeout=600)
    assert q.returncode == 0
    rows = _points(pg_url, "pg_int")
    assert all(r[1] == "done" for r in rows)


SEARCH = """
name: {name}
problem: {problem}
metrics: [tip_force_N, brake_volume_mm3]
objectives: {{tip_force_N: maximize, brake_volume_mm3: minimize}}
search:
  parameters:
    - {{path: beta1, low: 0.4, high: 1.1}}
    - {{path: tendon_N, low: 10, high: 30}}
  sampler: random
  n_trials: 24
  seed: 5
report: {{designs: false}}
"""


@pytest.mark.slow
def test_search_two_workers_share_budget(tmp_path, pg_url):
    f = tmp_path / "search.yaml"
    f.write_text(SEARCH.format(name="pg_search", problem=ROOT / "problems" / "aukes2014_pinch.yaml"))
    procs = [
        subprocess.Popen(
            [
                sys.executable,
                "-m",
                "finger_opt",
                "search",
                str(f),
                "--storage",
                pg_url,
                "--results-dir",
                str(tmp_path / f"m{k}"),
                "--no-report",
            ],
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            env=_env(),
            text=True,
        )
        for k in range(2)
    ]
    outs = [p.communicate(timeout=600) for p in procs]
    assert all(p.returncode == 0 for p in procs), outs
    import optuna

    st = optuna.load_study(study_name="pg_search", storage=pg_url.replace("postgresql://", "postgresql+psycopg://"))
    done = [t for t in st.trials if "finger_opt_status" in t.user_attrs]
    # the budget is shared and exact: checking it and asking are one step between coordinators
    assert len(done) == 24
    assert len({t.number for t in done}) == len(done)
    assert not [t for t in st.trials if t.state.name == "RUNNING"]
    # trials were told by the two coordinators (how many each took is theirs to race for)
    assert {int(t.user_attrs["worker"].split(":")[1]) for t in done} <= {p.pid for p in procs}
    # the two coordinators sampled different designs (different seed streams)
    assert len({(round(t.params["beta1"], 12), round(t.params["tendon_N"], 12)) for t in done}) == len(done)
    # the first to finish waited for the other's running trials: both wrote the same complete table
    import pandas as pd

    tables = [pd.read_csv(tmp_path / f"m{k}" / "pg_search" / "results.csv") for k in range(2)]
    assert all(len(t) == 24 for t in tables)
    cols = [c for c in tables[0].columns if c not in ("seconds", "worker")]
    pd.testing.assert_frame_equal(tables[0][cols], tables[1][cols])
