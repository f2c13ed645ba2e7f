# Zayas 1992 §5.4.1: retracted finger-bias grasp (d4 = 76.7 mm; d3 = 38.96 mm, the largest bias that
# keeps joint 1 of finger 1 within -60 deg over the rotation; the thesis prints "39 mm"), object
# rotated quasi-statically over 100 deg (phi_b = 50 ... -50), c_map held at 0.4891. The maximum
# moment for a single-point focus (error radius 0) - thesis: 1.07 N m at m_g = 79.65 N.
name: zayas1992-max-moment-100deg
focus:
  object_radius_mm: 27.46
  contact_angles_deg: [90, -50, -130]
  friction: 0.59
  moment_Nm: 0.9
  grasp_force_N: 67
  map: {half_width_radii: 0.3, points: 201}
  rotation_deg: {start: 50, stop: -50, count: 21}
  error_radius_mm: 0
fingers:
  utah_mit: {d3_mm: 38.96, d4_mm: 76.6996}
