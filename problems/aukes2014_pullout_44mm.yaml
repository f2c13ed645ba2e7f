# IJRR 2014 §6 (Figs. 16-17): pullout of a 44 mm cylinder from two opposed Table 3 fingers, with
# and without the middle joints locked, with and without friction.
#
# 44 mm is taken as the DIAMETER (radius 22 mm): the paper gives radii explicitly everywhere else
# ("45 mm radius sphere", "20 mm radius object", "sphere of radius 70 mm") and calls the test tube
# by its size, "a 44 mm cylinder", as one names a tube.
#
# Tendon 15 N, not the paper's 10 N: with the Table 3 springs and preloads the model's fingers
# close at 10 N only to q = (69.1, 16.4, 0) deg, a V wider than the object at every height: no
# position in the palm plane is touched by both fingers (0 of the 3965 object centres of a 61 x 65
# grid over x = -60..60 mm, y = 22..150 mm; tests/test_friction.py checks the centre line), so
# there is no grasp to pull from. The smallest tension
# at which the fingers reach the object on the centre line is 12.5 N (pull-in 0.016 N); 15 N is
# the nearest round value with a firm grasp. The real hand grasped the tube at 10 N, so its
# springs/preloads close the fingers further than Table 3's do in this model.
#
# Start: the object on the centre line touching the palm, where it settles (as shaken in the tests).
name: aukes2014-pullout-44mm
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
tendon_N: 15
object:
  radius_mm: 22
  center_mm: [0, 22]
field:
  x_mm: [-60, 60, 25]
  y_mm: [22, 110, 23]
pullout:
  angles_deg: [0, 10, 20, 30, 40, 50, 60]
  lock_joints: [2]           # the paper locks the second (middle) joint
  max_force_N: 100
  tolerance_N: 0.01
  increment_N: 0.1
friction:
  mu: 0.5                    # rubber pads on plastic tube: a moderate value (the paper gives none)
  palm_mu: 0.5
  object_rotation: free      # the tube turns on its roller: friction moments must cancel
