# The campaign of Dede (2003), chapters 5 and 6: `puma_experiment reproduce`.
# Each group runs a scenario (config/scenarios/<task>.yaml) with its law (`algorithm`) once per
# value of one swept parameter (`sweep`: node, parameter, values, label format), once per named set
# of overrides (`runs`, which may name their own `scenario` and `algorithm`), or once per law
# (`algorithms`: a list, or `thesis` for every registered law of the thesis); `robots` limits a
# group to the robots it is written for (a PUMA start pose); `overrides` apply to all its
# runs, and `variant` adds a named variant's overrides. Runs with identical parameters run once.
# The claims (puma_force_control/tools/claims.py) refer to the group names and run labels.

# The thesis setup is the scenarios' own (their comments say why each setting is there); the
# report labels each setting below, with the value the scenarios use.
setup_scenario: scenarios/line.yaml   # composed with admittance (the default law)
setup:
  - {parameter: "trajectory:profile", origin: thesis, value: thesis,
     note: "a clock-driven reference from t = 0 with the robot off the path: 'when the end-effector is near the surface the slope of the motion to the surface decreases' (5.4), the start 'not set along the surface normal' (fig. 5.12), the surface change gives a transient 'like the transient state at the start of the motion' (5.1); half a circle in 3 s"}
  - {parameter: "trajectory:switch_time", origin: thesis, value: 3.0,
     note: "'as the surface changes after 3 seconds' (5.1)"}
  - {parameter: "trajectory:desired_force", origin: thesis, note: "'the force to be applied to the surface is selected as 15 N' (chapter 5)"}
  - {parameter: "puma_sim:wall_x", origin: thesis, value: 0.6,
     note: "'this surface is located 0.6 meters away from O_0 in u1' (chapter 5)"}
  - {parameter: "puma_sim:friction_coefficient", origin: thesis, value: 0.0,
     note: "'no dry friction is considered for the simulations' (chapter 5)"}
  - {parameter: "force_controller:error_mapping", origin: thesis, value: ik,
     note: "the comparisons in joint space through the inverse kinematics (eq. 5.3)"}
  - {parameter: "puma_sim:control_period", origin: added here, value: 0.001,
     note: "the thesis gives no sample time; 1 ms is the period at which its finding (stable at K_F = 0.01, unstable above) holds, in the exact sampled-data theory (K_F,crit 0.0127) and in the converged physics (see the stability section; 2 and 3 ms stay in the stability study)"}
  - {parameter: "puma_sim:physics_substeps", origin: added here,
     note: "PyBullet steps per 1 ms step (the thesis' Simulink solver is not given): the smallest number at which the stability boundaries and the steady forces no longer depend on it (docs/convergence.md)"}
  - {parameter: "trajectory:surface_offset", origin: added here,
     note: "one path for every law, this far behind the wall: the thesis' stiffness and impedance results need an overrun ('the overrun into the surface is limited as K_F rises'), whose value it does not give"}
  - {parameter: "trajectory:radius", origin: added here, value: 0.1,
     note: "the circle's figures are lost in the text copy"}
  - {parameter: "trajectory:speed", origin: added here, value: 0.15,
     note: "the line's speed (its figures are lost)"}
  - {parameter: "puma_sim:seam_y", origin: added here, value: 0.1,
     note: "where the second plane meets the wall (fig. 5.2 is lost)"}
  - {parameter: "puma_sim:sensor_stiffness", origin: added here, value: 5000.0,
     note: "the thesis: a small sensor stiffness k_S, k_E >> k_S (eq. 4.16), no values"}
  - {parameter: "puma_sim:environment_stiffness", origin: added here, value: 1000000.0,
     note: "k_E >> k_S as the thesis assumes, so k_SE = 4975 N/m"}
  - {parameter: "puma_sim:torque_limits", origin: added here, value: "real PUMA 560 peak torques",
     note: "the thesis has no actuator model; with the limits the large joints are slower than the wrist, which is the thesis' own explanation of fig. 5.12"}
  - {parameter: "puma_sim:initial_joint_positions", origin: added here, value: "tip at (0.45, 0, 0), tool 20 deg off the normal",
     note: "the thesis' start is misoriented (fig. 5.12) but not given"}
  - {parameter: "force_controller:tool_inertia_compensation", origin: added here, value: true,
     note: "the thesis feeds back the ideal contact force; here F comes from a wrist F/T sensor carrying the 1 kg tool, whose weight and inertia are removed"}

