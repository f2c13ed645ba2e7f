"""Sweeps under real signals and dead processes (issue 16, item 5): real processes, real signals.

Each test holds designs in evaluation with the ``held_tendon_N`` test metric
(:mod:`held_metric`): the test knows which process evaluates which design at the
moment it sends a signal, so nothing depends on timing or on who wins a race.
"""

import os
import signal
import sqlite3
import subprocess
import sys

import pytest
from faults import HELD_STUDY, ROOT, alive, cli, descendants, env, held, held_study, kill_all, one_line, wait_for


def _rows(db):
    con = sqlite3.connect(db)
    try:
        return con.execute("select idx, status, attempts, result from finger_opt_points order by idx").fetchall()
    finally:
        con.close()


def _sweep(tmp_path, name, hold, *extra):
    f = held_study(tmp_path, name)
    return f, cli(["sweep", f, "--results-dir", tmp_path / "r", "--no-report", *extra], hold_dir=hold)


@pytest.mark.parametrize(
    "sig,code,workers",
    [(signal.SIGTERM, 143, 1), (signal.SIGTERM, 143, 2), (signal.SIGINT, 130, 2), (signal.SIGHUP, 129, 1)],
)
def test_stop_signal_hands_points_back(tmp_path, sig, code, workers):
    """SIGTERM (kill, systemd, Slurm, docker stop) stops a run like Ctrl-C: points handed back, workers
    stopped, exit 128 + signal, and the rerun finishes."""
    hold = tmp_path / "hold"
    hold.mkdir()
    name = f"sig{int(sig)}w{workers}"
    f, p = _sweep(tmp_path, name, hold, "--workers", workers)
    procs = set()
    try:
        wait_for(lambda: len(held(hold)) == workers, 120, f"{workers} designs held", p)
        procs = descendants(p.pid) | {pid for _, pid in held(hold)}
        p.send_signal(sig)
        _, err = p.communicate(timeout=120)
        assert p.returncode == code, err
        line = one_line(err)
        assert line.startswith("finger-opt: ") and "rerun the same command to continue" in line
        assert ("interrupted" if sig == signal.SIGINT else signal.Signals(sig).name) in line
        rows = _rows(tmp_path / "r" / name / "study.db")
        # handed back at once, not left running for the next run's clean-up to find
        assert [r[1] for r in rows] == ["pending"] * 6
        # the workers were stopped with their coordinator
        wait_for(lambda: not [q for q in procs if alive(q)], 30, "workers gone")
        (hold / "release").touch()
        q = cli(["sweep", f, "--results-dir", tmp_path / "r", "--no-report", "--workers", workers], hold_dir=hold)
        _, err = q.communicate(timeout=300)
        assert q.returncode == 0, err
        assert [r[1] for r in _rows(tmp_path / "r" / name / "study.db")] == ["done"] * 6
    finally:
        (hold / "release").touch()
        kill_all(procs | {p.pid})


@pytest.mark.parametrize("sig", [signal.SIGKILL, signal.SIGTERM])
def test_workers_end_with_their_coordinator(tmp_path, sig):
    """A --workers 2 coordinator killed (SIGKILL) or stopped (SIGTERM) leaves no process behind: no
    worker, no multiprocessing resource tracker."""
    hold = tmp_path / "hold"
    hold.mkdir()
    _, p = _sweep(tmp_path, "orphans", hold, "--workers", 2)
    procs = set()
    try:
        wait_for(lambda: len(held(hold)) == 2, 120, "both workers evaluating", p)
        procs = descendants(p.pid)
        assert {pid for _, pid in held(hold)} <= procs
        p.send_signal(sig)
        p.communicate(timeout=120)
        # the held designs never finish: only their coordinator's death can end the workers
        wait_for(lambda: not [q for q in procs if alive(q)], 60, "every process of the run gone")
    finally:
        (hold / "release").touch()
        kill_all(procs | {p.pid})


def test_two_workers_dying_at_once(tmp_path):
    """Both workers SIGKILLed while each evaluates a design: both designs get error rows, new workers
    take over, and the run finishes with every other design evaluated once."""
    hold = tmp_path / "hold"
    hold.mkdir()
    _, p = _sweep(tmp_path, "twodie", hold, "--workers", 2)
    procs = set()
    try:
        victims = wait_for(lambda: h if len(h := held(hold)) == 2 else None, 120, "both workers evaluating", p)
        procs = descendants(p.pid)
        for _, pid in victims:
            os.kill(pid, signal.SIGKILL)
        (hold / "release").touch()
        _, err = p.communicate(timeout=300)
        assert p.returncode == 0, err
    finally:
        (hold / "release").touch()
        kill_all(procs | {p.pid})
    import json

    rows = _rows(tmp_path / "r" / "twodie" / "study.db")
    assert [r[1] for r in rows] == ["done"] * 6 and all(r[2] == 1 for r in rows)
    killed = {int(t) - 10 for t, _ in victims}
    for idx, _, _, result in rows:
        res = json.loads(result)
        if idx in killed:
            assert (
                res["status"] == "error"
                and "worker process evaluating this design died (killed by SIGKILL)" in res["reason"]
            ), res
        else:
            assert res["status"] == "ok" and res["values"]["held_tendon_N"] == 10 + idx, res


UNGUARDED = '''
import sys
from finger_opt.api import metric, run_sweep, study_from_text

print("script ran", flush=True)


@metric("twice_tendon_N", quantity="twice the tendon force", unit="N", direction="maximize",
        kinds=("finger",), doc="twice the tendon force")
def twice_tendon(design, arg):
    return 2.0 * design.data["tendon_N"]


study = study_from_text("""{study}""")
out = run_sweep(study, sys.argv[1], workers=2, progress=False, views=False)
print("sweep done:", out.counts["done"], "of", study.n_points, flush=True)
'''


def test_unguarded_script_with_workers(tmp_path):
    """``run_sweep(..., workers=2)`` pasted into a script without the ``__main__`` guard, with a metric
    the script defines: it works, and the sweep runs once."""
    study = HELD_STUDY.format(name="unguarded", problem=ROOT / "problems" / "aukes2014_pinch.yaml").replace(
        "held_tendon_N", "twice_tendon_N"
    )
    script = tmp_path / "my_sweep.py"
    script.write_text(UNGUARDED.format(study=study))
    r = subprocess.run(
        [sys.executable, str(script), str(tmp_path / "r")],
        env=env(),
        capture_output=True,
        text=True,
        timeout=300,
        check=False,
    )
    assert r.returncode == 0, r.stderr
    assert r.stdout.count("sweep done: 6 of 6") == 1, r.stdout
    import pandas as pd

    t = pd.read_csv(tmp_path / "r" / "unguarded" / "results.csv")
    assert (t["status"] == "ok").all(), t["reason"].tolist()
    assert (t["twice_tendon_N"] == 2 * t["tendon_N"]).all()
