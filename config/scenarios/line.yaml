# Scenario line: a straight line on the wall x = 0.6 m (thesis figs. 5.4-5.7).
# Run: puma_launch scenarios/line.yaml --algorithm LAW [--robot ROBOT]
# A standard ros2 params file, one section per node (/** for all). The law (--algorithm, default
# admittance) brings its defaults from config/controller_<law>.yaml: its gains and the trajectory
# settings its reference needs (e.g. the path 5 mm behind the wall). The robot (--robot, default
# puma560_thesis) brings the task's placement from its model file (config/<robot>.yaml). Only the
# task's own settings are here.
puma_sim:
  ros__parameters:
    mode: lockstep
    # state 0 waits for the controller and the trajectory node (each announces its subscriptions
    # on its latched ~/ready)
    lockstep_wait_for: ["force_controller", "trajectory"]
    # thesis setup: a 1 ms digital controller (the thesis gives no sample time; 1 ms is the
    # period at which its finding, stable at K_F = 0.01 and unstable above, holds in the exact
    # sampled-data theory and in the converged physics: docs/convergence.md)
    control_period: 0.001   # s
    surface: planar
    duration: 7.0   # s, past the task's end: the launcher stops all nodes on done

force_controller:
  ros__parameters:
    algorithm: admittance
    input_wait_timeout: 30.0   # s: in lockstep, wait for late inputs rather than hold

trajectory:
  ros__parameters:
    task: line
    duration: 6.0   # s: the hold lets the slower laws (hybrid: (1 + kp)/ki = 1.6 s) settle
    desired_force: 15.0   # N (the laws without a force set-point ignore it)
