# The bundled P-TER device. Illustrative parameters, not measured on the Georgia Tech
# prototype: lengths and inertias of the right order for a desk-top planar haptic arm.
version: 1
name: P-TER (illustrative parameters)
links: {l1: 0.30, l2: 0.30}                      # m
inertia: {m11: 0.060, m22: 0.045, m12: 0.012}    # kg m^2
joint_limits_deg: {theta1: [-60, 150], theta2: [30, 240], elbow: [25, 155]}
actuators:                                       # N m, s
  brake1:           {max_torque: 6.0, time_constant: 0.015, residual: 0.01}
  brake2:           {max_torque: 6.0, time_constant: 0.015, residual: 0.01}
  clutch_direct:    {max_torque: 6.0, time_constant: 0.015, residual: 0.01}
  clutch_inverting: {max_torque: 6.0, time_constant: 0.015, residual: 0.01}
sensors: {angle_bits: 12, angle_range_deg: 340, angle_noise_deg: 0.02, velocity_cutoff_hz: 40, force_noise_N: 0.1}
