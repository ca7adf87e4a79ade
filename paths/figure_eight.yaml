# A closed, self-crossing figure eight (lemniscate of Gerono, x = 0.15 sin u,
# y = 0.38 + 0.08 sin 2u): curvature of both signs and a crossing the nearest-point search
# must not get confused by.
version: 1
name: Figure eight about (0, 0.38) m, 0.30 m wide
shape: spline
closed: true
points:
  - [0.0000, 0.3800]
  - [0.0574, 0.4366]
  - [0.1061, 0.4600]
  - [0.1386, 0.4366]
  - [0.1500, 0.3800]
  - [0.1386, 0.3234]
  - [0.1061, 0.3000]
  - [0.0574, 0.3234]
  - [0.0000, 0.3800]
  - [-0.0574, 0.4366]
  - [-0.1061, 0.4600]
  - [-0.1386, 0.4366]
  - [-0.1500, 0.3800]
  - [-0.1386, 0.3234]
  - [-0.1061, 0.3000]
  - [-0.0574, 0.3234]
speed: 0.10
