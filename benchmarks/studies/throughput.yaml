# The study throughput case of benchmarks/bench_batch.py: 200 users × 10 conditions × 8 s at
# 1 ms on one path = 16 M session-steps (--quick: 0.5 s, 1 M). Not a scientific study: no sweep,
# every law once, so the figure is the cost of the laws a study compares.
version: 1
name: throughput benchmark
device: default
paths:
  - ../../paths/offset_circle.yaml
users: 200
seed: 7
population: {model: follower}
duration: 8.0
dt: 0.001
sensors: realistic
chunk: 10
conditions:
  - {law: free}
  - {law: damping}
  - {law: force, translator: cone}
  - {law: velocity_field, translator: cone}
  - {law: impedance, translator: [cone, geometric, naive]}
  - {law: direct}
  - {law: predictive, translator: cone}
  - {law: active}
baseline: free
