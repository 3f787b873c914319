# Smoke campaign: the built-in default scenario under issue 3's dispersions.
# 45-100 s of tracing and compilation the first time on 2 cores (cached after:
# 5-10 s in all), then well under a second of planning.
#   jaxplan sweep campaigns/smoke.yaml            (add --force to run it again)
#   jaxplan report results/smoke.h5 --plots results/smoke-plots
name: smoke
seed: 2022
scenarios: 24
batch: 8
scenario: {}            # every key at its built-in default (jaxplan/scenario.py)
dispersions:
  chaser.r0: {dist: shell, radius: [30.0, 100.0]}            # start uniform in a 30-100 m shell
  target.q0: {dist: rotation}                                # uniformly random target attitude
  target.omega0: {dist: direction, norm: [0.0087, 0.0471]}   # 0.5-2.7 deg/s about a random axis
output: results/smoke.h5
