# A straight line that does not pass through the base: no single actuator holds it, so the
# control law must combine brakes and clutches along the way.
version: 1
name: Straight line y = 0.35 m
shape: line
start: [-0.25, 0.35]
end: [0.25, 0.35]
speed: 0.10
