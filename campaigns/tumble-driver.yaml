# A campaign with a failure driver built in: tumbles from 0.5 to 6 deg/s about
# a random axis. Beyond what the arm's joint rates can follow, captures fail
# (JOINT_RATE): `jaxplan report` must rank the tumble rate first
# (tests/test_drivers.py, slow).
#   jaxplan sweep campaigns/tumble-driver.yaml && jaxplan report results/tumble-driver.h5
name: tumble-driver
seed: 1501
scenarios: 400
batch: 100
scenario: {}
dispersions:
  chaser.r0: {dist: shell, radius: [30.0, 100.0]}
  target.q0: {dist: rotation}
  target.omega0: {dist: direction, norm: [0.0087, 0.1047]}
