# Smoke campaign: the built-in default scenario under issue 3's dispersions.
# 20-45 s the first time on 2 cores, by the machine's speed, nearly all of it
# tracing and compilation (2-4 s in all once cached), then well under a second
# of planning (docs/scaling.md).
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
