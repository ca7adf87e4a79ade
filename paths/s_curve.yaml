# An open S curve (one period of a sine, amplitude 0.06 m, from x = -0.20 to 0.20 m):
# smooth, with the curvature changing sign in the middle.
version: 1
name: S curve, 0.40 m long in x
shape: spline
closed: false
points:
  - [-0.200, 0.3800]
  - [-0.150, 0.4224]
  - [-0.100, 0.4400]
  - [-0.050, 0.4224]
  - [0.000, 0.3800]
  - [0.050, 0.3376]
  - [0.100, 0.3200]
  - [0.150, 0.3376]
  - [0.200, 0.3800]
speed: 0.10
