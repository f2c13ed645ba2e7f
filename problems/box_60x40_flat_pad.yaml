# problems/box_60x40.yaml (the Study II hand on the 60 x 40 mm box, stood on its 40 mm side) with a
# flat distal pad instead of the capsule's round one, for the README's "Objects of real shapes".
name: box-60x40-flat-pad
hand:
  finger:
    links_mm: [57, 40, 28]
    pad_radius_mm: 10
    joint_limits_deg: [[0, 120], [-20, 100], [0, 100]]
    pulley_radii_mm: [12, 8.4, 3.5]
    stiffness_Nm_per_rad: 0.063
    preload_deg: [-40, -60, -40]
    damping_Nms_per_rad: 0.001
    # The distal phalanx's pad flat over half-thickness t = 5 mm: the rectangle core
    # [[0, -t], [L, -t], [L, t], [0, t]] (L = 28 mm, its link) grown by 10 - t mm keeps the
    # capsule's 20 mm thickness, and is 2t shorter at its ends. The others are capsules.
    profiles:
      - null
      - null
      - {vertices_mm: [[0, -5], [28, -5], [28, 5], [0, 5]], radius_mm: 5}
  base_spacing_mm: 33        # ccw finger at (+33, 0), cw finger at (-33, 0)
tendon_N: 25
object:
  shape: box
  size_mm: [60, 40]
  corner_radius_mm: 2
  angle_deg: 90
field:
  x_mm: [-60, 60, 41]
  y_mm: [0, 150, 41]
acquisition:
  goal_half_width_mm: 5        # at rest against the palm within 5 mm of the centre line
  goal_gap_mm: 1
pullout:
  angles_deg: [0, 15, 30, 45, 60]
