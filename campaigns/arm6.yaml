# Bring your own arm (issue 22): a 6-joint elbow arm with a spherical wrist
# (the PUMA pattern without offsets, 1.8 m booms), written with only its DH
# table and its limits. Every other arm key takes its any-N default
# (arm.preset: none): branch_margin 0, q0 at mid-range. Here that is q = 0:
# the elbow at 90 deg and the wrist singular (q5 = 0), so every scenario's
# trajectory starts at manipulability 0 and is flagged NEAR_SINGULAR (a
# minor mode; the plan moves off it). Give arm.q0 to start elsewhere.
# Envisat-class target dispersions as in campaigns/envisat.yaml.
#   jaxplan sweep campaigns/arm6.yaml
name: arm6
seed: 2206
scenarios: 500
batch: 50
scenario:
  arm:
    dh:                                       # d, a, alpha, theta_offset
      - [0.35, 0.0, 1.5707963267948966, 0.0]  # base yaw (joint-1 axis along the boresight)
      - [0.0, 1.8, 0.0, 0.0]                  # shoulder, upper arm 1.8 m
      - [0.0, 0.0, 1.5707963267948966, 0.0]   # elbow
      - [1.8, 0.0, -1.5707963267948966, 0.0]  # forearm 1.8 m, wrist roll
      - [0.0, 0.0, 1.5707963267948966, 0.0]   # wrist pitch
      - [0.3, 0.0, 0.0, 0.0]                  # wrist roll, flange
    q_min: [-4.712, -4.712, -4.712, -4.712, -4.712, -4.712]
    q_max: [4.712, 4.712, 4.712, 4.712, 4.712, 4.712]
    qd_max: [0.1, 0.1, 0.1, 0.1, 0.1, 0.1]
    qdd_max: [0.05, 0.05, 0.05, 0.05, 0.05, 0.05]
dispersions:
  chaser.r0: {dist: shell, radius: [30.0, 100.0]}
  chaser.v0: {dist: normal, mean: [0, 0, 0], std: [0.01, 0.01, 0.01]}
  target.q0: {dist: rotation}
  target.inertia: {dist: uniform, low: [[120, 0, 0], [0, 170, 0], [0, 0, 220]], high: [[180, 0, 0], [0, 230, 0], [0, 0, 280]]}
  target.omega0: {dist: direction, norm: [0.0087, 0.0471]}
output: results/arm6.h5
