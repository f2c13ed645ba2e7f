"""Atomic file output: write to a temporary file beside the target, then rename.

An interrupted run therefore leaves either the old file or the new one,
never a truncated one.  A write that fails (a full disk) raises its OSError
with the target's path as ``filename``, so the message names the file a user
knows rather than the temporary one (or none).
"""

from __future__ import annotations

import json
import os
import stat
import tempfile
from pathlib import Path


def _umask_mode() -> int:
    # mkstemp creates files readable by the owner only; give finished output the
    # permissions an ordinary open() would (0666 less the umask).
    mask = os.umask(0)
    os.umask(mask)
    return (stat.S_IRUSR | stat.S_IWUSR | stat.S_IRGRP | stat.S_IWGRP | stat.S_IROTH | stat.S_IWOTH) & ~mask


def atomic_write_text(path: str | Path, text: str) -> None:
    """Write ``text`` to ``path`` atomically (UTF-8)."""
    atomic_write_bytes(path, text.encode("utf-8"))


def _named(exc: OSError, path: Path) -> OSError:
    """``exc`` naming ``path`` (instead of the temporary file, or nothing)."""
    exc.filename = str(path)
    return exc


def atomic_write_bytes(path: str | Path, data: bytes) -> None:
    """Write ``data`` to ``path`` atomically."""
    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    try:
        fd, tmp = tempfile.mkstemp(prefix=f".{p.name}.", suffix=".tmp", dir=p.parent)
    except OSError as exc:
        raise _named(exc, p) from None
    try:
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())
        os.chmod(tmp, _umask_mode())
        os.replace(tmp, p)
    except OSError as exc:
        Path(tmp).unlink(missing_ok=True)
        raise _named(exc, p) from None
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def atomic_write_json(path: str | Path, obj) -> None:
    """Write ``obj`` as indented JSON atomically."""
    atomic_write_text(path, json.dumps(obj, indent=2) + "\n")


def atomic_savefig(fig, path: str | Path, **kwargs) -> None:
    """``fig.savefig`` to a temporary file, then rename into place."""
    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    try:
        fd, tmp = tempfile.mkstemp(prefix=f".{p.stem}.", suffix=p.suffix or ".png", dir=p.parent)
    except OSError as exc:
        raise _named(exc, p) from None
    os.close(fd)
    try:
        fig.savefig(tmp, dpi=kwargs.pop("dpi", 130), **kwargs)
        os.chmod(tmp, _umask_mode())
        os.replace(tmp, p)
    except OSError as exc:
        Path(tmp).unlink(missing_ok=True)
        raise _named(exc, p) from None
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
