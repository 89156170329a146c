# force_controller with active stiffness control (Dede 2003, sections 3.1 and 5.1).
# X_D* = X_D - K_F F; the thesis swept K_F = 0.0001 .. 0.01 m/N (unstable above 0.01).
force_controller:
  ros__parameters:
    algorithm: stiffness
    inner_loop:        # eqs. 5.6-5.7: K_p = wn^2 M, K_v = 2 zeta wn M (section 5.1)
      wn: 50.0
      zeta: 0.8
    stiffness:
      k_f: 0.0001      # m/N
