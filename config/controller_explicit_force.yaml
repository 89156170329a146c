# force_controller with explicit_force: Force-based explicit force control (thesis 3.4, fig. 3.6), in the force subspace of fig. 5.49.
# Generated from the law's gain specs (python -m puma_force_control.control.config --write);
# each default is labelled: 'thesis' (its value in Dede 2003) or 'added here' (why).
force_controller:
  ros__parameters:
    algorithm: explicit_force
    inner_loop:
      wn: 50.0  # thesis: section 5.1: 'omega_n is selected as 50 rad/s'
      zeta: 0.8  # thesis: section 5.1: 'zeta is selected as 0.8'
    explicit_force:
      kp: 1.0  # proportional gain on the force error (N/N); added here: the thesis gives no values (fig. 3.6 only); these settle in about a second on the wall
      ki: 5.0  # integral gain on the force error (1/s); added here: the thesis gives no values (fig. 3.6 only); these settle in about a second on the wall
      kd: 0.0  # derivative gain on the force error (s); added here: the thesis gives no values (fig. 3.6 only); these settle in about a second on the wall
      kv: 50.0  # velocity damping along the force axes (N s/m); added here: damps the free-space approach the always-on force loop drives
      integral_limit: 30.0  # anti-windup clamp of the integral term (N); added here: twice F_D: the approach does not wind the integral up
trajectory:
  ros__parameters:
    surface_offset: 0.005  # the path lies this far behind the surface (m); added here: one path for every law, 5 mm behind the wall: the thesis' stiffness and impedance results need such an overrun ('the overrun into the surface is limited as K_F rises'); it gives no value
