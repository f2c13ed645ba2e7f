# IJRR 2014 §5.2 (Study II, Fig. 14): base spacing 33 mm. Two opposed Table 3 fingers, 25 N tendon
# tension each, on a 45 mm radius sphere (the "large object" of Fig. 11; the paper does not give
# Fig. 14's radius). Pull-in is evaluated with the object on the centre line touching the palm.
name: aukes2014-spacing-33
hand:
  finger:
    links_mm: [57, 40, 28]
    pad_radius_mm: 10
    joint_limits_deg: [[0, 120], [-20, 100], [0, 100]]
    pulley_radii_mm: [12, 8.4, 3.5]
    stiffness_Nm_per_rad: 0.063
    preload_deg: [-40, -60, -40]
    damping_Nms_per_rad: 0.001
  base_spacing_mm: 33        # ccw finger at (+33, 0), cw finger at (-33, 0)
tendon_N: 25
object:
  radius_mm: 45
field:
  x_mm: [-60, 60, 41]
  y_mm: [0, 150, 41]
acquisition:
  goal_half_width_mm: 5        # at rest against the palm within 5 mm of the centre line
  goal_gap_mm: 1
pullout:
  angles_deg: [0, 15, 30, 45, 60]
