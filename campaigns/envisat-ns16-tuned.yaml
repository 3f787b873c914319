# Issue 13: campaigns/envisat-ns16.yaml with the planner weights and stand-off
# that `jaxplan tune` found for N_S = 16 (docs/tuning.md):
#   jaxplan tune campaigns/envisat-ns16.yaml --keys planner.weights.position \
#     planner.weights.orientation planner.weights.velocity planner.weights.acceleration \
#     planner.weights.clearance planner.weights.growth planner.weights.velocity_limit \
#     planner.weights.joint_limit planner.weights.manipulability planner.standoff \
#     --train 1000 --holdout 4000 -o results/tune-ns16/tuned-ns16.yaml
# Same seed, scenarios and dispersions as envisat-ns16.yaml, so
#   jaxplan report results/envisat-ns16.h5 --compare results/envisat-ns16-tuned.h5
# pairs the rows (McNemar).
name: envisat-ns16-tuned
seed: 1202
scenarios: 1000
batch: 100
scenario:
  planner:
    n_samples: 16
    weights:
      position: 2.818128178839984
      orientation: 2.0026473933306
      joint_limit: 1.775709279719867
      manipulability: 0.15310719044296126
      clearance: 2.0834945528614686
      velocity: 21.550549361858064
      velocity_limit: 1.5855337539646515
      acceleration: 0.9608848126417848
      growth: 1.88708446874796
    standoff: 0.9705312711104226
dispersions:
  chaser.r0: {dist: shell, radius: [30.0, 100.0]}                      # seed: d <= 100 m
  chaser.v0: {dist: normal, mean: [0, 0, 0], std: [0.01, 0.01, 0.01]}  # 1 cm/s per axis
  target.q0: {dist: rotation}                                          # any attitude
  target.inertia: {dist: uniform, low: [[120, 0, 0], [0, 170, 0], [0, 0, 220]], high: [[180, 0, 0], [0, 230, 0], [0, 0, 280]]}  # +-20%
  target.omega0: {dist: direction, norm: [0.0087, 0.0471]}             # 0.5-2.7 deg/s
output: results/envisat-ns16-tuned.h5
