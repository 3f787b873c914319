# Benchmark workload (issue 6, benchmarks/): 7 joints, N_S = 256, the default
# N_int = 24, under issue 3's dispersions.
name: bench
seed: 7
scenarios: 1000
batch: 100
scenario:
  planner: {n_samples: 256}
dispersions:
  chaser.r0: {dist: shell, radius: [30.0, 100.0]}
  target.q0: {dist: rotation}
  target.omega0: {dist: direction, norm: [0.0087, 0.0471]}
output: results/bench.h5
