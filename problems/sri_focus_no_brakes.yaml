# Underactuated precision grasp (beyond the sources): three Table 3 tendon fingers, without brakes: every joint must balance with the one tendon tension.
# The fingers sit 120 deg apart around a 20 mm radius cylinder, each in its own frame rotated by
# base_angles_deg about its base, touching with the middle of its distal pad; the object rotates
# by +-10 deg. c_map = 0.1 (M_Bz = 0.03 N m, m_g = 15 N), friction 0.8 (rubber pads).
name: sri-focus-no_brakes
focus:
  object_radius_mm: 20
  contact_angles_deg: [-30, 90, -150]
  friction: 0.8
  moment_Nm: 0.03
  grasp_force_N: 15
  map: {half_width_radii: 1.0, points: 121}
  rotation_deg: {start: -10, stop: 10, count: 5}
  error_radius_mm: 1.0
fingers:
  tendon:
    finger:
      links_mm: [57, 40, 28]
      pad_radius_mm: 10
      joint_limits_deg: [[0, 120], [-20, 100], [0, 100]]
      pulley_radii_mm: [12, 8.4, 3.5]
      stiffness_Nm_per_rad: 0.063
      preload_deg: [-40, -60, -40]
      brake_limit_Nm: [0.3, 0.15, 0.08]
    bases_mm: [[33, -70], [44.12, 63.58], [-77.12, 6.42]]
    flexion: [ccw, ccw, ccw]
    base_angles_deg: [0, 120, 240]
    object_center_mm: [0, 0]
    pad_position: 0.5
    tendon_max_N: 40
    brakes: false
