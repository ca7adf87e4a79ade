# No guidance (law `free`): the hand drags the bare linkage along the S-curve; only the
# residual drag of the four actuators takes energy out.
version: 1
name: free drag across the workspace
device: default
path: ../paths/s_curve.yaml
controller: {law: free}
duration: 3.0
dt: 0.001
sensors: ideal
seed: 0
start: {handle: [0.0, 0.40]}
hand:
  targets:
    - {t: 0.0, at: [0.0, 0.40]}
    - {t: 1.5, at: [0.15, 0.45]}
    - {t: 3.0, at: [-0.1, 0.35]}
