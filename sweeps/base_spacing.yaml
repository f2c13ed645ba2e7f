# Study II of IJRR 2014 (§5.2, Fig. 14): base spacing of two opposed Table 3 fingers, 20 to 70 mm,
# on a 45 mm radius object at 25 N tendon tension (problems/aukes2014_spacing_33.yaml): the largest
# pull-in force over the field against the acquisition area. The paper: 60 mm pulls in harder but
# has no acquisition region; 33 mm has ~25% lower pull-in and an almost 2 x 2 cm region.
name: base_spacing
description: >
  Study II (IJRR 2014 §5.2): base spacing from 20 to 70 mm; maximum pull-in force over the field
  versus acquisition area (union of acquired grid cells, and the paper's convex hull).
problem: ../problems/aukes2014_spacing_33.yaml
parameters:
  - {path: hand.base_spacing_mm, values: [20, 25, 30, 33, 35, 40, 45, 50, 55, 60, 65, 70]}
metrics: [max_pull_in_N, acquisition_area_mm2, convex_hull_area_mm2]
objectives: {max_pull_in_N: maximize, acquisition_area_mm2: maximize}
constraints:
  # The hand must acquire the object from somewhere: at least the paper's "almost 2 x 2 cm" region
  # of the 33 mm hand (400 mm²). A hand that only holds what is placed in it fails the task.
  - {metric: acquisition_area_mm2, min: 400}
report:
  references:
    paper: {hand.base_spacing_mm: 33}    # the SRI hand (Table 3)
    wide: {hand.base_spacing_mm: 60}     # the paper's wide palm of Fig. 14
