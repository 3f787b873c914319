# Issue 23: the Envisat-class campaign (campaigns/envisat.yaml: same seed,
# same draws) with jerk-limited joint profiles: arm.qddd_max = 0.1 rad/s^3
# on every joint, so the moving-average window is tau = 2 * 0.05 / 0.1 = 1 s
# and every step of the acceleration (and of the joint torque) becomes a
# ramp over 1 s. benchmarks/jerk.py compares it row by row with the same
# scenarios without the limit.
#   jaxplan sweep campaigns/envisat-jerk.yaml
name: envisat-jerk
seed: 1201
scenarios: 1000
batch: 100
scenario:
  arm: {qddd_max: [0.1, 0.1, 0.1, 0.1, 0.1, 0.1, 0.1]}
dispersions:
  chaser.r0: {dist: shell, radius: [30.0, 100.0]}                      # seed: d <= 100 m
  chaser.v0: {dist: normal, mean: [0, 0, 0], std: [0.01, 0.01, 0.01]}  # 1 cm/s per axis
  target.q0: {dist: rotation}                                          # any attitude
  target.inertia: {dist: uniform, low: [[120, 0, 0], [0, 170, 0], [0, 0, 220]], high: [[180, 0, 0], [0, 230, 0], [0, 0, 280]]}  # +-20%
  target.omega0: {dist: direction, norm: [0.0087, 0.0471]}             # 0.5-2.7 deg/s
output: results/envisat-jerk.h5
