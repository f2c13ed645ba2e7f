"""The README's timing figures (registered for ``docs/figures.py``): each runs a benchmark, which times
finger-opt and its baseline side by side; ``--write`` rewrites them, ``--check`` checks their structure."""

from __future__ import annotations

import subprocess
import sys

from figures import ROOT, figure

BENCH_FIELD_COMMAND = "python benchmarks/bench_field.py --command --markdown"


@figure("field-command-speed", commands=[BENCH_FIELD_COMMAND], timing=True)
def field_command_speed(ctx) -> str:
    """The whole ``finger-opt field`` command against per-point IPOPT (``bench_field.py --command``)."""
    r = subprocess.run(
        [sys.executable, *BENCH_FIELD_COMMAND.split()[1:]], cwd=ROOT, capture_output=True, text=True, check=True
    )
    table = "\n".join(line for line in r.stdout.strip().splitlines() if not line.startswith("<!-- "))
    return f"`{BENCH_FIELD_COMMAND}` on the 2-core development machine:\n\n{table}\n"


BENCH_EQUILIBRIUM = "python benchmarks/bench_equilibrium.py"


@figure("equilibrium-speed", commands=[BENCH_EQUILIBRIUM], timing=True)
def equilibrium_speed(ctx) -> str:
    """A single equilibrium against per-point IPOPT on the same problems (``bench_equilibrium.py``)."""
    r = subprocess.run(
        [sys.executable, *BENCH_EQUILIBRIUM.split()[1:]], cwd=ROOT, capture_output=True, text=True, check=True
    )
    return f"```\n$ {BENCH_EQUILIBRIUM}\n{r.stdout.strip()}\n```\n"


BENCH_SWEEP = "python benchmarks/bench_sweep.py --repeat 5"
BENCH_REPORT = "python benchmarks/bench_report.py --repeat 3"


@figure("sweep-speed", commands=[BENCH_SWEEP, BENCH_REPORT], timing=True)
def sweep_speed(ctx) -> str:
    import re

    outs = {}
    for cmd in (BENCH_SWEEP, BENCH_REPORT):
        r = subprocess.run([sys.executable, *cmd.split()[1:]], cwd=ROOT, capture_output=True, text=True, check=True)
        outs[cmd] = r.stdout.strip()
    sw, rp = outs[BENCH_SWEEP], outs[BENCH_REPORT]

    def num(pattern, text):
        return float(re.search(pattern, text).group(1))

    mach_ms = num(r"analyses no-op\s+[\d.]+\s+([\d.]+)", sw)
    mach_pct = num(r"machinery / analyses alone:\s+([\d.]+) %", sw)
    inside = num(r"within one sweep .*?:\s+([\d.]+) %", sw)
    cli = num(r"whole command: ([\d.]+) s", sw)
    ev = num(r"evaluations \(plain loop of the analyses\)\s+([\d.]+)", rp)
    cold = num(r"report stage, first in the process\s+([\d.]+)", rp)
    warm = num(r"report stage, warm\s+([\d.]+)", rp)
    ratio = num(r"target < 1\): cold ([\d.]+)", rp)
    decide = num(r"decision stage \(front, references, views\)\s+([\d.]+)", rp)
    return (
        f"```\n$ {BENCH_SWEEP}\n{sw}\n\n$ {BENCH_REPORT}\n{rp}\n```\n\n"
        "Separate runs differ by up to ±15 % on this shared 2-core machine, so the overhead is measured two ways\n"
        f"that do not depend on that noise: the machinery alone costs about {mach_ms:.1f} ms per design ({mach_pct:.1f} % of the\n"
        f"analyses), and within one sweep the wall time exceeds the time spent inside the analyses by {inside:.1f} %\n"
        "(this also counts building each design's problem, the start-up and the tables). Study I's 100 designs\n"
        f"take {cli:.1f} s as a command (target: under 2 minutes). The report stage takes {cold:.2f} s the first time in a\n"
        f"process (importing matplotlib and Jinja2) and {warm:.2f} s warm, against {ev:.2f} s for the 100 evaluations\n"
        f"(target: less than the evaluations; ratio {ratio:.2f} cold). The decision stage ({decide:.2f} s) also\n"
        "computes the recommended designs' exact sensitivities and, as the study file has a `tolerances:`\n"
        "block, their 2000-sample tolerance analyses. The benchmarks time both sides in one run, so their\n"
        "ratios hold where the machine's speed drifts.\n"
    )


BENCH_REFINE = "python benchmarks/bench_refine.py"
BENCH_TOLERANCE = "python benchmarks/bench_tolerance.py"
BENCH_SENSITIVITY = "python benchmarks/bench_sensitivity.py"


@figure("design-speed", commands=[BENCH_REFINE, BENCH_TOLERANCE, BENCH_SENSITIVITY], timing=True)
def design_speed(ctx) -> str:
    outs = {}
    for cmd in (BENCH_REFINE, BENCH_TOLERANCE, BENCH_SENSITIVITY):
        r = subprocess.run([sys.executable, *cmd.split()[1:]], cwd=ROOT, capture_output=True, text=True, check=True)
        outs[cmd] = r.stdout.strip()
    sens = "\n".join(
        line for line in outs[BENCH_SENSITIVITY].splitlines() if line.startswith(("aukes2014", "largest", "time for"))
    )
    return (
        f"```\n$ {BENCH_REFINE}\n{outs[BENCH_REFINE]}\n\n$ {BENCH_TOLERANCE}\n{outs[BENCH_TOLERANCE]}\n\n"
        f"$ {BENCH_SENSITIVITY}    (the summary lines; it prints every derivative beside its difference)\n"
        f"{sens}\n```\n\nMeasured on the 2-core development machine, whose speed drifts by tens of per cent; each "
        "benchmark times both sides in one run, so the ratios hold.\n"
    )
