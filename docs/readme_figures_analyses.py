"""The README's figures of the analyses sections (brakes, pullout, focus maps), for ``docs/figures.py``.

The paper's and the thesis's own numbers are typed here: they are constants of the source.  Every
number finger-opt computes goes through ``ctx.n`` (or ``ctx.verbatim``) and is checked.
"""

from __future__ import annotations

import json
import math

import numpy as np
from figures import ROOT, figure

PINCH = "problems/aukes2014_pinch.yaml"
BRAKES = f"finger-opt brakes {PINCH} --json"
BRAKES_FRICTIONLESS = f"finger-opt brakes {PINCH} --mu 0 --json"

# The paper's worked example (IJRR 2014 §4.4): the published posture, the contact on the distal pad
# (u3 = 19 mm, v3 = 10 mm, normal along the pad), the force (−1.66, −1.18) N and the tension
# at which its constants of eqs. 30–32 fit each other (26.4 N, see the worked-example section).
PUBLISHED_Q_DEG = (76.0, 32.0, 17.0)
PUBLISHED_U_MM, PUBLISHED_V_MM = 19.0, 10.0
PUBLISHED_FORCE_N = math.hypot(1.66, 1.18)
PUBLISHED_TENSION_N = 26.4


def _published_state(gamma: float, mu: float) -> dict:
    """Eqs. 30–32 evaluated at the paper's published state (no command prints them).

    Returns per joint ``a_n``, ``a_t`` (the paper's sign of λ: minus ours), ``b`` and the brake
    torques |b − γ a_n| (frictionless) and |b − γ a_n| + γ μ |a_t| (worst vertex of the box).
    """
    from finger_opt.config.problem import load_problem
    from finger_opt.model.design import design_vector
    from finger_opt.statics.residual import joint_load_function

    design = load_problem(ROOT / PINCH).design
    n = design.n
    u, v, phi = np.zeros(n), np.zeros(n), np.zeros(n)
    u[-1], v[-1], phi[-1] = PUBLISHED_U_MM * 1e-3, PUBLISHED_V_MM * 1e-3, np.pi / 2
    b, JR = joint_load_function(n)(np.radians(PUBLISHED_Q_DEG), design_vector(design), u, v, phi, PUBLISHED_TENSION_N)
    b, JR = np.asarray(b).ravel(), np.asarray(JR)
    a_n = JR[:, 2 * (n - 1)] * PUBLISHED_FORCE_N
    a_t = JR[:, 2 * (n - 1) + 1] * PUBLISHED_FORCE_N
    frictionless = np.abs(b - gamma * a_n)
    return {
        "a_n": a_n,
        "a_t": -a_t,
        "b": b,
        "frictionless": frictionless,
        "worst": frictionless + gamma * mu * np.abs(a_t),
    }


def _case(d: dict, gamma: float, mu: float) -> np.ndarray:
    """The required torques of the load case (γ, μ) of a ``brakes --json`` output."""
    (case,) = [c for c in d["load_cases"] if c["gamma"] == gamma and c["mu"] == mu]
    return np.array(case["required_torque_Nm"])


def _reduction(ctx, ours: np.ndarray, theirs: np.ndarray) -> str:
    """'a–b' per cent by which ``ours`` is lower than ``theirs`` (over the entries given)."""
    lower = sorted((1 - ours / theirs) * 100)
    return f"{ctx.n(lower[0], '.0f')}–{ctx.n(lower[-1], '.0f')}"


