"""Optuna searches over finger designs: single- or multi-objective, with constraints, resumable.

The study lives in an Optuna RDB storage — the embedded SQLite file of the
results folder, or a shared ``postgresql://…`` that any number of machines
join by running the same command.  Each machine's coordinator asks Optuna for
trials (``study.ask`` with the file's distributions), evaluates them in its
worker processes and tells the results; Optuna's samplers see every machine's
trials.

- Objectives and directions come from the study file; constraints are set
  with ``Trial.set_constraint`` (g ≤ 0 feasible), which NSGA-II and TPE use.
- An infeasible design (invalid, or a metric without value) is told as FAIL
  with its reason (samplers skip it); it is kept in the results table.
- Heartbeats: the coordinator records a heartbeat for its running trials, the
  first when it asks the trial; a trial whose coordinator died is failed by
  ``fail_stale_trials`` and re-enqueued (``RetryHeartbeatStaleTrialCallback``)
  so its parameters are evaluated by whoever asks next.  No completed trial is
  lost: results are told one by one.
- The trial budget (``n_trials``) counts evaluated and running trials of all
  machines, and is exact: checking it and asking are one step under a lock
  shared by the coordinators (:mod:`.budget`).  A coordinator with nothing
  left to ask waits until the trials running elsewhere are told (or stale, and
  then re-enqueued), so every machine ends with the same complete table.
- Seeds: with the embedded store the sampler gets ``seed`` (a run is
  reproducible); coordinators of a shared study each get ``seed`` plus a number
  drawn from their worker id, so machines starting together do not propose the
  same designs.
"""

from __future__ import annotations

import json
import math
import random
import time
import warnings
import zlib
from dataclasses import dataclass
from decimal import Decimal
from pathlib import Path

import optuna
import sqlalchemy as sa

from ..errors import ConfigError
from . import parameters as P
from .backend import check_sqlite, engine_kwargs, masked, storage_errors, storage_url
from .budget import EVALUATED, BudgetLock, budget, fail_orphans
from .finish import finish_run
from .results import results_frame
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
from .sweep import DEFAULT_STALE_AFTER, write_config
from .worker import stop_if_importing_in_worker


@dataclass
class SearchOutcome:
    folder: Path
    evaluated: int
    n_trials: int
    interrupted: int  # 0, or the signal that stopped the run
    seconds: float
    table: object
    written: list


def _distributions(study: Study) -> dict:
    from optuna.distributions import CategoricalDistribution, FloatDistribution, IntDistribution

    out = {}
    for p in study.search:
        if p.kind == "categorical":
            # Optuna's categorical choices must be None/bool/int/float/str: lists go as JSON text
            out[p.path] = CategoricalDistribution(
                [c if isinstance(c, (str, int, float, bool, type(None))) else json.dumps(c) for c in p.choices]
            )
        elif p.kind == "int":
            out[p.path] = IntDistribution(int(p.low), int(p.high), log=p.log, step=int(p.step or 1))
        else:
            out[p.path] = FloatDistribution(p.low, p.high, log=p.log, step=p.step)
    return out


def _decode(study: Study, params: dict) -> dict:
    """Trial parameters → problem values (categorical JSON text back to lists)."""
    out = {}
    for p in study.search:
        v = params[p.path]
        if p.kind == "categorical" and isinstance(v, str) and v[:1] in "[{":
            v = json.loads(v)
        elif p.kind == "float" and p.step is not None:
            # Optuna's stepped floats carry binary rounding (0.30000000000000004): the decimal instead
            v = float(Decimal(repr(p.low)) + round((v - p.low) / p.step) * Decimal(repr(p.step)))
        out[p.path] = v
    return out


def make_sampler(study: Study, seed_offset: int = 0):
    s = study.search_settings
    seed = None if s.seed is None else s.seed + seed_offset
    name = s.sampler
    multi = len(study.objectives) > 1
    if name == "auto":
        name = "nsga2" if multi else "tpe"
    if name == "nsga2":
        kw = {} if s.population_size is None else {"population_size": s.population_size}
        return optuna.samplers.NSGAIISampler(seed=seed, **kw)
    if name == "tpe":
        return optuna.samplers.TPESampler(seed=seed, multivariate=True)
    if name == "qmc":
        return optuna.samplers.QMCSampler(seed=seed, scramble=True)
    return optuna.samplers.RandomSampler(seed=seed)


