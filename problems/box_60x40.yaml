# Issue 19's study object: a 60 x 40 mm box with 2 mm corners held by the Study II hand (IJRR 2014
# §5.2): two opposed Table 3 fingers 33 mm either side of the centre line, 25 N tendon tension each
# (problems/aukes2014_spacing_33.yaml, whose object is the 45 mm radius sphere). angle_deg turns the
# box counter-clockwise about its centre: 0° lays the 60 mm side on the palm, 90° (here) stands it
# on its 40 mm side, the orientation sweeps/box_orientation.yaml finds best (it turns the box 0 to
# 90°). The pull-in position is on the centre line touching the palm at that angle.
name: box-60x40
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
