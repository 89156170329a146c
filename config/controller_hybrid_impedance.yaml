# force_controller with hybrid impedance control (section 3.5, Anderson & Spong 1988).
# The thesis gives no values: Z_mp takes the impedance law's (zeta 0.8, wn 15 rad/s, 20 kg);
# Z_mf = M_f s + D_f, no stiffness term, so the force settles at F_D with zero error.
force_controller:
  ros__parameters:
    algorithm: hybrid_impedance
    inner_loop:
      wn: 50.0
      zeta: 0.8
    hybrid_impedance:
      position_wn: 15.0      # rad/s
      position_zeta: 0.8
      position_mass: 20.0    # kg
      force_mass: 1.0        # kg
      force_damping: 400.0   # N s/m
