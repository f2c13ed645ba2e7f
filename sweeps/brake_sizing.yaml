# Brake requirements over grip loads and designs: the §4.4 pinch (40 mm sphere at (0, 90) mm,
# 25 N tendon, problems/aukes2014_pinch.yaml) with the normal forces scaled by gamma (how much more
# than the unlocked finger's grip the locked finger must hold), friction up to mu = 0.5, and the proximal
# pulley ratio beta1 at constant tendon travel. Brakes are the SRI electrolaminate model, sized
# with the file's safety factor; a load no brake within the limits holds is recorded as infeasible.
name: brake_sizing
description: >
  Required brake torques and the smallest electrolaminate brakes for the §4.4 pinch, over grip
  loads (gamma, mu) and the pulley ratio beta1.
problem: ../problems/aukes2014_pinch.yaml
overrides:
  brakes.max_layers: 24      # the paper's brake has 12; let the sizing say how many a load needs
  brakes.load_cases: []      # only the swept load
  brakes.mu: 0.5             # friction |lambda| <= 0.5 at the contact, as in §4.4
parameters:
  - {path: beta1, values: [0.5, 0.6, 0.7, 0.8, 0.9]}
  - {path: brakes.gamma, values: [1, 1.5, 2, 2.5, 3, 3.5]}
metrics: ["brake_torque_Nm[1]", "brake_torque_Nm[2]", "brake_torque_Nm[3]", brake_torque_total_Nm,
          brake_volume_mm3, brake_layers_total, tip_force_N]
objectives: {brake_volume_mm3: minimize, tip_force_N: maximize}
constraints:
  # The brakes must fit the SRI hand's brake housings: its brakes have 12 layers per joint, so a
  # design that needs more than 3 x 12 layers in total does not fit that finger.
  - {metric: brake_layers_total, max: 36}
report:
  # The grip load is a condition, not a choice: the designer picks beta1 for the design load
  # gamma = 2 (the paper's worked example); the tables and heatmaps show every load.
  conditions: {brakes.gamma: 2}
  references:
    paper: {beta1: 0.7, brakes.gamma: 2}  # Table 3's pulleys and the §4.4 worked example's load
