"""What the fault tests share: process bookkeeping, and running the CLI with a test metric.

:func:`cli` runs ``tests/held_driver.py``, the CLI with :mod:`held_metric` imported: its
metric ``held_tendon_N`` is then registered in the coordinator and, by module
name, in its worker processes (never in the test process itself, whose registry
the metric contract test walks).
"""

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
HOLD_DIR = "FINGER_OPT_TEST_HOLD_DIR"
DRIVER = ROOT / "tests" / "held_driver.py"


HELD_STUDY = """
name: {name}
problem: {problem}
parameters:
  - {{path: tendon_N, values: [10, 11, 12, 13, 14, 15]}}
metrics: [held_tendon_N]
report: {{designs: false}}
"""


def held_study(folder: Path, name: str, template: str = HELD_STUDY, **fmt) -> Path:
    """A study file of the pinch finger (by default: six tendon forces, the held metric)."""
    f = Path(folder) / f"{name}.yaml"
    f.write_text(template.format(name=name, problem=ROOT / "problems" / "aukes2014_pinch.yaml", **fmt))
    return f


def env(hold_dir=None, **extra) -> dict:
    e = dict(os.environ, PYTHONPATH=os.pathsep.join([str(ROOT), str(ROOT / "tests")]), PYTHONDONTWRITEBYTECODE="1")
    e.pop(HOLD_DIR, None)
    if hold_dir is not None:
        e[HOLD_DIR] = str(hold_dir)
    e.update(extra)
    return e


def cli(args, hold_dir=None, **popen) -> subprocess.Popen:
    """``finger-opt ARGS`` in a new process, with the test metric registered."""
    return subprocess.Popen(
        [sys.executable, str(DRIVER), *map(str, args)],
        env=env(hold_dir),
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        **popen,
    )


def held(hold_dir) -> list[tuple[float, int]]:
    """``(tendon, pid)`` of the designs being held now."""
    out = []
    for f in Path(hold_dir).glob("held-*"):
        _, t, pid = f.name.split("-")
        out.append((float(t), int(pid)))
    return sorted(out)


def wait_for(cond, timeout: float, what: str, proc: subprocess.Popen | None = None):
    """Poll ``cond()`` until it is truthy; fail with ``what`` after ``timeout`` s (a bound, not a timing)."""
    deadline = time.time() + timeout
    while time.time() < deadline:
        v = cond()
        if v:
            return v
        if proc is not None and proc.poll() is not None:
            out, err = proc.communicate()
            raise AssertionError(f"process ended (status {proc.returncode}) before {what}:\n{out}\n{err}")
        time.sleep(0.05)
    raise AssertionError(f"timed out waiting for {what}")


def _stat(pid: int):
    try:
        text = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return None
    rest = text[text.rindex(")") + 2 :].split()
    return rest[0], int(rest[1])  # state, ppid


def alive(pid: int) -> bool:
    """The process exists and is not a zombie."""
    st = _stat(pid)
    return st is not None and st[0] not in ("Z", "X")


def descendants(pid: int) -> set[int]:
    """Every live process below ``pid`` (children, their children, …)."""
    parent = {}
    for d in Path("/proc").iterdir():
        if d.name.isdigit():
            st = _stat(int(d.name))
            if st is not None and st[0] not in ("Z", "X"):
                parent[int(d.name)] = st[1]
    out, todo = set(), [pid]
    while todo:
        p = todo.pop()
        for c, pp in parent.items():
            if pp == p and c not in out:
                out.add(c)
                todo.append(c)
    return out


def kill_all(pids) -> None:
    """Clean up after a failed test: no process of it may outlive it."""
    for p in pids:
        if alive(p):
            try:
                os.kill(p, signal.SIGKILL)
            except ProcessLookupError:
                pass


def one_line(text: str) -> str:
    lines = [ln for ln in text.strip().splitlines() if ln.strip()]
    assert len(lines) == 1, text
    return lines[0]
