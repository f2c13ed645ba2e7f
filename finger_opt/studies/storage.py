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
- Claims and results are scoped to the sweep's config hash: if a restart
  elsewhere replaced the sweep with a changed one, this run can neither take
  its points nor store results computed for the old one.
- ``--restart`` on shared storage is refused while other runs hold points with a
  live heartbeat (it would pull the points from under them).
- A cell that does not decode (a damaged store) is one :class:`~.backend.StorageError`
  line naming the store, the point and what to do.

Times are the workers' wall clocks (``time.time()``); machines sharing a
PostgreSQL study should keep their clocks within a fraction of ``stale_after``.
"""

from __future__ import annotations

import itertools
import json
import random
import time

import sqlalchemy as sa

from ..errors import ConfigError
from .backend import (
    StorageError,
    check_sqlite,
    damaged_hint,
    make_engine,
    masked,
    sqlite_path,
    storage_errors,
    storage_url,
)

BATCH = 500  # points per INSERT transaction

_META = sa.MetaData()
STUDIES = sa.Table(
    "finger_opt_studies",
    _META,
    sa.Column("name", sa.String(200), primary_key=True),
    sa.Column("config_hash", sa.String(64), nullable=False),
    sa.Column("config", sa.Text, nullable=False),
    sa.Column("created", sa.Float, nullable=False),
)
POINTS = sa.Table(
    "finger_opt_points",
    _META,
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
        Discard the stored sweep of this name first (refused while other runs hold live
        points, unless ``exclusive``); a damaged SQLite file is moved aside.
    exclusive : bool
        No other run can use this store (the local store under its lock file).

    Attributes
    ----------
    created : bool
        This run created the sweep's record (nothing of it was stored before).
    where : str
        The database file or the URL without its password (for messages).
    """

    def __init__(
        self,
        url: str,
        study: str,
        config_hash: str,
        config: dict,
        stale_after: float = 60.0,
        restart: bool = False,
        exclusive: bool = False,
    ):
        self.url = url
        self.study = study
        self.config_hash = config_hash
        self.stale_after = float(stale_after)
        self.exclusive = exclusive
        self._claim_stmt = None
        u = storage_url(url)
        path = sqlite_path(u)
        self.where = str(path) if path is not None else masked(url)
        check_sqlite(u, restart)
        self.engine = make_engine(u)
        self.dialect = self.engine.dialect.name
        with storage_errors(url, opening=True):
            self._create_tables()
            self.created = self._open(config, restart)

    def _create_tables(self) -> None:
        for attempt in range(6):
            try:
                _META.create_all(self.engine, checkfirst=True)
                return
            except (sa.exc.IntegrityError, sa.exc.ProgrammingError):
                # two workers creating the tables at the same moment (PostgreSQL): the loser retries
                if attempt == 5:
                    raise
                time.sleep(0.2 + random.random())

    def _open(self, config: dict, restart: bool) -> bool:
        ins = _insert(self.dialect)
        with self.engine.begin() as c:
            if restart:
                if not self.exclusive:
                    self._refuse_restart_if_held(c)
                c.execute(POINTS.delete().where(POINTS.c.study == self.study))
                c.execute(STUDIES.delete().where(STUDIES.c.name == self.study))
            res = c.execute(
                ins(STUDIES)
                .values(name=self.study, config_hash=self.config_hash, config=json.dumps(config), created=time.time())
                .on_conflict_do_nothing()
            )
            row = c.execute(sa.select(STUDIES.c.config_hash).where(STUDIES.c.name == self.study)).one()
        if row.config_hash != self.config_hash:
            raise ConfigError(
                "name",
                f"the storage already holds a different sweep named {self.study!r} "
                "(its file or base problem changed); rename it, or rerun with --restart "
                "to discard the stored results",
            )
        return res.rowcount == 1

    def _refuse_restart_if_held(self, c) -> None:
        """A restart on shared storage would pull the points from under other live runs: refuse it."""
        live = c.execute(
            sa.select(POINTS.c.worker, sa.func.count())
            .where(
                POINTS.c.study == self.study,
                POINTS.c.status == "running",
                POINTS.c.heartbeat >= time.time() - self.stale_after,
            )
            .group_by(POINTS.c.worker)
        ).all()
        if live:
            n = sum(int(r[1]) for r in live)
            who = ", ".join(sorted(str(r[0]) for r in live)[:3]) + (", …" if len(live) > 3 else "")
            raise ConfigError(
                "--restart",
                f"{n} point{'s' if n != 1 else ''} of {self.study!r} "
                f"{'are' if n != 1 else 'is'} being evaluated by other runs ({who}); "
                "a restart would discard their work: stop them first, or wait until "
                f"they finish (or fall silent for --stale-after {self.stale_after:g} s)",
            )

    # ---- points ---------------------------------------------------------------------------------
    def _guard(self):
        """The point's sweep is still the one this run opened (a restart elsewhere may replace it)."""
        return sa.exists().where(STUDIES.c.name == self.study, STUDIES.c.config_hash == self.config_hash)

    def same_study(self) -> bool:
        """The stored sweep of this name is still this run's (not replaced by a changed one)."""
        with self.engine.connect() as c:
            return c.execute(sa.select(self._guard())).scalar()

    def add_points(self, rows, expected: int | None = None) -> int:
        """Insert ``(idx, hash, params_dict)`` rows that are not there yet; returns how many were new.

        ``rows`` may be any iterable (a lazy grid): it is consumed in batches of
        :data:`BATCH`, each committed on its own, so the grid is never held in memory
        and an interrupted insertion is completed by the next run.  With ``expected``,
        nothing is read when the store already holds that many points.
        """
        ins = _insert(self.dialect)
        before = self.n_points()
        if expected is not None and before >= expected:
            return 0
        it = iter(rows)
        while True:
            batch = [
                {
                    "study": self.study,
                    "idx": int(i),
                    "hash": h,
                    "params": json.dumps(p),
                    "status": "pending",
                    "attempts": 0,
                }
                for i, h, p in itertools.islice(it, BATCH)
            ]
            if not batch:
                break
            with self.engine.begin() as c:
                c.execute(ins(POINTS).on_conflict_do_nothing(), batch)
        return self.n_points() - before

    def n_points(self) -> int:
        """Points stored for this sweep (any status)."""
        with self.engine.connect() as c:
            return int(
                c.execute(sa.select(sa.func.count()).select_from(POINTS).where(POINTS.c.study == self.study)).scalar()
            )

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
        claimable = sa.and_(
            POINTS.c.study == sa.bindparam("study_", type_=sa.String),
            sa.or_(POINTS.c.status == "pending", sa.and_(POINTS.c.status == "running", POINTS.c.heartbeat < stale)),
        )
        pick = sa.select(POINTS.c.idx).where(claimable).order_by(POINTS.c.idx).limit(1)
        if self.dialect == "postgresql":
            pick = pick.with_for_update(skip_locked=True)
        return (
            POINTS.update()
            .where(POINTS.c.idx == pick.scalar_subquery(), claimable, self._guard())
            .values(
                status="running",
                worker=sa.bindparam("worker_", type_=sa.String),
                heartbeat=sa.bindparam("now", type_=sa.Float),
                attempts=POINTS.c.attempts + 1,
            )
            .returning(POINTS.c.idx, POINTS.c.params)
        )

    def _claim(self, c, worker: str):
        if self._claim_stmt is None:
            self._claim_stmt = self._claim_statement()
        now = time.time()
        row = c.execute(
            self._claim_stmt, {"study_": self.study, "stale": now - self.stale_after, "worker_": worker, "now": now}
        ).first()
        return None if row is None else (int(row.idx), self._decode(row.params, row.idx, "params"))

    def _decode(self, text, idx, what: str):
        """A stored JSON cell; a cell that is not (a damaged store) is one error line, not a traceback."""
        try:
            v = json.loads(text)
        except (TypeError, ValueError):
            v = None
        ok = isinstance(v, dict) and (
            what == "params" or (isinstance(v.get("values"), dict) and isinstance(v.get("status"), str))
        )
        if not ok:
            raise StorageError(
                self.where,
                f"point {idx} of {self.study!r} holds a {what} that is not valid "
                f"JSON: the store is damaged; {damaged_hint(self.url)}",
            )
        return v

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
        # guarded: a result of this run's sweep is never stored into a changed sweep of the same name
        res = c.execute(
            POINTS.update()
            .where(POINTS.c.study == self.study, POINTS.c.idx == int(idx), POINTS.c.status != "done", self._guard())
            .values(status="done", result=json.dumps(result), worker=worker, heartbeat=time.time())
        )
        return res.rowcount == 1

    def release(self, worker: str, indices=None) -> None:
        """Hand points back unevaluated (a clean stop); ``indices`` None: every point the worker runs."""
        self._update_running(worker, indices, {"status": "pending", "worker": None, "heartbeat": None})

    def reset_running(self) -> int:
        """Every running point back to pending (only for a store no one else is using)."""
        with self.engine.begin() as c:
            res = c.execute(
                POINTS.update()
                .where(POINTS.c.study == self.study, POINTS.c.status == "running")
                .values(status="pending", worker=None, heartbeat=None)
            )
        return int(res.rowcount)

    def counts(self) -> dict:
        """Points per status (``pending``, ``running``, ``done``, and any status a damaged row holds)."""
        with self.engine.connect() as c:
            rows = c.execute(
                sa.select(POINTS.c.status, sa.func.count())
                .where(POINTS.c.study == self.study)
                .group_by(POINTS.c.status)
            ).all()
        out = {"pending": 0, "running": 0, "done": 0}
        out.update({r[0]: int(r[1]) for r in rows})
        return out

    def done(self) -> list[dict]:
        """Every finished point: ``idx``, ``hash``, ``params``, ``result``, ``worker``, ``attempts``."""
        with self.engine.connect() as c:
            rows = c.execute(
                sa.select(POINTS).where(POINTS.c.study == self.study, POINTS.c.status == "done").order_by(POINTS.c.idx)
            ).all()
        return [
            {
                "idx": r.idx,
                "hash": r.hash,
                "params": self._decode(r.params, r.idx, "params"),
                "result": self._decode(r.result, r.idx, "result"),
                "worker": r.worker,
                "attempts": r.attempts,
            }
            for r in rows
        ]

    def close(self) -> None:
        self.engine.dispose()
