# Scenario line x admittance: a straight line on the wall x = 0.6 m (thesis figs. 5.4-5.7).
# Run: puma_launch scenarios/line_admittance.yaml
# A standard ros2 params file, one section per node. The law's thesis gains are the controller's
# defaults, overridden by config/controller_admittance.yaml if it exists,
# which the launcher passes before this file. Only task-specific overrides are here.
puma_sim:
  ros__parameters:
    mode: lockstep
    # state 0 waits for the controller and the trajectory node (its /clock subscription)
    lockstep_wait_for: ["/joint_states=1", "/clock=1"]
    surface: planar
    duration: 5.0   # s, past the task's end: the launcher stops all nodes on done

force_controller:
  ros__parameters:
    algorithm: admittance

trajectory:
  ros__parameters:
    task: line
    duration: 4.0   # s
    desired_force: 15.0   # N
