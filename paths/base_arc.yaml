# The "circle about the base" of the design, as an arc (a full circle at r = 0.40 m leaves
# the joint limits below the x axis). Lock the direct clutch and the handle stays on it.
version: 1
name: Arc about the base, r = 0.40 m
shape: arc
center: [0.0, 0.0]
radius: 0.40
start_deg: 15       # polar angle about the base, counter-clockwise from start to end
end_deg: 165
speed: 0.10
