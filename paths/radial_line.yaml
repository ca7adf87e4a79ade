# A radial line along the +y direction from the base. Lock the inverting clutch (holds the
# polar angle) and the handle stays on it.
version: 1
name: Radial line at 90 deg, r = 0.25..0.52 m
shape: line
start: [0.0, 0.25]
end: [0.0, 0.52]
speed: 0.10
