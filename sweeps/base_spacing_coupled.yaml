# Study II of IJRR 2014 (§5.2, Fig. 14) with finger–finger contact: sweeps/base_spacing.yaml's
# spacing sweep, the hand solved as one system wherever its fingers can reach each other
# (hand.coupled: true). At small spacings the superposed fingers pass through each other over a
# third of the field (the 33 mm hand: 350 of 1083 points); here the distal phalanges rest on each
# other instead, which changes the pull-in and the acquisition region where the tips meet.
# Beside base_spacing.yaml, it says where superposition misleads a designer. A coupled field costs
# about 50 ms a point where the fingers can touch (benchmarks/bench_coupled.py): about a minute per
# design at the small spacings on one core.
name: base_spacing_coupled
description: >
  Study II (IJRR 2014 §5.2) with finger–finger contact (hand.coupled: true): base spacing from 20 to
  70 mm; maximum pull-in force over the field versus acquisition area, beside the superposed sweep
  (sweeps/base_spacing.yaml).
problem: ../problems/aukes2014_spacing_33.yaml
overrides: {hand.coupled: true}
parameters:
  - {path: hand.base_spacing_mm, values: [20, 25, 30, 33, 35, 40, 45, 50, 55, 60, 65, 70]}
metrics: [max_pull_in_N, acquisition_area_mm2, convex_hull_area_mm2]
objectives: {max_pull_in_N: maximize, acquisition_area_mm2: maximize}
constraints:
  # as in base_spacing.yaml: the paper's "almost 2 x 2 cm" region of the 33 mm hand (400 mm²)
  - {metric: acquisition_area_mm2, min: 400}
report:
  references:
    paper: {hand.base_spacing_mm: 33}    # the SRI hand (Table 3)
    wide: {hand.base_spacing_mm: 60}     # the paper's wide palm of Fig. 14
