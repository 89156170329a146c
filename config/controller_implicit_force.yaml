# force_controller with implicit force control (section 3.4, fig. 3.7): no force feedback; the
# reference is pushed into the surface by F_D over the known stiffnesses (servo and contact).
force_controller:
  ros__parameters:
    algorithm: implicit_force
    inner_loop:
      wn: 50.0
      zeta: 0.8
    implicit_force:
      stiffness: 4975.124378109453   # N/m, k_SE = 1 / (1/5000 + 1/1e6), the simulator's default (eq. 4.16)
