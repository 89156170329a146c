# force_controller with force-based explicit force control (section 3.4, fig. 3.6), in the force
# subspace of the hybrid scheme. The thesis gives no values; these settle in about a second on
# the planar task with the default simulator contact stiffness.
force_controller:
  ros__parameters:
    algorithm: explicit_force
    inner_loop:
      wn: 50.0
      zeta: 0.8
    explicit_force:
      kp: 1.0               # N/N
      ki: 5.0               # 1/s
      kd: 0.0               # s
      kv: 50.0              # N s/m, damping along the force axes
      integral_limit: 30.0  # N, anti-windup
