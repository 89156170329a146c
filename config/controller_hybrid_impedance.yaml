# force_controller with hybrid_impedance: Hybrid impedance control (Anderson & Spong 1988; thesis 3.5, fig. 3.8, eq. 3.14).
# Generated from the law's gain specs (python -m puma_force_control.control.config --write);
# each default is labelled: 'thesis' (its value in Dede 2003) or 'added here' (why).
force_controller:
  ros__parameters:
    algorithm: hybrid_impedance
    inner_loop:
      wn: 50.0  # thesis: section 5.1: 'omega_n is selected as 50 rad/s'
      zeta: 0.8  # thesis: section 5.1: 'zeta is selected as 0.8'
    hybrid_impedance:
      position_wn: 15.0  # natural frequency of Z_mp (rad/s), K_p = M_p wn^2; added here: the thesis gives no values (fig. 3.8 only): Z_mp takes the impedance law's
      position_zeta: 0.8  # damping ratio of Z_mp; added here: the thesis gives no values (fig. 3.8 only): Z_mp takes the impedance law's
      position_mass: 1.0  # target inertia M_p of Z_mp (kg); added here: the thesis gives no values (fig. 3.8 only): Z_mp takes the impedance law's
      force_mass: 1.0  # target inertia M_f of Z_mf (kg); added here: the thesis gives no values (fig. 3.8 only): unit M as impedance
      force_damping: 400.0  # target damping D_f of Z_mf (N s/m); added here: settles the force in about half a second on the wall
trajectory:
  ros__parameters:
    surface_offset: 0.005  # the path lies this far behind the surface (m); added here: one path for every law, 5 mm behind the wall: the thesis' stiffness and impedance results need such an overrun ('the overrun into the surface is limited as K_F rises'); it gives no value
