"""The README's figures: generated from the commands they quote, and checked.

Every number the README quotes from a command lives in a marked block::

    <!-- figure: NAME -->
    ...markdown this script writes...
    <!-- /figure: NAME -->

and each block is produced by a registered function that runs the quoted command(s) (through
the CLI, in this process) and returns the block's markdown.  Numbers go through ``ctx.n(value,
format)``, which records the exact value beside the printed text.

    python docs/figures.py --write [NAME ...]    # run the commands, rewrite the blocks and images
    python docs/figures.py --check [NAME ...]    # run them again and compare with the README
    python docs/figures.py --list

``--check`` rebuilds each block and compares it with the README's: the text around the numbers
must be the same, and every number the README prints must be the freshly computed value within
its printed rounding (half a unit of its last digit).  It exits 1 naming the figure and the number
that drifted (``study1: README says 2.07, the code gives 2.0734 (printed 2.07)``).

Timing figures (benchmarks: ``timing=True``) cannot be checked for equality on a shared machine:
``--write`` reruns them and rewrites the block, ``--check`` only checks the block's structure
(it is there, it quotes its commands, and it prints numbers).

A command whose own output is the block (a ``--markdown`` table) goes through
``ctx.verbatim(ctx.run(command))``: its numbers are checked like any other.

Adding a figure: a function ``fn(ctx) -> str`` decorated with ``@figure("name", commands=[...])``
and the two marker lines in the README.  ``ctx.run("finger-opt ...")`` runs a quoted command
(results under a temporary folder: ``--results-dir`` and ``--out`` are added or redirected);
``ctx.image(src, "docs/studies/x.png")`` copies a generated image into the docs on ``--write``.
"""

from __future__ import annotations

import argparse
import contextlib
import io
import json
import os
import re
import shlex
import shutil
import sys
import tempfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

ROOT = Path(__file__).resolve().parents[1]
README = ROOT / "README.md"
NUMBER = r"[−+-]?\d+(?:\.\d+)?"
MINUS = "−"


@dataclass
class Figure:
    name: str
    fn: Callable
    commands: list
    timing: bool = False


FIGURES: dict[str, Figure] = {}


def figure(name: str, *, commands: list[str], timing: bool = False):
    """Register ``fn(ctx) -> markdown`` as the README block ``name``."""

    def register(fn):
        if name in FIGURES:
            raise ValueError(f"figure {name!r} registered twice")
        FIGURES[name] = Figure(name, fn, list(commands), timing)
        return fn

    return register


@dataclass
class Context:
    tmp: Path
    write: bool
    numbers: list = field(default_factory=list)  # (exact value, printed text)
    images: list = field(default_factory=list)

    def n(self, value: float, spec: str = ".2f", *, plus: bool = False) -> str:
        """``value`` printed with ``spec`` (Unicode minus; ``plus``: a sign on positives), recorded."""
        text = format(float(value), spec)
        if plus and float(text) > 0:
            text = "+" + text
        text = text.replace("-", MINUS)
        self.numbers.append((float(value), text))
        return f"\x00{len(self.numbers) - 1}\x00"

    def verbatim(self, text: str) -> str:
        """``text`` (a command's own output) with every number recorded at its printed precision."""

        def one(m):
            got = m.group(0)
            decimals = len(got.split(".")[1]) if "." in got else 0
            return self.n(float(got.replace(MINUS, "-")), f".{decimals}f", plus=got.startswith("+"))

        return re.sub(NUMBER, one, text)

    def run(self, command: str) -> str:
        """Run a quoted ``finger-opt`` command in this process; its stdout.  Output folders go to tmp."""
        from finger_opt.cli import main

        done = self.tmp / ".commands.json"
        ran = json.loads(done.read_text()) if done.is_file() else {}
        if command in ran:
            return ran[command]
        argv = shlex.split(command)
        assert argv[0] == "finger-opt", command
        argv = argv[1:]
        if "--out" in argv:
            k = argv.index("--out")
            argv[k + 1] = str(self.tmp / argv[k + 1])
        if (argv[0] in ("sweep", "search", "refine") or "--from" in argv) and "--results-dir" not in argv:
            argv += ["--results-dir", str(self.tmp / "results")]
        buf = io.StringIO()
        cwd = os.getcwd()
        os.chdir(ROOT)
        try:
            with contextlib.redirect_stdout(buf), contextlib.redirect_stderr(io.StringIO()):
                rc = main(argv)
        finally:
            os.chdir(cwd)
        if rc != 0:
            raise RuntimeError(f"{command!r} exited with {rc}")
        ran[command] = buf.getvalue()
        done.write_text(json.dumps(ran))
        return ran[command]

    def results(self, name: str) -> Path:
        return self.tmp / "results" / name

    def out(self, rel: str) -> Path:
        return self.tmp / rel

    def image(self, src: Path, dst: str) -> None:
        self.images.append((Path(src), ROOT / dst))


def render(text: str, numbers: list) -> str:
    return re.sub("\x00(\\d+)\x00", lambda m: numbers[int(m.group(1))][1], text)


def blocks(readme: str) -> dict[str, tuple[int, int]]:
    """Block name → (start, end) character offsets of its content in the README."""
    out = {}
    for m in re.finditer(r"<!-- figure: ([\w.-]+) -->\n(.*?)<!-- /figure: \1 -->", readme, re.S):
        out[m.group(1)] = (m.start(2), m.end(2))
    return out


