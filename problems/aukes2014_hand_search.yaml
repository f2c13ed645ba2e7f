# A hand to search over (sweeps/search_hand.yaml): the Study II hand (two opposed Table 3 fingers,
# 45 mm radius object, 25 N tendon) on a coarser field (21 x 21, for speed), with the §4.4 grip
# load for its brakes (normal forces doubled, friction 0.5) and the SRI electrolaminate brake model.
name: aukes2014-hand-search
hand:
  finger:
    links_mm: [57, 40, 28]
    pad_radius_mm: 10
    joint_limits_deg: [[0, 120], [-20, 100], [0, 100]]
    pulley_radii_mm: [12, 8.4, 3.5]
    stiffness_Nm_per_rad: 0.063
    preload_deg: [-40, -60, -40]
    damping_Nms_per_rad: 0.001
  base_spacing_mm: 33
tendon_N: 25
object:
  radius_mm: 45
  center_mm: [0, 60]
field:
  x_mm: [-60, 60, 21]
  y_mm: [0, 150, 21]
brakes:
  gamma: 2
  mu: 0.5
  safety_factor: 1.5
  max_layers: 30         # the SRI brake has 12; the search may ask for thicker stacks
