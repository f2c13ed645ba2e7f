# Issue 19's study of a box (problems/box_60x40.yaml): the Study II hand (IJRR 2014 §5.2, two opposed
# Table 3 fingers at 33 mm, 25 N tendon) on a 60 x 40 mm box with 2 mm corners, turned from 0° (the
# 60 mm side on the palm) to 90° (the 40 mm side on the palm). The same metrics of the Study II
# object, the 45 mm radius sphere, come from `finger-opt field problems/aukes2014_spacing_33.yaml`
# (the README's "Objects of real shapes" puts them side by side). The acquisition holds the box's
# orientation (finger-opt field says so); the frictional pullout needs the box to settle in the
# grasp, which the shaped settle does not do yet, so it is not among the metrics.
name: box_orientation
description: >
  The Study II hand on a 60 x 40 mm box with 2 mm corners turned 0 to 90°: pull-in at the palm,
  the largest pull-in over the field and the acquisition area, orientation held.
problem: ../problems/box_60x40.yaml
parameters:
  - {path: object.angle_deg, values: [0, 15, 30, 45, 60, 75, 90]}
metrics: [pull_in_N, max_pull_in_N, acquisition_area_mm2, convex_hull_area_mm2]
objectives: {max_pull_in_N: maximize, acquisition_area_mm2: maximize}
report:
  references:
    flat: {object.angle_deg: 0}       # the long side on the palm
    upright: {object.angle_deg: 90}   # the short side on the palm
