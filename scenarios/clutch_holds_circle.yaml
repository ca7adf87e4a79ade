# The direct clutch held at full capacity (law `manual`): with l1 = l2 the handle can only
# move on its circle about the base, whatever the hand pushes, as long as 6 N m holds it.
version: 1
name: direct clutch holds the base circle
device: default
path: ../paths/base_arc.yaml
controller: {law: manual, params: {clutch_direct: 6.0}}
duration: 4.0
dt: 0.001
sensors: realistic
seed: 0
start: {handle: [0.0, 0.40]}
hand:
  stiffness: 100          # a gentle hand: the target wanders inside and outside the circle
  damping: 4
  max_force: 10
  targets:
    - {t: 0.0, at: [0.0, 0.40]}
    - {t: 0.8, at: [0.10, 0.30]}
    - {t: 1.6, at: [0.25, 0.40]}
    - {t: 2.4, at: [0.0, 0.50]}
    - {t: 3.2, at: [-0.25, 0.25]}
    - {t: 4.0, at: [-0.05, 0.45]}
  forces:
    - {from: 1.0, to: 1.5, constant: [0.0, -3.0]}   # and a straight push toward the base
