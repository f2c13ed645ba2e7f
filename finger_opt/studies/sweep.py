"""Parametric sweeps: every grid point of a study evaluated exactly once, resumable, on many machines.

``run_sweep(study)`` inserts the grid into the point store
(:mod:`.storage`), claims points one at a time, evaluates them (inline or in
``workers`` processes) and stores each result as it arrives.  Rerunning the
same command continues where a previous run stopped (Ctrl-C, SIGKILL, a lost
machine); several machines running it against one PostgreSQL storage share
the grid.  At the end the tables are written with what a designer decides from (the
front, the recommended designs and their drawings' data, :mod:`.finish`); the report is the
caller's (``finger_opt.report.write_report``; the CLI writes it).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from pathlib import Path

from ..errors import ConfigError
from ..io import atomic_write_text
from . import parameters as P
from .backend import StorageError, damaged_hint, masked, storage_errors
from .finish import finish_run
from .results import results_frame, write_meta
from .runner import (
    Heartbeat,
    InterruptFlag,
    PointRunner,
    best_postfix,
    note_lost_results,
    progress_bar,
    study_folder,
    update_best,
    worker_id,
)
from .spec import Study
from .storage import PointStore
from .worker import stop_if_importing_in_worker

DEFAULT_STALE_AFTER = 60.0  # s without a heartbeat before another worker may take a point
MAX_GRID_POINTS = 1_000_000  # points one sweep may hold: beyond, sample the space with a search


@dataclass
class SweepOutcome:
    """What one run of a sweep did.

    Attributes
    ----------
    folder : Path
    evaluated : int
        Points this run evaluated.
    counts : dict
        Points per status in the store after the run (pending, running, done).
    interrupted : int
        0, or the signal that stopped the run (2 SIGINT, 15 SIGTERM, 1 SIGHUP).
    seconds : float
    table : pandas.DataFrame
        Every finished point so far.
    """

    folder: Path
    evaluated: int
    counts: dict
    interrupted: int
    seconds: float
    table: object
    written: list


mask_url = masked


def check_grid_size(study: Study) -> None:
    """Refuse a grid of more than :data:`MAX_GRID_POINTS` points (before anything is written)."""
    sizes = [len(g) for g in study.grids]
    n = math.prod(sizes)
    if n > MAX_GRID_POINTS:
        raise ConfigError(
            "parameters",
            f"the grid has {n} points ({' x '.join(map(str, sizes))}), more than "
            f"the {MAX_GRID_POINTS} a sweep may hold; sample the space with "
            "finger-opt search (a search: block) instead",
        )


def write_config(study: Study, folder: Path, kind: str, storage: str) -> None:
    import yaml

    cfg = study.config()
    atomic_write_text(folder / "study.yaml", yaml.safe_dump(cfg, sort_keys=False, allow_unicode=True))
    write_meta(
        folder,
        {
            "type": kind,
            "name": study.name,
            "problem_kind": study.kind,
            "source": study.source,
            "storage": mask_url(storage),
            "config_hash": study.config_hash(),
            "parameters": [p.path for p in study.parameters] if kind == "sweep" else [p.path for p in study.search],
            "metrics": [m.label for m in study.metrics],
            "objectives": study.objectives,
            "constraints": [{"metric": c.label, "bound": c.bound, "sense": c.sense} for c in study.constraints],
            "metric_info": study.metric_info(),
            "references": study.references,
        },
    )


def sweep_table(store: PointStore, study: Study):
    return results_frame(store.done(), [p.path for p in study.parameters], [m.label for m in study.metrics])


def run_sweep(
    study: Study,
    results_root: str | Path = "results",
    workers: int = 1,
    storage: str | None = None,
    stale_after: float = DEFAULT_STALE_AFTER,
    restart: bool = False,
    progress: bool | None = None,
    views: bool = True,
    max_points: int | None = None,
) -> SweepOutcome:
    """Evaluate every grid point of ``study`` once (resuming what is stored).

    Parameters
    ----------
    study : Study
    results_root : path
        ``<results_root>/<name>/`` receives the tables, plots and report.
    workers : int
        Evaluator processes on this machine.
    storage : str, optional
        ``postgresql://…`` to share the sweep between machines; default an
        embedded SQLite file in the results folder.
    stale_after : float
        [s] a point whose worker sent no heartbeat for this long is taken over.
    restart : bool
        Discard stored results of this sweep first.
    progress : bool, optional
        Progress bar (default: on a terminal).
    views : bool
        Compute the drawings' data of the recommended designs at the end (the report draws them).
    max_points : int, optional
        Stop after evaluating this many points (the rest stays for a rerun).
    """
    if not study.parameters:
        raise ConfigError("parameters", "a sweep needs at least one parameter grid (or use finger-opt search)")
    if not stale_after > 0:
        raise ConfigError("--stale-after", "must be > 0 seconds")
    stop_if_importing_in_worker()
    check_grid_size(study)
    t0 = time.perf_counter()
    with study_folder(results_root, study.name, storage) as (folder, url, local):
        store = PointStore(url, study.name, study.config_hash(), study.config(), stale_after, restart, exclusive=local)
        try:
            with storage_errors(url):
                folder.mkdir(parents=True, exist_ok=True)
                if local:
                    store.reset_running()  # we hold the only lock: anything 'running' belongs to a dead run
                counts = store.counts()
                _refuse_unknown_statuses(study, store, counts)
                if not restart:
                    note_lost_results(folder, counts["done"])
                write_config(study, folder, "sweep", url)
                # lazily, in batches: a large grid is never held in memory
                store.add_points(((i, P.config_hash(v), v) for i, v in study.points()), expected=study.n_points)
                outcome = _drive(study, store, workers, progress, max_points)
                table = sweep_table(store, study)
                counts = store.counts()
        finally:
            store.close()
        table, written = finish_run(study, folder, table, outcome[1], views, progress)
        return SweepOutcome(folder, outcome[0], counts, outcome[1], time.perf_counter() - t0, table, written)


def _drive(study: Study, store: PointStore, workers: int, progress, max_points) -> tuple[int, int]:
    """Claim, evaluate and store until every point is done; returns (evaluated, stop signal or 0)."""
    me = worker_id()
    points = PointRunner(workers)
    payload = study.metric_payload()
    counts = store.counts()
    bar = progress_bar(study.n_points, counts["done"], f"sweep {study.name}", progress)
    best: dict = {}
    for row in store.done():
        update_best(best, study.objectives, row["result"])
    running: set = set()
    hb = Heartbeat(
        lambda keys: store.heartbeat(me, keys), lambda: list(running), interval=max(0.5, store.stale_after / 6)
    )
    hb.start()
    evaluated, interrupted, exhausted = 0, False, False
    claimed: list = []  # claimed with the last result's commit, not yet submitted

    def wanted() -> bool:
        return not exhausted and (max_points is None or evaluated + len(running) + len(claimed) < max_points)

    flag = InterruptFlag().__enter__()
    try:
        while True:
            while points.free() > 0 and (claimed or wanted()):
                got = claimed.pop() if claimed else store.claim(me)
                if got is None:
                    exhausted = True
                    break
                idx, values = got
                running.add(idx)
                points.submit(idx, payload, values)
                if workers == 1:
                    break
            finished = points.wait(timeout=1.0)
            flag.check()  # a result finished after Ctrl-C may be the interrupt itself: not stored
            for idx, res in finished:
                running.discard(idx)
                evaluated += 1
                if wanted():
                    # one commit stores this result and takes the next point
                    nxt = store.complete_and_claim(me, idx, res)
                    if nxt is None:
                        exhausted = True
                    else:
                        running.add(nxt[0])  # heartbeats cover it from now on
                        claimed.append(nxt)
                else:
                    store.complete(me, idx, res)
                update_best(best, study.objectives, res)
                bar.update(1)
                bar.set_postfix_str(best_postfix(best), refresh=False)
            if not running and not claimed:
                if max_points is not None and evaluated >= max_points:
                    break
                if exhausted:
                    # Nothing claimable. A run ends only when every point is done: points still
                    # running elsewhere either finish or, if their worker died, go stale and come
                    # back to the queue, so wait for one or the other; points that are gone (a
                    # restart elsewhere deleted them) are put back.
                    left = store.counts()
                    if left["done"] >= study.n_points:
                        break
                    if not store.same_study():
                        raise ConfigError(
                            "name",
                            f"the stored sweep {study.name!r} was replaced by a changed "
                            "one (--restart elsewhere) while this run worked on it; rerun "
                            "to join the new one, or rename this one",
                        )
                    if left["running"] == 0 and left["pending"] == 0:
                        _restore_points(study, store, left)
                    elif left["pending"] == 0:
                        bar.set_description_str(f"sweep {study.name} (waiting: {left['running']} running elsewhere)")
                        time.sleep(min(5.0, store.stale_after / 4))
                    exhausted = False
    except KeyboardInterrupt:
        interrupted = True
        points.shutdown(kill=True)
        # every point this run holds, also one claimed in the instant the signal arrived
        store.release(me)
        running.clear()
    except BaseException:
        points.shutdown(kill=True)
        try:
            store.release(me)
        except Exception:  # noqa: BLE001, S110 — the storage itself may be what failed
            pass
        raise
    finally:
        flag.__exit__()
        hb.stop()
        points.shutdown()
        bar.close()
    return evaluated, (flag.signum or 2) if interrupted else 0


def _refuse_unknown_statuses(study: Study, store: PointStore, counts: dict) -> None:
    odd = {k: v for k, v in counts.items() if k not in ("pending", "running", "done")}
    if odd:
        raise StorageError(
            store.where,
            f"sweep {study.name!r} has points with a status no run sets ({odd}): "
            f"the store is damaged; {damaged_hint(store.url)}",
        )


def _restore_points(study: Study, store: PointStore, left: dict) -> None:
    """Nothing claimable or running, yet the sweep is unfinished: put its missing points back."""
    _refuse_unknown_statuses(study, store, left)
    if store.add_points(((i, P.config_hash(v), v) for i, v in study.points()), expected=study.n_points):
        return
    raise StorageError(
        store.where,
        f"sweep {study.name!r}: {left['done']} of {study.n_points} points done and "
        f"none left to evaluate (points with unknown indices): the store is damaged; "
        f"{damaged_hint(store.url)}",
    )
