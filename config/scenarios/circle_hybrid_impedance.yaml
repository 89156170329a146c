# Scenario circle x hybrid_impedance: a circle (radius 0.1 m) on the wall x = 0.6 m (figs. 5.8-13).
# Run: puma_launch scenarios/circle_hybrid_impedance.yaml
# A standard ros2 params file, one section per node. The law's thesis gains are the controller's
# defaults, overridden by config/controller_hybrid_impedance.yaml if it exists,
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
    surface: planar
    duration: 7.5   # s, past the task's end: the launcher stops all nodes on done

force_controller:
  ros__parameters:
    algorithm: hybrid_impedance
    input_wait_timeout: 30.0   # s: in lockstep, wait for late inputs rather than hold

trajectory:
  ros__parameters:
    task: circle
    duration: 7.0   # s
    desired_force: 15.0   # N
    # thesis setup: one path for every law, 5 mm behind the wall (added here: the thesis' stiffness
    # and impedance results need such an overrun, "the overrun into the surface is limited as K_F
    # rises"; it gives no value)
    surface_offset: 0.005   # m
