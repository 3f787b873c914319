# The seed's study (thesis §4): capture success over the NOISBPP sampling
# budget N_S and the waypoint spacing Delta t_int, with realistic dispersions.
#   jaxplan sweep campaigns/thesis-study.yaml
#   jaxplan report results/thesis-study.h5 --plots results/thesis-study-plots
name: thesis-study
seed: 2022
scenarios: 200
batch: 50
scenario: {}
dispersions:
  chaser.r0: {dist: shell, radius: [30.0, 100.0]}             # seed: d <= 100 m
  chaser.v0: {dist: normal, mean: [0, 0, 0], std: [0.01, 0.01, 0.01]}   # 1 cm/s per axis after the far approach
  target.q0: {dist: rotation}
  target.omega0: {dist: direction, norm: [0.0087, 0.0471]}    # 0.5-2.7 deg/s (Envisat 2013: 2.67 deg/s)
  target.inertia: {dist: uniform, low: [[120, 0, 0], [0, 170, 0], [0, 0, 220]], high: [[180, 0, 0], [0, 230, 0], [0, 0, 280]]}
sweep:
  planner.dt_int: [2.0, 5.0, 10.0]
  planner.n_samples: [16, 64, 256]
output: results/thesis-study.h5
