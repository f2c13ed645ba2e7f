"""The ``finger-opt`` command line: parse, call the library, print or write.

Exit status: 0 success; 1 the analysis ran but found no valid answer (e.g.
an equilibrium that does not converge, or an invalid object position: the
result is still printed); 2 a user mistake (bad problem file or arguments) or
an unusable storage or disk (unreachable, damaged, full), reported on one line
of stderr without a traceback; 128 + N a sweep or search stopped by signal N
(130 Ctrl-C, 143 SIGTERM, 129 SIGHUP) after handing its points back.
"""

from __future__ import annotations

import argparse
import json
import sys

from .errors import ConfigError

EPILOG_MAIN = """examples:
  finger-opt equilibrium problems/aukes2014_pinch.yaml
  finger-opt equilibrium problems/aukes2014_pinch.yaml --json
  finger-opt equilibrium problems/aukes2014_pinch.yaml --plot results/pinch.png
  finger-opt brakes problems/aukes2014_pinch.yaml --gamma 2 --mu 0.5 --out results/brakes
  finger-opt field problems/aukes2014_spacing_33.yaml --out results/spacing33
  finger-opt pullout problems/aukes2014_spacing_33.yaml --angles-deg 0,15,30,45,60
  finger-opt focus problems/zayas1992_robust_50deg.yaml --out results/zayas50
  finger-opt export-mjcf problems/aukes2014_pinch.yaml -o results/pinch.xml
  finger-opt verify problems/aukes2014_pinch.yaml
  finger-opt sweep sweeps/pulley_ratio.yaml
  finger-opt search sweeps/search_hand.yaml --workers 2
  finger-opt report results/pulley_ratio
  finger-opt sensitivity problems/aukes2014_pinch.yaml
  finger-opt tolerance sweeps/pulley_ratio.yaml --from knee
  finger-opt refine sweeps/pulley_ratio.yaml --from knee --objective tip_force_N
  finger-opt metrics
"""

EPILOG_EQ = """The problem file gives the finger (mm, deg, N·m), the tendon tension (N) and
the object (mm).  The finger closes from its open posture as the tension rises
from zero; the answer is the equilibrium it settles in, checked by the eq. 25
residual.

example:
  finger-opt equilibrium problems/aukes2014_pinch.yaml --json --plot pinch.png
"""


class _Parser(argparse.ArgumentParser):
    """argparse with one-line errors and exit status 2."""

    def error(self, message):  # noqa: D401
        self.exit(2, f"{self.prog}: {message}\n")


_PLOT_SUFFIXES = (".png", ".pdf", ".svg")


def _check_plot_path(path: str, option: str) -> None:
    """Reject a plot path matplotlib cannot write before any work is done."""
    from pathlib import Path

    p = Path(path)
    if p.suffix.lower() not in _PLOT_SUFFIXES:
        raise ConfigError(option, f"must end in one of {', '.join(_PLOT_SUFFIXES)}, got {path!r}")
    for parent in p.parents:
        if parent.exists():
            if not parent.is_dir():
                raise ConfigError(option, f"{parent} is a file, not a folder")
            break


def _cmd_equilibrium(args) -> int:
    from .config.problem import load_problem
    from .report.equilibrium import equilibrium_table, equilibrium_to_dict
    from .statics.equilibrium import solve_equilibrium

    if args.plot:
        _check_plot_path(args.plot, "--plot")
    prob = load_problem(args.problem)
    eq = solve_equilibrium(prob.design, prob.object_center, prob.object_radius, prob.tendon,
                           locked=prob.locked)
    if args.plot:
        from .report.draw import plot_equilibrium
        plot_equilibrium(eq, prob.design, prob.object_center, prob.object_radius, args.plot,
                         title=prob.name)
    if args.json:
        print(json.dumps(equilibrium_to_dict(eq)))
    else:
        print(equilibrium_table(eq, title=f"{prob.name}: equilibrium"))
        if args.plot:
            print(f"\nplot written to {args.plot}")
    return 0 if eq.converged else 1


EPILOG_BRAKES = """The brakes lock every joint at the equilibrium of the problem file (or at the
angles of --lock-deg, free joints settling first).  Each contact's normal force
is then scaled by gamma and a tangential force lambda*f_n added along the
phalanx surface, lambda in [-mu, mu]; the brakes must hold the change (eq. 25,
the paper's eqs. 30-32).  With a brakes: block in the problem file, the
smallest electrolaminate brake per joint is sized for required torque x safety.

examples:
  finger-opt brakes problems/aukes2014_pinch.yaml
  finger-opt brakes problems/aukes2014_pinch.yaml --gamma 2 --mu 0 --json
  finger-opt brakes problems/aukes2014_pinch.yaml --safety 2 --out results/brakes
"""


def _nonneg(option: str, value, minimum: float = 0.0):
    if value is None:
        return None
    if not (value == value) or value < minimum or value == float("inf"):
        raise ConfigError(option, f"must be a finite number >= {minimum:g}, got {value:g}")
    return value


def _lock_angles(text: str, prob):
    """``--lock-deg 76,32,free`` → radians with NaN for free joints, checked against the limits."""
    import numpy as np

    parts = [p.strip() for p in text.split(",")]
    n = prob.design.n
    if len(parts) != n:
        raise ConfigError("--lock-deg", f"must have {n} comma-separated values (one per joint), got {len(parts)}")
    out = np.full(n, np.nan)
    for i, p in enumerate(parts):
        if p.lower() in ("free", "-", "nan", ""):
            continue
        try:
            v = float(p)
        except ValueError:
            raise ConfigError(f"--lock-deg[{i}]", f"must be a number or 'free', got {p!r}") from None
        lo, hi = np.degrees(prob.design.joint_limits[i])
        if not (v == v) or not lo - 1e-9 <= v <= hi + 1e-9:
            raise ConfigError(f"--lock-deg[{i}]", f"must lie within the joint limits [{lo:g}, {hi:g}]")
        out[i] = np.radians(v)
    return out


