"""Force-field speed: finger-opt's batched field against per-point IPOPT, side by side.

For 2-, 3- and 4-phalanx fingers (Table 3's finger and scaled variants) and
21², 41², 81² grids of object positions, one run times

* finger-opt: ``force_field`` on a one-finger hand (every point an exact,
  proved equilibrium on the closing-from-open branch);
* the baseline: IPOPT (MUMPS, tol 1e-12) solving the same minimum-potential
  problem point by point from the open posture, one solver built per phalanx
  count with the design and object as parameters.

It checks that both agree where both succeed (max |Δq| ≤ 1e-6 rad, same
active contacts: gap ≤ 1e-7 m) and prints µs per point, the speed ratio and
how many points disagree, split into "branch" (IPOPT settled with another set
of contacts: it is a local solver started from the open posture and may pass
through an object the closing finger is stopped by, which the closing-path
rule forbids) and "numeric" (same contacts, |Δq| > 1e-6 rad).

    python benchmarks/bench_field.py [--grids 21,41,81] [--phalanges 2,3,4] [--ipopt-max 2000]
                                     [--threads N] [--repeats 5] [--no-contact-curvature]
    python benchmarks/bench_field.py --command [--markdown]
    python benchmarks/bench_field.py --shapes [--grids 41] [--repeats 5]

``--command`` times the whole ``finger-opt field`` command (a fresh process, start-up
included) on a 101² grid of one Table 3 finger (object r 20 mm, tendon 25 N, x −60…60 mm,
y 25…150 mm) against per-point IPOPT on the same points, and prints field solve,
acquisition, start-up and total with the ratios (``--markdown``: as the README block).

``--shapes`` times the field on shaped objects beside today's circle, interleaved (one field
of each object in turn, ``--repeats`` rounds, the median reported): the Table 3 finger on a 41²
grid (x −60…60 mm, y 0…150 mm, tendon 25 N) against a circle of radius 20 mm, a sharp
40 × 40 mm box (the circle is its inscribed circle), and the box with 5 mm corners at 0° and at
30°.  It prints µs per point, the points that converged, and the box/circle ratio (issue 19's
target: at most 3×), and the process's CPU time per field with its ratio: on a shared machine the
wall time also counts the time the process waited for a core, the CPU time only its own work.

``--ipopt-max`` caps the points IPOPT solves per case (a random subset; its
cost per point is then extrapolated, which is fair: IPOPT's per-point cost
does not depend on the batch).  ``--threads`` is finger-opt's
``SolverOptions.threads`` (default: the machine's cores, as for a user); IPOPT
runs on one thread, so ``--threads 1`` gives the like-for-like single-core
ratio.  Each finger-opt field is timed ``--repeats`` times (default 5) and the
median reported; the timed fields are interleaved with the IPOPT solves (one
field, then a fifth of the solves, ...), so that both sample the same stretch
of a shared machine whose speed drifts by tens of per cent over seconds
(IPOPT's figure is a mean over up to 2000 solves).  One-time costs, paid once per process
in real use (compiled kernels once per machine), are kept out: an untimed
warm-up field on the first grid builds and compiles the kernels, and the
0.4 s SciPy import that the first over-determined point triggers falls into
one repeat, which the median discards.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from baseline import ipopt_solver  # noqa: E402

from finger_opt.analyses.field import force_field
from finger_opt.model.design import FingerDesign, design_vector
from finger_opt.model.hand import Hand
from finger_opt.statics.equilibrium import SolverOptions

MM, DEG = 1e-3, np.pi / 180


def finger(n: int) -> FingerDesign:
    links = {2: [70, 50], 3: [57, 40, 28], 4: [48, 36, 26, 20]}[n]
    radii = {2: [12, 7], 3: [12, 8.4, 3.5], 4: [12, 8.4, 5, 3]}[n]
    pre = {2: [-40, -50], 3: [-40, -60, -40], 4: [-40, -60, -50, -40]}[n]
    lim = [[0, 120]] + [[-20, 100]] * (n - 1)
    return FingerDesign(
        links=np.array(links) * MM,
        pad_radius=10 * MM,
        joint_limits=np.array(lim) * DEG,
        pulley_radii=np.array(radii) * MM,
        stiffness=0.063,
        preload=np.array(pre) * DEG,
        base=[0.033, 0.0],
    )


COMMAND_HAND = """name: bench-field-command
hand:
  finger: {links_mm: [57, 40, 28], pad_radius_mm: 10, joint_limits_deg: [[0, 120], [-20, 100], [0, 100]],
           pulley_radii_mm: [12, 8.4, 3.5], stiffness_Nm_per_rad: 0.063, preload_deg: [-40, -60, -40]}
  fingers: [{base_mm: [33, 0], flexion: ccw}]
