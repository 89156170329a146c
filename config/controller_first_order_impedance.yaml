# force_controller with first_order_impedance: First-order impedance control (thesis section 3.2, fig. 3.2, eq. 3.5).
# Generated from the law's gain specs (python -m puma_force_control.control.config --write);
# each default is labelled: 'thesis' (its value in Dede 2003) or 'added here' (why).
force_controller:
  ros__parameters:
    algorithm: first_order_impedance
    inner_loop:
      wn: 50.0  # thesis: section 5.1: 'omega_n is selected as 50 rad/s'
      zeta: 0.8  # thesis: section 5.1: 'zeta is selected as 0.8'
    first_order_impedance:
      k_f1: 0.0001  # position compliance K_F1 (m/N): X_D* = X_D - K_F1 F; added here: the thesis does not simulate this law (section 3.2 only); the stiffness law's K_F
      k_f2: 0.005  # velocity compliance K_F2 (m/(N s)): X_D*' = -K_F2 F; added here: the thesis does not simulate this law (section 3.2 only); yields 75 mm/s at 15 N
trajectory:
  ros__parameters:
    surface_offset: 0.005  # the path lies this far behind the surface (m); added here: one path for every law, 5 mm behind the wall: the thesis' stiffness and impedance results need such an overrun ('the overrun into the surface is limited as K_F rises'); it gives no value