def open_study(
    study: Study, url: str, stale_after: float, restart: bool, seed_offset: int = 0, exclusive: bool = False
):
    """The Optuna study for ``study`` in ``url`` (created if absent; a changed config is refused).

    ``restart`` discards the stored search (refused while other coordinators run trials of it,
    unless ``exclusive``: the local store, which no one else can use); a damaged SQLite file is
    moved aside instead.
    """
    from optuna.storages import RDBStorage, RetryHeartbeatStaleTrialCallback

    optuna.logging.set_verbosity(optuna.logging.WARNING)
    # heartbeats with ask/tell (not Study.optimize) are what a coordinator with worker processes needs
    warnings.filterwarnings("ignore", category=optuna.exceptions.ExperimentalWarning)
    warnings.filterwarnings("ignore", message="Heartbeat of storage is supposed to be used with Study.optimize")
    heartbeat = max(1, int(stale_after / 6))
    u = storage_url(url)
    check_sqlite(u, restart)
    with storage_errors(url, opening=True):
        for attempt in range(6):
            try:
                storage = RDBStorage(
                    u.render_as_string(hide_password=False),
                    engine_kwargs=engine_kwargs(u),
                    heartbeat_interval=heartbeat,
                    grace_period=max(int(stale_after), heartbeat + 1),
                    heartbeat_stale_trial_callback=RetryHeartbeatStaleTrialCallback(max_retry=3),
                )
                break
            except (sa.exc.IntegrityError, sa.exc.ProgrammingError):
                # several machines starting at once race to create Optuna's tables: the loser retries
                if attempt == 5:
                    raise
                time.sleep(0.5 + random.random())
            except sa.exc.DBAPIError:
                raise
            except Exception as exc:  # noqa: BLE001 — e.g. Optuna's schema-version check
                raise ConfigError("--storage", f"cannot open {masked(url)}: {' '.join(str(exc).split())}") from None
        if restart:
            if not exclusive:
                _refuse_restart_if_running(study, storage, stale_after)
            try:
                optuna.delete_study(study_name=study.name, storage=storage)
            except KeyError:
                pass
    ost = optuna.create_study(
        study_name=study.name,
        storage=storage,
        load_if_exists=True,
        directions=[d for _, d in study.objectives],
        sampler=make_sampler(study, seed_offset),
    )
    h = study.config_hash()
    stored = ost.user_attrs.get("config_hash")
    if stored is None:
        # small attributes only: the resolved study lives in the results folder (study.yaml)
        ost.set_user_attr("config_hash", h)
        ost.set_user_attr("study_file", str(study.source))
        ost.set_metric_names([label for label, _ in study.objectives])
    elif stored != h:
        raise ConfigError(
            "name",
            f"the storage already holds a different search named {study.name!r} "
            "(its file or base problem changed); rename it, or rerun with --restart",
        )
    return ost, storage


def _refuse_restart_if_running(study: Study, storage, stale_after: float) -> None:
    """A restart of a shared search would delete the trials other coordinators are running: refuse it."""
    from optuna.trial import TrialState

    try:
        ost = optuna.load_study(study_name=study.name, storage=storage)
    except KeyError:
        return
    optuna.storages.fail_stale_trials(ost)  # the trials of dead coordinators do not count
    n = len(ost.get_trials(deepcopy=False, states=(TrialState.RUNNING,)))
    if n:
        raise ConfigError(
            "--restart",
            f"{n} trial{'s' if n != 1 else ''} of {study.name!r} "
            f"{'are' if n != 1 else 'is'} being evaluated by other runs; a restart "
            "would discard their work: stop them first, or wait until they finish "
            f"(or fall silent for --stale-after {stale_after:g} s)",
        )


def constraint_name(c) -> str:
    """The Optuna constraint key of a study constraint, e.g. ``tip_force_N>=0.5``."""
    return f"{c.label}{'<=' if c.sense == 'max' else '>='}{c.bound:g}"


def search_table(ost, study: Study):
    rows = []
    for t in ost.get_trials(deepcopy=False):
        if EVALUATED not in t.user_attrs:
            continue
        res = {
            "values": t.user_attrs.get("metrics", {}),
            "status": t.user_attrs[EVALUATED],
            "reason": t.user_attrs.get("reason", ""),
            "seconds": t.user_attrs.get("seconds", 0.0),
            "hash": t.user_attrs.get("hash", ""),
        }
        rows.append(
            {
                "idx": t.number,
                "params": _decode(study, t.params),
                "result": res,
                "worker": t.user_attrs.get("worker", ""),
            }
        )
    return results_frame(rows, [p.path for p in study.search], [m.label for m in study.metrics])


