"""Shared PostgreSQL storage under real faults (issue 16, items 3, 5, 6): a real server, real processes,
real signals.

Designs are held in evaluation with the ``held_tendon_N`` test metric (:mod:`held_metric`), so each
test knows what every coordinator is doing when it acts, and asserts the guarantee itself.
"""

import json
import signal
import subprocess
import sys
import sysconfig
from pathlib import Path

import pytest
from faults import HELD_STUDY, ROOT, alive, cli, descendants, env, held, held_study, kill_all, one_line, wait_for

psycopg = pytest.importorskip("psycopg")


SEARCH = """
name: {name}
problem: {problem}
metrics: [held_tendon_N]
objectives: {{held_tendon_N: maximize}}
search:
  parameters:
    - {{path: tendon_N, low: 10, high: 30}}
  sampler: random
  n_trials: {n}
  seed: 4
report: {{designs: false}}
"""


def _file(tmp_path, name, template=HELD_STUDY, **fmt):
    return held_study(tmp_path, name, template, **fmt)


def _sql(url, query, args=()):
    with psycopg.connect(url, autocommit=True) as conn:
        cur = conn.execute(query, args)
        return cur.fetchall() if cur.description else None


def _points(url, name):
    return _sql(url, "select idx, status, attempts, result from finger_opt_points where study=%s order by idx", (name,))


def _hold(tmp_path):
    d = tmp_path / "hold"
    d.mkdir(exist_ok=True)
    return d


def test_sigterm_hands_points_back_at_once(tmp_path, pg_url):
    """On shared storage a SIGTERMed coordinator's points are pending again at once (not after
    --stale-after), it exits 143, and its workers are gone."""
    hold = _hold(tmp_path)
    f = _file(tmp_path, "pg_term")
    p = cli(
        ["sweep", f, "--storage", pg_url, "--results-dir", tmp_path / "a", "--no-report", "--workers", 2], hold_dir=hold
    )
    procs = set()
    try:
        wait_for(lambda: len(held(hold)) == 2, 120, "both workers evaluating", p)
        procs = descendants(p.pid)
        p.send_signal(signal.SIGTERM)
        _, err = p.communicate(timeout=120)
        assert p.returncode == 143, err
        assert "stopped by SIGTERM" in one_line(err)
        assert [r[1] for r in _points(pg_url, "pg_term")] == ["pending"] * 6
        wait_for(lambda: not [q for q in procs if alive(q)], 30, "the workers gone")
    finally:
        (hold / "release").touch()
        kill_all(procs | {p.pid})


def test_restart_refused_while_another_run_holds_points(tmp_path, pg_url):
    """--restart on shared storage is refused while another coordinator holds live points; that
    coordinator finishes undisturbed, every point once."""
    hold = _hold(tmp_path)
    f = _file(tmp_path, "pg_restart")
    a = cli(["sweep", f, "--storage", pg_url, "--results-dir", tmp_path / "a", "--no-report"], hold_dir=hold)
    try:
        wait_for(lambda: held(hold), 120, "the first run evaluating", a)
        b = cli(["sweep", f, "--storage", pg_url, "--results-dir", tmp_path / "b", "--no-report", "--restart"])
        _, err = b.communicate(timeout=120)
        assert b.returncode == 2, err
        line = one_line(err)
        assert line.startswith("finger-opt: --restart: 1 point of 'pg_restart' is being evaluated by other runs"), line
        assert _points(pg_url, "pg_restart")[0][1] == "running"
        (hold / "release").touch()
        out, err = a.communicate(timeout=300)
        assert a.returncode == 0, err
        assert "6 of 6 done" in out
    finally:
        (hold / "release").touch()
        kill_all({a.pid})
    rows = _points(pg_url, "pg_restart")
    assert [r[1] for r in rows] == ["done"] * 6 and all(r[2] == 1 for r in rows)


def test_search_restart_refused_while_another_run_holds_trials(tmp_path, pg_url):
    hold = _hold(tmp_path)
    f = _file(tmp_path, "pg_srch_restart", SEARCH, n=2)
    a = cli(["search", f, "--storage", pg_url, "--results-dir", tmp_path / "a", "--no-report"], hold_dir=hold)
    try:
        wait_for(lambda: held(hold), 120, "the first run's trial running", a)
        b = cli(["search", f, "--storage", pg_url, "--results-dir", tmp_path / "b", "--no-report", "--restart"])
        _, err = b.communicate(timeout=120)
        assert b.returncode == 2, err
        assert one_line(err).startswith(
            "finger-opt: --restart: 1 trial of 'pg_srch_restart' is being evaluated by other runs"
        )
        (hold / "release").touch()
        _, err = a.communicate(timeout=300)
        assert a.returncode == 0, err
    finally:
        (hold / "release").touch()
        kill_all({a.pid})
    assert len([t for t in _trials(pg_url, "pg_srch_restart") if "finger_opt_status" in t.user_attrs]) == 2


