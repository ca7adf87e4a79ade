# A closed square with sharp corners (side 0.16 m, centred at (0, 0.38) m, counter-clockwise):
# tests how a law copes with a sudden change of direction.
version: 1
name: Square, side 0.16 m, about (0, 0.38) m
shape: polyline
closed: true
points:
  - [-0.08, 0.30]
  - [0.08, 0.30]
  - [0.08, 0.46]
  - [-0.08, 0.46]
speed: 0.10