def _cmd_brakes(args) -> int:
    from .analyses.brakes import BrakeAnalysisError, LockPostureError, brakes_for_problem
    from .config.problem import load_problem
    from .report.brakes import brakes_table, brakes_to_dict, write_brake_outputs

    gamma = _nonneg("--gamma", args.gamma)
    mu = _nonneg("--mu", args.mu)
    safety = _nonneg("--safety", args.safety, 1.0)
    if args.out:
        from pathlib import Path
        p = Path(args.out)
        if p.exists() and not p.is_dir():
            raise ConfigError("--out", f"{p} is a file, not a folder")
    prob = load_problem(args.problem)
    locked = _lock_angles(args.lock_deg, prob) if args.lock_deg is not None else None
    try:
        res = brakes_for_problem(prob, gamma=gamma, mu=mu, safety=safety, locked=locked)
    except LockPostureError as exc:
        if "overlaps" in str(exc):   # the object cannot be where the file puts it: a user mistake
            raise ConfigError("object.center_mm", str(exc).split(": ", 1)[-1]) from None
        print(f"finger-opt: brakes: {exc}", file=sys.stderr)
        return 1
    except BrakeAnalysisError as exc:
        where = ("--lock-deg" if args.lock_deg else
                 "locked_deg" if "locked" in str(exc) else "brakes.load_cases")
        raise ConfigError(where, str(exc)) from None
    written = write_brake_outputs(res, args.out, prob.name or "problem") if args.out else []
    if args.json:
        print(json.dumps(brakes_to_dict(res)))
    else:
        print(brakes_table(res, title=f"{prob.name}: brake torques"))
        for w in written:
            print(f"written {w}")
    return 0


EPILOG_FIELD = """Solves every finger of the hand at every grid point (object fixed), sums the
forces, integrates the quasi-static object trajectories (eq. 33) and measures
the acquisition region and the pull-in force.

examples:
  finger-opt field problems/aukes2014_spacing_33.yaml --out results/spacing33
  finger-opt field problems/aukes2014_spacing_60.yaml --out results/spacing60 --goal grasp
"""

EPILOG_PULLOUT = """The object settles in the hand from object.center_mm (default: on the centre
line touching the palm); then a force along each angle (0 = straight out of
the palm, positive towards +x) grows until no equilibrium remains.

With --friction MU (or a problem file with a friction: block) the load grows in
increments along each angle and every step solves the quasi-static problem with
Coulomb friction (stick, slip, separated per contact) from the previous state;
the free and locked hands are pulled with and without friction.

examples:
  finger-opt pullout problems/aukes2014_spacing_33.yaml --angles-deg 0,15,30,45,60
  finger-opt pullout problems/aukes2014_spacing_33.yaml --lock-joints 2 --json
  finger-opt pullout problems/aukes2014_pullout_44mm.yaml --friction 0.5 --locked 2 --out results/pullout44
"""


def _float_list(text: str, option: str) -> list[float]:
    if not text.strip():
        raise ConfigError(option, "must list at least one comma-separated number, got an empty string")
    out = []
    for i, p in enumerate(text.split(",")):
        try:
            v = float(p)
        except ValueError:
            raise ConfigError(f"{option}[{i}]", f"must be a number, got {p.strip()!r}") from None
        if v != v or abs(v) == float("inf"):
            raise ConfigError(f"{option}[{i}]", "must be a finite number")
        out.append(v)
    return out


def _out_dir(path: str, option: str = "--out"):
    from pathlib import Path
    p = Path(path)
    if p.exists() and not p.is_dir():
        raise ConfigError(option, f"{p} is a file, not a folder")
    return p


def _cmd_field(args) -> int:
    from .analyses.acquisition import acquisition_region, pull_in
    from .analyses.field import force_field
    from .config.hand import load_hand_problem
    from .report.field import field_summary, write_field_outputs

    out = _out_dir(args.out)
    if args.refine is not None and not 0 <= args.refine <= 4:
        raise ConfigError("--refine", f"must be a whole number from 0 to 4, got {args.refine}")
    hp = load_hand_problem(args.problem)
    ff = force_field(hp.hand, hp.xs, hp.ys, hp.object_radius, hp.tendon)
    acq = acquisition_region(hp.hand, ff, hp.goal_half_width, hp.goal_gap, hp.external_force,
                             refine=hp.refine if args.refine is None else args.refine,
                             exact=hp.exact or args.exact, step=hp.step, max_steps=hp.max_steps,
                             goal=args.goal or hp.goal)
    pin = pull_in(hp.hand, ff, hp.object_center)
    written = write_field_outputs(ff, acq, pin, hp.hand, out, hp.name, plots=not args.no_plots)
    summ = field_summary(ff, acq, pin)
    print(f"{hp.name}: {summ['n_points']} points ({summ['n_valid']} valid, {summ['n_failed']} failed) "
          f"x {len(hp.hand)} fingers in {summ['solve_seconds']:.2f} s "
          f"({summ['us_per_point_per_finger']:.0f} µs per point per finger)")
    pi, mx = summ["pull_in_N"], summ["max_pull_in_N"]
    print(f"pull-in at ({summ['pull_in_position_mm'][0]:.1f}, {summ['pull_in_position_mm'][1]:.1f}) mm: "
          f"{'n/a' if pi is None else f'{pi:.3f} N'}; maximum over the field "
          + ("n/a (no valid point)" if mx is None else
             f"{mx:.3f} N at ({summ['max_pull_in_position_mm'][0]:.1f}, "
             f"{summ['max_pull_in_position_mm'][1]:.1f}) mm"))
    over = summ["hull_overestimate"]
    print(f"acquisition ({acq.goal_kind} goal): {summ['acquisition_area_mm2']:.0f} mm² "
          f"(convex hull {summ['convex_hull_area_mm2']:.0f} mm²"
          + (f", {over * 100:+.0f} %" if over is not None else "") + ")")
    for w in written:
        print(f"written {w}")
    return 0