@figure("brakes-worked-example", commands=[BRAKES, BRAKES_FRICTIONLESS])
def brakes_worked_example(ctx) -> str:
    n = ctx.n
    d = json.loads(ctx.run(BRAKES))
    gamma, mu = d["gamma"], d["mu"]
    (contact,) = d["contacts"]
    coef = d["coefficients"]
    own = {
        "a_n": np.array([c["contacts"][0]["normal_Nm"] for c in coef]),
        "a_t": np.array([c["contacts"][0]["tangential_Nm"] for c in coef]),
        "b": np.array([c["constant_Nm"] for c in coef]),
        "frictionless": _case(json.loads(ctx.run(BRAKES_FRICTIONLESS)), gamma, 0.0),
        "worst": _case(d, gamma, mu),
    }
    pub = _published_state(gamma, mu)

    def row(values, specs=(".3f", ".3f", ".3f"), plus=False):
        return ", ".join(n(x, s, plus=plus) for x, s in zip(values, specs))

    def rows(key, specs=(".3f", ".3f", ".3f"), plus=False, note=""):
        return f"{row(pub[key], specs, plus)}{note} | {row(own[key], specs, plus)}"

    q = "/".join(n(x, ".2f") for x in d["locked_q_deg"])
    off = np.abs(np.array(d["locked_q_deg"]) - PUBLISHED_Q_DEG)
    at_specs = (".3f", ".4f", ".3f")
    # the prose's claims in words: if one stops holding, the figure fails instead of printing it
    assert np.all(own["frictionless"] < pub["frictionless"]) and np.all(own["worst"] < pub["worst"])
    assert np.sign(own["a_t"][1]) != np.sign(-pub["a_t"][1])  # a_t,2 (pub["a_t"] has the paper's sign)
    assert np.max(np.abs(own["b"] - own["a_n"])) <= 1e-9  # γ = 1, λ = 0 needs no brake
    # how much lower our torques are than the published state's, frictionless and worst case
    lower_1, lower_3 = (
        _reduction(
            ctx,
            np.array([own["frictionless"][j], own["worst"][j]]),
            np.array([pub["frictionless"][j], pub["worst"][j]]),
        )
        for j in (0, -1)
    )
    return f"""| at γ = {n(gamma, ".0f")} [N·m], joints 1/2/3 | paper | finger-opt at the published state (76/32/17°, 2.04 N, b at 26.4 N) | finger-opt at its own equilibrium ({q}°, {n(contact["normal_force_N"], ".2f")} N, {n(d["tendon_N"], ".0f")} N) |
| --- | --- | --- | --- |
| a_n (eqs. 30–32) | 0.19, 0.12, 0.04 | {rows("a_n")} |
| a_t | −0.09, −0.003, +0.02 | {rows("a_t", at_specs, True, " (paper's sign of λ)")} |
| b | 0.19, 0.12, 0.03 | {rows("b")} |
| \\|τ\\| frictionless | 0.20, 0.11, 0.05 | {rows("frictionless")} |
| \\|τ\\| worst with \\|λ\\| ≤ {n(mu, ".1f")} | 0.29, 0.12, 0.07 | {rows("worst")} |

(`{BRAKES}`, its load case γ = {n(gamma, ".0f")}, μ = {n(mu, ".1f")}, and the same with `--mu 0`; the published-state column
evaluates eqs. 30–32 with `finger_opt.statics.residual.joint_load_function` at the paper's posture, force
and tension.) How to read the differences:

* **Evaluated at the paper's published posture and force, finger-opt reproduces every number of
  eqs. 30–32 and both torque triples to the paper's rounding.** There is one condition: b must be taken
  at 26.4 N tendon tension, not 25 N. The worked-example section above shows that the paper's constants
  correspond to 26.4 N.
* **The paper's λ has the opposite sign to ours.** Here the tangential force on the object is positive
  towards the fingertip (the contact frame's tangent). In the paper, a positive λ lowers τ₁, so its
  tangential force on the object points towards the base (or it is the force on the finger). All three
  a_t flip together at the published state. The worst case over λ ∈ [−μ, μ] is symmetric, so the required
  torques do not depend on this choice.
* **At finger-opt's own equilibrium the torques are lower** (joint 1 by {lower_1} %, the distal joint by
  {lower_3} %). The normal force there is {n(contact["normal_force_N"], ".2f")} N, not 2.04 N, and the posture differs by {n(off.min(), ".0f")}–{n(off.max(), ".0f")}°.
  Both come from the paper's worked example not being an equilibrium of Table 3 (previous section). Our
  a_t,2 has a different sign from the published-state value (it is tiny: the line of a distal tangential
  force passes close to joint 2). At γ = 1, λ = 0 the brake torques vanish to the equilibrium's residual
  (≤ 1e−9 N·m). The paper has "approximately zero" there, because its b and a_n differ in the second
  decimal.
"""