tendon_N: 25
object: {radius_mm: 20}
field: {x_mm: [-60, 60, 101], y_mm: [25, 150, 101]}
"""


def command_row(ipopt_max: int, repeats: int, markdown: bool) -> None:
    """The whole ``finger-opt field`` command on the 101² grid against per-point IPOPT.

    The command runs as a user runs it (a fresh process, ``--no-plots``), ``repeats``
    times, interleaved with shares of the IPOPT solves of a random sample of its valid
    points (IPOPT's total is its mean per point times the valid points); the medians are
    reported.  Field solve and acquisition are the command's own timings
    (``summary.json``); start-up is the rest of its wall time (imports, problem, kernels,
    pull-in, tables).  The command runs with Python's bytecode cache, as on a user's
    machine (an install compiles it, or the first import writes it): an environment with
    ``PYTHONDONTWRITEBYTECODE`` set, as the development machine's is, would compile the
    31 modules it imports from source on every run (0.05 s).
    """
    import json
    import os
    import subprocess
    import tempfile

    from finger_opt.config.hand import hand_problem_from_text

    hp = hand_problem_from_text(COMMAND_HAND)
    d = hp.hand.fingers[0]
    S = ipopt_solver(d.n)
    dv = design_vector(d)
    X, Y = np.meshgrid(hp.xs, hp.ys)
    pts = np.c_[X.ravel(), Y.ravel()]
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        prob = Path(tmp) / "hand.yaml"
        prob.write_text(COMMAND_HAND)
        cmd = [
            sys.executable,
            "-m",
            "finger_opt.cli",
            "field",
            str(prob),
            "--out",
            str(Path(tmp) / "out"),
            "--no-plots",
        ]
        env = {k: v for k, v in os.environ.items() if k != "PYTHONDONTWRITEBYTECODE"}
        # untimed: compiles the kernels (once per machine) and writes the bytecode cache
        subprocess.run(cmd, check=True, capture_output=True, env=env)
        summ = json.loads((Path(tmp) / "out" / "summary.json").read_text())
        valid = summ["n_valid"]
        rng = np.random.default_rng(1)
        sample = rng.choice(pts.shape[0], min(ipopt_max, pts.shape[0]), replace=False)
        t_ip, n_ip = 0.0, 0
        for chunk in np.array_split(sample, repeats):
            t0 = time.perf_counter()
            subprocess.run(cmd, check=True, capture_output=True, env=env)
            wall = time.perf_counter() - t0
            summ = json.loads((Path(tmp) / "out" / "summary.json").read_text())
            rows.append((wall, summ["solve_seconds"], summ["acquisition_seconds"]))
            for k in chunk:
                p = np.r_[dv, pts[k], hp.object_radius, hp.tendon]
                t1 = time.perf_counter()
                S(x0=d.open_posture, p=p, lbx=d.lower, ubx=d.upper, lbg=0, ubg=np.inf)
                t_ip += time.perf_counter() - t1
                n_ip += 1
    wall, solve, acq = (float(np.median([r[i] for r in rows])) for i in range(3))
    startup = wall - solve - acq
    ipopt = t_ip / n_ip * valid
    lines = [
        "| `finger-opt field`, 101² grid, one Table 3 finger | time [s] | IPOPT / this |",
        "|---|---|---|",
        f"| field solve ({pts.shape[0]} points and the {hp.xs.size}-point palm row, {valid} valid) "
        f"| {solve:.2f} | {ipopt / solve:.0f}× |",
        f"| acquisition | {acq:.2f} ({acq / solve * 100:.0f} % of the solve) | |",
        f"| start-up and the rest (imports, kernels, pull-in, tables) | {startup:.2f} | |",
        f"| **whole command** | **{wall:.2f}** | **{ipopt / wall:.1f}×** |",
        f"| per-point IPOPT on the {valid} valid points ({t_ip / n_ip * 1e3:.2f} ms each) | {ipopt:.1f} | 1× |",
    ]
    if markdown:
        print("<!-- figure: field-command-speed -->")
        print("\n".join(lines))
        print("<!-- /figure: field-command-speed -->")
    else:
        print(f"whole command on the 101² grid (median of {repeats}; IPOPT: {n_ip} points, extrapolated)")
        print("\n".join(lines))


def shapes_rows(grid: int, repeats: int, tendon: float, opt: SolverOptions) -> None:
    """The ``--shapes`` rows: circle, sharp box, rounded box at 0° and 30°, interleaved."""
    from finger_opt.model.shape import box, circle

    objects = [
        ("circle r 20 mm", circle(20 * MM)),
        ("box 40x40 mm, sharp", box([40 * MM, 40 * MM])),
        ("box 40x40 mm, r 5 mm, 0°", box([40 * MM, 40 * MM], 5 * MM)),
        ("box 40x40 mm, r 5 mm, 30°", box([40 * MM, 40 * MM], 5 * MM, angle=30 * DEG)),
    ]
    hand = Hand((finger(3),))
    xs, ys = np.linspace(-0.06, 0.06, grid), np.linspace(0.0, 0.15, grid)
    for _, obj in objects:  # untimed warm-up: build, compile and import once
        force_field(hand, xs[::4], ys[::4], obj, tendon, options=opt, progress=False)
    runs = {name: [] for name, _ in objects}
    cpu = {name: [] for name, _ in objects}
    fields = {}
    for _ in range(repeats):
        for name, obj in objects:
            t0, c0 = time.perf_counter(), time.process_time()
            fields[name] = force_field(hand, xs, ys, obj, tendon, options=opt, progress=False)
            runs[name].append(time.perf_counter() - t0)
            cpu[name].append(time.process_time() - c0)
    print(
        f"force field of the Table 3 finger on a {grid}² grid (x -60..60 mm, y 0..150 mm), tendon {tendon:g} N, "
        f"{opt.threads} thread(s); median of {repeats} interleaved runs"
    )
    print(
        f"{'object':<28} {'points':>7} {'valid':>6} {'converged':>10} {'field [s]':>10} {'µs/pt':>8} {'/ circle':>9} "
        f"{'CPU [s]':>8} {'/ circle':>9}"
    )
    base = base_cpu = None
    for name, _ in objects:
        ff = fields[name]
        b = ff.forces.batches[0]
        M = ff.forces.points.shape[0] + (0 if ff.palm is None else ff.palm.points.shape[0])
        t = float(np.median(runs[name]))
        us = t / M * 1e6
        c = float(np.median(cpu[name]))
        base, base_cpu = base or us, base_cpu or c
        print(
            f"{name:<28} {M:>7} {int(b.valid.sum()):>6} {int(b.converged.sum()):>10} {t:>10.3f} {us:>8.1f} "
            f"{us / base:>8.2f}× {c:>8.3f} {c / base_cpu:>8.2f}×"
        )


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--grids", default="21,41,81")
    ap.add_argument("--phalanges", default="2,3,4")
    ap.add_argument("--ipopt-max", type=int, default=2000)
    ap.add_argument("--radius-mm", type=float, default=20.0)
    ap.add_argument("--tendon", type=float, default=25.0)
    ap.add_argument(
        "--repeats",
        type=int,
        default=5,
        help="finger-opt fields timed per case, interleaved with the IPOPT solves; the median is reported",
    )
    ap.add_argument(
        "--threads",
        type=int,
        default=None,
        help="finger-opt threads (default: SolverOptions default, the machine's cores)",
    )
    ap.add_argument(
        "--no-contact-curvature",
        action="store_true",
        help="SolverOptions(contact_curvature=False): the conservative Newton model throughout",
    )
    ap.add_argument(
        "--command",
        action="store_true",
        help="only the whole `finger-opt field` command on the 101² grid against IPOPT",
    )
    ap.add_argument(
        "--markdown",
        action="store_true",
        help="with --command: print the README's <!-- figure: field-command-speed --> block",
    )
    ap.add_argument(
        "--shapes",
        action="store_true",
        help="the field on boxes beside the circle (Table 3 finger, first of --grids, default 41²)",
    )
    args = ap.parse_args()
    if args.shapes:
        kw = {} if args.threads is None else {"threads": args.threads}
        grid = 41 if args.grids == "21,41,81" else int(args.grids.split(",")[0])
        shapes_rows(grid, args.repeats, args.tendon, SolverOptions(**kw))
        return
    if args.command or args.markdown:
        command_row(args.ipopt_max, args.repeats, args.markdown)
        return
    R = args.radius_mm * MM
    rng = np.random.default_rng(0)
    kw = {} if args.threads is None else {"threads": args.threads}
    opt = SolverOptions(contact_curvature=not args.no_contact_curvature, **kw)
    grids = [int(v) for v in args.grids.split(",")]
    print(
        f"force field of one finger, object radius {args.radius_mm:g} mm, tendon {args.tendon:g} N; "
        f"grid x -60..60 mm, y 0..150 mm; finger-opt on {opt.threads} thread(s), IPOPT on 1"
        + ("" if opt.contact_curvature else "; contact_curvature off")
    )
    print(
        f"{'n':>2} {'grid':>6} {'points':>7} {'valid':>6} {'finger-opt [s]':>15} {'µs/pt':>7} "
        f"{'IPOPT µs/pt':>12} {'ratio':>7} {'max|dq| [rad]':>14} {'branch/numeric/failed of':>26}"
    )
    for n in [int(v) for v in args.phalanges.split(",")]:
        d = finger(n)
        hand = Hand((d,))
        S = ipopt_solver(n)
        dv = design_vector(d)
        # untimed warm-up: build, compile and import once
        force_field(
            hand,
            np.linspace(-0.06, 0.06, grids[0]),
            np.linspace(0, 0.15, grids[0]),
            R,
            args.tendon,
            options=opt,
            progress=False,
        )
        for g in grids:
            xs = np.linspace(-0.06, 0.06, g)
            ys = np.linspace(0.0, 0.15, g)
            ff = force_field(hand, xs, ys, R, args.tendon, options=opt, progress=False)
            b = ff.forces.batches[0]
            pts = ff.forces.points
            sample = np.flatnonzero(b.valid)
            if sample.size > args.ipopt_max:
                sample = rng.choice(sample, args.ipopt_max, replace=False)
            # Interleaved: one finger-opt field, then a share of the IPOPT solves, and
            # so on, so both sample the same stretch of a machine whose speed drifts
            # by tens of per cent over seconds.
            runs, t_ip = [], 0.0
            dq_max, branch, numeric, failed = 0.0, 0, 0, 0
            for chunk in np.array_split(sample, args.repeats):
                t0 = time.perf_counter()
                force_field(hand, xs, ys, R, args.tendon, options=opt, progress=False)
                runs.append(time.perf_counter() - t0)
                for k in chunk:
                    p = np.r_[dv, pts[k], R, args.tendon]
                    t1 = time.perf_counter()
                    sol = S(x0=d.open_posture, p=p, lbx=d.lower, ubx=d.upper, lbg=0, ubg=np.inf)
                    t_ip += time.perf_counter() - t1
                    if not (S.stats()["success"] and b.converged[k]):
                        failed += 1
                        continue
                    q_ip = np.asarray(sol["x"]).ravel()
                    g_ip = np.asarray(sol["g"]).ravel()
                    same_set = np.array_equal(g_ip <= 1e-7, b.active[k])
                    dq = float(np.max(np.abs(q_ip - b.q[k])))
                    if not same_set:
                        branch += 1
                    elif dq > 1e-6:
                        numeric += 1
                    else:
                        dq_max = max(dq_max, dq)
            t_fo = float(np.median(runs))
            ip_us = t_ip / max(sample.size, 1) * 1e6
            fo_us = t_fo / pts.shape[0] * 1e6
            print(
                f"{n:>2} {g:>4}² {pts.shape[0]:>7} {int(b.valid.sum()):>6} {t_fo:>15.3f} {fo_us:>7.1f} "
                f"{ip_us:>12.1f} {ip_us / fo_us:>7.1f} {dq_max:>14.1e} "
                f"{f'{branch}/{numeric}/{failed} of {sample.size}':>26}"
            )


if __name__ == "__main__":
    main()
