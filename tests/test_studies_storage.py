"""Study stores that are damaged, full, unreachable or misnamed (issue 16, items 3, 4, 7).

Every failure is one line on stderr naming the file or URL and what to do, with
exit status 2, and ``--restart`` recovers a damaged store.  Disk-full tests use
a real small filesystem (a tmpfs, when this user may mount one) or else a real
file-size limit (RLIMIT_FSIZE) on the real process.
"""

import os
import resource
import shutil
import signal
import socket
import sqlite3
import subprocess
import sys
import threading
from contextlib import contextmanager
from pathlib import Path

import pandas as pd
import pytest
from faults import ROOT, env, one_line

from finger_opt.cli import main

SWEEP = """
name: {name}
problem: {problem}
parameters:
  - {{path: beta1, values: [0.5, 0.6, 0.7, 0.8, 0.9]}}
  - {{path: tendon_N, values: [15, 25]}}
metrics: [tendon_travel_mm]
report: {{designs: false}}
"""


def _study(tmp_path, name="st", **fmt):
    f = tmp_path / f"{name}.yaml"
    f.write_text(SWEEP.format(name=name, problem=ROOT / "problems" / "aukes2014_pinch.yaml", **fmt))
    return f


def _run(capsys, *args):
    code = main([str(a) for a in args])
    cap = capsys.readouterr()
    return code, cap.out, cap.err


