# force_controller with hybrid: Hybrid position/force control (Raibert & Craig; thesis 3.4, fig. 3.5, modified as fig. 5.49).
# Generated from the law's gain specs (python -m puma_force_control.control.config --write);
# each default is labelled: 'thesis' (its value in Dede 2003) or 'added here' (why).
force_controller:
  ros__parameters:
    algorithm: hybrid
    inner_loop:
      wn: 50.0  # thesis: section 5.1: 'omega_n is selected as 50 rad/s'
      zeta: 0.8  # thesis: section 5.1: 'zeta is selected as 0.8'
    hybrid:
      kp: 10.0  # proportional gain of the force PI (N/N); thesis: fig. 5.58: k_p = 10, k_i = 7
      ki: 7.0  # integral gain of the force PI (1/s); thesis: fig. 5.58: k_p = 10, k_i = 7
      contact_threshold_on: 1.0  # |F| on the force axes that starts hybrid mode (N); added here: the thesis switches 'as soon as the end-effector hits the surface'; a threshold above the sensor's noise
      contact_threshold_off: 0.2  # |F| below which contact ends after the dwell (N); added here: hysteresis against chattering
      contact_dwell: 0.05  # time |F| must stay below the off threshold (s); added here: a bouncing tip does not switch modes at every bounce
      approach_depth: 0.0  # before contact, aim this far past X_D along F_D (m); thesis: fig. 5.50: plain position control toward X_D before contact
trajectory:
  ros__parameters:
    surface_offset: 0.005  # the path lies this far behind the surface (m); added here: one path for every law, 5 mm behind the wall: the thesis' stiffness and impedance results need such an overrun ('the overrun into the surface is limited as K_F rises'); it gives no value