@figure("brake-design-paper", commands=[])
def brake_design_paper(ctx) -> str:
    from finger_opt.model.brake import ElectrolaminateModel

    m = ElectrolaminateModel()  # the defaults of the table above
    layers, outer = 12, 24e-3  # the paper's proximal brake (Fig. 4 caption)
    return f"""With these defaults the paper's 12-layer, 24 mm brake holds {ctx.n(m.holding_torque(layers, outer), ".2f")} N·m
({ctx.n(m.shear_stress / 1e3, ".1f")} kPa holding stress per interface; `ElectrolaminateModel().holding_torque(12, 24e-3)`).
The paper requires 0.29 N·m at the proximal joint in §4.4. The model is only as good as its
pressure: calibrate `holding_stress_kPa` on a real stack before building to its numbers.
"""


def _focus_cmd(name: str, out: str) -> str:
    return f"finger-opt focus {name} --out {out} --json --no-plots"


SRI_BRAKES = _focus_cmd("problems/sri_focus_brakes.yaml", "sri_brakes")
SRI_NO_BRAKES = _focus_cmd("problems/sri_focus_no_brakes.yaml", "sri_no_brakes")


def _binding(limits: list[str]) -> str:
    """The binding constraints in words: the leading tendons, then what binds next."""
    tendons = []
    for c in limits:
        if not c.startswith("T"):
            break
        tendons.append(str(int(c[1:]) + 1))  # 0-based finger → the README's 1-based
    assert tendons and limits[len(tendons)].startswith("B1"), limits  # the prose names the middle brakes
    return f"tendon (finger {', '.join(tendons)}), then the middle brakes"


@figure("focus-brakes", commands=[SRI_BRAKES, SRI_NO_BRAKES])
def focus_brakes(ctx) -> str:
    n = ctx.n
    b, nb = json.loads(ctx.run(SRI_BRAKES)), json.loads(ctx.run(SRI_NO_BRAKES))
    # without brakes every limit is a joint's balance (B…), and nothing is admissible
    assert all(c.startswith("B") for c in nb["limiting_joints"]) and nb["max_moment_Nm"] == 0, nb
    return f"""| | with brakes (0.3 / 0.15 / 0.08 N·m) | without brakes |
| --- | --- | --- |
| stable region | {n(b["stable_area_mm2"], ".0f")} mm² | {n(nb["stable_area_mm2"], ".0f")} mm² |
| net SAS region | {n(b["net_sas_area_mm2"], ".0f")} mm² | **{n(nb["net_sas_area_mm2"], ".0f")} mm²** |
| robust maximum moment, ±{n(b["error_radius_mm"], ".0f")} mm about the centre | {n(b["max_moment_Nm"], ".3f")} N·m at m_g = {n(b["max_moment_grasp_force_N"], ".1f")} N | {n(nb["max_moment_Nm"], ".0f")} |
| binding | {_binding(b["limiting_joints"])} | every joint's balance |

(`{SRI_BRAKES}`, and the same for `sri_focus_no_brakes.yaml`.)
"""


ZAYAS_STABLE = _focus_cmd("problems/zayas1992_stable_region.yaml", "zayas_stable")
ZAYAS_100 = _focus_cmd("problems/zayas1992_max_moment_100deg.yaml", "zayas100")
ZAYAS_50 = _focus_cmd("problems/zayas1992_robust_50deg.yaml", "zayas50")