def _cmd_pullout(args) -> int:
    import numpy as np

    from .analyses.pullout import pullout
    from .config.hand import load_hand_problem
    from .report.pullout import plot_pullout, pullout_to_dict

    out = _out_dir(args.out) if args.out else None
    hp = load_hand_problem(args.problem)
    angles = np.radians(_float_list(args.angles_deg, "--angles-deg")) if args.angles_deg is not None else hp.angles
    lock = _float_list(args.lock_joints, "--lock-joints") if args.lock_joints is not None else hp.lock_joints
    nmin = min(f.n for f in hp.hand.fingers)
    for i, j in enumerate(lock):
        if j != int(j) or not 1 <= j <= nmin:
            raise ConfigError(f"--lock-joints[{i}]", f"must be a whole joint number 1..{nmin}, got {j:g}")
    lock = [int(j) for j in lock]
    if args.friction is not None or (hp.friction is not None and not args.frictionless):
        return _pullout_friction(args, hp, angles, lock, out)
    results = [pullout(hp.hand, hp.object_radius, hp.tendon, hp.object_center, angles,
                       max_force=hp.max_force, tolerance=hp.force_tol)]
    if lock:
        results.append(pullout(hp.hand, hp.object_radius, hp.tendon, hp.object_center, angles,
                               lock_joints=lock, max_force=hp.max_force, tolerance=hp.force_tol))
    data = pullout_to_dict(results, lock)
    if out is not None:
        from .io import atomic_write_json, atomic_write_text
        out.mkdir(parents=True, exist_ok=True)
        import pandas as pd
        atomic_write_text(out / "pullout.csv", pd.concat([r.frame() for r in results]).to_csv(index=False))
        atomic_write_json(out / "pullout.json", data)
        plot_pullout(results, out / "pullout.png", title=f"{hp.name}: pullout force")
    if args.json:
        print(json.dumps(data))
    else:
        print(f"{hp.name}: frictionless pullout, object settled at "
              f"({results[0].start[0] * 1e3:.1f}, {results[0].start[1] * 1e3:.1f}) mm")
        head = f"{'angle [deg]':>11} {'free [N]':>10}" + (f" {'locked ' + ','.join(map(str, lock)) + ' [N]':>16}" if lock else "")
        if lock and any("wedged" in r for r in results[1].reason):
            print("(locked: the wedged grasp's holding capacity before the object moves, a lower bound)")
        print(head)
        for a in range(len(angles)):
            row = f"{np.degrees(angles[a]):>11.1f} {results[0].force[a]:>10.3f}"
            if lock:
                row += f" {results[1].force[a]:>16.3f}"
            print(row)
        if out is not None:
            print(f"written {out / 'pullout.csv'}, {out / 'pullout.json'}, {out / 'pullout.png'}")
    return 0


def _pullout_friction(args, hp, angles, lock, out) -> int:
    """``pullout --friction MU`` (or a file with ``friction:``): incremental frictional pullout,
    free and locked, with and without friction, from one settled grasp."""
    import numpy as np

    from .analyses.field import hand_forces
    from .analyses.friction import FrictionModel, frictional_pullout
    from .analyses.pullout import settle

    if args.friction is not None:
        mu = args.friction
        if not (mu == mu and 0 <= mu < float("inf")):
            raise ConfigError("--friction", f"must be a finite number >= 0, got {mu:g}")
        rot = hp.friction.rotation if hp.friction is not None else "free"
        fm = FrictionModel.uniform(hp.hand, mu, rotation=rot)
    else:
        fm = hp.friction
    increment = hp.increment if args.increment is None else _nonneg("--increment", args.increment, 1e-6)
    x0, outcome = settle(hp.hand, hp.object_radius, hp.tendon, hp.object_center)
    hf = hand_forces(hp.hand, x0[None], hp.object_radius, hp.tendon)
    settled = None
    if hf.ok[0] and hf.contacts[:, 0].sum() > 0:
        settled = (x0, [b.q[0] for b in hf.batches])
    zero = FrictionModel(tuple(np.zeros_like(m) for m in fm.mu), 0.0, fm.rotation)
    runs = [(zero, ())] + ([(zero, tuple(lock))] if lock else [])
    if not fm.frictionless:
        runs += [(fm, ())] + ([(fm, tuple(lock))] if lock else [])
    results = []
    for model, lj in runs:
        results.append(frictional_pullout(
            hp.hand, hp.object_radius, hp.tendon, hp.object_center, angles, friction=model,
            lock_joints=lj, max_force=hp.max_force, increment=increment, tolerance=hp.force_tol,
            settled=settled, start_outcome=outcome))
    from .report.friction import frictional_pullout_to_dict, run_label
    data = frictional_pullout_to_dict(results)
    data["problem"] = hp.name
    data["object_radius_mm"] = hp.object_radius * 1e3
    data["tendon_N"] = hp.tendon
    written = []
    if out is not None:
        written = _write_friction_outputs(hp, results, out, plots=not args.no_plots)
    if args.json:
        print(json.dumps(data))
        return 0
    print(f"{hp.name}: frictional pullout (incremental, Coulomb; object rotation {fm.rotation}), "
          f"object settled at ({x0[0] * 1e3:.1f}, {x0[1] * 1e3:.1f}) mm, tendon {hp.tendon:g} N")
    labels = [run_label(r) for r in results]
    print(f"{'angle [deg]':>11} " + " ".join(f"{lb:>24}" for lb in labels))
    for a in range(len(angles)):
        print(f"{np.degrees(angles[a]):>11.1f} " + " ".join(f"{r.force[a]:>24.3f}" for r in results))
    for r in results:
        for p in r.paths:
            for ev in p.releases:
                print(f"{run_label(r)}, {np.degrees(p.angle):g}°: brake of finger {ev['finger']} joint "
                      f"{ev['joint']} slipped at {ev['load_N']:.3f} N ({ev['torque_Nm']:.4f} N·m > "
                      f"{ev['limit_Nm']:g} N·m); the joint is free from there")
    print(f"solved in {sum(r.seconds for r in results):.1f} s; largest equilibrium residual "
          f"{max((m for m in (run['max_residual'] for run in data['runs']) if m is not None), default=float('nan')):.1e}")
    for w in written:
        print(f"written {w}")
    ok = all(np.isfinite(r.force).all() and len(r.paths) for r in results)
    return 0 if ok else 1