# ---- item 4: a damaged SQLite store ----------------------------------------------------------------
def _truncate(db):
    with open(db, "r+b") as fh:
        fh.truncate(db.stat().st_size // 2)


def _garbage_header(db):
    with open(db, "r+b") as fh:
        fh.write(os.urandom(100))


def _garbage_page(db):
    with open(db, "r+b") as fh:
        fh.seek(4096)  # page 2 on: the tables' b-trees
        fh.write(b"\xa5" * (db.stat().st_size - 4096))


def _text_file(db):
    db.write_text("this is not a database\n")


def _sql(statement):
    def corrupt(db):
        con = sqlite3.connect(db)
        con.execute(statement)
        con.commit()
        con.close()

    return corrupt


CORRUPTIONS = {
    "truncated": _truncate,
    "garbage header": _garbage_header,
    "garbage pages": _garbage_page,
    "text file": _text_file,
    "result not JSON": _sql("update finger_opt_points set result = '{not json' where idx = 3"),
    "params not JSON": _sql("update finger_opt_points set params = '[1, ' where idx = 4"),
    "result not a result": _sql("update finger_opt_points set result = '[]' where idx = 5"),
    "unknown status": _sql("update finger_opt_points set status = 'bogus' where idx = 6"),
}


@pytest.mark.parametrize("how", list(CORRUPTIONS))
def test_damaged_store_one_line_then_restart(tmp_path, capsys, how):
    f = _study(tmp_path)
    assert _run(capsys, "sweep", f, "--results-dir", tmp_path / "r", "--no-report")[0] == 0
    db = tmp_path / "r" / "st" / "study.db"
    assert not db.with_name("study.db-wal").exists()  # checkpointed: the file holds everything
    CORRUPTIONS[how](db)
    code, _, err = _run(capsys, "sweep", f, "--results-dir", tmp_path / "r", "--no-report")
    assert code == 2, err
    line = one_line(err)
    assert line.startswith(f"finger-opt: {db}: ") and "--restart" in line, line
    # --restart recovers it: a file SQLite cannot read is moved aside (and the message says where)
    code, _, err = _run(capsys, "sweep", f, "--results-dir", tmp_path / "r", "--no-report", "--restart")
    assert code == 0, err
    aside = sorted(db.parent.glob("study.db.damaged-*"))
    if how in ("truncated", "garbage header", "garbage pages", "text file"):
        assert len(aside) == 1 and f"moved it aside to {aside[0]}" in err
    else:
        assert not aside
    t = pd.read_csv(db.parent / "results.csv")
    assert len(t) == 10 and (t["status"] == "ok").all()


def test_damaged_search_store(tmp_path, capsys):
    """A search's store (Optuna's tables in the same study.db) is checked the same way."""
    f = _study(tmp_path, "srch")
    f.write_text(
        f.read_text() + "objectives: {tendon_travel_mm: minimize}\nsearch:\n  parameters:\n"
        "    - {path: beta1, low: 0.4, high: 1.1}\n  sampler: random\n  n_trials: 3\n"
    )
    args = ["search", f, "--results-dir", tmp_path / "r", "--no-report"]
    assert _run(capsys, *args)[0] == 0
    db = tmp_path / "r" / "srch" / "study.db"
    _garbage_page(db)
    code, _, err = _run(capsys, *args)
    assert code == 2 and one_line(err).startswith(f"finger-opt: {db}: is damaged"), err
    code, _, err = _run(capsys, *args, "--restart")
    assert code == 0, err
    assert "moved it aside to" in err and len(pd.read_csv(db.parent / "results.csv")) == 3


@pytest.mark.parametrize("how", ["empty file", "dropped table"])
def test_rebuilt_store_is_announced(tmp_path, capsys, how):
    """An empty store file or a dropped table is rebuilt, and the run says so (its designs are redone)."""
    f = _study(tmp_path)
    assert _run(capsys, "sweep", f, "--results-dir", tmp_path / "r", "--no-report")[0] == 0
    db = tmp_path / "r" / "st" / "study.db"
    if how == "empty file":
        db.write_bytes(b"")
    else:
        _sql("drop table finger_opt_points")(db)
    code, out, err = _run(capsys, "sweep", f, "--results-dir", tmp_path / "r", "--no-report")
    assert code == 0, err
    assert "the store holds 0 finished designs, but results.parquet of an earlier run lists 10" in one_line(err)
    assert "10 points evaluated by this run" in out


# ---- item 3: storage URLs that do not work ----------------------------------------------------------
@pytest.mark.parametrize(
    "url,needle",
    [
        (
            "postgresqlfoo://x",
            "--storage: must be a postgresql://USER@HOST/DB or sqlite:///PATH URL, got 'postgresqlfoo://x'",
        ),
        ("postgresql+psycopg2://u@h/db", "finger-opt drives PostgreSQL with psycopg 3"),
        ("sqlite:///", "--storage: an SQLite storage needs a file"),
        ("not a url", "--storage: must be a postgresql://"),
    ],
)
def test_bad_storage_urls(tmp_path, capsys, url, needle):
    f = _study(tmp_path)
    for cmd in ("sweep", "search"):
        code, _, err = _run(capsys, cmd, f, "--results-dir", tmp_path / "r", "--storage", url)
        assert code == 2 and needle in one_line(err), err
    assert not (tmp_path / "r").exists()


def test_sqlite_storage_that_is_not_a_database(tmp_path, capsys):
    f = _study(tmp_path)
    notes = tmp_path / "notes.txt"
    notes.write_text("my notes\n")
    code, _, err = _run(capsys, "sweep", f, "--results-dir", tmp_path / "r", "--storage", f"sqlite:///{notes}")
    assert code == 2
    assert one_line(err) == (
        f"finger-opt: {notes}: is not an SQLite database (its header is not SQLite's); "
        "rerun with --restart to move it aside and start over"
    )
    assert notes.read_text() == "my notes\n" and not (tmp_path / "r").exists()


def test_postgres_without_the_extra(tmp_path):
    """Without psycopg (the postgres extra), a postgresql:// storage is one line naming the extra."""
    f = _study(tmp_path)
    code = "import sys; sys.modules['psycopg'] = None\nfrom finger_opt.cli import main; sys.exit(main(sys.argv[1:]))"
    for cmd in ("sweep", "search"):
        r = subprocess.run(
            [
                sys.executable,
                "-c",
                code,
                cmd,
                str(f),
                "--results-dir",
                str(tmp_path / "r"),
                "--storage",
                "postgresql://u@db-host/finger",
            ],
            env=env(),
            capture_output=True,
            text=True,
            timeout=120,
            check=False,
        )
        assert r.returncode == 2
        assert one_line(r.stderr) == (
            "finger-opt: --storage: a postgresql:// storage needs the psycopg driver, "
            "which is not installed: pip install 'finger-opt[postgres]'"
        )


@contextmanager
def silent_server():
    """A real TCP server that accepts connections and never says a word."""
    srv = socket.socket()
    srv.bind(("127.0.0.1", 0))
    srv.listen(16)
    held, stop = [], threading.Event()

    def serve():
        srv.settimeout(0.2)
        while not stop.is_set():
            try:
                held.append(srv.accept()[0])
            except TimeoutError:
                pass

    t = threading.Thread(target=serve, daemon=True)
    t.start()
    try:
        yield srv.getsockname()[1]
    finally:
        stop.set()
        t.join()
        for c in held:
            c.close()
        srv.close()


@pytest.mark.parametrize(
    "cmd,query,environ", [("sweep", "?connect_timeout=2", {}), ("search", "", {"PGCONNECT_TIMEOUT": "2"})]
)
def test_server_that_never_answers(tmp_path, cmd, query, environ):
    """A port that accepts TCP but never answers: the connect timeout (default 10 s; here 2 s from the
    URL or libpq's environment) ends the run with one line, for a sweep and a search."""
    pytest.importorskip("psycopg")
    f = _study(tmp_path)
    f.write_text(
        f.read_text() + "objectives: {tendon_travel_mm: minimize}\nsearch:\n  parameters:\n"
        "    - {path: beta1, low: 0.4, high: 1.1}\n  n_trials: 3\n"
    )
    with silent_server() as port:
        r = subprocess.run(
            [
                sys.executable,
                "-m",
                "finger_opt",
                cmd,
                str(f),
                "--results-dir",
                str(tmp_path / "r"),
                "--storage",
                f"postgresql://u@127.0.0.1:{port}/db{query}",
            ],
            env=env(**environ),
            capture_output=True,
            text=True,
            timeout=120,
            check=False,
        )
    assert r.returncode == 2
    line = one_line(r.stderr)
    assert line.startswith(f"finger-opt: --storage: cannot open postgresql://u@127.0.0.1:{port}/db")
    assert "connection timeout expired" in line and "?connect_timeout=S" in line
    assert not (tmp_path / "r").exists()


# ---- item 7: a full disk -----------------------------------------------------------------------------
def _mount_tmpfs(where: Path, size: int) -> bool:
    if os.geteuid() != 0 or shutil.which("mount") is None:
        return False
    where.mkdir(parents=True, exist_ok=True)
    r = subprocess.run(
        ["mount", "-t", "tmpfs", "-o", f"size={size}", "tmpfs", str(where)], capture_output=True, check=False
    )
    return r.returncode == 0


def _fill(where: Path, leave: int) -> Path:
    """Fill the filesystem at ``where`` up, then free ``leave`` bytes."""
    filler = where / "filler"
    with open(filler, "wb", buffering=0) as fh:
        for chunk in (65536, 512):
            try:
                while fh.write(b"\0" * chunk):
                    pass
            except OSError:
                pass
    size = filler.stat().st_size
    os.truncate(filler, max(size - leave, 0))
    return filler


@pytest.fixture
def small_disk(tmp_path):
    """``(folder, mode)``: a real 8 MiB tmpfs (mode 'tmpfs'), or a plain folder whose writers run
    under a file-size limit (mode 'fsize') where this user may not mount."""
    mnt = tmp_path / "disk"
    if _mount_tmpfs(mnt, 8 << 20):
        try:
            yield mnt, "tmpfs"
        finally:
            subprocess.run(["umount", "-l", str(mnt)], capture_output=True, check=False)
    else:
        mnt.mkdir()
        yield mnt, "fsize"


def _limited(mode, limit):
    """preexec_fn of a process whose every file stays under ``limit`` bytes (mode 'fsize')."""
    if mode != "fsize":
        return None

    def pre():
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)  # a write past the limit fails with EFBIG instead
        resource.setrlimit(resource.RLIMIT_FSIZE, (limit, limit))

    return pre