@figure("focus-thesis", commands=[ZAYAS_STABLE, ZAYAS_100, ZAYAS_50])
def focus_thesis(ctx) -> str:
    import yaml

    from finger_opt.model import utah_mit
    from finger_opt.model.grasp import internal_forces, particular_forces

    n = ctx.n
    # the row "stable region at c_map = 0.4891" names the thesis's c_map; the file's M and m_g give it
    st, d100, d50 = (json.loads(ctx.run(c)) for c in (ZAYAS_STABLE, ZAYAS_100, ZAYAS_50))
    # the centre alone over 50°: the same file with no error disk
    data = yaml.safe_load((ROOT / "problems/zayas1992_robust_50deg.yaml").read_text())
    data["focus"]["error_radius_mm"] = 0
    p = ctx.out("zayas50_centre.yaml")
    p.write_text(yaml.safe_dump(data))
    c50 = json.loads(ctx.run(_focus_cmd(str(p), "zayas50_centre")))
    assert abs(st["c_map"] - 0.4891) < 1e-4, st["c_map"]
    # "the 50° case falls between the full-disk and centre-only values"
    assert d50["max_moment_Nm"] < 1.2 < c50["max_moment_Nm"]
    # Table 5-1 from the model's force solutions (no command prints them), at the thesis's exact
    # radius (1.0812 in; the problem files round it to 27.46 mm), as tests/test_focus.py
    psi = np.radians(st["contact_angles_deg"])
    X, Z = internal_forces(psi, [0.0], [0.0], 89.33, utah_mit.RADIUS)
    centre = np.hypot(X, Z)[0]
    XE = particular_forces(psi, 1.2, utah_mit.RADIUS)
    scale = d100["c_map"] * d100["object_radius_mm"] * 1e-3  # M = c_map r_c m_g
    best100, best_at = d100["best_single_focus_moment_Nm"], d100["best_single_focus_mm"]
    spacing_um = 2 * d100["map_half_width_mm"] / (d100["map_points"] - 1) * 1e3
    agree100 = abs(best100 / 1.07 - 1) * 100
    agree50 = abs(d50["max_moment_Nm"] / 1.2 - 1) * 100
    below = (1 - c50["max_moment_Nm"] / c50["best_single_focus_moment_Nm"]) * 100

    def limited(d):  # 'J22 at phi_b = 25 deg' → 'J22 at φ_b = 25°'
        j, _, at = d["max_moment_limited_by"].partition(" at phi_b = ")
        return f"{j} at φ_b = {n(float(at.removesuffix(' deg')), '.0f')}°"

    def at(pt):
        return f"({n(pt[0], '.2f')}, {n(pt[1], '.2f')}) mm"

    return f"""| quantity | thesis | finger-opt |
| --- | --- | --- |
| centre internal forces at m_g = 89.33 N (Table 5-1) | 38.75, 25.29, 25.29 N | {", ".join(n(f, ".2f") for f in centre)} N |
| tangential forces at M = 1.2 N·m | −18.95, −12.37, −12.37 N | {", ".join(n(f, ".3f") for f in XE)} N |
| stable region at c_map = 0.4891 | (plot) | {n(st["stable_area_mm2"], ".1f")} mm² |
| max moment, retracted finger-bias, 100° of rotation, single focus | 1.07 N·m at m_g = 79.65 N | {n(best100, ".3f")} N·m at {n(best100 / scale, ".2f")} N, focus at {at(best_at)} ({n(d100["map_points"], ".0f")}² grid, {n(spacing_um, ".0f")} µm spacing) |
| the same, 50°, focus anywhere within 1 mm of the centre | 1.2 N·m at m_g = 89.33 N | {n(d50["max_moment_Nm"], ".3f")} N·m at {n(d50["max_moment_grasp_force_N"], ".2f")} N (limited by {limited(d50)}); the centre alone: {n(c50["max_moment_Nm"], ".3f")} N·m at {n(c50["max_moment_grasp_force_N"], ".1f")} N |

![net SAS over 50°](docs/zayas1992_robust_50deg.png)

The thesis searched by hand. It scaled M_Bz and m_g together and read the plots until "a few pixel
points" (100°) or a region about 1 mm around the centre (50°) were left. Here the numbers are exact, and
they agree within {n(agree100, ".1f")} % and {n(agree50, ".0f")} %. The 50° case falls between the full-disk and centre-only values, as a
visual "about 1 mm" criterion would. The net region is bounded on the left and below by J20 and J22, as
in the thesis's Fig. 5-17.

**The thesis's claim that the object centre is the best focus for torque** holds for stability alone: at
the centre all three contacts share one slip potential, |X|/Z = c_map. It does not hold once joint torques
count over 100° of rotation. There the centre admits only {n(d100["max_moment_Nm"], ".3f")} N·m, limited by {limited(d100)}, while
{at(best_at)} admits {n(best100, ".3f")} N·m. Over 50° the centre admits {n(c50["max_moment_Nm"], ".3f")} N·m, {n(below, ".1f")} % below the best single focus,
{at(c50["best_single_focus_mm"])} ({n(c50["best_single_focus_moment_Nm"], ".3f")} N·m).
"""


