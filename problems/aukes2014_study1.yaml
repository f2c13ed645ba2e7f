# IJRR 2014 §5.1 (Study I, Fig. 13): pulley radii at constant tendon travel. Two opposed Table 3
# fingers (33 mm base spacing), 50 N tendon tension, a 70 mm radius object "near the palm": its
# centre at (0, 80) mm, a 10 mm gap to the palm. (At (0, 70) the object would overlap the open
# fingers; at 75 mm the proximal phalanges push it out; from 80 mm to ~100 mm the hand pulls it in.)
# The field is a small window near the palm, for the maximum pull-in force there.
name: aukes2014-study1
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
tendon_N: 50
object:
  radius_mm: 70
  center_mm: [0, 80]
field:
  x_mm: [-20, 20, 5]
  y_mm: [76, 106, 7]