def _tell(ost, study: Study, trial, res: dict, me: str) -> None:
    from optuna.trial import TrialState

    trial.set_user_attr(EVALUATED, res["status"])
    trial.set_user_attr("metrics", res["values"])
    trial.set_user_attr("reason", res.get("reason", ""))
    trial.set_user_attr("seconds", float(res.get("seconds", 0.0)))
    trial.set_user_attr("hash", res.get("hash", ""))
    trial.set_user_attr("worker", me)
    vals = [res["values"].get(label) for label, _ in study.objectives]
    for c in study.constraints:
        # Optuna's g <= 0 convention (the trial's constraints, which NSGA-II and TPE read and
        # trials_dataframe shows); a design without the metric's value violates it without bound
        trial.set_constraint(constraint_name(c), c.g(res["values"].get(c.label)))
    if res["status"] == "ok" and all(v is not None and math.isfinite(v) for v in vals):
        ost.tell(trial, vals)
    else:
        ost.tell(trial, state=TrialState.FAIL)


def run_search(
    study: Study,
    results_root: str | Path = "results",
    workers: int = 1,
    storage: str | None = None,
    n_trials: int | None = None,
    stale_after: float = DEFAULT_STALE_AFTER,
    restart: bool = False,
    progress: bool | None = None,
    views: bool = True,
) -> SearchOutcome:
    """Run (or continue) the search of ``study`` until ``n_trials`` designs are evaluated.

    At the end the tables, the recommended designs and (``views``) their drawings' data are
    written (:mod:`.finish`); the report is the caller's (the CLI writes it).
    """
    if study.search is None:
        raise ConfigError(
            "search", "required key is missing (the file has no search: block; use finger-opt sweep for a grid)"
        )
    total = n_trials if n_trials is not None else study.search_settings.n_trials
    if total < 1:
        raise ConfigError("--n-trials", f"must be >= 1, got {total}")
    if not stale_after > 0:
        raise ConfigError("--stale-after", "must be > 0 seconds")
    stop_if_importing_in_worker()
    t0 = time.perf_counter()
    with study_folder(results_root, study.name, storage) as (folder, url, local):
        ost, rdb = open_study(study, url, stale_after, restart, exclusive=local)
        lock = BudgetLock(url, study.name, exclusive=local)
        try:
            with storage_errors(url):
                folder.mkdir(parents=True, exist_ok=True)
                me = worker_id()
                if not local:
                    # one of several coordinators on a shared study: its own seed stream, whenever it starts
                    ost.sampler = make_sampler(study, zlib.crc32(me.encode()) % 1_000_003)
                if local:
                    _fail_local_running(ost, rdb)
                if not restart:
                    used, now_running = budget(ost)
                    note_lost_results(folder, used - now_running)
                write_config(study, folder, "search", url)
                evaluated, interrupted = _drive(ost, rdb, study, workers, total, progress, me, lock, stale_after)
                table = search_table(ost, study)
                _write_importances(ost, study, folder)
        finally:
            lock.close()
        table, written = finish_run(study, folder, table, interrupted, views, progress, search=True)
        return SearchOutcome(folder, evaluated, total, interrupted, time.perf_counter() - t0, table, written)


def _fail_local_running(ost, rdb):
    """With the local lock held, RUNNING trials belong to a dead run: fail and re-enqueue them."""
    from optuna.trial import TrialState

    for t in ost.get_trials(deepcopy=False, states=(TrialState.RUNNING,)):
        rdb.set_trial_state_values(t._trial_id, TrialState.FAIL)
        ost.enqueue_trial(t.params, skip_if_exists=False)


def _known(ost, study: Study, values: dict, seen: dict):
    """The stored result of a design already evaluated in this study (by its config hash), or None."""
    try:
        h = P.config_hash(study.point_problem(values))
    except ConfigError:
        return None
    if h not in seen:
        for t in ost.get_trials(deepcopy=False):
            th = t.user_attrs.get("hash")
            if th and EVALUATED in t.user_attrs and th not in seen:
                seen[th] = {
                    "values": t.user_attrs.get("metrics", {}),
                    "status": t.user_attrs[EVALUATED],
                    "reason": t.user_attrs.get("reason", ""),
                    "hash": th,
                    "trial": t.number,
                }
    return seen.get(h)


def _ask(ost, rdb, dists: dict, total: int, lock: BudgetLock, running: dict):
    """A new trial within the budget (None when it is spent), registered and beating from its first instant."""
    with lock:
        optuna.storages.fail_stale_trials(ost)
        if lock.shared:
            fail_orphans(ost, rdb, running)
        if budget(ost)[0] >= total:
            return None
        trial = ost.ask(dists)
        running[trial.number] = trial
        rdb.record_heartbeat(trial._trial_id)
    return trial


