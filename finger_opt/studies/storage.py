"""Where a sweep keeps its points: a work queue in SQLite (local) or PostgreSQL (many machines).

Why not Optuna's GridSampler: with several workers on one study it hands the
same grid point to more than one of them, and a killed worker's trial stays
RUNNING.  A sweep needs *every point exactly once*, so its points live in one
table (SQLAlchemy Core, so the same code serves SQLite and PostgreSQL):

``finger_opt_points(study, idx, hash, params, status, worker, heartbeat, attempts, result)``

- Points are inserted with ``ON CONFLICT DO NOTHING``: every worker inserts the
  whole grid at start, and each point exists once whoever came first.
- A worker *claims* a point in one statement: on PostgreSQL
  ``UPDATE … WHERE idx = (SELECT … FOR UPDATE SKIP LOCKED LIMIT 1)``, so two
  workers never get the same row; on SQLite inside ``BEGIN IMMEDIATE`` (one
  writer at a time; the default local store is also guarded by a lock file,
  so only one coordinator uses it).
- While evaluating, the worker refreshes ``heartbeat``; a point whose worker
  went silent for ``stale_after`` seconds (killed with SIGKILL, machine lost)
  becomes claimable again.  A clean stop (Ctrl-C) hands its points back at once.
- ``complete`` stores the result only if the point is not already done, so a
  result is never written twice.

Times are the workers' wall clocks (``time.time()``); machines sharing a
PostgreSQL study should keep their clocks within a fraction of ``stale_after``.
"""

from __future__ import annotations

import json
import random
import time

import sqlalchemy as sa

from ..errors import ConfigError

_META = sa.MetaData()
STUDIES = sa.Table(
    "finger_opt_studies", _META,
    sa.Column("name", sa.String(200), primary_key=True),
    sa.Column("config_hash", sa.String(64), nullable=False),
    sa.Column("config", sa.Text, nullable=False),
    sa.Column("created", sa.Float, nullable=False),
)
POINTS = sa.Table(
    "finger_opt_points", _META,
    sa.Column("study", sa.String(200), primary_key=True),
    sa.Column("idx", sa.Integer, primary_key=True),
    sa.Column("hash", sa.String(64), nullable=False),
    sa.Column("params", sa.Text, nullable=False),
    sa.Column("status", sa.String(16), nullable=False, server_default="pending"),
    sa.Column("worker", sa.String(200)),
    sa.Column("heartbeat", sa.Float),
    sa.Column("attempts", sa.Integer, nullable=False, server_default="0"),
    sa.Column("result", sa.Text),
    sa.Index("finger_opt_points_claim", "study", "status"),
)


def make_engine(url: str) -> sa.Engine:
    """An engine for ``url``; SQLite gets real transactions (``BEGIN IMMEDIATE``) and a busy timeout."""
    if url.startswith("sqlite"):
        eng = sa.create_engine(url, connect_args={"timeout": 60})

        @sa.event.listens_for(eng, "connect")
        def _connect(dbapi_conn, _record):
            # let SQLAlchemy, not pysqlite, decide when transactions begin
            dbapi_conn.isolation_level = None
            dbapi_conn.execute("PRAGMA journal_mode=WAL")
            # WAL + NORMAL: every commit is atomic and survives a killed process; only a power
            # loss may drop the last commits (those points are then evaluated again)
            dbapi_conn.execute("PRAGMA synchronous=NORMAL")

        @sa.event.listens_for(eng, "begin")
        def _begin(conn):
            conn.exec_driver_sql("BEGIN IMMEDIATE")
        return eng
    if url.startswith("postgresql"):
        return sa.create_engine(url, pool_pre_ping=True)
    raise ConfigError("--storage", f"must be a sqlite:/// or postgresql:// URL, got {url!r}")


def _one_line(msg) -> str:
    return " ".join(str(msg).split())


def _masked(url: str) -> str:
    try:
        return sa.engine.make_url(url).render_as_string(hide_password=True)
    except Exception:      # noqa: BLE001
        return url


