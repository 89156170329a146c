# force_controller with stiffness: Active stiffness control (thesis section 3.1, fig. 3.1; modified joint-space form, fig. 5.3).
# Generated from the law's gain specs (python -m puma_force_control.control.config --write);
# each default is labelled: 'thesis' (its value in Dede 2003) or 'added here' (why).
force_controller:
  ros__parameters:
    algorithm: stiffness
    inner_loop:
      wn: 50.0  # thesis: section 5.1: 'omega_n is selected as 50 rad/s'
      zeta: 0.8  # thesis: section 5.1: 'zeta is selected as 0.8'
    stiffness:
      k_f: 0.0001  # compliance K_F (m/N): X_D* = X_D - K_F F (thesis: unstable above 0.01); thesis: fig. 5.12: k_F = 0.0001; swept to 0.01, 'over 0.01 ... unstable'
      two_sided_stiffness: 0.0  # k_SE assumed by the two-sided variant (N/m); 0 = one-sided (the thesis' law); added here: chapter 6 proposes a two-sided law; the thesis' own is one-sided
