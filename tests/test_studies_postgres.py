"""Several workers on one PostgreSQL storage: exactly once, nothing lost, SIGKILL and Ctrl-C survived.

A real server is started from Debian's postgresql package (``initdb`` +
``pg_ctl`` in a temporary folder, a Unix socket, no TCP); the tests are skipped
when the package is not installed.  ``.ci/run`` installs it.
"""

import glob
import os
import shutil
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest

from conftest import ROOT

psycopg = pytest.importorskip("psycopg")


def _pg_bin():
    for cand in [os.path.dirname(shutil.which("initdb") or "")] + sorted(glob.glob("/usr/lib/postgresql/*/bin"))[::-1]:
        if cand and os.path.isfile(os.path.join(cand, "initdb")) and os.path.isfile(os.path.join(cand, "pg_ctl")):
            return cand
    return None


def _as_postgres(cmd):
    """PostgreSQL refuses to run as root: run its tools as the 'postgres' user then."""
    if os.geteuid() == 0:
        return ["runuser", "-u", "postgres", "--"] + cmd
    return cmd


@pytest.fixture(scope="module")
def pg_url(tmp_path_factory):
    bindir = _pg_bin()
    if bindir is None:
        pytest.skip("PostgreSQL server binaries (Debian package postgresql) not installed")
    if os.geteuid() == 0 and shutil.which("runuser") is None:
        pytest.skip("running as root without runuser")
    import tempfile
    # not under pytest's tmp folder: that is private to the user running the tests (0700), and the
    # server runs as 'postgres' when the tests run as root
    base = Path(tempfile.mkdtemp(prefix="finger-opt-pg-"))
    data, sock = base / "data", base / "sock"
    sock.mkdir()
    os.chmod(base, 0o777)
    os.chmod(sock, 0o777)
    if os.geteuid() == 0:
        shutil.chown(base, "postgres")
        shutil.chown(sock, "postgres")
    s = socket.socket()
    s.bind(("127.0.0.1", 0))
    port = s.getsockname()[1]
    s.close()
    subprocess.run(_as_postgres([f"{bindir}/initdb", "-D", str(data), "-A", "trust", "-U", "postgres"]),
                   check=True, capture_output=True)
    subprocess.run(_as_postgres([f"{bindir}/pg_ctl", "-D", str(data), "-l", str(base / "log"), "-w", "start",
                                 "-o", f"-k {sock} -p {port} -c listen_addresses=''"]),
                   check=True, capture_output=True)
    url = f"postgresql://postgres@/postgres?host={sock}&port={port}"
    yield url
    subprocess.run(_as_postgres([f"{bindir}/pg_ctl", "-D", str(data), "-m", "immediate", "stop"]),
                   capture_output=True)
    shutil.rmtree(base, ignore_errors=True)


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
    return subprocess.Popen([sys.executable, "-m", "finger_opt", "sweep", str(f), "--storage", url,
                             "--results-dir", str(out), "--no-report", *extra],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, env=_env(), text=True)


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
    assert all(r[2] == 1 for r in rows), "a point was claimed twice"
    workers = {r[3] for r in rows}
    assert len(workers) == 2, "both workers should have taken points"
    # a worker ends only when the whole sweep is done, so every machine writes the complete table
    import pandas as pd
    tables = [pd.read_csv(tmp_path / f"m{k}" / "pg_two" / "results.csv") for k in range(2)]
    assert all(len(t) == 18 and t["index"].is_unique for t in tables)


def test_sigkill_leaves_nothing_stuck(tmp_path, pg_url):
    f = _study_file(tmp_path, "pg_kill")
    p = _worker(f, pg_url, tmp_path / "a", "--stale-after", "3")
    deadline = time.time() + 300
    while time.time() < deadline:
        time.sleep(0.3)
        try:
            rows = _points(pg_url, "pg_kill")
        except Exception:      # noqa: BLE001 — tables not created yet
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
        except Exception:      # noqa: BLE001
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


def test_search_two_workers_share_budget(tmp_path, pg_url):
    f = tmp_path / "search.yaml"
    f.write_text(SEARCH.format(name="pg_search", problem=ROOT / "problems" / "aukes2014_pinch.yaml"))
    procs = [subprocess.Popen([sys.executable, "-m", "finger_opt", "search", str(f), "--storage", pg_url,
                               "--results-dir", str(tmp_path / f"m{k}"), "--no-report"],
                              stdout=subprocess.PIPE, stderr=subprocess.PIPE, env=_env(), text=True)
             for k in range(2)]
    outs = [p.communicate(timeout=600) for p in procs]
    assert all(p.returncode == 0 for p in procs), outs
    import optuna
    st = optuna.load_study(study_name="pg_search", storage=pg_url)
    done = [t for t in st.trials if "finger_opt_status" in t.user_attrs]
    # the budget is shared: at most one extra trial per coordinator that asked at the same moment
    assert 24 <= len(done) <= 26
    assert len({t.number for t in done}) == len(done)
    assert len({t.user_attrs["worker"] for t in done}) == 2
    # the two coordinators sampled different designs (different seed streams)
    assert len({(round(t.params["beta1"], 12), round(t.params["tendon_N"], 12)) for t in done}) == len(done)