def _write_friction_outputs(hp, results, out, plots=True) -> list:
    """pullout.csv, trajectories.csv, pullout.json and the plots of the frictional pullout."""
    import numpy as np

    from .io import atomic_write_json, atomic_write_text
    from .report.friction import (frictional_pullout_to_dict, plot_polar, plot_trajectories,
                                  pullout_table, trajectories_table)

    out.mkdir(parents=True, exist_ok=True)
    files = [out / "pullout.csv", out / "trajectories.csv", out / "pullout.json"]
    atomic_write_text(files[0], pullout_table(results).to_csv(index=False))
    atomic_write_text(files[1], trajectories_table(results).to_csv(index=False))
    data = frictional_pullout_to_dict(results)
    data.update(problem=hp.name, object_radius_mm=hp.object_radius * 1e3, tendon_N=hp.tendon)
    atomic_write_json(files[2], data)
    if plots:
        from .analyses.field import force_field
        ff = force_field(hp.hand, hp.xs, hp.ys, hp.object_radius, hp.tendon, progress=None)
        plot_polar(results, out / "pullout_polar.png", title=f"{hp.name}: pullout force [N]")
        files.append(out / "pullout_polar.png")
        degs = np.degrees(results[0].angles)
        show = [a for a in (0.0, 30.0) if np.any(np.abs(degs - a) < 1e-9)] or [float(degs[0])]
        plot_trajectories(results, ff, out / "trajectories.png", angles_deg=show,
                          title=f"{hp.name}: object paths at {', '.join(f'{a:g}°' for a in show)}")
        files.append(out / "trajectories.png")
    return files


EPILOG_FOCUS = """Contact codes (1 stable, 2 slipping, 3 separating per contact), the stable
region, and with fingers the safe-and-stable (SAS) region per rotation sample,
the net SAS region over the rotation range and, with error_radius_mm, the robust
maximum moment (Zayas 1992).

examples:
  finger-opt focus problems/zayas1992_robust_50deg.yaml --out results/zayas50
  finger-opt focus problems/sri_focus_brakes.yaml --out results/sri_brakes --json
"""


def _cmd_focus(args) -> int:
    from .analyses.focus import (focus_map, most_robust_focus, robust_maximum_moment,
                                 robust_maximum_moment_search)
    from .config.focus import load_focus_problem
    from .report.focus import focus_summary, write_focus_outputs

    out = _out_dir(args.out)
    fp = load_focus_problem(args.problem)
    fm = focus_map(fp.grasp, fp.xs, fp.hand, fp.rotations)
    robust = best = None
    if fp.hand is not None:
        best = most_robust_focus(fm.net_sas(), fp.xs)
        if fp.error_radius is not None:
            if fm.linear:
                robust = robust_maximum_moment(fm, fp.error_radius, fp.focus)
            else:
                from types import SimpleNamespace
                mom, mg = robust_maximum_moment_search(fp.grasp, fp.xs, fp.hand, fp.rotations,
                                                       fp.error_radius, fp.focus)
                robust = SimpleNamespace(moment=mom, grasp_force=mg, error_radius=fp.error_radius,
                                         centre=fp.focus, limiting="bisection on m_g at fixed c_map",
                                         best_point=None, best_point_moment=None)
    written = write_focus_outputs(fm, out, fp.name, robust, best, plots=not args.no_plots)
    summ = focus_summary(fm, robust, best)
    if args.json:
        print(json.dumps(summ))
    else:
        print(f"{fp.name}: c_map = {summ['c_map']:.4f}; stable region {summ['stable_area_mm2']:.1f} mm²")
        if "net_sas_area_mm2" in summ:
            print("SAS per rotation sample [mm²]: " + ", ".join(
                f"{p:g}°: {a:.1f}" for p, a in zip(summ["rotation_deg"], summ["sas_area_mm2"])))
            rf = summ["robust_focus_mm"]
            print(f"net SAS {summ['net_sas_area_mm2']:.1f} mm²; limiting: "
                  f"{', '.join(summ['limiting_joints'][:6]) or 'none'}")
            print("most robust focus " + ("none (empty net region)" if rf is None else
                  f"({rf[0]:.2f}, {rf[1]:.2f}) mm, clearance {summ['clearance_mm']:.2f} mm"))
        if robust is not None:
            print(f"robust maximum moment (error disk {summ['error_radius_mm']:g} mm): "
                  f"{summ['max_moment_Nm']:.4f} N·m at m_g = {summ['max_moment_grasp_force_N']:.2f} N, "
                  f"limited by {summ['max_moment_limited_by']}")
            bf = summ["best_single_focus_mm"]
            if bf is not None:
                print(f"best single-point focus ({bf[0]:.2f}, {bf[1]:.2f}) mm: "
                      f"{summ['best_single_focus_moment_Nm']:.4f} N·m")
        for w in written:
            print(f"written {w}")
    return 0


