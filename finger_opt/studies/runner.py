"""What sweeps and searches share: evaluating designs in worker processes, heartbeats, signals.

One *coordinator* process per machine talks to the storage; ``--workers N``
evaluator processes (:mod:`.pool`) only compute (they never touch the database,
so SQLite's single-writer locking cannot bite, and a worker that crashes cannot
corrupt it).  With one worker the coordinator evaluates in-process (no start-up
cost).  Ctrl-C, SIGTERM and SIGHUP stop the coordinator cleanly
(:class:`InterruptFlag`): it hands its points back and stops its workers.
"""

from __future__ import annotations

import logging
import os
import signal
import socket
import threading
import uuid
from contextlib import contextmanager
from pathlib import Path

from ..errors import ConfigError
from .point import error_result, evaluate_payload

log = logging.getLogger("finger_opt.studies")


def worker_id() -> str:
    """``host:pid:random`` — unique per coordinator run."""
    return f"{socket.gethostname()}:{os.getpid()}:{uuid.uuid4().hex[:6]}"


class PointRunner:
    """Runs the points of a study (:func:`.point.evaluate_point`) inline (``workers == 1``) or in worker
    processes (:class:`.pool.WorkerPool`).

    ``submit(key, payload, values)`` while ``free() > 0``; ``wait(timeout)`` returns finished
    ``(key, result)`` pairs, an evaluation that raised, or whose worker process died, as its
    :func:`error_result` (the dead worker is replaced).
    """

    def __init__(self, workers: int = 1):
        if workers < 1:
            raise ConfigError("--workers", f"must be >= 1, got {workers}")
        self.workers = workers
        self._pool = None
        self._done: list = []

    def free(self) -> int:
        if self.workers == 1:
            return 1
        return self.workers - (self._pool.busy() if self._pool is not None else 0)

    def submit(self, key, payload: dict, values: dict) -> None:
        if self.workers == 1:
            try:
                self._done.append((key, evaluate_payload(payload, values)))
            except Exception as exc:  # noqa: BLE001 — recorded as the design's result
                self._done.append((key, error_result(payload["metrics"], exc)))
            return
        if self._pool is None:
            from .pool import WorkerPool, boot_message

            self._pool = WorkerPool(self.workers, boot_message(payload["metrics"]))
        self._pool.submit(key, payload, values)

    def wait(self, timeout: float | None = None) -> list:
        out, self._done = self._done, []
        if out or self._pool is None or not self._pool.busy():
            return out
        return self._pool.wait(timeout)

    def shutdown(self, kill: bool = False) -> None:
        if self._pool is not None:
            self._pool.shutdown(kill=kill)
            self._pool = None


def local_url(folder: Path) -> str:
    """The embedded SQLite store of a results folder."""
    return f"sqlite:///{(Path(folder) / 'study.db').resolve()}"


@contextmanager
def study_folder(results_root, name: str, storage: str | None):
    """``(folder, url, local)`` of a study run.

    With no ``storage`` the embedded store lives in the folder, which is created and locked
    for this run (``local`` True: nothing else uses the store, so whatever it holds as running
    belongs to a dead run).  With a shared storage the folder is the caller's to create once
    the storage has opened, so a bad URL leaves nothing behind.
    """
    folder = Path(results_root) / name
    if storage is not None:
        yield folder, storage, False
        return
    folder.mkdir(parents=True, exist_ok=True)
    with LocalLock(folder):
        yield folder, local_url(folder), True


class Heartbeat(threading.Thread):
    """Calls ``beat(keys)`` every ``interval`` seconds with the keys ``keys()`` returns."""

    def __init__(self, beat, keys, interval: float):
        super().__init__(daemon=True, name="finger-opt-heartbeat")
        self.beat, self.keys, self.interval = beat, keys, interval
        self._stop = threading.Event()

    def run(self):
        while not self._stop.wait(self.interval):
            try:
                self.beat(self.keys())
            except Exception:  # noqa: BLE001 — a missed beat is retried; stale only after many
                pass

    def stop(self):
        self._stop.set()


