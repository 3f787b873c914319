# Bring your own arm (issue 22): a 5-joint arm, the 6-joint arm of
# campaigns/arm6.yaml without its last wrist roll, written with only its
# DH table and its limits (arm.preset: none, every other key at its any-N
# default). Five joints cannot put the end-effector on an arbitrary grasp
# frame (6 constraints) nor match its twist (6 more): expect IK_FAILED and
# CAPTURE_MISS, and see docs/configuration.md.
#   jaxplan sweep campaigns/arm5.yaml
name: arm5
seed: 2205
scenarios: 500
batch: 50
scenario:
  arm:
    dh:                                       # d, a, alpha, theta_offset
      - [0.35, 0.0, 1.5707963267948966, 0.0]  # base yaw
      - [0.0, 1.8, 0.0, 0.0]                  # shoulder, upper arm 1.8 m
      - [0.0, 0.0, 1.5707963267948966, 0.0]   # elbow
      - [1.8, 0.0, -1.5707963267948966, 0.0]  # forearm 1.8 m, wrist roll
      - [0.3, 0.0, 0.0, 0.0]                  # wrist pitch, flange
    q_min: [-4.712, -4.712, -4.712, -4.712, -4.712]
    q_max: [4.712, 4.712, 4.712, 4.712, 4.712]
    qd_max: [0.1, 0.1, 0.1, 0.1, 0.1]
    qdd_max: [0.05, 0.05, 0.05, 0.05, 0.05]
dispersions:
  chaser.r0: {dist: shell, radius: [30.0, 100.0]}
  chaser.v0: {dist: normal, mean: [0, 0, 0], std: [0.01, 0.01, 0.01]}
  target.q0: {dist: rotation}
  target.inertia: {dist: uniform, low: [[120, 0, 0], [0, 170, 0], [0, 0, 220]], high: [[180, 0, 0], [0, 230, 0], [0, 0, 280]]}
  target.omega0: {dist: direction, norm: [0.0087, 0.0471]}
output: results/arm5.h5