EPILOG_MJCF = """Writes the MuJoCo model of a problem file (finger: or hand: files) and its object,
built with MuJoCo's own model API: capsule phalanges, hinge joints with stiff
limits, springs (stiffness, springref = preload) and the file's damping, a fixed
tendon with the pulley radii as coefficients driven by a tendon-force actuator,
locked joints as stiff equality constraints, the brake limits, and per-phalanx
and palm friction from the friction: block.  The object is fixed, or with
--free-object translates (and turns, unless friction.object_rotation is fixed).
`finger-opt verify` checks that it settles where finger-opt says.  Needs the sim
extra: pip install 'finger-opt[sim]'.

examples:
  finger-opt export-mjcf problems/aukes2014_pinch.yaml -o pinch.xml
  finger-opt export-mjcf problems/aukes2014_pullout_44mm.yaml -o hand.xml --free-object
"""


def _load_any_problem(path: str):
    """A finger ``Problem`` or, for a file with a ``hand:`` block, a ``HandProblem``."""
    from .config.yaml_io import load_yaml

    data = load_yaml(path)
    if isinstance(data, dict) and "hand" in data:
        from .config.hand import parse_hand_problem
        return parse_hand_problem(data, path)
    from .config.problem import parse_problem
    return parse_problem(data, path)


def _cmd_export_mjcf(args) -> int:
    from pathlib import Path

    from .export.mjcf import load_mujoco, problem_parts, problem_spec
    from .io import atomic_write_text

    out = Path(args.output)
    if out.suffix.lower() != ".xml":
        raise ConfigError("-o", f"must end in .xml, got {args.output!r}")
    if out.parent.exists() and not out.parent.is_dir():
        raise ConfigError("-o", f"{out.parent} is a file, not a folder")
    if args.friction is not None and not 0 <= args.friction < float("inf"):
        raise ConfigError("--friction", "must be a number >= 0")
    load_mujoco()
    prob = _load_any_problem(args.problem)
    parts = problem_parts(prob)
    friction = None
    if args.friction is not None:
        from .analyses.friction import FrictionModel
        from .model.hand import Hand
        rot = parts["friction"].rotation if parts["friction"] is not None else "free"
        friction = FrictionModel.uniform(Hand(tuple(parts["fingers"])), args.friction, rotation=rot)
    spec = problem_spec(prob, free_object=args.free_object, friction=friction, brakes=args.brakes,
                        quasi_static=args.quasi_static)
    spec.compile()          # a model MuJoCo cannot load is never written
    out.parent.mkdir(parents=True, exist_ok=True)
    atomic_write_text(out, spec.to_xml())
    print(f"written {out}: {len(parts['fingers'])} finger(s), object radius {parts['object_radius'] * 1e3:g} mm, "
          f"tendon {parts['tendon']:g} N")
    return 0


EPILOG_VERIFY = """Settles the exported model in MuJoCo the way the paper settled its fingers
(tension ramped slowly from 0, joints overdamped, object fixed) and prints
finger-opt's answer beside MuJoCo's: for a finger file the posture, the force on
the object and the torques of stops and locks; for a hand file a sample of force-
field points (--points); with --pullout the pullout force per direction, free and
with pullout.lock_joints locked, with the file's friction, the load ramped until
the object escapes.  Exit 0 when every row agrees within its tolerance, 1 when
some do not (they are listed).  Needs the sim extra: pip install 'finger-opt[sim]'.

examples:
  finger-opt verify problems/aukes2014_pinch.yaml
  finger-opt verify problems/aukes2014_spacing_33.yaml --points 12 --json
  finger-opt verify problems/aukes2014_pullout_44mm.yaml --pullout --angles-deg 0,30,60
"""


def _cmd_verify(args) -> int:
    import numpy as np

    from .export.mjcf import load_mujoco
    from .report.verify import verify_markdown, verify_text, verify_to_dict

    load_mujoco()
    if args.points < 1:
        raise ConfigError("--points", f"must be >= 1, got {args.points}")
    prob = _load_any_problem(args.problem)
    hand = hasattr(prob, "hand")
    if (args.pullout or args.angles_deg or args.lock_joints) and not hand:
        raise ConfigError("--pullout", "needs a hand problem file (a hand: block)")
    if (args.angles_deg or args.lock_joints) and not args.pullout:
        raise ConfigError("--angles-deg" if args.angles_deg else "--lock-joints", "goes with --pullout")
    angles = np.radians(_float_list(args.angles_deg, "--angles-deg")) if args.angles_deg else None
    lock = None
    if args.lock_joints is not None:
        nmin = min(f.n for f in prob.hand.fingers)
        lock = [] if args.lock_joints.strip().lower() in ("", "none") else _float_list(args.lock_joints,
                                                                                        "--lock-joints")
        for i, j in enumerate(lock):
            if j != int(j) or not 1 <= j <= nmin:
                raise ConfigError(f"--lock-joints[{i}]", f"must be a whole joint number 1..{nmin}, got {j:g}")
        lock = [int(j) for j in lock]
    from .verify import verify_problem
    v = verify_problem(prob, points=args.points, seed=args.seed, pullout=args.pullout, angles=angles,
                       lock_joints=lock)
    if args.json:
        print(json.dumps(verify_to_dict(v)))
    elif args.markdown:
        print(verify_markdown(v))
    else:
        print(verify_text(v))
    return 0 if v.agrees else 1


