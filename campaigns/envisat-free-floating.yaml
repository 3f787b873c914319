# Issue 23: the Envisat-class campaign (campaigns/envisat.yaml: same seed,
# same draws) with the base free-floating over the arm phase: no thrust and
# no attitude control from t_start to t_f, the base moving by conservation
# of momentum as the arm moves. The plan is built on the base it floats to
# (planner.floating) and judged on the base integrated along the flown
# trajectory. benchmarks/floating.py compares it row by row with the
# free-flying campaign.
#   jaxplan sweep campaigns/envisat-free-floating.yaml
name: envisat-free-floating
seed: 1201
scenarios: 1000
batch: 100
scenario:
  chaser: {mode: free-floating}
dispersions:
  chaser.r0: {dist: shell, radius: [30.0, 100.0]}                      # seed: d <= 100 m
  chaser.v0: {dist: normal, mean: [0, 0, 0], std: [0.01, 0.01, 0.01]}  # 1 cm/s per axis
  target.q0: {dist: rotation}                                          # any attitude
  target.inertia: {dist: uniform, low: [[120, 0, 0], [0, 170, 0], [0, 0, 220]], high: [[180, 0, 0], [0, 230, 0], [0, 0, 280]]}  # +-20%
  target.omega0: {dist: direction, norm: [0.0087, 0.0471]}             # 0.5-2.7 deg/s
output: results/envisat-free-floating.h5
