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
