# IJRR 2014 (Aukes et al.) §4.4: one SRI finger pinching a 40 mm diameter sphere
# centred at (0, 90) mm, 25 N tendon tension, Table 3 parameters.
# The pad radius of 10 mm is the paper's contact offset v3 = 10 mm.
name: aukes2014-pinch
finger:
  base_mm: [33, 0]                 # l0 = 33 mm: proximal joint in the palm frame
  flexion: ccw
  links_mm: [57, 40, 28]           # proximal -> distal
  pad_radius_mm: 10
  joint_limits_deg: [[0, 120], [-20, 100], [0, 100]]
  pulley_radii_mm: [12, 8.4, 3.5]
  stiffness_Nm_per_rad: 0.063
  preload_deg: [-40, -60, -40]
  damping_Nms_per_rad: 0.001
  brake_limit_Nm: [0.3, 0.15, 0.08]   # illustrative slip limits (the paper gives none)
tendon_N: 25
object:
  radius_mm: 20
  center_mm: [0, 90]
# Brake sizing (§3.2, §4.4; `finger-opt brakes`): lock at the equilibrium, then hold twice the
# normal force with friction |lambda| <= 0.5 at the contact, and a heavier frictionless squeeze.
# The proximal envelope is the paper's brake (12 layers, 24 mm active outer diameter); the
# smaller distal envelopes are assumptions, as are the brake_limit_Nm values above.
brakes:
  gamma: 2
  mu: 0.5
  safety_factor: 1.25
  load_cases:
    - {gamma: 2.5, mu: 0}
  max_outer_diameter_mm: [24, 20, 16]
  max_layers: 12
