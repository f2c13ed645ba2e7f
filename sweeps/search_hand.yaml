# A multi-objective search (NSGA-II) over pulley ratios, base spacing and finger length of the
# two-finger hand: maximum pull-in force, acquisition area and total brake size for the grip load.
name: search_hand
description: >
  Multi-objective search over beta1, beta2 (constant tendon travel), base spacing and finger
  length: maximise the maximum pull-in force and the acquisition area of a 45 mm radius object,
  minimise the total brake volume needed to hold the doubled grip (mu 0.5) at (0, 60) mm.
problem: ../problems/aukes2014_hand_search.yaml
metrics: [max_pull_in_N, acquisition_area_mm2, brake_volume_mm3, pull_in_N, tip_force_N]
objectives: {max_pull_in_N: maximize, acquisition_area_mm2: maximize, brake_volume_mm3: minimize}
constraints:
  # The distal phalanges must hold the object at (0, 60) mm with at least 0.5 N: a design whose
  # fingertips miss it cannot hold it there against a disturbance, whatever its brakes.
  - {metric: tip_force_N, min: 0.5}
report:
  references:
    paper: {beta1: 0.7, beta2: 0.42, hand.base_spacing_mm: 33, finger_length_mm: 125}   # Table 3
search:
  parameters:
    - {path: beta1, low: 0.4, high: 1.1}
    - {path: beta2, low: 0.2, high: 1.0}
    - {path: hand.base_spacing_mm, low: 20, high: 60, step: 1}
    - {path: finger_length_mm, low: 110, high: 140}
  sampler: nsga2
  population_size: 12
  n_trials: 60
  seed: 1
