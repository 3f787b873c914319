# Issue 12, class 1 at N_S = 16: the default fixture (body +x) under Envisat-class
# tumbles: 0.5-2.7 deg/s about any axis (Envisat 2013: 2.67 deg/s,
# Kucharski et al. 2014), with inertia and velocity dispersions.
#   jaxplan sweep campaigns/envisat.yaml
name: envisat-ns16
seed: 1202
scenarios: 1000
batch: 100
scenario: {planner: {n_samples: 16}}
dispersions:
  chaser.r0: {dist: shell, radius: [30.0, 100.0]}                      # seed: d <= 100 m
  chaser.v0: {dist: normal, mean: [0, 0, 0], std: [0.01, 0.01, 0.01]}  # 1 cm/s per axis
  target.q0: {dist: rotation}                                          # any attitude
  target.inertia: {dist: uniform, low: [[120, 0, 0], [0, 170, 0], [0, 0, 220]], high: [[180, 0, 0], [0, 230, 0], [0, 0, 280]]}  # +-20%
  target.omega0: {dist: direction, norm: [0.0087, 0.0471]}             # 0.5-2.7 deg/s
output: results/envisat-ns16.h5