def _while_held(tmp_path, pg_url, name, statement):
    """Run a sweep, change the store with ``statement`` while it evaluates a point, let it go on:
    (status, stdout, stderr)."""
    hold = _hold(tmp_path)
    f = _file(tmp_path, name)
    a = cli(["sweep", f, "--storage", pg_url, "--results-dir", tmp_path / "a", "--no-report"], hold_dir=hold)
    try:
        wait_for(lambda: held(hold), 120, "the run evaluating", a)
        _sql(pg_url, statement, (name,))
        (hold / "release").touch()
        out, err = a.communicate(timeout=300)
        return a.returncode, out, err
    finally:
        (hold / "release").touch()
        kill_all({a.pid})


def test_points_deleted_under_a_running_coordinator(tmp_path, pg_url):
    """A restart elsewhere deletes the points while this run holds one (the instant a refusal cannot
    see): the run puts the grid back and ends only when every point is done."""
    code, out, err = _while_held(tmp_path, pg_url, "pg_gone", "delete from finger_opt_points where study = %s")
    assert code == 0, err
    assert "6 of 6 done" in out, out
    rows = _points(pg_url, "pg_gone")
    assert [r[1] for r in rows] == ["done"] * 6
    assert all(json.loads(r[3])["values"]["held_tendon_N"] == 10 + r[0] for r in rows)


def test_sweep_replaced_by_a_changed_one(tmp_path, pg_url):
    """A restart elsewhere with a changed study: this run stores none of its results into the new sweep,
    and stops with one line."""
    code, _, err = _while_held(
        tmp_path, pg_url, "pg_changed", "update finger_opt_studies set config_hash = 'changed' where name = %s"
    )
    assert code == 2, err
    assert one_line(err).startswith("finger-opt: name: the stored sweep 'pg_changed' was replaced by a changed one")
    assert not [r for r in _points(pg_url, "pg_changed") if r[1] == "done"]


def _trials(url, name):
    import optuna

    st = optuna.load_study(study_name=name, storage=url.replace("postgresql://", "postgresql+psycopg://"))
    return st.get_trials(deepcopy=False)


def test_search_sigkilled_coordinator_trial_recovered(tmp_path, pg_url):
    """A search coordinator SIGKILLed while its trial runs: the rerun with the same budget fails the
    stale trial, evaluates its parameters again, and finishes the budget."""
    hold = _hold(tmp_path)
    f = _file(tmp_path, "pg_srch_kill", SEARCH, n=3)
    args = ["search", f, "--storage", pg_url, "--results-dir", tmp_path / "a", "--no-report", "--stale-after", 2]
    a = cli(args, hold_dir=hold)
    try:
        wait_for(lambda: held(hold), 120, "the first trial running", a)
        a.send_signal(signal.SIGKILL)
        a.wait()
    finally:
        kill_all({a.pid})
    killed = [t for t in _trials(pg_url, "pg_srch_kill") if t.state.name == "RUNNING"]
    assert len(killed) == 1
    (hold / "release").touch()
    b = cli(args, hold_dir=hold)
    _, err = b.communicate(timeout=300)
    assert b.returncode == 0, err
    trials = _trials(pg_url, "pg_srch_kill")
    assert not [t for t in trials if t.state.name == "RUNNING"]
    done = [t for t in trials if "finger_opt_status" in t.user_attrs]
    assert len(done) == 3
    retry = [t for t in done if t.system_attrs.get("failed_trial") == killed[0].number]
    assert len(retry) == 1 and retry[0].params == killed[0].params
    assert [t.state.name for t in trials if t.number == killed[0].number] == ["FAIL"]


def test_search_first_to_finish_waits_for_the_others(tmp_path, pg_url):
    """Two coordinators on one budget: the one with nothing left to ask waits for the trial the other
    still runs, and both write the same complete table."""
    hold = _hold(tmp_path)
    f = _file(tmp_path, "pg_srch_wait", SEARCH, n=4)

    def args(out):
        return ["search", f, "--storage", pg_url, "--results-dir", tmp_path / out, "--no-report"]

    b = cli(args("b"), hold_dir=hold)  # b holds its trial until released
    a = None
    try:
        wait_for(lambda: held(hold), 120, "b's trial running", b)
        a = cli(args("a"))  # a evaluates the other three at once
        wait_for(
            lambda: len([t for t in _trials(pg_url, "pg_srch_wait") if "finger_opt_status" in t.user_attrs]) == 3,
            120,
            "a's three trials told",
        )
        assert a.poll() is None, "a must wait for b's running trial"
        (hold / "release").touch()
        outs = [p.communicate(timeout=300) for p in (a, b)]
        assert a.returncode == 0 and b.returncode == 0, outs
    finally:
        (hold / "release").touch()
        kill_all({b.pid} | ({a.pid} if a else set()))
    import pandas as pd

    tables = [pd.read_csv(tmp_path / k / "pg_srch_wait" / "results.csv") for k in ("a", "b")]
    assert len(tables[0]) == 4
    cols = [c for c in tables[0].columns if c not in ("seconds", "worker")]
    pd.testing.assert_frame_equal(tables[0][cols], tables[1][cols])


