"""Electrolaminate joint brakes: holding torque of a design, and the smallest design that holds.

An electrolaminate brake (IJRR 2014 §3.2) is a stack of interleaved flexible
sheets — patterned electrodes under a thin dielectric, alternately fixed to
the two phalanges of a joint — that an applied voltage clamps together.
Its holding torque is modelled as

    T = layers × (p × μ_b × A × r_eff)

* ``layers``: clamped sliding interfaces in the stack;
* ``p``: clamping pressure, either electrostatic, ``p = ½ ε₀ ε_r (V / t)²`` for
  a parallel-plate capacitor with dielectric thickness ``t`` at voltage ``V``,
  or calibrated: a measured holding stress ``μ_b p`` per interface;
* ``μ_b``: sheet-on-sheet friction coefficient;
* ``A = π (r_o² − r_i²)`` the active annulus, and
  ``r_eff = ⅔ (r_o³ − r_i³) / (r_o² − r_i²)`` its effective radius under
  uniform pressure (the torque of uniform shear stress over the annulus).

Assumptions: uniform pressure over the annulus (no edge effects, electrodes
cover the whole annulus), Coulomb friction with one coefficient, every
interface equally clamped, no time or voltage history (the paper's Fig. 4
shows the holding torque growing over seconds after switching on: size for
the settled value and test), and no Johnsen–Rahbek enhancement (which only
adds pressure, so the electrostatic estimate is conservative).

Defaults and where they come from
---------------------------------
* 24 mm active outer diameter and 12 layers: the paper's proximal brake
  (Fig. 4 caption); they are the default packaging limits of every joint.
* 250 µm coated Kapton sheets with 420 µm spacers (§3.2): the stack height.
* ε_r = 3.4: polyimide (Kapton HN) at 1 kHz, manufacturer's datasheet.
* 25 µm dielectric and 1000 V: assumptions (the paper gives neither); the
  field, 40 V/µm, is well below polyimide's breakdown strength (~300 V/µm).
* μ_b = 0.4: below polyimide film-on-film kinetic friction (~0.5 by the
  datasheet) to allow for the coating.
* 8 mm inner diameter: an assumption for the joint bushing and electrode tab.

With these the paper's brake holds about 0.40 N·m (see ``ElectrolaminateModel``),
against the 0.29 N·m the paper's §4.4 requires at the proximal joint.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from ..units import M_TO_MM

VACUUM_PERMITTIVITY = 8.8541878128e-12  # F/m
# Packaging limits of a joint unless given: the paper's proximal brake.
DEFAULT_MAX_OUTER_DIAMETER = 24e-3  # m
DEFAULT_MAX_LAYERS = 12


@dataclass(frozen=True)
class ElectrolaminateModel:
    """Material, electrical and manufacturing parameters of one family of brakes (SI).

    Attributes
    ----------
    friction_coefficient : float
        Sheet-on-sheet friction μ_b.
    pressure_model : {'electrostatic', 'calibrated'}
    relative_permittivity, voltage, dielectric_thickness : float
        Electrostatic pressure inputs [-, V, m].
    holding_stress : float
        Calibrated holding stress μ_b·p per interface [Pa] (``calibrated`` only;
        a measured torque per layer per unit area divided by the test brake's
        effective radius).
    inner_diameter : float
        Active annulus inner diameter [m].
    sheet_thickness, spacer_thickness : float
        Per layer, for the stack height [m].
    diameter_step : float
        Outer diameters are searched in steps of this [m].
    """

    friction_coefficient: float = 0.4
    pressure_model: str = "electrostatic"
    relative_permittivity: float = 3.4
    voltage: float = 1000.0
    dielectric_thickness: float = 25e-6
    holding_stress: float = float("nan")
    inner_diameter: float = 8e-3
    sheet_thickness: float = 250e-6
    spacer_thickness: float = 420e-6
    diameter_step: float = 0.5e-3

    @property
    def pressure(self) -> float:
        """Clamping pressure p [Pa] (electrostatic model)."""
        e = self.voltage / self.dielectric_thickness
        return 0.5 * VACUUM_PERMITTIVITY * self.relative_permittivity * e * e

    @property
    def shear_stress(self) -> float:
        """Holding stress per interface μ_b·p [Pa]."""
        if self.pressure_model == "calibrated":
            return self.holding_stress
        return self.friction_coefficient * self.pressure

    def torque_per_layer(self, outer_diameter: float) -> float:
        """Holding torque of one interface of an annulus with this outer diameter [N·m]."""
        ro, ri = outer_diameter / 2.0, self.inner_diameter / 2.0
        if ro <= ri:
            return 0.0
        area = math.pi * (ro * ro - ri * ri)
        r_eff = 2.0 / 3.0 * (ro**3 - ri**3) / (ro * ro - ri * ri)
        return self.shear_stress * area * r_eff

    def holding_torque(self, layers: int, outer_diameter: float) -> float:
        """``layers × torque_per_layer`` [N·m]."""
        return layers * self.torque_per_layer(outer_diameter)

    def stack_height(self, layers: int) -> float:
        """Height of the sheet stack [m]."""
        return layers * (self.sheet_thickness + self.spacer_thickness)


@dataclass(frozen=True)
class BrakeSizing:
    """The smallest brake for one joint, or why none fits.

    Attributes
    ----------
    design_torque : float
        Required torque × safety factor [N·m].
    feasible : bool
    layers : int
        Layers of the chosen design (of the largest allowed one when infeasible).
    outer_diameter, inner_diameter : float
        [m]
    holding_torque : float
        Of the chosen design [N·m] (the largest allowed one when infeasible).
    margin : float
        ``holding_torque − design_torque`` [N·m]; negative = shortfall.
    stack_height : float
        [m]
    note : str
        Why none fits, and what would.
    """

    design_torque: float
    feasible: bool
    layers: int
    outer_diameter: float
    inner_diameter: float
    holding_torque: float
    margin: float
    stack_height: float
    note: str = ""


def size_brake(
    model: ElectrolaminateModel, design_torque: float, max_outer_diameter: float, max_layers: int
) -> BrakeSizing:
    """Smallest electrolaminate brake holding ``design_torque`` within the packaging limits.

    "Smallest" is the least active volume ``layers × π r_o²`` (stack height
    times footprint), ties broken by the smaller diameter.  Outer diameters
    are searched from one ``diameter_step`` above the inner diameter up to
    ``max_outer_diameter``; for each, the fewest layers that hold.

    Parameters
    ----------
    model : ElectrolaminateModel
    design_torque : float
        Torque to hold, safety factor included [N·m] (≥ 0).
    max_outer_diameter : float
        [m]
    max_layers : int

    Returns
    -------
    BrakeSizing
    """
    ri = model.inner_diameter
    step = model.diameter_step
    best = None
    count = int(math.floor((max_outer_diameter - ri) / step + 1e-9))
    for k in range(1, count + 1):
        od = ri + k * step
        per = model.torque_per_layer(od)
        if per <= 0:
            continue
        layers = max(1, math.ceil(design_torque / per - 1e-12))
        if layers > max_layers:
            continue
        volume = layers * od * od
        if best is None or volume < best[0] - 1e-18:
            best = (volume, layers, od)
    if best is not None:
        _, layers, od = best
        hold = model.holding_torque(layers, od)
        return BrakeSizing(design_torque, True, layers, od, ri, hold, hold - design_torque, model.stack_height(layers))
    od = ri + count * step if count >= 1 else max_outer_diameter
    hold = model.holding_torque(max_layers, od)
    per = model.torque_per_layer(od)
    if per > 0:
        need = math.ceil(design_torque / per - 1e-12)
        note = (
            f"needs {design_torque:.3f} N·m; the largest allowed brake ({max_layers} layers, "
            f"{od * M_TO_MM:.1f} mm) holds {hold:.3f} N·m, short by {design_torque - hold:.3f} N·m; "
            f"{need} layers at {od * M_TO_MM:.1f} mm would hold"
        )
    else:
        note = (
            f"no active area: the outer diameter limit {max_outer_diameter * M_TO_MM:.1f} mm is not "
            f"above the inner diameter {ri * M_TO_MM:.1f} mm plus one step"
        )
    return BrakeSizing(
        design_torque, False, max_layers, od, ri, hold, hold - design_torque, model.stack_height(max_layers), note
    )
