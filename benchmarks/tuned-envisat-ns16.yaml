# Tuned by: jaxplan tune campaigns/envisat-ns16.yaml --keys planner.weights.position planner.weights.orientation planner.weights.velocity planner.weights.acceleration planner.weights.clearance planner.weights.growth planner.weights.velocity_limit planner.weights.joint_limit planner.weights.manipulability planner.standoff --train 1000 --holdout 4000 -o results/tune-ns16/tuned-ns16.yaml
# Campaign 'envisat-ns16' (seed 1202), grid point 0; 1000 training scenarios,
# best training success at step 19 of 20.
#   key                                 before       after
#   planner.weights.position                10      2.8181
#   planner.weights.orientation              3      2.0026
#   planner.weights.velocity                10      21.551
#   planner.weights.acceleration             1     0.96088
#   planner.weights.clearance                1      2.0835
#   planner.weights.growth                   2      1.8871
#   planner.weights.velocity_limit           1      1.5855
#   planner.weights.joint_limit              1      1.7757
#   planner.weights.manipulability         0.1     0.15311
#   planner.standoff                         2     0.97053
# held-out: 4000 scenarios (campaign rows 0..3999), never seen by the optimiser
#              success    rate  95% Wilson
#   before        3930   98.2%  [97.8, 98.6]
#   after         3984   99.6%  [99.4, 99.8]
#   paired: 67 scenarios gained, 13 lost; McNemar exact p = 6.42e-10
# Use it as a scenario file, or as the mapping under a campaign's 'scenario:'.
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
