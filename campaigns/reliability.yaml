# Demonstrating a reliability: the smoke campaign's scenarios, run in blocks
# of 100 until P(serious failure) <= 1% is shown with 95% confidence (one-sided
# Clopper-Pearson), shown unreachable, or 3,000 scenarios are done.
#   jaxplan sweep campaigns/reliability.yaml
#   jaxplan report results/reliability.h5
name: reliability
seed: 2022
scenarios: 100          # the block size
batch: 50
scenario: {}
dispersions:
  chaser.r0: {dist: shell, radius: [30.0, 100.0]}
  target.q0: {dist: rotation}
  target.omega0: {dist: direction, norm: [0.0087, 0.0471]}
stop:
  demonstrate: {failure_rate: 0.01, confidence: 0.95}
  max_scenarios: 3000
