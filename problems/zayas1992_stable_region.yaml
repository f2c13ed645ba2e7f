# Zayas 1992 §5.4.1: the stable region (contact code 111) of the semi-symmetric three-contact grasp
# of a 27.46 mm radius cylinder at c_map = M_Bz/(m_g r_c) = 0.9/(67 x 0.02746) = 0.4891, mu = 0.59.
# No fingers: the analysis stops at the stable region.
name: zayas1992-stable-region
focus:
  object_radius_mm: 27.46
  contact_angles_deg: [90, -50, -130]
  friction: 0.59
  moment_Nm: 0.9
  grasp_force_N: 67
  map: {half_width_radii: 1.0, points: 401}