def _cli(args, mode, limit=None):
    return subprocess.run(
        [sys.executable, "-m", "finger_opt", *map(str, args)],
        env=env(),
        capture_output=True,
        text=True,
        timeout=300,
        preexec_fn=_limited(mode, limit),
        check=False,
    )


# free bytes left on the tmpfs: measured, they run out while opening the store (24 kB), writing
# study.yaml (80 kB), and about 11 and 53 points into the sweep (400 kB, 1.1 MB)
@pytest.mark.parametrize("room", [24_000, 80_000, 400_000, 1_100_000])
def test_disk_full_during_a_sweep(tmp_path, small_disk, room):
    """The disk fills while the sweep runs: one line with the path, exit 2, whatever was being written;
    the store stays consistent, and once there is room the rerun finishes every point once."""
    disk, mode = small_disk
    f = tmp_path / "big.yaml"
    f.write_text(
        SWEEP.format(name="full", problem=ROOT / "problems" / "aukes2014_pinch.yaml").replace(
            "values: [15, 25]", "start: 10, stop: 40, count: 60"
        )
    )
    filler = _fill(disk, room) if mode == "tmpfs" else None
    # (with a file-size limit instead, half the room: the write-ahead log alone grows to ~1 MiB)
    r = _cli(["sweep", f, "--results-dir", disk / "r", "--no-report"], mode, limit=room // 2)
    assert r.returncode == 2, (r.stdout, r.stderr)
    line = one_line(r.stderr)
    assert line.startswith(f"finger-opt: {disk}/r/full/"), line
    assert any(s in line for s in ("No space left on device", "disk is full", "File too large", "disk I/O error"))
    if filler is not None:
        filler.unlink()
    db = disk / "r" / "full" / "study.db"

    def stored():
        try:
            con = sqlite3.connect(db)
            try:
                return dict(con.execute("select idx, result from finger_opt_points where status = 'done'"))
            finally:
                con.close()
        except sqlite3.Error:  # the disk filled before the table was there
            return {}

    before = stored()
    r = _cli(["sweep", f, "--results-dir", disk / "r", "--no-report"], mode, limit=1 << 30)
    assert r.returncode == 0, r.stderr
    con = sqlite3.connect(db)
    attempts = dict(con.execute("select idx, attempts from finger_opt_points where status = 'done'"))
    con.close()
    after = stored()
    assert len(after) == 300
    # what was stored before the disk filled was kept, not evaluated again
    assert all(after[i] == res and attempts[i] == 1 for i, res in before.items())
    assert len(pd.read_csv(disk / "r" / "full" / "results.csv")) == 300


def test_disk_full_at_the_report(tmp_path, small_disk, capsys):
    """The report stage on a full disk: one line naming the file it could not write, exit 2."""
    disk, mode = small_disk
    f = _study(tmp_path)
    assert _run(capsys, "sweep", f, "--results-dir", disk / "r", "--no-report")[0] == 0
    filler = _fill(disk, 0) if mode == "tmpfs" else None
    r = _cli(["report", disk / "r" / "st"], mode, limit=4096)
    assert r.returncode == 2, (r.stdout, r.stderr)
    line = one_line(r.stderr)
    assert line.startswith(f"finger-opt: {disk}/r/st/"), line
    assert ("No space left on device" if mode == "tmpfs" else "File too large") in line
    if filler is not None:
        filler.unlink()


def test_wal_stays_bounded(tmp_path):
    """A 400-point sweep: SQLite's write-ahead log stays near its 1 MiB limit (was: 2 MB after 103
    points, growing to the 4 MiB of SQLite's default checkpoint)."""
    import sqlalchemy as sa

    from finger_opt.studies.spec import study_from_text
    from finger_opt.studies.sweep import run_sweep

    text = SWEEP.format(name="wal", problem=ROOT / "problems" / "aukes2014_pinch.yaml").replace(
        "values: [15, 25]", "start: 10, stop: 40, count: 80"
    )
    wal = tmp_path / "wal" / "study.db-wal"
    sizes = []

    def after_commit(conn):
        if wal.exists():
            sizes.append(wal.stat().st_size)

    sa.event.listen(sa.engine.Engine, "commit", after_commit)
    try:
        out = run_sweep(study_from_text(text), tmp_path, progress=False, views=False)
    finally:
        sa.event.remove(sa.engine.Engine, "commit", after_commit)
    assert out.counts["done"] == 400 and len(sizes) >= 400
    print(f"WAL over a 400-point sweep: max {max(sizes) / 1024:.0f} KiB over {len(sizes)} commits")
    assert max(sizes) < 1.25 * (1 << 20)
