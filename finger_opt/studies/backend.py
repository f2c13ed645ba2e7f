"""Opening a study's database: URLs, drivers, timeouts, damaged files and one-line errors.

Sweeps (:mod:`.storage`) and searches (:mod:`.search`, Optuna's RDB storage) keep
their state in the same kinds of database, so both open it through here:

- :func:`storage_url` accepts ``sqlite:///PATH`` and ``postgresql://…`` only, and
  always drives PostgreSQL with psycopg 3 (``postgresql+psycopg``: SQLAlchemy 2.0
  reads a bare ``postgresql://`` as psycopg2, which the ``postgres`` extra does not
  install).
- PostgreSQL connections get a connect timeout, a statement timeout and TCP
  keepalives by default (:data:`PG_DEFAULTS`), so a server that accepts the
  connection but never answers, or one that vanishes mid-run, ends the run with
  one line instead of hanging it.  libpq's own settings win: the URL's query
  (``?connect_timeout=30``, ``?options=-c statement_timeout=5min``) or the
  ``PGCONNECT_TIMEOUT`` / ``PGOPTIONS`` environment variables.
- An SQLite file is checked before use (:func:`sqlite_problem`: header and
  ``PRAGMA quick_check``); a damaged one is refused with what to do, and
  ``--restart`` moves it aside (:func:`move_aside`) instead of failing on it.
  SQLite runs in WAL mode with a bounded log (:data:`SQLITE_PRAGMAS`).
- :func:`storage_errors` turns what the database raises during a run (a full
  disk, a lost server, a statement timeout, a cell that is not JSON) into one
  :class:`StorageError` line naming the file or the URL (exit status 2).
"""

from __future__ import annotations

import json
import logging
import os
import sqlite3
import time
from contextlib import contextmanager
from pathlib import Path

import sqlalchemy as sa

from ..errors import ConfigError

log = logging.getLogger("finger_opt.studies")

# libpq parameters finger-opt sets unless the URL or the environment sets them.
PG_DEFAULTS = {
    "connect_timeout": 10,  # s: a server that never answers the handshake
    "options": "-c statement_timeout=60s",  # no single statement may hang a run
    "keepalives": 1,
    "keepalives_idle": 30,  # a server or network lost mid-run: ~1 min
    "keepalives_interval": 10,
    "keepalives_count": 3,
}
_PG_ENV = {"connect_timeout": "PGCONNECT_TIMEOUT", "options": "PGOPTIONS"}
SQLITE_BUSY_TIMEOUT_S = 60
# WAL mode, with the log checkpointed every 256 pages (1 MiB of 4 KiB pages) and truncated back to
# 1 MiB after a checkpoint: a sweep's log stays about 1 MiB, however many points it stores.
SQLITE_PRAGMAS = (
    "PRAGMA journal_mode=WAL",
    "PRAGMA synchronous=NORMAL",
    "PRAGMA wal_autocheckpoint=256",
    f"PRAGMA journal_size_limit={1 << 20}",
)
_SQLITE_HEADER = b"SQLite format 3\x00"
_DRIVERS = {
    "sqlite": "sqlite",
    "sqlite+pysqlite": "sqlite",
    "postgresql": "postgresql",
    "postgresql+psycopg": "postgresql",
}


class StorageError(ConfigError):
    """The storage cannot be used (unreachable, damaged, full): one line, exit status 2.

    ``path`` is the database file or the URL without its password.
    """


def _one_line(msg) -> str:
    return " ".join(str(msg).split())


def masked(url) -> str:
    """The URL without its password (for files and messages)."""
    try:
        return sa.engine.make_url(url).render_as_string(hide_password=True)
    except Exception:  # noqa: BLE001 — not an SQLAlchemy URL; shown as given
        return str(url)


