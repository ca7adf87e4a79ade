# The inverting clutch held at full capacity (law `manual`): with l1 = l2 the polar angle
# θ1 + θ2 cannot change, so the handle can only move along its radial line.
version: 1
name: inverting clutch holds the radial line
device: default
path: ../paths/radial_line.yaml
controller: {law: manual, params: {clutch_inverting: 6.0}}
duration: 4.0
dt: 0.001
sensors: realistic
seed: 0
start: {handle: [0.0, 0.40]}
hand:
  stiffness: 100          # a gentle hand: the target wanders to both sides of the line
  damping: 4
  max_force: 10
  targets:
    - {t: 0.0, at: [0.0, 0.40]}
    - {t: 0.8, at: [0.10, 0.47]}
    - {t: 1.6, at: [-0.12, 0.30]}
    - {t: 2.4, at: [0.08, 0.50]}
    - {t: 3.2, at: [-0.05, 0.28]}
    - {t: 4.0, at: [0.0, 0.42]}
  forces:
    - {from: 2.0, to: 2.5, constant: [3.0, 0.0]}   # and a sideways push
