# Issue 12: the Envisat-class campaign (campaigns/envisat.yaml) on a seed
# nothing was tuned on (1301): the held-out check of arm.branch_margin and
# the planner's other numbers, which were chosen on seed 1201.
#   jaxplan sweep campaigns/envisat-heldout.yaml
name: envisat-heldout
seed: 1301
scenarios: 1000
batch: 100
scenario: {}
dispersions:
  chaser.r0: {dist: shell, radius: [30.0, 100.0]}                      # seed: d <= 100 m
  chaser.v0: {dist: normal, mean: [0, 0, 0], std: [0.01, 0.01, 0.01]}  # 1 cm/s per axis
  target.q0: {dist: rotation}                                          # any attitude
  target.inertia: {dist: uniform, low: [[120, 0, 0], [0, 170, 0], [0, 0, 220]], high: [[180, 0, 0], [0, 230, 0], [0, 0, 280]]}  # +-20%
  target.omega0: {dist: direction, norm: [0.0087, 0.0471]}             # 0.5-2.7 deg/s
output: results/envisat-heldout.h5