def _drive(
    ost, rdb, study: Study, workers: int, total: int, progress, me: str, lock: BudgetLock, stale_after: float
) -> tuple[int, int]:
    """Ask, evaluate and tell until the budget is spent and no trial runs anywhere;
    returns (evaluated, stop signal or 0)."""
    points = PointRunner(workers)
    payload = study.metric_payload()
    dists = _distributions(study)
    bar = progress_bar(total, min(budget(ost)[0], total), f"search {study.name}", progress)
    best: dict = {}
    running: dict = {}  # trial number -> trial
    hb = Heartbeat(
        lambda keys: [rdb.record_heartbeat(running[k]._trial_id) for k in keys if k in running],
        lambda: list(running),
        interval=max(0.5, rdb.get_heartbeat_interval() or 5),
    )
    hb.start()
    evaluated, interrupted = 0, False
    seen: dict = {}  # design hash -> stored result
    flag = InterruptFlag().__enter__()
    try:
        while True:
            while points.free() > 0:
                trial = _ask(ost, rdb, dists, total, lock, running)
                if trial is None:
                    break
                values = _decode(study, trial.params)
                known = _known(ost, study, values, seen)
                if known is not None:
                    # samplers (NSGA-II on a step grid, say) propose a design again: its result is
                    # the stored one, told at once instead of recomputed
                    res = dict(known, seconds=0.0)
                    trial.set_user_attr("repeat_of", known["trial"])
                    _tell(ost, study, running.pop(trial.number), res, me)
                    evaluated += 1
                    bar.update(1)
                    continue
                points.submit(trial.number, payload, values)
                if workers == 1:
                    break
            finished = points.wait(timeout=1.0)
            flag.check()  # a result finished after Ctrl-C may be the interrupt itself: not told
            for num, res in finished:
                _tell(ost, study, running.pop(num), res, me)
                evaluated += 1
                update_best(best, study.objectives, res)
                bar.update(1)
                bar.set_postfix_str(best_postfix(best), refresh=False)
            if not running:
                # the budget is spent: end once no trial runs anywhere (a dead coordinator's goes
                # stale, is failed and re-enqueued, and then asked again here)
                with lock:
                    optuna.storages.fail_stale_trials(ost)
                    if lock.shared:
                        fail_orphans(ost, rdb, running)
                    used, elsewhere = budget(ost)
                if used >= total and elsewhere == 0:
                    break
                if used >= total:
                    bar.set_description_str(f"search {study.name} (waiting: {elsewhere} running elsewhere)")
                    time.sleep(min(5.0, stale_after / 4))
    except KeyboardInterrupt:
        interrupted = True
        points.shutdown(kill=True)
        _hand_back(ost, running)
    except BaseException:
        points.shutdown(kill=True)
        try:
            _hand_back(ost, running)
        except Exception:  # noqa: BLE001, S110 — the storage itself may be what failed
            pass
        raise
    finally:
        flag.__exit__()
        hb.stop()
        points.shutdown()
        bar.close()
    return evaluated, (flag.signum or 2) if interrupted else 0


def _hand_back(ost, running: dict) -> None:
    """Fail this run's running trials and re-enqueue their parameters for the next run."""
    from optuna.trial import TrialState

    for trial in list(running.values()):
        ost.tell(trial, state=TrialState.FAIL)
        ost.enqueue_trial(trial.params, skip_if_exists=False)
    running.clear()


def _write_importances(ost, study: Study, folder: Path) -> None:
    """Parameter importances per objective (Optuna's PED-ANOVA), when enough trials completed.

    PED-ANOVA ranks parameters by how much they matter for reaching *low* values, so a
    maximised objective is negated.  It needs no extra package (fANOVA needs scikit-learn).
    """
    from optuna.trial import TrialState

    from ..io import atomic_write_json

    done = [t for t in ost.get_trials(deepcopy=False, states=(TrialState.COMPLETE,))]
    out = {}
    if len(done) >= 4 and len(study.search) >= 1:
        for k, (label, direction) in enumerate(study.objectives):
            sign = -1.0 if direction == "maximize" else 1.0
            try:
                with warnings.catch_warnings():
                    warnings.simplefilter("ignore")
                    imp = optuna.importance.get_param_importances(
                        ost,
                        evaluator=optuna.importance.PedAnovaImportanceEvaluator(),
                        target=lambda t, k=k, sign=sign: sign * t.values[k],
                    )
                out[label] = {p: float(v) for p, v in imp.items()}
            except Exception as exc:  # noqa: BLE001 — e.g. a parameter that never varied
                out[label] = {"error": str(exc)}
    atomic_write_json(folder / "importances.json", out)
