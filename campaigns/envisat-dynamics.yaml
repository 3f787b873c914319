# Issue 23: the Envisat-class campaign (campaigns/envisat.yaml: same seed,
# same draws, so the same plans row by row) with the arm's dynamics checked
# on the whole joint trajectory: JOINT_TORQUE against arm.tau_max, and
# BASE_REACTION, whether the base's actuators (chaser.f_max per body axis,
# chaser.torque_max) can hold the base on its path and attitude against the
# arm's reaction (the free-flying hypothesis), all at their defaults.
#   jaxplan sweep campaigns/envisat-dynamics.yaml
name: envisat-dynamics
seed: 1201
scenarios: 1000
batch: 100
scenario:
  planner: {dynamics_checks: true}
dispersions:
  chaser.r0: {dist: shell, radius: [30.0, 100.0]}                      # seed: d <= 100 m
  chaser.v0: {dist: normal, mean: [0, 0, 0], std: [0.01, 0.01, 0.01]}  # 1 cm/s per axis
  target.q0: {dist: rotation}                                          # any attitude
  target.inertia: {dist: uniform, low: [[120, 0, 0], [0, 170, 0], [0, 0, 220]], high: [[180, 0, 0], [0, 230, 0], [0, 0, 280]]}  # +-20%
  target.omega0: {dist: direction, norm: [0.0087, 0.0471]}             # 0.5-2.7 deg/s
output: results/envisat-dynamics.h5
