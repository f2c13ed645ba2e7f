"""The SQLite store's write-ahead log over a 400-point sweep: SQLite's defaults against finger-opt's (issue 16 §7).

Runs, in one process and alternating, the same 400-point sweep (the pinch finger, a metric
that needs no solve, so the store's commits dominate) with the store's pragmas as they were
(WAL, ``synchronous=NORMAL``, SQLite's default checkpoint every 1000 pages and no size
limit) and as they are (also ``wal_autocheckpoint=256``, ``journal_size_limit`` 1 MiB).
After every commit it records the size of ``study.db-wal``, and prints the largest size and
the sweep's wall time of each, and their ratio.

    python benchmarks/bench_wal.py [--repeat 3]
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import sqlalchemy as sa  # noqa: E402

from finger_opt.studies import backend  # noqa: E402
from finger_opt.studies.spec import study_from_text  # noqa: E402
from finger_opt.studies.sweep import run_sweep  # noqa: E402

STUDY = f"""
name: wal
problem: {ROOT / "problems" / "aukes2014_pinch.yaml"}
parameters:
  - {{path: beta1, values: [0.5, 0.6, 0.7, 0.8, 0.9]}}
  - {{path: tendon_N, start: 10, stop: 40, count: 80}}
metrics: [tendon_travel_mm]
report: {{designs: false}}
"""
BEFORE = ("PRAGMA journal_mode=WAL", "PRAGMA synchronous=NORMAL")


def one(pragmas) -> tuple[int, float]:
    """(largest WAL size [bytes], wall time [s]) of the sweep with these pragmas."""
    backend.SQLITE_PRAGMAS = pragmas
    with tempfile.TemporaryDirectory() as tmp:
        wal = Path(tmp) / "wal" / "study.db-wal"
        sizes = [0]

        def commit(conn):
            if wal.exists():
                sizes.append(wal.stat().st_size)

        sa.event.listen(sa.engine.Engine, "commit", commit)
        try:
            t0 = time.perf_counter()
            out = run_sweep(study_from_text(STUDY), tmp, progress=False, views=False)
            dt = time.perf_counter() - t0
        finally:
            sa.event.remove(sa.engine.Engine, "commit", commit)
        assert out.counts["done"] == 400
        return max(sizes), dt


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args()
    now = backend.SQLITE_PRAGMAS
    res = {"SQLite defaults (before)": [], "finger-opt (now)": []}
    for _ in range(args.repeat):
        res["SQLite defaults (before)"].append(one(BEFORE))
        res["finger-opt (now)"].append(one(now))
    backend.SQLITE_PRAGMAS = now
    print(f"400-point sweep, SQLite store (best of {args.repeat} for the time)")
    print(f"{'':26} {'largest WAL [KiB]':>18} {'sweep [s]':>10}")
    for k, v in res.items():
        print(f"{k:26} {max(s for s, _ in v) / 1024:>18.0f} {min(t for _, t in v):>10.2f}")
    (b, tb), (n, tn) = [(max(s for s, _ in v), min(t for _, t in v)) for v in res.values()]
    print(f"WAL now / before: {n / b:.2f}; sweep time now / before: {tn / tb:.2f}")


if __name__ == "__main__":
    main()
