# Scenario discontinuous_circle: half a circle on each plane of the corner, the surface switch at
#   t = 3 s (thesis figs. 5.14-5.18).
# Run: puma_launch scenarios/discontinuous_circle.yaml --algorithm LAW [--robot ROBOT]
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
    surface: discontinuous
    duration: 7.0   # s, past the task's end: the launcher stops all nodes on done

force_controller:
  ros__parameters:
    algorithm: admittance
    input_wait_timeout: 30.0   # s: in lockstep, wait for late inputs rather than hold
    # admittance on this surface (thesis section 5.3, fig. 5.44): kp = 0.002, ki = 0.01,
    # kd = 1e-7 along u1. The thesis gives the u2 gains only on its diagrams; the planar gains
    # (kp = 0.0008, ki = 0.01, fig. 5.42) are used there, softer than u1's as the switch's
    # transient required. Axes u1, u2, u3.
    admittance.kp_axes: [0.002, 0.0008, 0.002]
    admittance.ki_axes: [0.01, 0.01, 0.01]
    admittance.kd_axes: [1.0e-7, 0.0, 1.0e-7]

trajectory:
  ros__parameters:
    task: discontinuous_circle
    duration: 6.5   # s
    desired_force: 15.0   # N (the laws without a force set-point ignore it)
