"""One evaluator process of a sweep or search: ``python -m finger_opt.studies.worker FD PARENT_PID``.

The coordinator (:class:`.pool.WorkerPool`) starts it with one end of a socket
pair as file descriptor ``FD`` and talks to it in pickled messages
(:class:`multiprocessing.connection.Connection` framing)::

    coordinator → worker   {"sys_path", "sys_argv", "modules", "main"}      once, at start
    worker → coordinator   ("ready", pid)  or  ("boot-error", message)
    coordinator → worker   (key, payload, values)   …   None: stop
    worker → coordinator   ("result", key, result)

Start-up imports the modules that define the study's metrics (``modules``), so a
metric registered in the user's own package works in the workers.  A metric
defined in the user's script (``main``) needs the script: it is run as
``__mp_main__``, as :mod:`multiprocessing` would, but only up to its call of
``run_sweep`` or ``run_search``, which raise :class:`StopScript` here (see
:func:`stop_if_importing_in_worker`): a script without the
``if __name__ == "__main__":`` guard therefore works too.

A worker ends with its coordinator: ``PR_SET_PDEATHSIG`` (Linux) kills it the
moment the coordinator dies, even mid-evaluation; a watchdog thread checks the
parent's pid every second (other systems, and a coordinator that died before
the death signal was armed); an idle worker reads EOF.  Ctrl-C, SIGTERM and
SIGHUP are the coordinator's to handle (it hands the points back and stops the
workers), so a worker ignores them: a terminal's Ctrl-C and systemd's SIGTERM
reach the whole process group.
"""

from __future__ import annotations

import os
import signal
import sys
import threading
import time

BOOTING = False
"""True while this worker runs the user's script to register its metrics."""

_PR_SET_PDEATHSIG = 1
_PARENT_POLL_S = 1.0


class StopScript(BaseException):
    """Ends the import of the user's script in a worker at its ``run_sweep``/``run_search`` call."""


def stop_if_importing_in_worker() -> None:
    """Called first by ``run_sweep`` and ``run_search``: inside a worker's import of the user's
    script, stop the script there (its definitions above the call are kept)."""
    if BOOTING:
        raise StopScript


def _die_with_parent(parent: int) -> None:
    if sys.platform.startswith("linux"):
        import ctypes

        try:
            ctypes.CDLL(None, use_errno=True).prctl(_PR_SET_PDEATHSIG, int(signal.SIGKILL), 0, 0, 0)
        except (OSError, AttributeError):  # no prctl: the watchdog below still applies
            pass
    if os.getppid() != parent:  # the coordinator died before the signal was armed
        os._exit(0)

    def watch():
        while True:
            time.sleep(_PARENT_POLL_S)
            if os.getppid() != parent:
                os._exit(0)

    threading.Thread(target=watch, daemon=True, name="finger-opt-parent-watch").start()


def _boot(hello: dict) -> None:
    global BOOTING
    import importlib
    import runpy

    sys.path[:] = hello["sys_path"]
    sys.argv[:] = hello["sys_argv"]
    for name in hello["modules"]:
        importlib.import_module(name)
    if hello["main"]:
        BOOTING = True
        try:
            runpy.run_path(hello["main"], run_name="__mp_main__")
        except StopScript:
            pass
        finally:
            BOOTING = False


def main(argv: list[str]) -> int:
    from multiprocessing.connection import Connection

    fd, parent = int(argv[0]), int(argv[1])
    for sig in (signal.SIGINT, signal.SIGTERM, signal.SIGHUP):
        signal.signal(sig, signal.SIG_IGN)
    _die_with_parent(parent)
    conn = Connection(fd)
    try:
        hello = conn.recv()
    except (EOFError, OSError):
        return 0
    try:
        _boot(hello)
    except BaseException as exc:  # noqa: BLE001 — reported to the coordinator, which says it in one line
        what = f"running {hello['main']}" if hello.get("main") else "importing the metrics' modules"
        conn.send(("boot-error", f"{what} failed: {type(exc).__name__}: {exc}"))
        return 3
    from .point import error_result, evaluate_payload

    conn.send(("ready", os.getpid()))
    while True:
        try:
            msg = conn.recv()
        except (EOFError, OSError):
            return 0
        if msg is None:
            return 0
        key, payload, values = msg
        try:
            res = evaluate_payload(payload, values)
        except Exception as exc:  # noqa: BLE001 — recorded as the design's result
            res = error_result(payload["metrics"], exc)
        conn.send(("result", key, res))


if __name__ == "__main__":
    # run as the module's own name, so that BOOTING is the flag run_sweep reads
    from finger_opt.studies.worker import main as _main

    sys.exit(_main(sys.argv[1:]))
