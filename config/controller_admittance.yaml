# force_controller with admittance: Admittance control: a PID force compensator modifying the reference (thesis 3.3, fig. 3.4).
# Generated from the law's gain specs (python -m puma_force_control.control.config --write);
# each default is labelled: 'thesis' (its value in Dede 2003) or 'added here' (why).
force_controller:
  ros__parameters:
    algorithm: admittance
    inner_loop:
      wn: 50.0  # thesis: section 5.1: 'omega_n is selected as 50 rad/s'
      zeta: 0.8  # thesis: section 5.1: 'zeta is selected as 0.8'
    admittance:
      kp: 0.0008  # proportional gain k_p (m/N); thesis: fig. 5.42: k_p = 0.0008, k_i = 0.01 (planar surface)
      ki: 0.01  # integral gain k_i (m/(N s)); thesis: fig. 5.42: k_p = 0.0008, k_i = 0.01 (planar surface)
      kd: 0.0  # derivative gain k_d (m s/N); added here: the planar captions give no k_d (1e-7 on the discontinuous surface)
trajectory:
  ros__parameters:
    surface_offset: 0.005  # the path lies this far behind the surface (m); added here: one path for every law, 5 mm behind the wall: the thesis' stiffness and impedance results need such an overrun ('the overrun into the surface is limited as K_F rises'); it gives no value
