"""The trial budget of a search shared by several coordinators, and trials nobody is running any more.

A search ends when ``n_trials`` designs are evaluated.  With several
coordinators on one storage, "is there budget left?" and "ask a trial" must be
one step, or two coordinators asking at the same moment both take the last
slot; and a coordinator must not stop while others still run trials, or the
tables they write differ.  So:

- :class:`BudgetLock` serialises *check, ask, first heartbeat* between the
  coordinators of one search: a PostgreSQL advisory lock (released by the
  server if its holder dies), or a lock file beside an SQLite store.  The budget
  is then exact: evaluated trials plus running ones never exceed ``n_trials``.
- Every trial has a heartbeat from the moment it is asked (recorded under the
  lock), so a coordinator killed at any instant leaves a trial that goes stale
  and is failed and re-enqueued by Optuna's ``fail_stale_trials``.  A running
  trial without a heartbeat, seen under the lock, belongs to a coordinator that
  died inside it (between ask and heartbeat): :func:`fail_orphans` fails and
  re-enqueues it at once.
- :func:`budget` counts what the budget and the end of a run depend on.
"""

from __future__ import annotations

import hashlib

import sqlalchemy as sa

from .backend import make_engine, sqlite_path

EVALUATED = "finger_opt_status"  # user attr: set on every trial finger-opt evaluated


class BudgetLock:
    """Mutual exclusion of the budget check and ``ask`` between the coordinators of one search.

    Parameters
    ----------
    url : str
        The search's storage.
    name : str
        The search's name (one lock per search).
    exclusive : bool
        Only this coordinator uses the storage (the local store under its lock file): no lock.
    """

    def __init__(self, url: str, name: str, exclusive: bool):
        self._conn = self._engine = self._fh = None
        self._path = None
        if exclusive:
            return
        path = sqlite_path(url)
        if path is not None:
            self._path = path.with_name(path.name + ".budget-lock")
        else:
            self._engine = make_engine(url)
            self._conn = self._engine.connect()
            self._key = int.from_bytes(
                hashlib.sha256(f"finger-opt search {name}".encode()).digest()[:8], "big", signed=True
            )

    def __enter__(self):
        if self._conn is not None:
            self._conn.execute(sa.text("SELECT pg_advisory_lock(:k)"), {"k": self._key})
            self._conn.commit()
        elif self._path is not None:
            import fcntl

            self._fh = open(self._path, "a+")
            fcntl.flock(self._fh, fcntl.LOCK_EX)
        return self

    def __exit__(self, *exc):
        if self._conn is not None:
            self._conn.execute(sa.text("SELECT pg_advisory_unlock(:k)"), {"k": self._key})
            self._conn.commit()
        elif self._fh is not None:
            import fcntl

            fcntl.flock(self._fh, fcntl.LOCK_UN)
            self._fh.close()
            self._fh = None
        return False

    @property
    def shared(self) -> bool:
        return self._conn is not None or self._path is not None

    def close(self) -> None:
        if self._conn is not None:
            self._conn.close()
            self._engine.dispose()
            self._conn = None


def budget(ost) -> tuple[int, int]:
    """``(used, running)``: trials evaluated by finger-opt or running now, and those running now."""
    from optuna.trial import TrialState

    used = running = 0
    for t in ost.get_trials(deepcopy=False, states=(TrialState.COMPLETE, TrialState.FAIL, TrialState.RUNNING)):
        if t.state == TrialState.RUNNING:
            running += 1
            used += 1
        elif EVALUATED in t.user_attrs:
            used += 1
    return used, running


def fail_orphans(ost, rdb, mine) -> int:
    """Under :class:`BudgetLock`: fail and re-enqueue running trials that have no heartbeat.

    Every coordinator records a trial's first heartbeat before it releases the lock, so
    such a trial's coordinator died between asking and that heartbeat.  ``mine``: trial
    numbers this coordinator runs.  Returns how many were failed.
    """
    from optuna.trial import TrialState

    others = [t for t in ost.get_trials(deepcopy=False, states=(TrialState.RUNNING,)) if t.number not in mine]
    if not others:
        return 0
    ids = [t._trial_id for t in others]
    try:
        # Optuna's heartbeat table (its RDB schema since v2.9); without it, nothing to recover here
        with rdb.engine.connect() as c:
            beating = {
                r[0]
                for r in c.execute(
                    sa.text(
                        "SELECT trial_id FROM trial_heartbeats WHERE trial_id IN "
                        f"({', '.join(str(int(i)) for i in ids)})"
                    )
                )
            }
    except sa.exc.DBAPIError:
        return 0
    callback = rdb.get_heartbeat_stale_trial_callback()
    n = 0
    for t in others:
        if t._trial_id in beating:
            continue
        try:
            if not rdb.set_trial_state_values(t._trial_id, state=TrialState.FAIL):
                continue
        except Exception:  # noqa: BLE001, S112 — another coordinator finished or failed it first
            continue
        n += 1
        if callback is not None:
            callback(ost, rdb.get_trial(t._trial_id))
    return n