def _insert(dialect: str):
    if dialect == "postgresql":
        from sqlalchemy.dialects.postgresql import insert
    else:
        from sqlalchemy.dialects.sqlite import insert
    return insert


class PointStore:
    """The points of one sweep in a database.

    Parameters
    ----------
    url : str
        SQLAlchemy URL (``sqlite:///…`` or ``postgresql://…``).
    study : str
        The sweep's name.
    config_hash : str
        Hash of the resolved sweep; a different sweep under the same name is refused.
    config : dict
        The resolved sweep (stored for ``finger-opt report`` and other machines).
    stale_after : float
        Seconds without a heartbeat after which a running point is claimable again.
    restart : bool
        Discard the stored sweep of this name first.
    """

    def __init__(self, url: str, study: str, config_hash: str, config: dict, stale_after: float = 60.0,
                 restart: bool = False):
        self.url = url
        self.study = study
        self.stale_after = float(stale_after)
        self._claim_stmt = None
        self.engine = make_engine(url)
        self.dialect = self.engine.dialect.name
        for attempt in range(6):
            try:
                _META.create_all(self.engine, checkfirst=True)
                break
            except (sa.exc.IntegrityError, sa.exc.ProgrammingError):
                # two workers creating the tables at the same moment (PostgreSQL): the loser retries
                if attempt == 5:
                    raise
                time.sleep(0.2 + random.random())
            except sa.exc.OperationalError as exc:
                raise ConfigError("--storage", f"cannot open {_masked(url)}: {_one_line(exc.orig)}") from None
        ins = _insert(self.dialect)
        with self.engine.begin() as c:
            if restart:
                c.execute(POINTS.delete().where(POINTS.c.study == study))
                c.execute(STUDIES.delete().where(STUDIES.c.name == study))
            c.execute(ins(STUDIES).values(name=study, config_hash=config_hash, config=json.dumps(config),
                                          created=time.time()).on_conflict_do_nothing())
            row = c.execute(sa.select(STUDIES.c.config_hash).where(STUDIES.c.name == study)).one()
        if row.config_hash != config_hash:
            raise ConfigError("name", f"the storage already holds a different sweep named {study!r} "
                                      "(its file or base problem changed); rename it, or rerun with --restart "
                                      "to discard the stored results")

    # ---- points ---------------------------------------------------------------------------------
    def add_points(self, rows) -> int:
        """Insert ``(idx, hash, params_dict)`` rows that are not there yet; returns how many were new."""
        ins = _insert(self.dialect)
        rows = [{"study": self.study, "idx": int(i), "hash": h, "params": json.dumps(p), "status": "pending",
                 "attempts": 0} for i, h, p in rows]
        new = 0
        with self.engine.begin() as c:
            before = c.execute(sa.select(sa.func.count()).select_from(POINTS)
                               .where(POINTS.c.study == self.study)).scalar()
            for k in range(0, len(rows), 500):
                c.execute(ins(POINTS).on_conflict_do_nothing(), rows[k:k + 500])
            after = c.execute(sa.select(sa.func.count()).select_from(POINTS)
                              .where(POINTS.c.study == self.study)).scalar()
            new = after - before
        return int(new)

    def claim(self, worker: str):
        """Take one claimable point: ``(idx, params)``, or None when there is none."""
        with self.engine.begin() as c:
            return self._claim(c, worker)

    def complete_and_claim(self, worker: str, idx: int, result: dict):
        """:meth:`complete` and :meth:`claim` in one transaction (one commit per point)."""
        with self.engine.begin() as c:
            self._complete(c, worker, idx, result)
            return self._claim(c, worker)

    def _claim_statement(self):
        """The claim UPDATE, built once with bound parameters (it runs once per point)."""
        stale = sa.bindparam("stale", type_=sa.Float)
        claimable = sa.and_(POINTS.c.study == sa.bindparam("study_", type_=sa.String),
                            sa.or_(POINTS.c.status == "pending",
                                   sa.and_(POINTS.c.status == "running", POINTS.c.heartbeat < stale)))
        pick = sa.select(POINTS.c.idx).where(claimable).order_by(POINTS.c.idx).limit(1)
        if self.dialect == "postgresql":
            pick = pick.with_for_update(skip_locked=True)
        return (POINTS.update()
                .where(POINTS.c.idx == pick.scalar_subquery(), claimable)
                .values(status="running", worker=sa.bindparam("worker_", type_=sa.String),
                        heartbeat=sa.bindparam("now", type_=sa.Float), attempts=POINTS.c.attempts + 1)
                .returning(POINTS.c.idx, POINTS.c.params))

    def _claim(self, c, worker: str):
        if self._claim_stmt is None:
            self._claim_stmt = self._claim_statement()
        now = time.time()
        row = c.execute(self._claim_stmt, {"study_": self.study, "stale": now - self.stale_after,
                                           "worker_": worker, "now": now}).first()
        return None if row is None else (int(row.idx), json.loads(row.params))

    def _update_running(self, owner: str, indices, values: dict) -> None:
        """Set ``values`` on those of ``indices`` (None: all) that worker ``owner`` is still running."""
        where = [POINTS.c.study == self.study, POINTS.c.worker == owner, POINTS.c.status == "running"]
        if indices is not None:
            indices = [int(i) for i in indices]
            if not indices:
                return
            where.append(POINTS.c.idx.in_(indices))
        with self.engine.begin() as c:
            c.execute(POINTS.update().where(*where).values(**values))

    def heartbeat(self, worker: str, indices) -> None:
        """Refresh the heartbeat of this worker's running points."""
        self._update_running(worker, indices, {"heartbeat": time.time()})

    def complete(self, worker: str, idx: int, result: dict) -> bool:
        """Store a point's result (once); False if it was already done."""
        with self.engine.begin() as c:
            return self._complete(c, worker, idx, result)

    def _complete(self, c, worker, idx, result) -> bool:
        res = c.execute(POINTS.update().where(POINTS.c.study == self.study, POINTS.c.idx == int(idx),
                                              POINTS.c.status != "done")
                        .values(status="done", result=json.dumps(result), worker=worker, heartbeat=time.time()))
        return res.rowcount == 1

    def release(self, worker: str, indices=None) -> None:
        """Hand points back unevaluated (a clean stop); ``indices`` None: every point the worker runs."""
        self._update_running(worker, indices, {"status": "pending", "worker": None, "heartbeat": None})

    def reset_running(self) -> int:
        """Every running point back to pending (only for a store no one else is using)."""
        with self.engine.begin() as c:
            res = c.execute(POINTS.update().where(POINTS.c.study == self.study, POINTS.c.status == "running")
                            .values(status="pending", worker=None, heartbeat=None))
        return int(res.rowcount)

    def counts(self) -> dict:
        """Points per status."""
        with self.engine.connect() as c:
            rows = c.execute(sa.select(POINTS.c.status, sa.func.count()).where(POINTS.c.study == self.study)
                             .group_by(POINTS.c.status)).all()
        out = {"pending": 0, "running": 0, "done": 0}
        out.update({r[0]: int(r[1]) for r in rows})
        return out

    def done(self) -> list[dict]:
        """Every finished point: ``idx``, ``hash``, ``params``, ``result``, ``worker``, ``attempts``."""
        with self.engine.connect() as c:
            rows = c.execute(sa.select(POINTS).where(POINTS.c.study == self.study, POINTS.c.status == "done")
                             .order_by(POINTS.c.idx)).all()
        return [{"idx": r.idx, "hash": r.hash, "params": json.loads(r.params), "result": json.loads(r.result),
                 "worker": r.worker, "attempts": r.attempts} for r in rows]

    def close(self) -> None:
        self.engine.dispose()

