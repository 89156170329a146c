# Scenario discontinuous_circle x admittance: half a circle on each plane of the corner,
#   the surface switch at t = 3 s (thesis figs. 5.14-5.18).
# Run: puma_launch scenarios/discontinuous_circle_admittance.yaml
# A standard ros2 params file, one section per node. The law's thesis gains are the controller's
# defaults, overridden by config/controller_admittance.yaml if it exists,
# which the launcher passes before this file. Only task-specific overrides are here.
puma_sim:
  ros__parameters:
    mode: lockstep
    # state 0 waits for the controller and the trajectory node (each announces its subscriptions
    # on its latched ~/ready)
    lockstep_wait_for: ["force_controller", "trajectory"]
    # thesis setup: a 2 ms digital controller (added here: the thesis gives no sample time; 2 ms
    # is the one whose stability limit matches its finding, stable at K_F = 0.01, unstable above)
    control_period: 0.002   # s
    surface: discontinuous
    duration: 7.0   # s, past the task's end: the launcher stops all nodes on done

force_controller:
  ros__parameters:
    algorithm: admittance
    input_wait_timeout: 30.0   # s: in lockstep, wait for late inputs rather than hold
    # Thesis section 5.3, fig. 5.44: kp = 0.002, ki = 0.01, kd = 1e-7 along u1. The thesis gives
    # the u2 gains only on its diagrams; the planar gains (kp = 0.0008, ki = 0.01, fig. 5.42) are
    # used there, softer than u1's as the switch's transient required. Axes u1, u2, u3.
    admittance.kp_axes: [0.002, 0.0008, 0.002]
    admittance.ki_axes: [0.01, 0.01, 0.01]
    admittance.kd_axes: [1.0e-7, 0.0, 1.0e-7]

trajectory:
  ros__parameters:
    task: discontinuous_circle
    duration: 6.5   # s
    desired_force: 15.0   # N
    # thesis setup: one path for every law, 5 mm behind the wall (added here: the thesis' stiffness
    # and impedance results need such an overrun, "the overrun into the surface is limited as K_F
    # rises"; it gives no value)
    surface_offset: 0.005   # m