variants:
  ours:
    description: "Our setup where it differs from the thesis': the smooth reference (minimum-jerk approach to the path, aligned orientation, the discontinuous circle stopping at the seam), impedance M = 20 kg (holds the contact), the hybrid law's guarded approach."
    overrides:
      force_controller: {impedance.mass: 20.0, hybrid.approach_depth: 0.005}
      trajectory: {profile: smooth}

groups:
  # -- 5.1 stiffness control ---------------------------------------------------------------------
  - name: stiffness_line_kf
    title: "Stiffness control, straight line, K_F sweep (figs. 5.4-5.7)"
    scenario: scenarios/line.yaml
    algorithm: stiffness
    note: "K_F = 0.0001 is the thesis' (fig. 5.12), 0.01 its largest stable; 0.001 and 0.02 (above the limit) are added."
    sweep: {node: force_controller, parameter: stiffness.k_f, values: [0.0001, 0.001, 0.01, 0.02], label: "k_f={}"}

  - name: stiffness_circle_kf
    title: "Stiffness control, circle, K_F sweep (figs. 5.8-5.13)"
    scenario: scenarios/circle.yaml
    algorithm: stiffness
    drawn_path: true
    sweep: {node: force_controller, parameter: stiffness.k_f, values: [0.0001, 0.001, 0.01], label: "k_f={}"}

  - name: stiffness_discontinuous_kf
    title: "Stiffness control, circle across two planes, K_F sweep (figs. 5.14-5.18)"
    scenario: scenarios/discontinuous_circle.yaml
    algorithm: stiffness
    force_axes: [0, 1]
    sweep: {node: force_controller, parameter: stiffness.k_f, values: [0.0001, 0.001, 0.01], label: "k_f={}"}

  # -- 5.2 impedance control ---------------------------------------------------------------------
  - name: impedance_line_wn
    title: "Impedance control, straight line, wn = 15 and 6 rad/s (figs. 5.19-5.22)"
    scenario: scenarios/line.yaml
    algorithm: impedance
    sweep: {node: force_controller, parameter: impedance.wn, values: [15.0, 6.0], label: "wn={:g}"}

  - name: impedance_circle_wn
    title: "Impedance control, circle, wn = 15 and 6 rad/s (figs. 5.23-5.28)"
    scenario: scenarios/circle.yaml
    algorithm: impedance
    drawn_path: true
    sweep: {node: force_controller, parameter: impedance.wn, values: [15.0, 6.0], label: "wn={:g}"}

  - name: impedance_discontinuous_wn
    title: "Impedance control, circle across two planes, wn = 15 and 6 rad/s (figs. 5.29-5.33)"
    scenario: scenarios/discontinuous_circle.yaml
    algorithm: impedance
    force_axes: [0, 1]
    sweep: {node: force_controller, parameter: impedance.wn, values: [15.0, 6.0], label: "wn={:g}"}

  # -- 5.3 admittance control --------------------------------------------------------------------
  - name: admittance_line_pid
    title: "Admittance control, straight line, PID sets (figs. 5.34-5.37)"
    scenario: scenarios/line.yaml
    algorithm: admittance
    note: "kp = 0.0008, ki = 0.01 is the thesis' (fig. 5.42), kp = 0.002 its discontinuous-surface u1 gain (5.3); ki = 0.03 is added."
    runs:
      "kp=0.0008 ki=0.01": {force_controller: {admittance.kp: 0.0008, admittance.ki: 0.01}}
      "kp=0.002 ki=0.01": {force_controller: {admittance.kp: 0.002, admittance.ki: 0.01}}
      "kp=0.0008 ki=0.03": {force_controller: {admittance.kp: 0.0008, admittance.ki: 0.03}}

  - name: admittance_circle_pid
    title: "Admittance control, circle, PID sets (figs. 5.38-5.43)"
    scenario: scenarios/circle.yaml
    algorithm: admittance
    drawn_path: true
    runs:
      "kp=0.0008 ki=0.01": {force_controller: {admittance.kp: 0.0008, admittance.ki: 0.01}}
      "kp=0.002 ki=0.01": {force_controller: {admittance.kp: 0.002, admittance.ki: 0.01}}
      "kp=0.0008 ki=0.03": {force_controller: {admittance.kp: 0.0008, admittance.ki: 0.03}}

  - name: admittance_discontinuous_u2
    title: "Admittance control, circle across two planes, u2 gains (figs. 5.44-5.48)"
    scenario: scenarios/discontinuous_circle.yaml
    algorithm: admittance
    force_axes: [0, 1]
    note: "u1: kp = 0.002, ki = 0.01, kd = 1e-7 (the thesis', 5.3); the thesis' u2 gains are on its lost diagrams: 'u2 as u1' repeats u1's, the softer ones are added."
    runs:
      "u2 as u1": {force_controller: {admittance.kp_axes: [0.002, 0.002, 0.002], admittance.ki_axes: [0.01, 0.01, 0.01], admittance.kd_axes: [1.0e-7, 1.0e-7, 1.0e-7]}}
      "u2 softer": {force_controller: {admittance.kp_axes: [0.002, 0.0008, 0.002], admittance.ki_axes: [0.01, 0.01, 0.01], admittance.kd_axes: [1.0e-7, 0.0, 1.0e-7]}}
      "u2 softest": {force_controller: {admittance.kp_axes: [0.002, 0.0004, 0.002], admittance.ki_axes: [0.01, 0.005, 0.01], admittance.kd_axes: [1.0e-7, 0.0, 1.0e-7]}}

  # -- 5.4 hybrid position/force control ---------------------------------------------------------
  - name: hybrid_line_gains
    title: "Hybrid position/force control, straight line, PI sets (figs. 5.50-5.53)"
    scenario: scenarios/line.yaml
    algorithm: hybrid
    note: "kp = 10, ki = 7 is the thesis' (fig. 5.58); its other sets are on the lost diagrams: these are added around it."
    runs:
      "kp=10 ki=7": {force_controller: {hybrid.kp: 10.0, hybrid.ki: 7.0}}
      "kp=10 ki=2": {force_controller: {hybrid.kp: 10.0, hybrid.ki: 2.0}}
      "kp=10 ki=15": {force_controller: {hybrid.kp: 10.0, hybrid.ki: 15.0}}
      "kp=20 ki=7": {force_controller: {hybrid.kp: 20.0, hybrid.ki: 7.0}}

  - name: hybrid_line_gains_offset20
    title: "Hybrid position/force control, straight line, PI sets, the path 20 mm behind the wall (a faster impact)"
    scenario: scenarios/line.yaml
    algorithm: hybrid
    note: "The line's PI sets with the path 20 mm (not 5 mm) behind the wall: the arm hits it at 0.7-0.9 m/s (by the physics step) instead of ~0.17 m/s; the overshoot comes from the impact (claims 5 and 5b state each run's impact speed)."
    overrides:
      trajectory: {surface_offset: 0.02}
    runs:
      "kp=10 ki=7": {force_controller: {hybrid.kp: 10.0, hybrid.ki: 7.0}}
      "kp=10 ki=2": {force_controller: {hybrid.kp: 10.0, hybrid.ki: 2.0}}
      "kp=10 ki=15": {force_controller: {hybrid.kp: 10.0, hybrid.ki: 15.0}}
      "kp=20 ki=7": {force_controller: {hybrid.kp: 20.0, hybrid.ki: 7.0}}

  - name: hybrid_circle_gains
    title: "Hybrid position/force control, circle, PI sets (figs. 5.54-5.59)"
    scenario: scenarios/circle.yaml
    algorithm: hybrid
    drawn_path: true
    runs:
      "kp=10 ki=7": {force_controller: {hybrid.kp: 10.0, hybrid.ki: 7.0}}
      "kp=10 ki=2": {force_controller: {hybrid.kp: 10.0, hybrid.ki: 2.0}}
      "kp=10 ki=15": {force_controller: {hybrid.kp: 10.0, hybrid.ki: 15.0}}
      "kp=20 ki=7": {force_controller: {hybrid.kp: 20.0, hybrid.ki: 7.0}}

  # -- all laws, thesis gains --------------------------------------------------------------------
  - name: line_all
    title: "All laws on the straight line, thesis gains"
    compare: true
    scenario: scenarios/line.yaml
    algorithms: thesis

  - name: circle_all
    title: "All laws on the circle, thesis gains (figs. 5.8-5.13, 5.23-5.28, 5.38-5.43, 5.54-5.59)"
    compare: true
    drawn_path: true
    scenario: scenarios/circle.yaml
    algorithms: thesis

  - name: discontinuous_all
    title: "All laws on the circle across two planes, surface switch at 3 s (figs. 5.14-5.18, 5.29-5.33, 5.44-5.48)"
    compare: true
    drawn_path: true
    force_axes: [0, 1]
    scenario: scenarios/discontinuous_circle.yaml
    algorithms: thesis

  - name: implicit_line_stiffness
    title: "Implicit force control, straight line: assumed stiffness right and 50 % off"
    scenario: scenarios/line.yaml
    algorithm: implicit_force
    sweep: {node: force_controller, parameter: implicit_force.stiffness, values: [4975.124378109453, 2487.5621890547263], label: "stiffness={:.0f}"}

  # -- joint space through IK against the inverse Jacobian (chapter 6) ---------------------------
  - name: error_mapping_singular
    title: "Joint-space comparison through IK vs the inverse Jacobian, start 3 deg short of the elbow singularity"
    scenario: scenarios/line.yaml
    algorithm: admittance
    note: "The arm starts raised, its links 2-6 nearly in line (the thesis' reference configuration of appendix A, joint 3 at 87 deg instead of 90: det J ~ 0)."
    robots: [puma560_thesis]   # its start pose is the PUMA's
    overrides:
      puma_sim: {initial_joint_positions: [-0.25, -1.0252, 1.52, 0.0, -1.0, 0.0]}
      trajectory: {initial_joint_positions: [-0.25, -1.0252, 1.52, 0.0, -1.0, 0.0]}
    runs:
      ik: {force_controller: {error_mapping: ik}}
      jacobian_inverse: {force_controller: {error_mapping: jacobian_inverse}}

  - name: error_mapping_large_error
    title: "Joint-space comparison through IK vs the inverse Jacobian, start 0.43 m and 110 deg off, away from singularities"
    scenario: scenarios/line.yaml
    algorithm: admittance
    robots: [puma560_thesis]   # its start pose is the PUMA's
    overrides:
      puma_sim: {initial_joint_positions: [0.9, -1.4, -2.0, 1.5, -0.2, 2.0]}
      trajectory: {initial_joint_positions: [0.9, -1.4, -2.0, 1.5, -0.2, 2.0]}
    runs:
      ik: {force_controller: {error_mapping: ik}}
      jacobian_inverse: {force_controller: {error_mapping: jacobian_inverse}}

  # -- chapter 6 ---------------------------------------------------------------------------------
  - name: set_point_step
    title: "A set-point change, 15 -> 10 N at 4 s, straight line (chapter 6: position/force controllers against force compensators)"
    overrides:
      puma_sim: {duration: 7.5}
      trajectory: {force_profile: step, force_step_time: 4.0, force_step_value: 10.0, duration: 7.0}
    runs:
      admittance: {scenario: scenarios/line.yaml, algorithm: admittance}
      hybrid: {scenario: scenarios/line.yaml, algorithm: hybrid}
      stiffness: {scenario: scenarios/line.yaml, algorithm: stiffness}
      impedance: {scenario: scenarios/line.yaml, algorithm: impedance}

  - name: impedance_bounce
    title: "Impedance control, straight line: bouncing off against wn and M (chapter 6)"
    scenario: scenarios/line.yaml
    algorithm: impedance
    runs:
      "M=1 wn=15": {force_controller: {impedance.mass: 1.0, impedance.wn: 15.0}}
      "M=1 wn=6": {force_controller: {impedance.mass: 1.0, impedance.wn: 6.0}}
      "M=20 wn=15": {force_controller: {impedance.mass: 20.0, impedance.wn: 15.0}}
      "M=20 wn=6": {force_controller: {impedance.mass: 20.0, impedance.wn: 6.0}}

  - name: two_sided
    title: "Two-sided stiffness and impedance control, straight line (chapter 6, proposed)"
    note: "Two-sided: out of contact the contact spring (k_SE = 4975 N/m) extends beyond the surface estimated in contact."
    runs:
      "stiffness, one-sided": {scenario: scenarios/line.yaml, algorithm: stiffness, force_controller: {stiffness.k_f: 0.01}}
      "stiffness, two-sided": {scenario: scenarios/line.yaml, algorithm: stiffness, force_controller: {stiffness.k_f: 0.01, stiffness.two_sided_stiffness: 4975.124378109453}}
      "impedance, one-sided": {scenario: scenarios/line.yaml, algorithm: impedance}
      "impedance, two-sided": {scenario: scenarios/line.yaml, algorithm: impedance, force_controller: {impedance.two_sided_stiffness: 4975.124378109453}}
      "impedance wn=6, one-sided": {scenario: scenarios/line.yaml, algorithm: impedance, force_controller: {impedance.wn: 6.0}}
      "impedance wn=6, two-sided": {scenario: scenarios/line.yaml, algorithm: impedance, force_controller: {impedance.wn: 6.0, impedance.two_sided_stiffness: 4975.124378109453}}

  - name: hybrid_contact_loss
    title: "Losing contact on purpose: the line across a 3 cm slot in the wall (chapter 6)"
    note: "'Switch at contact' is the thesis' hybrid ('as soon as the end-effector hits the surface'), at 0.1 N (above the F/T compensation's residual); the hysteresis and dwell are added here."
    overrides:
      puma_sim: {surface: planar_slot}
    runs:
      "hybrid, switch at contact": {scenario: scenarios/line.yaml, algorithm: hybrid, force_controller: {hybrid.contact_threshold_on: 0.1, hybrid.contact_threshold_off: 0.1, hybrid.contact_dwell: 0.0}}
      "hybrid, hysteresis and dwell": {scenario: scenarios/line.yaml, algorithm: hybrid}
      admittance: {scenario: scenarios/line.yaml, algorithm: admittance}

  - name: admittance_environment
    title: "Admittance control with preset PID, straight line, environment stiffness down to the sensor's (chapter 6)"
    scenario: scenarios/line.yaml
    algorithm: admittance
    sweep: {node: puma_sim, parameter: environment_stiffness, values: [1000000.0, 20000.0, 10000.0, 5000.0], label: "k_E={:g}"}

  - name: stiffness_environment
    title: "Stiffness control with a fixed K_F, straight line, environment stiffness down to the sensor's (sections 3.1-3.3: the gains 'should change' with the environment)"
    scenario: scenarios/line.yaml
    algorithm: stiffness
    note: "K_F at its default (the thesis' 0.0001, fig. 5.12); the setup's k_E = 1e6 is line_all's stiffness run (claim 21 takes it from there)."
    sweep: {node: puma_sim, parameter: environment_stiffness, values: [20000.0, 10000.0, 5000.0], label: "k_E={:g}"}

  - name: variable_force
    title: "A varying desired force, straight line: a ramp over 2 s and a 5 N sine at 0.5 Hz (chapter 6)"
    runs:
      "admittance, ramp": {scenario: scenarios/line.yaml, algorithm: admittance, trajectory: {force_profile: ramp, force_ramp_time: 2.0}}
      "admittance, sine": {scenario: scenarios/line.yaml, algorithm: admittance, trajectory: {force_profile: sine, force_amplitude: 5.0, force_frequency: 0.5}}
      "hybrid, ramp": {scenario: scenarios/line.yaml, algorithm: hybrid, trajectory: {force_profile: ramp, force_ramp_time: 2.0}}
      "hybrid, sine": {scenario: scenarios/line.yaml, algorithm: hybrid, trajectory: {force_profile: sine, force_amplitude: 5.0, force_frequency: 0.5}}

  # -- our setup beside the thesis' --------------------------------------------------------------
  - name: circle_all_ours
    title: "All laws on the circle, our setup"
    variant: ours
    compare: true
    scenario: scenarios/circle.yaml
    algorithms: thesis

  - name: discontinuous_all_ours
    title: "All laws on the circle across two planes, our setup"
    variant: ours
    compare: true
    force_axes: [0, 1]
    scenario: scenarios/discontinuous_circle.yaml
    algorithms: thesis

# Critical gains, bisected in-process on the line task at each control period (2.5 s runs, the arm
# starting at rest on the wall, pressing it with start_force); the report sets them beside the
# predictions of puma_force_control/stability.py (the exact sampled-data eigenvalues of the arm's
# contact loop, linearised at that start). A bisection stays within the gain's range.
stability:
  periods: [0.001, 0.002, 0.003]
  duration: 2.5
  entries:
    - {law: stiffness, scenario: scenarios/line.yaml, gain: stiffness.k_f, low: 0.001, high: 0.1}
    - {law: admittance, scenario: scenarios/line.yaml, gain: admittance.kp, low: 0.0008, high: 0.1, start_force: 15.0}
    - {law: admittance, scenario: scenarios/line.yaml, gain: admittance.ki, low: 0.01, high: 10.0, start_force: 15.0}
    - {law: hybrid, scenario: scenarios/line.yaml, gain: hybrid.ki, low: 7.0, high: 1000.0, start_force: 15.0}
    - {law: impedance, scenario: scenarios/line.yaml, gain: impedance.mass, low: 0.05, high: 20.0, increasing: false}