EPILOG_SWEEP = """A study file names a base problem, parameter grids (any numeric field by its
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

EPILOG_SEARCH = """The study file's search: block gives the parameter ranges, the sampler
(nsga2, tpe, random, qmc; auto = NSGA-II for several objectives, else TPE), the
trial budget and the seed; objectives and constraints (g <= 0) are the file's.

examples:
  finger-opt search sweeps/search_hand.yaml --n-trials 40
  finger-opt search sweeps/search_hand.yaml --workers 2 --storage postgresql://user:pw@db-host/finger
"""


def _study_args(args):
    from .studies.backend import storage_url
    from .studies.spec import load_study

    if args.workers < 1:
        raise ConfigError("--workers", f"must be >= 1, got {args.workers}")
    if not args.stale_after > 0:
        raise ConfigError("--stale-after", f"must be > 0 seconds, got {args.stale_after:g}")
    if args.storage is not None:
        storage_url(args.storage)
    return load_study(args.problem)


def _stopped(signum: int) -> str:
    import signal

    try:
        return "interrupted" if signum == signal.SIGINT else f"stopped by {signal.Signals(signum).name}"
    except ValueError:
        return f"stopped by signal {signum}"


def _print_front(folder, study) -> None:
    """The counts and the recommended designs (``recommended.csv``) of a finished study."""
    import json

    import pandas as pd

    dec = json.loads((folder / "decision.json").read_text())
    print(f"{dec['n_designs']} designs: " + ", ".join(f"{v} {k}" for k, v in dec["counts"].items())
          + f"; {dec['n_feasible']} feasible, {len(dec['front'])} on the front")
    if dec["n_feasible"] == 0 and dec["n_designs"]:
        print("no design meets the constraints: the recommendations are the least-violating designs")
    rec = pd.read_csv(folder / "recommended.csv", dtype={"index": "Int64"})
    if len(rec):
        cols = ["role", "index", *[c for c in rec.columns if c in study.parameter_paths],
                *[o for o, _ in study.objectives], "feasible"]
        print("recommended designs (recommended.csv; the rules are in the report):")
        print(rec[cols].to_string(index=False, float_format=lambda v: f"{v:.5g}", na_rep="-"))


def _cmd_sweep(args) -> int:
    from .studies.sweep import run_sweep

    st = _study_args(args)
    out = run_sweep(st, args.results_dir, workers=args.workers, storage=args.storage,
                    stale_after=args.stale_after, restart=args.restart, views=not args.no_report)
    c = out.counts
    if out.interrupted:
        print(f"finger-opt: {_stopped(out.interrupted)}: {c['done']} of {st.n_points} points done; "
              "rerun the same command to continue", file=sys.stderr)
        return 128 + out.interrupted
    print(f"sweep {st.name}: {out.evaluated} points evaluated by this run in {out.seconds:.1f} s; "
          f"{c['done']} of {st.n_points} done" + (f", {c['running']} running elsewhere" if c["running"] else ""))
    _print_front(out.folder, st)
    _write_study_report(out, args.no_report)
    return 0


def _write_study_report(out, skip: bool) -> None:
    from .report.study import write_report

    written = list(out.written)
    if not skip:
        written += write_report(out.folder)
    for w in written:
        print(f"written {w}")


def _cmd_search(args) -> int:
    from .studies.search import run_search

    st = _study_args(args)
    if args.n_trials is not None and args.n_trials < 1:
        raise ConfigError("--n-trials", f"must be >= 1, got {args.n_trials}")
    out = run_search(st, args.results_dir, workers=args.workers, storage=args.storage, n_trials=args.n_trials,
                     stale_after=args.stale_after, restart=args.restart, views=not args.no_report)
    if out.interrupted:
        print(f"finger-opt: {_stopped(out.interrupted)} after {out.evaluated} trials; rerun the same command "
              "to continue", file=sys.stderr)
        return 128 + out.interrupted
    print(f"search {st.name}: {out.evaluated} trials evaluated by this run in {out.seconds:.1f} s "
          f"(budget {out.n_trials})")
    _print_front(out.folder, st)
    _write_study_report(out, args.no_report)
    return 0


def _cmd_report(args) -> int:
    from pathlib import Path

    from .report.study import write_report
    from .studies.finish import finish_folder

    folder = Path(args.folder)
    if not (folder / "study.json").is_file():
        raise ConfigError("FOLDER", f"{folder} is not a study results folder (no study.json)")
    done = finish_folder(folder, args.storage, views=not args.no_designs)
    for w in done.written + write_report(folder, designs=False if args.no_designs else None):
        print(f"written {w}")
    return 0


def _cmd_metrics(args) -> int:
    from .objectives.registry import describe

    rows = describe()
    if args.json:
        print(json.dumps(rows))
        return 0
    w = max(len(r["name"]) for r in rows)
    for r in rows:
        print(f"{r['name']:<{w}}  {r['direction']:<8}  {r['problems']:<18}  {r['description']}")
    return 0


def build_parser() -> argparse.ArgumentParser:
    """The argument parser (exposed for documentation and tests)."""
    from . import __version__

    p = _Parser(prog="finger-opt", description="Design underactuated, tendon-driven robot fingers.",
                epilog=EPILOG_MAIN, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--version", action="version", version=f"finger-opt {__version__}")
    sub = p.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    sub.required = True
    e = sub.add_parser("equilibrium", help="quasi-static finger–object equilibrium",
                       description="Solve the quasi-static equilibrium of a finger against a fixed object.",
                       epilog=EPILOG_EQ, formatter_class=argparse.RawDescriptionHelpFormatter)
    e.add_argument("problem", help="problem file (YAML)")
    e.add_argument("--json", action="store_true", help="print one JSON object instead of a table")
    e.add_argument("--plot", metavar="FILE.png", help="draw finger, object and contact forces to scale")
    e.set_defaults(func=_cmd_equilibrium)
    b = sub.add_parser("brakes", help="brake torques for grip loads, and brake sizing",
                       description="Required brake torques of the locked finger under changed "
                                   "contact loads (IJRR 2014 §4.4), and electrolaminate brake sizing.",
                       epilog=EPILOG_BRAKES, formatter_class=argparse.RawDescriptionHelpFormatter)
    b.add_argument("problem", help="problem file (YAML)")
    b.add_argument("--gamma", type=float, metavar="G",
                   help="normal-force scale of the design load (default: brakes.gamma, else 2)")
    b.add_argument("--mu", type=float, metavar="M",
                   help="friction bound |lambda| <= M at every contact (default: brakes.mu, else 0.5)")
    b.add_argument("--safety", type=float, metavar="S",
                   help="safety factor on the required torque for sizing (default: brakes.safety_factor, else 1.5)")
    b.add_argument("--lock-deg", metavar="Q1,Q2,..",
                   help="lock these joints while closing (degrees, 'free' for a free joint); "
                        "default: the file's locked_deg")
    b.add_argument("--json", action="store_true", help="print one JSON object instead of the table")
    b.add_argument("--out", metavar="DIR", help="also write CSV tables and the torque-vs-gamma plot here")
    b.set_defaults(func=_cmd_brakes)
    f = sub.add_parser("field", help="force field, acquisition region and pull-in of a hand",
                       description="Force field of a hand over a grid of object positions, "
                                   "quasi-static trajectories, acquisition region and pull-in.",
                       epilog=EPILOG_FIELD, formatter_class=argparse.RawDescriptionHelpFormatter)
    f.add_argument("problem", help="hand problem file (YAML, with a hand: block)")
    f.add_argument("--out", required=True, metavar="DIR", help="write field.csv, summary.json and plots here")
    f.add_argument("--no-plots", action="store_true", help="skip the plots")
    f.add_argument("--goal", choices=["palm", "grasp"],
                   help="acquired = at rest against the palm (default) or in any stable grasp")
    f.add_argument("--refine", type=int, metavar="K", help="boundary refinement levels (default: the file's)")
    f.add_argument("--exact", action="store_true", help="trajectories from exact equilibria (slow)")
    f.set_defaults(func=_cmd_field)
    po = sub.add_parser("pullout", help="pullout force per direction, frictionless or with friction",
                        description="Pullout force of a hand per pull direction (§4.6, §6): frictionless "
                                    "(bisection on the exact field) or, with --friction, by incremental "
                                    "loading with Coulomb friction.",
                        epilog=EPILOG_PULLOUT, formatter_class=argparse.RawDescriptionHelpFormatter)
    po.add_argument("problem", help="hand problem file (YAML, with a hand: block)")
    po.add_argument("--angles-deg", metavar="A,B,..", help="pull directions (default: the file's pullout.angles_deg)")
    po.add_argument("--lock-joints", "--locked", dest="lock_joints", metavar="J,..",
                    help="also pull with these joints locked at the settled grasp")
    po.add_argument("--friction", type=float, metavar="MU",
                    help="frictional pullout (incremental, Coulomb μ=MU at every contact and the palm), "
                         "with and without friction; default: the file's friction: block if any")
    po.add_argument("--frictionless", action="store_true",
                    help="ignore the file's friction: block (the frictionless bisection method)")
    po.add_argument("--increment", type=float, metavar="N",
                    help="load increment of the frictional pullout (default: pullout.increment_N, else 0.1)")
    po.add_argument("--json", action="store_true", help="print one JSON object")
    po.add_argument("--no-plots", action="store_true", help="with --out and friction: skip the plots")
    po.add_argument("--out", metavar="DIR", help="also write pullout.csv, pullout.json and a polar plot "
                                                 "(with friction also trajectories.csv and trajectories.png)")
    po.set_defaults(func=_cmd_pullout)
    fo = sub.add_parser("focus", help="grasp-force-focus maps: stable, SAS and net regions",
                        description="Grasp-force-focus constraint sets of a three-contact planar grasp.",
                        epilog=EPILOG_FOCUS, formatter_class=argparse.RawDescriptionHelpFormatter)
    fo.add_argument("problem", help="focus problem file (YAML, with a focus: block)")
    fo.add_argument("--out", required=True, metavar="DIR", help="write summary.json, focus_map.csv and plots here")
    fo.add_argument("--json", action="store_true", help="print the summary as one JSON object")
    fo.add_argument("--no-plots", action="store_true", help="skip the plots")
    fo.set_defaults(func=_cmd_focus)
    mj = sub.add_parser("export-mjcf", help="write the MuJoCo model of a finger or hand problem and its object",
                        description="Export a problem file (design, object, friction, locks) to MuJoCo MJCF.",
                        epilog=EPILOG_MJCF, formatter_class=argparse.RawDescriptionHelpFormatter)
    mj.add_argument("problem", help="finger or hand problem file (YAML)")
    mj.add_argument("-o", "--output", required=True, metavar="FILE.xml")
    mj.add_argument("--friction", type=float, metavar="MU",
                    help="one friction coefficient for every contact (default: the file's friction: block, "
                         "else frictionless)")
    mj.add_argument("--free-object", action="store_true",
                    help="let the object translate (and turn, unless friction.object_rotation is fixed)")
    mj.add_argument("--brakes", choices=["locked", "frictionloss"], default="locked",
                    help="locked joints as equality constraints (default) or as frictionloss = brake limit")
    mj.add_argument("--quasi-static", action="store_true",
                    help="write the overdamped joint damping `verify` settles with instead of the file's")
    mj.set_defaults(func=_cmd_export_mjcf)
    ve = sub.add_parser("verify", help="check a design in MuJoCo: finger-opt and the settled export side by side",
                        description="Settle the exported model in MuJoCo and compare it with finger-opt.",
                        epilog=EPILOG_VERIFY, formatter_class=argparse.RawDescriptionHelpFormatter)
    ve.add_argument("problem", help="finger or hand problem file (YAML)")
    ve.add_argument("--points", type=int, default=12, metavar="N", help="hand files: field points (default 12)")
    ve.add_argument("--seed", type=int, default=0, help="hand files: which field points (default 0)")
    ve.add_argument("--pullout", action="store_true", help="hand files: compare pullout forces instead")
    ve.add_argument("--angles-deg", metavar="A,B,..", help="with --pullout: pull directions "
                                                            "(default: the file's pullout.angles_deg)")
    ve.add_argument("--lock-joints", "--locked", dest="lock_joints", metavar="J,..",
                    help="with --pullout: joints locked in the second pull (default: pullout.lock_joints; "
                         "'none': the free hand only)")
    out_fmt = ve.add_mutually_exclusive_group()
    out_fmt.add_argument("--json", action="store_true", help="print the table as one JSON object")
    out_fmt.add_argument("--markdown", action="store_true", help="print the table as Markdown")
    ve.set_defaults(func=_cmd_verify)
    for name, fn, helptext, desc, epi in (
            ("sweep", _cmd_sweep, "evaluate a parameter grid of designs (YAML study file)",
             "Evaluate every grid point of a study once; resumable, shareable between machines.", EPILOG_SWEEP),
            ("search", _cmd_search, "Optuna search over designs (study file with a search: block)",
             "Single- or multi-objective Optuna search with constraints; resumable.", EPILOG_SEARCH)):
        sp = sub.add_parser(name, help=helptext, description=desc, epilog=epi,
                            formatter_class=argparse.RawDescriptionHelpFormatter)
        sp.add_argument("problem", metavar="STUDY.yaml", help="study file (sweeps/*.yaml)")
        sp.add_argument("--workers", type=int, default=1, metavar="N",
                        help="evaluator processes on this machine (default 1)")
        sp.add_argument("--storage", metavar="URL",
                        help="shared postgresql://user:password@host/db (default: embedded SQLite in "
                             "the results folder); libpq settings go in its query, e.g. "
                             "?connect_timeout=30 (default 10 s)")
        sp.add_argument("--results-dir", default="results", metavar="DIR",
                        help="write DIR/<name>/ (default: results)")
        sp.add_argument("--stale-after", type=float, default=60.0, metavar="S",
                        help="seconds without a heartbeat before another worker takes a design over (default 60)")
        sp.add_argument("--restart", action="store_true", help="discard stored results of this study first")
        sp.add_argument("--no-report", action="store_true",
                        help="skip report.md/report.html and the recommended designs' drawing data "
                             "(recommended.csv is still written)")
        if name == "search":
            sp.add_argument("--n-trials", type=int, metavar="N", help="trial budget (default: search.n_trials)")
        sp.set_defaults(func=fn)
    rp = sub.add_parser("report", help="write report.md and report.html of a sweep or search",
                        description="(Re)write the report of a study's results folder.")
    rp.add_argument("folder", metavar="FOLDER", help="results/<name>")
    rp.add_argument("--storage", metavar="URL", help="refresh the tables from this storage first")
    rp.add_argument("--no-designs", action="store_true", help="skip the drawings of the best designs")
    rp.set_defaults(func=_cmd_report)
    from .cli_design import add_commands
    add_commands(sub, argparse.RawDescriptionHelpFormatter)
    me = sub.add_parser("metrics", help="list the metrics studies can compute")
    me.add_argument("--json", action="store_true")
    me.set_defaults(func=_cmd_metrics)
    return p


def _log_notices() -> None:
    """The library's notices (a store rebuilt or moved aside) as ``finger-opt: …`` lines on stderr."""
    import logging

    class Stderr(logging.Handler):
        def emit(self, record):
            print(f"finger-opt: {record.getMessage()}", file=sys.stderr)   # sys.stderr now, not at set-up

    lg = logging.getLogger("finger_opt")
    if not any(type(h).__name__ == "Stderr" for h in lg.handlers):
        lg.addHandler(Stderr())
        lg.setLevel(logging.WARNING)
        lg.propagate = False


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``finger-opt`` console script."""
    parser = build_parser()
    args = parser.parse_args(argv)
    _log_notices()
    try:
        return args.func(args)
    except ConfigError as exc:
        print(f"finger-opt: {exc}", file=sys.stderr)
        return 2
    except OSError as exc:
        where = f"{exc.filename}: " if exc.filename else ""
        print(f"finger-opt: {where}{exc.strerror or exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("finger-opt: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
