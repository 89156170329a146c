# force_controller with position-based second order impedance control (sections 3.2 and 5.2).
# M X_I'' + D X_I' + K X_I = -F + M X_D'' + D X_D' + K X_D with K = M wn^2, D = 2 zeta wn M;
# the thesis used zeta = 0.8 and wn = 15 and 6 rad/s. It does not give M: 20 kg keeps the contact
# loop stable for both wn on this arm (with 1 kg the tip bounces on the wall).
force_controller:
  ros__parameters:
    algorithm: impedance
    inner_loop:
      wn: 50.0
      zeta: 0.8
    impedance:
      wn: 15.0         # rad/s
      zeta: 0.8
      mass: 20.0       # kg
