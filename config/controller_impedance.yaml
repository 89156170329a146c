# force_controller with impedance: Position-based second order impedance control (thesis section 3.2, fig. 3.3, eq. 3.6).
# Generated from the law's gain specs (python -m puma_force_control.control.config --write);
# each default is labelled: 'thesis' (its value in Dede 2003) or 'added here' (why).
force_controller:
  ros__parameters:
    algorithm: impedance
    inner_loop:
      wn: 50.0  # thesis: section 5.1: 'omega_n is selected as 50 rad/s'
      zeta: 0.8  # thesis: section 5.1: 'zeta is selected as 0.8'
    impedance:
      wn: 15.0  # target impedance natural frequency (rad/s), K = M wn^2; thesis: section 5.2: 'omega_n is selected as 15, 6 rad/s'
      zeta: 0.8  # damping ratio of the target impedance, D = 2 zeta wn M; thesis: section 5.2: 'zeta is selected as 0.8'
      mass: 1.0  # target inertia M (kg); the thesis' unit M (20 kg holds the contact); thesis: section 5.2: (Ms^2 + Ds + K)^-1 'considered as a second order system', i.e. unit M
      two_sided_stiffness: 0.0  # k_SE assumed by the two-sided variant (N/m); 0 = one-sided (the thesis' law); added here: chapter 6 proposes a two-sided law; the thesis' own is one-sided
