"""``finger-opt sweep`` and ``finger-opt search``: design studies from a study file."""

from __future__ import annotations

import signal
import sys

from ..errors import ConfigError
from .base import Command


def stopped(signum: int) -> str:
    """``interrupted`` (Ctrl-C) or ``stopped by SIGTERM``: how a run ended early, in words."""
    try:
        return "interrupted" if signum == signal.SIGINT else f"stopped by {signal.Signals(signum).name}"
    except ValueError:
        return f"stopped by signal {signum}"


class StudyCommand(Command):
    """What a sweep and a search share: the study file, workers, storage, the report at the end."""

    def add_arguments(self, parser):
        parser.add_argument("problem", metavar="STUDY.yaml", help="study file (sweeps/*.yaml)")
        parser.add_argument(
            "--workers", type=int, default=1, metavar="N", help="evaluator processes on this machine (default 1)"
        )
        parser.add_argument(
            "--storage",
            metavar="URL",
            help="shared postgresql://user:password@host/db (default: embedded SQLite in "
            "the results folder); libpq settings go in its query, e.g. "
            "?connect_timeout=30 (default 10 s)",
        )
        parser.add_argument(
            "--results-dir", default="results", metavar="DIR", help="write DIR/<name>/ (default: results)"
        )
        parser.add_argument(
            "--stale-after",
            type=float,
            default=60.0,
            metavar="S",
            help="seconds without a heartbeat before another worker takes a design over (default 60)",
        )
        parser.add_argument("--restart", action="store_true", help="discard stored results of this study first")
        parser.add_argument(
            "--no-report",
            action="store_true",
            help="skip report.md/report.html and the recommended designs' drawing data "
            "(recommended.csv is still written)",
        )

    @staticmethod
    def study(args):
        """The study file, once the arguments that need no file are checked."""
        from ..studies.backend import storage_url
        from ..studies.spec import load_study

        if args.workers < 1:
            raise ConfigError("--workers", f"must be >= 1, got {args.workers}")
        if not args.stale_after > 0:
            raise ConfigError("--stale-after", f"must be > 0 seconds, got {args.stale_after:g}")
        if args.storage is not None:
            storage_url(args.storage)
        return load_study(args.problem)

    @staticmethod
    def finish(out, st, skip_report: bool) -> None:
        """Print the counts and the recommended designs, write the report, list what was written."""
        from ..report.study import study_summary_text, write_report

        print(study_summary_text(out.folder, st.parameter_paths, st.objectives))
        written = list(out.written)
        if not skip_report:
            written += write_report(out.folder)
        for w in written:
            print(f"written {w}")


class SweepCommand(StudyCommand):
    name = "sweep"
    help = "evaluate a parameter grid of designs (YAML study file)"
    description = "Evaluate every grid point of a study once; resumable, shareable between machines."
    epilog = """A study file names a base problem, parameter grids (any numeric field by its
key path, e.g. hand.base_spacing_mm or hand.finger.links_mm[2], or the derived
beta1, beta2, tendon_travel_mm, phalanx_ratio, finger_length_mm), the metrics
(finger-opt metrics lists them) and the objectives.  Every grid point is
evaluated once; results go to RESULTS/<name>/ (results.csv, results.parquet,
plots, report.md, report.html).  Rerun the same command to continue an
interrupted sweep; run it on several machines with the same --storage
postgresql://... URL to share the work.

examples:
  finger-opt sweep sweeps/pulley_ratio.yaml
  finger-opt sweep sweeps/base_spacing.yaml --workers 2
  finger-opt sweep sweeps/base_spacing.yaml --storage postgresql://user:pw@db-host/finger
"""

    def run(self, args) -> int:
        from ..studies.sweep import run_sweep

        st = self.study(args)
        out = run_sweep(
            st,
            args.results_dir,
            workers=args.workers,
            storage=args.storage,
            stale_after=args.stale_after,
            restart=args.restart,
            views=not args.no_report,
        )
        c = out.counts
        if out.interrupted:
            print(
                f"finger-opt: {stopped(out.interrupted)}: {c['done']} of {st.n_points} points done; "
                "rerun the same command to continue",
                file=sys.stderr,
            )
            return 128 + out.interrupted
        print(
            f"sweep {st.name}: {out.evaluated} points evaluated by this run in {out.seconds:.1f} s; "
            f"{c['done']} of {st.n_points} done" + (f", {c['running']} running elsewhere" if c["running"] else "")
        )
        self.finish(out, st, args.no_report)
        return 0


class SearchCommand(StudyCommand):
    name = "search"
    help = "Optuna search over designs (study file with a search: block)"
    description = "Single- or multi-objective Optuna search with constraints; resumable."
    epilog = """The study file's search: block gives the parameter ranges, the sampler
(nsga2, tpe, random, qmc; auto = NSGA-II for several objectives, else TPE), the
trial budget and the seed; objectives and constraints (g <= 0) are the file's.

examples:
  finger-opt search sweeps/search_hand.yaml --n-trials 40
  finger-opt search sweeps/search_hand.yaml --workers 2 --storage postgresql://user:pw@db-host/finger
"""

    def add_arguments(self, parser):
        super().add_arguments(parser)
        parser.add_argument("--n-trials", type=int, metavar="N", help="trial budget (default: search.n_trials)")

    def run(self, args) -> int:
        from ..studies.search import run_search

        st = self.study(args)
        if args.n_trials is not None and args.n_trials < 1:
            raise ConfigError("--n-trials", f"must be >= 1, got {args.n_trials}")
        out = run_search(
            st,
            args.results_dir,
            workers=args.workers,
            storage=args.storage,
            n_trials=args.n_trials,
            stale_after=args.stale_after,
            restart=args.restart,
            views=not args.no_report,
        )
        if out.interrupted:
            print(
                f"finger-opt: {stopped(out.interrupted)} after {out.evaluated} trials; rerun the same command "
                "to continue",
                file=sys.stderr,
            )
            return 128 + out.interrupted
        print(
            f"search {st.name}: {out.evaluated} trials evaluated by this run in {out.seconds:.1f} s "
            f"(budget {out.n_trials})"
        )
        self.finish(out, st, args.no_report)
        return 0
