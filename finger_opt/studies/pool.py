"""The coordinator's evaluator processes (``--workers N``): plain subprocesses, one design each.

Each worker is ``python -m finger_opt.studies.worker`` (:mod:`.worker`) with a
socket pair to its coordinator.  Why not :class:`concurrent.futures.ProcessPoolExecutor`:

- A worker that dies (a crash in a native library, the OOM killer, a stray
  ``kill -9``) takes only its own design with it: that design gets an ``error``
  row naming how the process ended, and a fresh process takes its place.  A
  process pool breaks as a whole and fails every design in flight.
- Workers end with their coordinator (see :mod:`.worker`): a SIGKILLed
  coordinator leaves no orphans, and there is no multiprocessing resource
  tracker to outlive it.
- Workers never re-run the user's script to start (multiprocessing's spawn
  does, and a script without the ``if __name__ == "__main__":`` guard then
  starts the sweep again in every worker); they import only what defines the
  study's metrics (:func:`boot_message`).
"""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
from dataclasses import dataclass
from multiprocessing.connection import Connection, wait
from pathlib import Path

from ..errors import ConfigError

_BUILTIN = "finger_opt."
_MAX_START_FAILURES = 3
_STOP_WAIT_S = 10.0


def boot_message(metric_labels) -> dict:
    """What a worker imports before it evaluates: the modules of the study's metrics.

    Built-in metrics need nothing.  A metric registered by the user's own module is
    imported by its name; one defined in the running script needs the script's path.

    Raises
    ------
    ConfigError
        For a metric defined where a worker cannot import it (an interactive session).
    """
    from ..objectives.registry import REGISTRY

    modules, main = set(), None
    for label in metric_labels:
        m = REGISTRY.get(str(label).split("[", 1)[0])
        mod = getattr(getattr(m, "fn", None), "__module__", None) or ""
        if not mod or mod.startswith(_BUILTIN):
            continue
        if mod in ("__main__", "__mp_main__"):
            main = getattr(sys.modules.get("__main__"), "__file__", None)
            if main is None:
                raise ConfigError(
                    "--workers",
                    f"the metric {label!r} is defined in an interactive session, "
                    "where worker processes cannot import it: define it in a module, "
                    "or use workers=1",
                )
            main = str(Path(main).resolve())
        else:
            modules.add(mod)
    return {"sys_path": list(sys.path), "sys_argv": list(sys.argv), "modules": sorted(modules), "main": main}


def _how(code: int | None) -> str:
    if code is None:
        return "ended"
    if code < 0:
        try:
            return f"killed by {signal.Signals(-code).name}"
        except ValueError:
            return f"killed by signal {-code}"
    return f"exit status {code}"


@dataclass
class _Worker:
    proc: subprocess.Popen
    conn: Connection
    task: tuple | None = None  # (key, payload, values) it is evaluating
    ready: bool = False


class WorkerPool:
    """Up to ``size`` worker processes, started on demand, each evaluating one design at a time.

    Parameters
    ----------
    size : int
    boot : dict
        :func:`boot_message`.
    """

    def __init__(self, size: int, boot: dict):
        self.size = size
        self.boot = boot
        self._workers: list[_Worker] = []
        self._start_failures = 0

    def _spawn(self) -> _Worker:
        ours, theirs = socket.socketpair()
        env = dict(os.environ)
        # the worker imports finger_opt from where this process did, whatever its sys.path says
        root = str(Path(__file__).resolve().parents[2])
        env["PYTHONPATH"] = root + (os.pathsep + env["PYTHONPATH"] if env.get("PYTHONPATH") else "")
        try:
            proc = subprocess.Popen(
                [sys.executable, "-m", "finger_opt.studies.worker", str(theirs.fileno()), str(os.getpid())],
                pass_fds=(theirs.fileno(),),
                stdin=subprocess.DEVNULL,
                env=env,
            )
        finally:
            theirs.close()
        conn = Connection(ours.detach())
        conn.send(self.boot)
        w = _Worker(proc, conn)
        self._workers.append(w)
        return w

    def busy(self) -> int:
        """Workers evaluating a design."""
        return sum(w.task is not None for w in self._workers)

    def submit(self, key, payload: dict, values: dict) -> None:
        """Hand a design to an idle worker (starting one if fewer than ``size`` run)."""
        while True:
            w = next((w for w in self._workers if w.task is None), None)
            if w is None or w.proc.poll() is None:
                break
            self._drop(w)  # died while idle: nothing lost, and no design goes to it
        if w is None:
            if len(self._workers) >= self.size:
                raise RuntimeError("no idle worker: submit only while busy() < size")
            w = self._spawn()
        self._send(w, (key, payload, values))

    def _drop(self, w: _Worker) -> int:
        """Forget a dead (or dying) worker; returns its exit status."""
        w.conn.close()
        try:
            code = w.proc.wait(timeout=_STOP_WAIT_S)
        except subprocess.TimeoutExpired:  # closed its end yet lives on: not ours to trust
            w.proc.kill()
            code = w.proc.wait()
        self._workers.remove(w)
        return code

    def _send(self, w: _Worker, task: tuple) -> None:
        w.task = task
        try:
            w.conn.send(task)
        except OSError:  # it died: wait() finds its EOF and handles the task
            pass

    def wait(self, timeout: float | None = None) -> list:
        """Finished ``(key, result)`` pairs; a design whose worker died gets its error result."""
        from .point import error_result

        out: list = []
        if not self._workers:
            return out
        for conn in wait([w.conn for w in self._workers], timeout):
            w = next(x for x in self._workers if x.conn is conn)
            try:
                msg = conn.recv()
            except (EOFError, OSError):
                self._lost(w, out, error_result)
                continue
            if msg[0] == "ready":
                w.ready = True
                self._start_failures = 0
            elif msg[0] == "result":
                w.task = None
                out.append((msg[1], msg[2]))
            elif msg[0] == "boot-error":
                self.shutdown(kill=True)
                raise ConfigError("--workers", f"worker processes cannot start: {msg[1]}")
        return out

    def _lost(self, w: _Worker, out: list, error_result) -> None:
        """Worker ``w`` died: its design is an error row (or, if it died while starting, goes to another)."""
        code = self._drop(w)
        if w.task is None:
            return  # idle: nothing lost, replaced when needed
        if not w.ready:
            # it never started evaluating: the design goes to a new worker, unless starting keeps failing
            self._start_failures += 1
            if self._start_failures >= _MAX_START_FAILURES:
                self.shutdown(kill=True)
                raise ConfigError(
                    "--workers", f"worker processes exit while starting ({_how(code)}); see the messages above"
                )
            self._send(self._spawn(), w.task)
            return
        key, payload, _ = w.task
        out.append(
            (
                key,
                error_result(
                    payload["metrics"], RuntimeError(f"the worker process evaluating this design died ({_how(code)})")
                ),
            )
        )

    def shutdown(self, kill: bool = False) -> None:
        """Stop every worker: at once (``kill``) or after its current design."""
        for w in self._workers:
            if kill:
                w.proc.kill()
            else:
                try:
                    w.conn.send(None)
                except OSError:
                    pass
        for w in self._workers:
            try:
                w.proc.wait(timeout=None if kill else _STOP_WAIT_S)
            except subprocess.TimeoutExpired:
                w.proc.kill()
                w.proc.wait()
            w.conn.close()
        self._workers = []
