# force_controller with adaptive_admittance: Adaptive admittance control: the PID admittance of 3.3 with gains scheduled on an online
# Generated from the law's gain specs (python -m puma_force_control.control.config --write);
# each default is labelled: 'thesis' (its value in Dede 2003) or 'added here' (why).
force_controller:
  ros__parameters:
    algorithm: adaptive_admittance
    inner_loop:
      wn: 50.0  # thesis: section 5.1: 'omega_n is selected as 50 rad/s'
      zeta: 0.8  # thesis: section 5.1: 'zeta is selected as 0.8'
    adaptive_admittance:
      loop_gain: 3.9800995024875623  # force loop gain G = k k_p (1); added here: the thesis' admittance gains (k_p = 0.0008, k_i = 0.01, fig. 5.42) on its wall
      bandwidth: 9.990009990009991  # force loop bandwidth w_c = k k_i / (1 + k k_p) (rad/s); added here: the thesis' admittance gains (k_p = 0.0008, k_i = 0.01, fig. 5.42) on its wall
      derivative_gain: 0.0  # G_d = k k_d (s); added here: like admittance's k_d: none on the planar surface
      initial_stiffness: 4975.124378109453  # the estimate's start, k_SE (N/m); added here: the thesis' k_SE (eq. 4.16, k_S = 5000, k_E = 1e6 N/m)
      forgetting: 0.995  # RLS forgetting factor per control cycle (1); added here: a memory of 200 cycles (0.2 s at the thesis setup's 1 ms; chosen as 0.4 s at 2 ms, kept)
      contact_force: 3.0  # the estimator learns only above this force (N); added here: a fifth of F_D: off the surface the spring law does not hold, and a fast arm's F/T reading carries newtons of tool-compensation error
      contact_cycles: 10.0  # ... and only after this many control cycles in contact; added here: 10 ms at 1 ms (chosen as 20 ms at 2 ms, kept): an impact's first samples are not the spring
      min_stiffness: 50.0  # lower clamp of the estimate (N/m); added here: bounds k_p = G / k^ on a barely touched surface
      max_stiffness: 1000000.0  # upper clamp of the estimate (N/m); added here: the thesis' stiffest wall, k_E = 1e6 N/m
trajectory:
  ros__parameters:
    surface_offset: 0.005  # the path lies this far behind the surface (m); added here: one path for every law, 5 mm behind the wall: the thesis' stiffness and impedance results need such an overrun ('the overrun into the surface is limited as K_F rises'); it gives no value
