# Scenario discontinuous_circle x impedance: half a circle on each plane of the corner,
#   the surface switch at t = 3 s (thesis figs. 5.14-5.18).
# Run: puma_launch scenarios/discontinuous_circle_impedance.yaml
# A standard ros2 params file, one section per node. The law's thesis gains are the controller's
# defaults, overridden by config/controller_impedance.yaml if it exists,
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
    algorithm: impedance
    input_wait_timeout: 30.0   # s: in lockstep, wait for late inputs rather than hold

trajectory:
  ros__parameters:
    task: discontinuous_circle
    duration: 6.5   # s
    desired_force: 15.0   # N (ignored by this law: it has no force set-point)
    # thesis setup: one path for every law, 5 mm behind the wall (added here: the thesis' stiffness
    # and impedance results need such an overrun, "the overrun into the surface is limited as K_F
    # rises"; it gives no value)
    surface_offset: 0.005   # m