def wrap(md: str, width: int = 105) -> str:
    """Reflow the plain paragraphs of ``md`` to ``width`` (tables, lists, images, code left alone)."""
    import textwrap

    out, para, code = [], [], False

    def flush():
        if para:
            out.extend(textwrap.wrap(" ".join(para), width, break_long_words=False, break_on_hyphens=False))
            para.clear()

    for line in md.split("\n"):
        if line.startswith("```"):
            flush()
            code = not code
            out.append(line)
        elif (
            code
            or not line.strip()
            or line.lstrip()[:1] in "|!#<"
            or line.lstrip()[:2] in ("* ", "- ")
            or line.startswith("  ")
        ):
            flush()
            out.append(line)
        else:
            para.append(line.strip())
    flush()
    return "\n".join(out)


def compare(name: str, skeleton: str, numbers: list, old: str) -> list[str]:
    """Drifts between the README's block ``old`` and the fresh block (skeleton + numbers).

    Whitespace is compared loosely (``--write`` reflows paragraphs to the printed numbers' widths).
    """
    parts = re.split("\x00(\\d+)\x00", skeleton)
    pattern = "".join(
        re.sub(r"(\\\s|\\\n|\s)+", r"\\s+", re.escape(p)) if i % 2 == 0 else f"({NUMBER})" for i, p in enumerate(parts)
    )
    m = re.fullmatch(pattern, old, re.S)
    if m is None:
        fresh = render(skeleton, numbers)
        a, b = old.splitlines(), fresh.splitlines()
        line = next(
            (f"README: {x!r}\n    fresh:  {y!r}" for x, y in zip(a, b) if x != y),
            f"README has {len(a)} lines, the script writes {len(b)}",
        )
        return [f"{name}: the text differs from what the script writes (run --write):\n    {line}"]
    drifts = []
    for k, got in enumerate(m.groups()):
        value, printed = numbers[int(parts[2 * k + 1])]
        x = float(got.replace(MINUS, "-"))
        decimals = len(got.split(".")[1]) if "." in got else 0
        if abs(x - value) > 0.5 * 10**-decimals + 1e-9 * max(1.0, abs(value)):
            drifts.append(f"{name}: README says {got}, the code gives {value:.6g} (printed {printed})")
    return drifts


def run_figures(names: list[str], write: bool, readme_path: Path = README, workdir: Path | None = None) -> int:
    """Write or check the figures ``names``; 1 if a check failed (printed).

    ``workdir``: run every figure's commands under this folder (kept), instead of a temporary one
    per figure; a command already run there is not run again (tests share the bundled studies).
    """
    text = readme_path.read_text()
    where = blocks(text)
    problems = []
    fresh = {}  # name -> rewritten content (spliced in by position at the end)
    for name in names:
        fig = FIGURES[name]
        if name not in where:
            problems.append(f"{name}: no block <!-- figure: {name} --> in {readme_path.name}")
            continue
        old = text[where[name][0] : where[name][1]]
        if fig.timing and not write:
            missing = [c for c in fig.commands if c not in old]
            if missing or not re.search(NUMBER, old):
                problems.append(f"{name}: the timing block does not quote {missing or 'any number'}")
            continue
        with (
            contextlib.nullcontext(str(workdir))
            if workdir is not None
            else tempfile.TemporaryDirectory(prefix=f"figure-{name}-")
        ) as tmp:
            ctx = Context(Path(tmp), write)
            skeleton = fig.fn(ctx)
            if not skeleton.endswith("\n"):
                skeleton += "\n"
            if write:
                fresh[name] = wrap(render(skeleton, ctx.numbers))
                for src, dst in ctx.images:
                    dst.parent.mkdir(parents=True, exist_ok=True)
                    shutil.copyfile(src, dst)
            else:
                problems += compare(name, skeleton, ctx.numbers, old)
                problems += [
                    f"{name}: image {dst.relative_to(ROOT)} is missing (run --write)"
                    for _, dst in ctx.images
                    if not dst.is_file()
                ]
        print(f"figure {name}: {'written' if write else 'checked'}", file=sys.stderr)
    if write and fresh:
        new = text
        for name in sorted(fresh, key=lambda k: -where[k][0]):
            a, b = where[name]
            new = new[:a] + fresh[name] + new[b:]
        if new != text:
            readme_path.write_text(new)
    for p in problems:
        print(p)
    return 1 if problems else 0


def main(argv=None) -> int:
    import readme_figures  # noqa: F401  (registers the figures)
    import readme_figures_analyses  # noqa: F401  (the analyses sections: brakes, pullout, focus)
    import readme_figures_coupled  # noqa: F401  (finger–finger contact: Study II coupled)
    import readme_figures_speed  # noqa: F401  (the timing figures)

    ap = argparse.ArgumentParser(description="Generate (--write) or check (--check) the README's figures.")
    g = ap.add_mutually_exclusive_group(required=True)
    g.add_argument("--write", action="store_true")
    g.add_argument("--check", action="store_true")
    g.add_argument("--list", action="store_true")
    ap.add_argument("names", nargs="*", help="figures (default: all)")
    ap.add_argument("--readme", default=str(README), help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.list:
        for f in FIGURES.values():
            print(f"{f.name}{' (timing)' if f.timing else ''}: {'; '.join(f.commands)}")
        return 0
    unknown = [n for n in args.names if n not in FIGURES]
    if unknown:
        print(f"unknown figure(s) {', '.join(unknown)} (known: {', '.join(FIGURES)})")
        return 2
    return run_figures(args.names or list(FIGURES), args.write, Path(args.readme))


sys.modules.setdefault("figures", sys.modules[__name__])
sys.path.insert(0, str(Path(__file__).resolve().parent))

if __name__ == "__main__":
    sys.exit(main())