class LocalLock:
    """An exclusive lock file: one coordinator per local results folder.

    The default embedded store is for the worker processes one command starts;
    a second command on the same folder is refused (use ``--storage
    postgresql://…`` for several)."""

    def __init__(self, folder: Path):
        self.path = Path(folder) / ".lock"
        self._fh = None

    def __enter__(self):
        import fcntl

        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._fh = open(self.path, "a+")
        try:
            fcntl.flock(self._fh, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            self._fh.seek(0)
            who = self._fh.read().strip()
            self._fh.close()
            raise ConfigError(
                "--storage",
                f"another run is using {self.path.parent} ({who or 'unknown'}); "
                "use --workers N for more processes, or a shared "
                "--storage postgresql://… for several commands",
            ) from None
        self._fh.seek(0)
        self._fh.truncate()
        self._fh.write(f"pid {os.getpid()} on {socket.gethostname()}\n")
        self._fh.flush()
        return self

    def __exit__(self, *exc):
        import fcntl

        if self._fh is not None:
            fcntl.flock(self._fh, fcntl.LOCK_UN)
            self._fh.close()
        return False


STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)
"""Signals that stop a run cleanly: Ctrl-C; ``kill``, systemd, Slurm and ``docker stop``; a closed terminal."""


class InterruptFlag:
    """Remembers a stop signal (:data:`STOP_SIGNALS`) while the coordinator works, then raises
    KeyboardInterrupt.

    ``signum`` is the first signal received (0: none); the command exits with 128 + signum,
    as a process killed by it would (130 for Ctrl-C, 143 for SIGTERM).  Signals after the
    first are ignored, so that handing the points back is not itself interrupted.  SIGHUP
    is left alone where it is ignored (``nohup``).

    Native code (CasADi, IPOPT) may catch the interrupt itself and surface it as an ordinary
    error of the design being evaluated; the flag lets the coordinator tell that apart from a
    real failure: a result finished after the signal is discarded, not stored, and the run stops.
    """

    def __init__(self):
        self.signum = 0
        self._old: dict = {}

    @property
    def set(self) -> bool:
        return bool(self.signum)

    def __enter__(self):
        if threading.current_thread() is threading.main_thread():

            def handler(signum, frame):
                if self.signum:
                    return
                self.signum = signum
                raise KeyboardInterrupt

            for sig in STOP_SIGNALS:
                old = signal.getsignal(sig)
                if sig == signal.SIGHUP and old == signal.SIG_IGN:
                    continue
                self._old[sig] = old
                signal.signal(sig, handler)
        return self

    def check(self):
        if self.signum:
            raise KeyboardInterrupt

    def __exit__(self, *exc):
        for sig, old in self._old.items():
            signal.signal(sig, old)
        self._old = {}
        return False


def note_lost_results(folder: Path, stored: int) -> None:
    """Say so when the store holds fewer finished designs than the table an earlier run wrote.

    The store was emptied, rebuilt or replaced (an empty file, a dropped table, a restart
    elsewhere): the designs missing from it will be evaluated again.
    """
    f = Path(folder) / "results.parquet"
    if not f.is_file():
        return
    try:
        import pyarrow.parquet as pq

        listed = pq.ParquetFile(f).metadata.num_rows
    except Exception:  # noqa: BLE001 — an unreadable old table says nothing about the store
        return
    if listed > stored:
        log.warning(
            f"{folder}: the store holds {stored} finished design{'s' if stored != 1 else ''}, but "
            f"results.parquet of an earlier run lists {listed}: the store was emptied, rebuilt or "
            "replaced, and the missing designs will be evaluated again"
        )


def progress_bar(total: int, initial: int, desc: str, enabled: bool | None):
    from tqdm import tqdm

    # disable=None: a bar only on a terminal (logs and CI stay clean)
    return tqdm(
        total=total,
        initial=initial,
        desc=desc,
        unit="design",
        dynamic_ncols=True,
        disable=None if enabled is None else not enabled,
    )


def best_postfix(best: dict) -> str:
    return "  ".join(f"{k}{'↑' if d == 'maximize' else '↓'} {v:.4g}" for k, (d, v) in best.items() if v is not None)


def update_best(best: dict, objectives, result: dict) -> None:
    if result.get("status") != "ok":
        return
    for label, direction in objectives:
        v = result["values"].get(label)
        if v is None:
            continue
        cur = best.get(label, (direction, None))[1]
        if cur is None or (v > cur if direction == "maximize" else v < cur):
            best[label] = (direction, v)
