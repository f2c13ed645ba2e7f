"""``finger-opt report``: (re)write the report of a study's results folder."""

from __future__ import annotations

from ..errors import ConfigError
from .base import Command


class ReportCommand(Command):
    name = "report"
    help = "write report.md and report.html of a sweep or search"
    description = "(Re)write the report of a study's results folder."

    def add_arguments(self, parser):
        parser.add_argument("folder", metavar="FOLDER", help="results/<name>")
        parser.add_argument("--storage", metavar="URL", help="refresh the tables from this storage first")
        parser.add_argument("--no-designs", action="store_true", help="skip the drawings of the best designs")

    def run(self, args) -> int:
        from pathlib import Path

        from ..report.study import write_report
        from ..studies.folder import finish_folder

        folder = Path(args.folder)
        if not (folder / "study.json").is_file():
            raise ConfigError("FOLDER", f"{folder} is not a study results folder (no study.json)")
        done = finish_folder(folder, args.storage, views=not args.no_designs)
        for w in done.written + write_report(folder, designs=False if args.no_designs else None):
            print(f"written {w}")
        return 0