def storage_url(url: str) -> sa.engine.URL:
    """The validated URL of a study storage, PostgreSQL driven by psycopg 3.

    Raises
    ------
    ConfigError
        For anything but ``sqlite:///PATH`` and ``postgresql[+psycopg]://…``, and for a
        PostgreSQL URL without the ``postgres`` extra installed.
    """
    try:
        u = sa.engine.make_url(url)
    except Exception:  # noqa: BLE001 — SQLAlchemy's ArgumentError, or not a string
        u = None
    kind = _DRIVERS.get(u.drivername) if u is not None else None
    if kind is None:
        hint = (
            " (finger-opt drives PostgreSQL with psycopg 3: postgresql:// or postgresql+psycopg://)"
            if u is not None and u.drivername.startswith("postgresql+")
            else ""
        )
        raise ConfigError(
            "--storage", f"must be a postgresql://USER@HOST/DB or sqlite:///PATH URL, got {masked(url)!r}{hint}"
        )
    if kind == "sqlite":
        if not u.database or u.database == ":memory:" or u.database.startswith("file:"):
            raise ConfigError("--storage", f"an SQLite storage needs a file: sqlite:///PATH, got {url!r}")
        return u
    try:
        import psycopg  # noqa: F401
    except ImportError:
        raise ConfigError(
            "--storage",
            "a postgresql:// storage needs the psycopg driver, which is not "
            "installed: pip install 'finger-opt[postgres]'",
        ) from None
    return u.set(drivername="postgresql+psycopg")


def sqlite_path(url) -> Path | None:
    """The file of an SQLite URL (None for PostgreSQL)."""
    u = url if isinstance(url, sa.engine.URL) else storage_url(url)
    return Path(u.database) if _DRIVERS[u.drivername] == "sqlite" else None


def pg_connect_args(u: sa.engine.URL) -> dict:
    """:data:`PG_DEFAULTS` less what the URL's query or libpq's environment variables set."""
    return {
        k: v for k, v in PG_DEFAULTS.items() if k not in u.query and not (k in _PG_ENV and os.environ.get(_PG_ENV[k]))
    }


def engine_kwargs(u: sa.engine.URL) -> dict:
    """``create_engine`` keyword arguments for a validated URL (also given to Optuna's RDBStorage)."""
    if _DRIVERS[u.drivername] == "sqlite":
        return {"connect_args": {"timeout": SQLITE_BUSY_TIMEOUT_S}}
    return {"connect_args": pg_connect_args(u), "pool_pre_ping": True}


def make_engine(url) -> sa.Engine:
    """An engine for a study storage URL.

    SQLite gets real transactions (``BEGIN IMMEDIATE``: one writer at a time, no
    upgrade deadlocks), a busy timeout and :data:`SQLITE_PRAGMAS`; PostgreSQL gets
    :func:`pg_connect_args`.
    """
    u = url if isinstance(url, sa.engine.URL) else storage_url(url)
    eng = sa.create_engine(u, **engine_kwargs(u))
    if _DRIVERS[u.drivername] == "sqlite":

        @sa.event.listens_for(eng, "connect")
        def _connect(dbapi_conn, _record):
            # let SQLAlchemy, not pysqlite, decide when transactions begin
            dbapi_conn.isolation_level = None
            # WAL + NORMAL: every commit is atomic and survives a killed process; only a power
            # loss may drop the last commits (those points are then evaluated again)
            for pragma in SQLITE_PRAGMAS:
                dbapi_conn.execute(pragma)

        @sa.event.listens_for(eng, "begin")
        def _begin(conn):
            conn.exec_driver_sql("BEGIN IMMEDIATE")

    return eng


# ---- damaged SQLite files -------------------------------------------------------------------------
def sqlite_problem(path: Path) -> str | None:
    """What is wrong with the SQLite file ``path``, or None when it is sound, empty or absent.

    SQLite itself creates an empty file on its first connection, so an empty file is a store
    that was never written (a run stopped at once), not a damaged one.
    """
    path = Path(path)
    if not path.exists():
        return None
    if path.is_dir():
        return "is a directory, not an SQLite file"
    try:
        with open(path, "rb") as fh:
            head = fh.read(len(_SQLITE_HEADER))
    except OSError as exc:
        return f"cannot be read ({exc.strerror})"
    if not head:
        return None
    if head != _SQLITE_HEADER:
        return "is not an SQLite database (its header is not SQLite's)"
    con = None
    try:
        con = sqlite3.connect(str(path), timeout=SQLITE_BUSY_TIMEOUT_S)
        rows = con.execute("PRAGMA quick_check").fetchall()
    except sqlite3.DatabaseError as exc:
        return f"is damaged ({_one_line(exc)})"
    finally:
        if con is not None:
            con.close()
    if rows != [("ok",)]:
        return f"is damaged ({_one_line(rows[0][0])}{'; …' if len(rows) > 1 else ''})"
    return None


