# Both brakes locked (law `lock`): the hand target runs away, the handle does not move
# (the spring force stays far below what 6 N m per joint holds).
version: 1
name: locked brakes hold the handle
device: default
path: ../paths/straight_line.yaml
controller: {law: lock}
duration: 3.0
dt: 0.001
sensors: realistic
seed: 0
start: {handle: [0.0, 0.35]}
hand:
  stiffness: 400
  damping: 6
  max_force: 40
  targets:
    - {t: 0.0, at: [0.0, 0.35]}
    - {t: 1.0, at: [0.03, 0.37]}
    - {t: 2.0, at: [-0.03, 0.33]}
    - {t: 3.0, at: [0.0, 0.35]}
