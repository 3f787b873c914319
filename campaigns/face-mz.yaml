# Issue 12, class 2: a grapple fixture on the target's body -z (major axis) face, 1.8 m from
# the CoM, its grasp frame's z axis pointing into the body (the approach
# direction), under Envisat-class tumbles and the usual dispersions.
name: face-mz
seed: 1212
scenarios: 1000
batch: 100
scenario:
  target:
    grasp_position: [0.0, 0.0, -1.8]
    grasp_rotation: [[0.0, 1.0, 0.0], [-1.0, 0.0, 0.0], [0.0, 0.0, 1.0]]
dispersions:
  chaser.r0: {dist: shell, radius: [30.0, 100.0]}                      # seed: d <= 100 m
  chaser.v0: {dist: normal, mean: [0, 0, 0], std: [0.01, 0.01, 0.01]}  # 1 cm/s per axis
  target.q0: {dist: rotation}                                          # any attitude
  target.omega0: {dist: direction, norm: [0.0087, 0.0471]}             # 0.5-2.7 deg/s
  target.inertia: {dist: uniform, low: [[120, 0, 0], [0, 170, 0], [0, 0, 220]], high: [[180, 0, 0], [0, 230, 0], [0, 0, 280]]}  # +-20%
output: results/face-mz.h5
