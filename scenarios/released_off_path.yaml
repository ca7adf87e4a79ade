# What passivity protects against: the hand lets go 1 cm off the line under a stiff, undamped
# impedance (20,000 N/m, no damping). Run it with `--law active`: closed through sampled
# sensors, the motors' spring never settles; with no hand they put in ~1.6 J in 3 s, the
# handle keeps crossing the line about +-1 cm and is pushed along it (with this seed past the
# line's end: the 26 mm max error). Under the passive law (the file's own) the device has no
# energy to give: the handle does not move.
# estimator: filter keeps the published energy figures the file's; the default Kalman estimate
# gives the same picture (benchmarks/bench_released.py, 12 seeds each).
version: 1
name: hand released 1 cm off the line, stiff undamped impedance
device: default
path: ../paths/straight_line.yaml
controller: {law: impedance, translator: cone, params: {stiffness: 20000, damping: 0, estimator: filter}}
duration: 3.0
dt: 0.001
sensors: realistic
seed: 0
start: {handle: [0.0, 0.36]}
