# force_controller with implicit_force: Implicit force control (thesis 3.4, fig. 3.7): no force feedback.
# Generated from the law's gain specs (python -m puma_force_control.control.config --write);
# each default is labelled: 'thesis' (its value in Dede 2003) or 'added here' (why).
force_controller:
  ros__parameters:
    algorithm: implicit_force
    inner_loop:
      wn: 50.0  # thesis: section 5.1: 'omega_n is selected as 50 rad/s'
      zeta: 0.8  # thesis: section 5.1: 'zeta is selected as 0.8'
    implicit_force:
      stiffness: 4975.124378109453  # assumed contact stiffness k_E, sensor and environment in series (N/m); added here: the simulator's k_SE (eq. 4.16); fig. 3.7 gives none
trajectory:
  ros__parameters:
    surface_offset: 0.0  # the path lies this far behind the surface (m); added here: X_D on the undeformed surface: the law pushes the reference in by the deflection F_D causes (fig. 3.7), an overrun would add to it
