# Issue 12, class 3: the default fixture under fast tumbles, 2.7-4 deg/s
# about any axis (beyond Envisat's 2.67 deg/s), with inertia and velocity
# dispersions. The wrist must follow up to 0.07 rad/s of a 0.1 rad/s limit.
name: fast-tumble
seed: 1203
scenarios: 1000
batch: 100
scenario: {}
dispersions:
  chaser.r0: {dist: shell, radius: [30.0, 100.0]}                      # seed: d <= 100 m
  chaser.v0: {dist: normal, mean: [0, 0, 0], std: [0.01, 0.01, 0.01]}  # 1 cm/s per axis
  target.q0: {dist: rotation}                                          # any attitude
  target.inertia: {dist: uniform, low: [[120, 0, 0], [0, 170, 0], [0, 0, 220]], high: [[180, 0, 0], [0, 230, 0], [0, 0, 280]]}  # +-20%
  target.omega0: {dist: direction, norm: [0.0471, 0.0698]}             # 2.7-4 deg/s
output: results/fast-tumble.h5
