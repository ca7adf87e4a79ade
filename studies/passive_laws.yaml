# Which passive law guides simulated people best, and what passivity costs against the
# active twin. 240 users: 40 pick the impedance gains of the sweep (training users), the other
# 200 are the reported, held-out users who meet every condition on each of three bundled paths.
# Full run, as `make study` (README §8: ~5 min on 2 cores):
# `pter-lab study studies/passive_laws.yaml --workers 2 --engine batch`; without `--engine batch`
# it runs on the scalar engine, the reference, in ~18x the CPU (hours). A quick look, as
# `make study-quick` (12 users: 2 training, 10 reported):
# `pter-lab study studies/passive_laws.yaml --users 12 --workers 2 --engine batch`.
version: 1
name: passive laws vs the active twin
device: default
paths:
  - ../paths/base_arc.yaml        # open, 1.05 m: the direct clutch's own circle
  - ../paths/offset_circle.yaml   # closed, smooth, needs continuous redirection
  - ../paths/square.yaml          # closed, sharp corners
users: 240
seed: 2026
population: {model: follower}     # the default ranges (see README: simulated users)
duration: 8.0
dt: 0.001
sensors: realistic
chunk: 10
conditions:
  - {law: free}                                                # no guidance: the baseline
  - {law: damping}
  - {law: force, translator: [cone, geometric, naive]}
  - {law: velocity_field, translator: [cone, geometric, naive]}
  - {law: impedance, translator: [cone, geometric, naive]}
  - {law: direct}                                              # commands brake capacities itself
  - {law: predictive, translator: cone}   # its translator only adds one candidate; ~7x the cost (scalar engine; ~3x on the batch one)
  - {law: active}                                              # ideal motors: the active twin
baseline: free
sweep:
  law: impedance
  translator: cone
  grid: {stiffness: [1000, 3000, 6000], damping: [30, 60, 120]}
  train_fraction: 0.1667          # 40 of 240 users
  objective: rms_error_mm
