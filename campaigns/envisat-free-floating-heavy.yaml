# Issue 23: the free-floating Envisat-class campaign
# (campaigns/envisat-free-floating.yaml: same seed, same draws) on a base
# heavy enough to float: 5,000 kg with 7,500 kg m^2 about each axis (a
# uniform 3 m cube of 5 t; the arm of 166.6 kg is then 3.2% of the system,
# against ETS-VII's 5.2%). Only the mass properties change: the base's
# geometry (chaser.half_size) is the default's, and f_max is scaled with
# the mass so that u_MAX = F_MAX/m_c stays 0.01 m/s^2 and the guidance is
# the same. On the default 400 kg base the arm turns the floating base by
# tens of degrees against an 8.6 deg FoV margin (docs/failures.md).
#   python benchmarks/floating.py campaigns/envisat-free-floating-heavy.yaml
name: envisat-free-floating-heavy
seed: 1201
scenarios: 1000
batch: 100
scenario:
  chaser:
    mode: free-floating
    mass: 5000.0
    inertia: [[7500.0, 0, 0], [0, 7500.0, 0], [0, 0, 7500.0]]
    f_max: 50.0
dispersions:
  chaser.r0: {dist: shell, radius: [30.0, 100.0]}                      # seed: d <= 100 m
  chaser.v0: {dist: normal, mean: [0, 0, 0], std: [0.01, 0.01, 0.01]}  # 1 cm/s per axis
  target.q0: {dist: rotation}                                          # any attitude
  target.inertia: {dist: uniform, low: [[120, 0, 0], [0, 170, 0], [0, 0, 220]], high: [[180, 0, 0], [0, 230, 0], [0, 0, 280]]}  # +-20%
  target.omega0: {dist: direction, norm: [0.0087, 0.0471]}             # 0.5-2.7 deg/s
output: results/envisat-free-floating-heavy.h5