P44 = "problems/aukes2014_pullout_44mm.yaml"
ANGLES = "0,10,20,30,40,50,60"
PULL_FRICTION = (
    f"finger-opt pullout {P44} --friction 0.5 --locked 2 --angles-deg {ANGLES} --out pullout44 --json --no-plots"
)
PULL_BISECTION = f"finger-opt pullout {P44} --frictionless --locked 2 --angles-deg {ANGLES} --json"


def _paths_at(traj, angle: float) -> dict:
    """Per (μ, locked) at ``angle`` [deg]: the first and last step of its path (``trajectories.csv``)."""
    t = traj[np.isclose(traj["angle_deg"], angle)]
    out = {}
    for (mu, locked), g in t.groupby(["mu", t["locked"].notna()]):
        g = g.sort_values("step")
        out[float(mu), bool(locked)] = (g.iloc[0], g.iloc[-1], g)
    return out


@figure("pullout-friction", commands=[PULL_FRICTION, PULL_BISECTION])
def pullout_friction(ctx) -> str:
    import pandas as pd
    import yaml

    n = ctx.n
    d = json.loads(ctx.run(PULL_FRICTION))
    runs = {(r["mu"][0][0], bool(r["locked_joints"])): np.array(r["pullout_N"]) for r in d["runs"]}
    (free0, lock0), (free5, lock5) = (runs[0.0, False], runs[0.0, True]), (runs[0.5, False], runs[0.5, True])
    bis_free, bis_lock = (np.array(r["pullout_N"]) for r in json.loads(ctx.run(PULL_BISECTION))["runs"])
    angles = np.array(d["runs"][0]["angles_deg"])
    tol = yaml.safe_load((ROOT / P44).read_text())["pullout"]["tolerance_N"]
    # the prose's claims in words: if one stops holding, the figure fails instead of printing it
    assert np.all(lock0 > free0) and np.all(lock5 > free5)  # locking raises it at every angle
    assert np.all(free5 > free0) and np.all(lock5 > lock0)  # so does friction
    assert np.argmax(free5 / free0) == 0  # most at 0°
    assert np.max(np.abs(free0 - bis_free)) <= tol  # μ = 0 is the bisection method to the tolerance
    table = "\n".join(
        f"| {n(a, '.0f')}° | " + " | ".join(n(v[i], ".3f") for v in (free0, lock0, free5, lock5, bis_free)) + " |"
        for i, a in enumerate(angles)
    )
    traj = pd.read_csv(ctx.out("pullout44") / "trajectories.csv")
    at0, at30 = _paths_at(traj, 0.0), _paths_at(traj, 30.0)
    assert max(abs(g["x_mm"]).max() + abs(g["rotation_deg"]).max() for _, _, g in at0.values()) < 1e-6

    def end_x(mu, locked):
        return n(at30[mu, locked][1]["x_mm"], ".1f")

    def lean(mu, locked):  # lateral over vertical travel to pullout
        s, e, _ = at30[mu, locked]
        return (e["x_mm"] - s["x_mm"]) / (e["y_mm"] - s["y_mm"])

    assert lean(0.5, False) > lean(0.0, False) and lean(0.5, True) > lean(0.0, True)
    # the snap at 0°: the first load at which the object jumps up between the proximal phalanges
    g = at0[0.0, False][2]
    jump = np.diff(g["y_mm"].to_numpy())
    snap0, snap5 = (runs_snap[0][0] for runs_snap in (d["runs"][0]["snaps_N"], d["runs"][2]["snaps_N"]))
    # 25 N: the same file at the paper's analysis tension
    data = yaml.safe_load((ROOT / P44).read_text())
    data["tendon_N"] = 25
    p = ctx.out("pullout_44mm_25N.yaml")
    p.write_text(yaml.safe_dump(data))
    hi = {
        (r["mu"][0][0], bool(r["locked_joints"])): r["pullout_N"]
        for r in json.loads(ctx.run(f"finger-opt pullout {p} --friction 0.5 --locked 2 --angles-deg 0,30 --json"))[
            "runs"
        ]
    }

    def pair(mu, locked, spec=".2f"):
        return f"{n(hi[mu, locked][0], spec)} / {n(hi[mu, locked][1], spec)}"

    k = int(np.argmax(lock0 - bis_lock))  # where the frictionless method's locked branch ends earliest
    assert lock0[k] - bis_lock[k] > tol
    gain0, gain5 = (lock0 / free0 - 1) * 100, (lock5 / free5 - 1) * 100
    return f"""**Results** (`{PULL_FRICTION.replace(" --out pullout44 --json --no-plots", "")}`;
the last column with `--frictionless` instead of `--friction 0.5`; μ = 0.5 at the phalanges and the palm, joint 2 locked
at the settled angle, brakes unlimited; pullout force in N):

| angle | μ=0 free | μ=0 locked | μ=0.5 free | μ=0.5 locked | frictionless bisection (free) |
|---:|---:|---:|---:|---:|---:|
{table}

Trajectories (`trajectories.csv`): at 0° every path stays on the centre line (|x| = 0 to round-off, no
rotation), as the paper says it must by symmetry. At 30° the object ends, at pullout, at x = {end_x(0.0, False)} mm
(free) / {end_x(0.0, True)} mm (locked) without friction and at {end_x(0.5, False)} mm / {end_x(0.5, True)} mm with μ = 0.5 (lateral over vertical
travel {n(lean(0.0, False), ".2f")} → {n(lean(0.5, False), ".2f")} free, {n(lean(0.0, True), ".2f")} → {n(lean(0.5, True), ".2f")} locked), rolling {n(at30[0.5, False][1]["rotation_deg"], ".0f")}° / {n(at30[0.5, True][1]["rotation_deg"], ".0f")}° as it goes.

**Against the paper.**
* *Locking raises the pullout force at every angle* (Fig. 17): reproduced, with and without friction
  (+{n(gain0.min(), ".0f")}…{n(gain0.max(), ".0f")} % without, +{n(gain5.min(), ".0f")}…{n(gain5.max(), ".0f")} % with friction here).
* *Friction adds lateral motion at 30°* (Fig. 16: "the frictionless simulation underestimates the lateral
  motion"): reproduced — the frictional paths lean further towards the pull.
* Friction raises the pullout force at every angle, most at 0° (+{n((free5[0] / free0[0] - 1) * 100, ".0f")} % free); the frictionless method is
  reproduced by μ = 0 to the tolerance (at most {n(np.max(np.abs(free0 - bis_free)), ".4f")} N apart in the table; tested).
* Not comparable in magnitude: the paper's forces come from the real hand at 10 N; ours from the model at
  15 N (above), and the model's grasp differs in kind: on the palm the object is held only by the small
  pull-in force, and at {n(snap0, ".2f")} N (μ = 0) or {n(snap5, ".1f")} N (μ = 0.5) it snaps up to a second equilibrium between the
  proximal phalanges, ~{n(jump.max(), ".0f")} mm higher, from which it is then pulled out. At 25 N (the paper's analysis
  tension; the same file with `tendon_N: 25`) the same trends hold:
  0° / 30° pullout {pair(0.0, False)} (μ=0 free), {pair(0.0, True)} (μ=0 locked), {pair(0.5, False)} (μ=0.5 free),
  {pair(0.5, True, ".1f")} N (μ=0.5 locked; stuck contacts wedge the locked fingers).

**More friction never lowered the pullout force** in our runs (tested at μ = 0, 0.25, 0.5, free and
locked, 0° and 30°), but the model does not guarantee it: friction changes the path, and a path that sticks
in a worse place, or a stuck contact that makes a brake slip earlier, can lower it.

**μ = 0.** The incremental method then follows the frictionless equilibria continuously and agrees with
the bisection method to the tolerance (table). For locked grasps it can report *more*: where contacts wedge
a locked finger during the pull, the frictionless method's force field is not smooth and its branch ends
early (or it reports the wedge's holding capacity, a lower bound), while the incremental method finds the
contact forces by the linear programme and goes on (e.g. {n(lock0[k], ".2f")} N against {n(bis_lock[k], ".2f")} N at {n(angles[k], ".0f")}° here, joint 2
locked, the table's `--frictionless` run).
"""
