# force_controller with hybrid position/force control (sections 3.4 and 5.4, fig. 5.49).
# Position subspace: joint PD of the inner loop; force subspace: one Cartesian PI mapped by J^T,
# k_p = 10, k_i = 7 (figs. 5.58-5.59). Position control until contact, with hysteresis.
force_controller:
  ros__parameters:
    algorithm: hybrid
    inner_loop:
      wn: 50.0
      zeta: 0.8
    hybrid:
      kp: 10.0
      ki: 7.0                     # 1/s
      contact_threshold_on: 1.0   # N
      contact_threshold_off: 0.2  # N
      contact_dwell: 0.05         # s
      approach_depth: 0.005       # m, aim past X_D before contact (guarded move)