def move_aside(path: Path) -> Path:
    """Rename a damaged SQLite file (and its -wal, -shm, -journal files) to ``NAME.damaged-STAMP``."""
    path = Path(path)
    stamp = time.strftime("%Y%m%d-%H%M%S")
    dest = path.with_name(f"{path.name}.damaged-{stamp}")
    k = 1
    while dest.exists():
        k += 1
        dest = path.with_name(f"{path.name}.damaged-{stamp}-{k}")
    os.replace(path, dest)
    for suffix in ("-wal", "-shm", "-journal"):
        side = path.with_name(path.name + suffix)
        if side.exists():
            os.replace(side, dest.with_name(dest.name + suffix))
    return dest


def damaged_hint(url) -> str:
    """What to do about a damaged store (for messages)."""
    if sqlite_path(url) is not None:
        return "rerun with --restart to move it aside and start over"
    return "rerun with --restart to discard the stored study"


def check_sqlite(url, restart: bool) -> None:
    """Refuse a damaged SQLite store, or with ``restart`` move it aside (and say where)."""
    path = sqlite_path(url)
    if path is None:
        return
    problem = sqlite_problem(path)
    if problem is None:
        return
    if not restart:
        raise StorageError(str(path), f"{problem}; {damaged_hint(url)}")
    dest = move_aside(path)
    log.warning(f"{path} {problem}: moved it aside to {dest}; starting a new store")


# ---- errors during a run --------------------------------------------------------------------------
def _explain(exc: BaseException, url) -> tuple[str, str]:
    """``(where, message)`` of a database error, for one line."""
    path = sqlite_path(url)
    where = str(path) if path is not None else masked(url)
    if isinstance(exc, json.JSONDecodeError):
        return where, f"holds a value that is not valid JSON ({exc.msg}): the store is damaged; {damaged_hint(url)}"
    orig = getattr(exc, "orig", None) or exc
    text = _one_line(orig).split(" [SQL:")[0]
    low = text.lower()
    if path is not None:
        if "disk is full" in low or "disk i/o error" in low or "no space" in low:
            return where, (
                f"{text}: the disk is full or failing; free space and rerun the same command "
                "to continue (finished points are kept)"
            )
        if "not a database" in low or "malformed" in low:
            return where, f"{text}; {damaged_hint(url)}"
        if "locked" in low:
            return where, f"{text} (another process held it for {SQLITE_BUSY_TIMEOUT_S} s)"
        if "unable to open" in low:
            return where, f"{text} (does its folder exist, and may this user write there?)"
        return where, text
    if "timeout" in low and ("connect" in low or "connection" in low):
        return where, f"cannot reach the server: {text} (change the limit with ?connect_timeout=S in the URL)"
    if "statement timeout" in low or "canceling statement" in low:
        return where, f"{text} (statement_timeout; change it with ?options=-c statement_timeout=S in the URL)"
    return where, text


@contextmanager
def storage_errors(url, opening: bool = False):
    """Re-raise database errors (and JSON that does not parse) as one-line :class:`StorageError`.

    ``opening``: the errors of opening a server's database read ``--storage: cannot open URL: …``.
    """
    try:
        yield
    except (sa.exc.DBAPIError, sqlite3.DatabaseError, json.JSONDecodeError) as exc:
        where, message = _explain(exc, url)
        if opening and sqlite_path(url) is None:
            raise StorageError("--storage", f"cannot open {where}: {message}") from None
        raise StorageError(where, message) from None
