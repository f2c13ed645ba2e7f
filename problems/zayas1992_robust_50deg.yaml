# Zayas 1992 §5.4.2: the same grasp over 50 deg of rotation (phi_b = 50 ... 0) with the focus
# required anywhere within 1 mm of the cylinder centre - thesis: 1.2 N m at m_g = 89.33 N.
name: zayas1992-robust-50deg
focus:
  object_radius_mm: 27.46
  contact_angles_deg: [90, -50, -130]
  friction: 0.59
  moment_Nm: 0.9
  grasp_force_N: 67
  map: {half_width_radii: 0.3, points: 201}
  rotation_deg: {start: 50, stop: 0, count: 11}
  error_radius_mm: 1.0
fingers:
  utah_mit: {d3_mm: 38.96, d4_mm: 76.6996}
