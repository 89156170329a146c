# force_controller with admittance control, PID force compensator (sections 3.3 and 5.3).
# X_c = X_D + S (k_p E + k_i int E + k_d dE/dt), E = F_D - F; planar surface gains of fig. 5.42.
# On the discontinuous surface the thesis used kp = 0.002, ki = 0.01, kd = 1e-7 along u1 and
# other gains along u2: set them per axis, e.g. kp_axes: [0.002, 0.0008, 0.0008].
force_controller:
  ros__parameters:
    algorithm: admittance
    inner_loop:
      wn: 50.0
      zeta: 0.8
    admittance:
      kp: 0.0008       # m/N
      ki: 0.01         # m/(N s)
      kd: 0.0          # m s/N
