# A full circle not centred on the base: the radius and polar angle of the handle both change
# around it, so it needs continuous redirection (s = 0 at the circle's rightmost point).
version: 1
name: Circle about (0, 0.38) m, r = 0.08 m
shape: circle
center: [0.0, 0.38]
radius: 0.08
speed: 0.10
