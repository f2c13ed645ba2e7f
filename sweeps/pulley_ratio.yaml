# Study I of IJRR 2014 (§5.1, Fig. 13): pulley ratios beta1 = r2/r1 and beta2 = r3/r2 at constant
# tendon travel s_t (eq. 36; the Table 3 design's, 48.8 mm), 70 mm radius object near the palm,
# 50 N tendon. Where does the paper's selected design (0.7, 0.42) sit on the trade-off between
# pull-in force and fingertip force?
name: pulley_ratio
description: >
  Study I (IJRR 2014 §5.1): pulley ratios at constant tendon travel; pull-in force versus fingertip
  force on a 70 mm radius object 10 mm from the palm, 50 N tendon tension.
problem: ../problems/aukes2014_study1.yaml
parameters:
  - {path: beta1, start: 0.3, stop: 1.2, count: 10}
  - {path: beta2, values: [0.2, 0.3, 0.42, 0.5, 0.6, 0.7, 0.8, 0.9, 1.0, 1.1]}
metrics: [pull_in_N, tip_force_N, max_pull_in_N, tendon_travel_mm]
objectives: {pull_in_N: maximize, tip_force_N: maximize}
constraints:
  # The hand must draw the object in: a design whose fingers push the 70 mm object out of the palm
  # (negative pull-in) fails the task however hard its fingertips press, so it is never on the front.
  - {metric: pull_in_N, min: 0}
report:
  references:
    paper: {beta1: 0.7, beta2: 0.42}     # the design the paper selects (§5.1)
# Manufacturing tolerances of the fingers (each finger is made separately, so each gets its own
# draw), for the tolerance analysis of the recommended designs (`finger-opt tolerance
# sweeps/pulley_ratio.yaml --from knee`): ± in the key's unit, or in % of the design's value.
tolerances:
  distribution: uniform
  samples: 2000
  seed: 1
  quantities:
    hand.finger.links_mm: 0.2               # machined phalanges
    hand.finger.pad_radius_mm: 0.1
    hand.finger.pulley_radii_mm: 0.05       # pulley radii (the study's beta1, beta2 set them)
    hand.finger.stiffness_Nm_per_rad: 5%    # torsion springs
    hand.finger.preload_deg: 1              # spring preload angles
    hand.base_spacing_mm: 0.2
    tendon_N: 2%                            # tendon tension control