def test_pg_timeouts_default_and_overridable(pg_url, monkeypatch):
    """A statement timeout and a connect timeout by default; libpq's own settings (the URL's query,
    PGOPTIONS) win."""
    from finger_opt.studies.backend import make_engine, pg_connect_args, storage_url

    monkeypatch.delenv("PGOPTIONS", raising=False)
    monkeypatch.delenv("PGCONNECT_TIMEOUT", raising=False)

    def show(url):
        eng = make_engine(url)
        try:
            with eng.connect() as c:
                return c.exec_driver_sql("show statement_timeout").scalar()
        finally:
            eng.dispose()

    assert show(pg_url) == "1min"
    assert pg_connect_args(storage_url(pg_url))["connect_timeout"] == 10
    assert show(pg_url + "&options=-c%20statement_timeout%3D5s") == "5s"
    assert "connect_timeout" not in pg_connect_args(storage_url(pg_url + "&connect_timeout=30"))
    monkeypatch.setenv("PGOPTIONS", "-c statement_timeout=7s")
    assert show(pg_url) == "7s"


LOWEST = {"sqlalchemy": "2.0.26", "psycopg": "3.1.8", "psycopg-binary": "3.1.8"}


@pytest.mark.slow
def test_lowest_allowed_versions(tmp_path, pg_url):
    """The lowest SQLAlchemy and psycopg that pyproject.toml allows: a sweep, a search and a connect
    timeout against the real server (SQLAlchemy 2.0 reads a bare postgresql:// as psycopg2)."""
    import tomllib

    deps = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    assert "sqlalchemy>=" + LOWEST["sqlalchemy"] in deps["dependencies"]
    assert "psycopg[binary]>=" + LOWEST["psycopg"] in deps["optional-dependencies"]["postgres"]
    venv = tmp_path / "venv"
    subprocess.run([sys.executable, "-m", "venv", str(venv)], check=True)
    py = venv / "bin" / "python"
    site = subprocess.run(
        [py, "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"],
        capture_output=True,
        text=True,
        check=True,
    ).stdout.strip()
    # everything else from this environment; these packages at their lowest versions in front of it
    Path(site, "zz_finger_opt_test.pth").write_text(sysconfig.get_paths()["purelib"] + "\n")
    r = subprocess.run(
        [py, "-m", "pip", "install", "-q", "--no-deps", *[f"{k}=={v}" for k, v in LOWEST.items()]],
        capture_output=True,
        text=True,
        check=False,
    )
    if r.returncode != 0:
        pytest.skip(f"cannot install the lowest versions here: {r.stderr.strip().splitlines()[-1:]}")
    got = subprocess.run(
        [py, "-c", "import sqlalchemy, psycopg; print(sqlalchemy.__version__, psycopg.__version__)"],
        capture_output=True,
        text=True,
        check=True,
    ).stdout.split()
    assert got == [LOWEST["sqlalchemy"], LOWEST["psycopg"]]
    e = env()
    f = _file(tmp_path, "pg_lowest", HELD_STUDY.replace("held_tendon_N", "tendon_travel_mm"))
    s = _file(tmp_path, "pg_lowest_s", SEARCH.replace("held_tendon_N", "tendon_travel_mm"), n=3)
    for args in (["sweep", f, "--storage", pg_url], ["search", s, "--storage", pg_url], ["sweep", f]):
        r = subprocess.run(
            [py, "-m", "finger_opt", *map(str, args), "--results-dir", str(tmp_path / "r"), "--no-report"],
            env=e,
            capture_output=True,
            text=True,
            timeout=300,
            check=False,
        )
        assert r.returncode == 0, (args, r.stderr)
    from test_studies_storage import silent_server

    with silent_server() as port:
        r = subprocess.run(
            [
                py,
                "-m",
                "finger_opt",
                "sweep",
                str(f),
                "--results-dir",
                str(tmp_path / "r2"),
                "--storage",
                f"postgresql://u@127.0.0.1:{port}/db?connect_timeout=2",
            ],
            env=e,
            capture_output=True,
            text=True,
            timeout=120,
            check=False,
        )
    assert r.returncode == 2 and "connection timeout expired" in one_line(r.stderr)
