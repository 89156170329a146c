# The chapter-5 campaign of Dede (2003): `puma_experiment reproduce`.
# Each group runs one scenario (config/scenarios/...) once per value of one swept parameter
# (`sweep`: node, parameter, values, label format), or once (`runs` of named overrides).
# The claims at the end of the report refer to these group names.
groups:
  - name: stiffness_line_kf
    title: "Stiffness control, straight line, K_F sweep (thesis figs. 5.4-5.7)"
    scenario: scenarios/line_stiffness.yaml
    sweep: {node: force_controller, parameter: stiffness.k_f, values: [0.0001, 0.001, 0.005, 0.02]}

  - name: impedance_line_wn
    title: "Impedance control, straight line, wn = 15 and 6 rad/s (thesis figs. 5.19-5.22)"
    scenario: scenarios/line_impedance.yaml
    sweep: {node: force_controller, parameter: impedance.wn, values: [15.0, 6.0]}

  - name: admittance_line_pid
    title: "Admittance control, straight line, PID sets (thesis figs. 5.34-5.37)"
    scenario: scenarios/line_admittance.yaml
    runs:
      "kp=0.0008 ki=0.01": {force_controller: {admittance.kp: 0.0008, admittance.ki: 0.01}}
      "kp=0.002 ki=0.01": {force_controller: {admittance.kp: 0.002, admittance.ki: 0.01}}
      "kp=0.0008 ki=0.03": {force_controller: {admittance.kp: 0.0008, admittance.ki: 0.03}}

  - name: hybrid_line_gains
    title: "Hybrid position/force control, straight line, PI sets (thesis figs. 5.50-5.53)"
    scenario: scenarios/line_hybrid.yaml
    runs:
      "kp=10 ki=7": {force_controller: {hybrid.kp: 10.0, hybrid.ki: 7.0}}
      "kp=10 ki=2": {force_controller: {hybrid.kp: 10.0, hybrid.ki: 2.0}}
      "kp=10 ki=15": {force_controller: {hybrid.kp: 10.0, hybrid.ki: 15.0}}
      "kp=20 ki=7": {force_controller: {hybrid.kp: 20.0, hybrid.ki: 7.0}}

  - name: line_all
    title: "All seven laws on the straight line, thesis gains"
    compare: true
    runs_from_scenarios:
      stiffness: scenarios/line_stiffness.yaml
      impedance: scenarios/line_impedance.yaml
      admittance: scenarios/line_admittance.yaml
      hybrid: scenarios/line_hybrid.yaml
      hybrid_impedance: scenarios/line_hybrid_impedance.yaml
      explicit_force: scenarios/line_explicit_force.yaml
      implicit_force: scenarios/line_implicit_force.yaml

  - name: circle_all
    title: "All seven laws on the circle, thesis gains (thesis figs. 5.8-5.13, 5.23-5.28, 5.38-5.43, 5.54-5.59)"
    compare: true
    drawn_path: true
    runs_from_scenarios:
      stiffness: scenarios/circle_stiffness.yaml
      impedance: scenarios/circle_impedance.yaml
      admittance: scenarios/circle_admittance.yaml
      hybrid: scenarios/circle_hybrid.yaml
      hybrid_impedance: scenarios/circle_hybrid_impedance.yaml
      explicit_force: scenarios/circle_explicit_force.yaml
      implicit_force: scenarios/circle_implicit_force.yaml

  - name: discontinuous_all
    title: "Circle across two planes at 90 deg, surface switch at 3 s (thesis figs. 5.14-5.18, 5.29-5.33, 5.44-5.48)"
    compare: true
    drawn_path: true
    force_axes: [0, 1]
    runs_from_scenarios:
      stiffness: scenarios/discontinuous_circle_stiffness.yaml
      impedance: scenarios/discontinuous_circle_impedance.yaml
      admittance: scenarios/discontinuous_circle_admittance.yaml
      hybrid: scenarios/discontinuous_circle_hybrid.yaml

  - name: implicit_line_stiffness
    title: "Implicit force control, straight line: assumed stiffness right and 50 % off"
    scenario: scenarios/line_implicit_force.yaml
    sweep: {node: force_controller, parameter: implicit_force.stiffness, values: [4975.124378109453, 2487.5621890547263]}

  # The arm starts 0.43 m and 110 deg away from the reference's first pose (the tool pointing
  # down instead of at the wall), and the reference reaches the wall 50 ms later.
  - name: error_mapping_large_error
    title: "Joint-space comparison through IK vs the inverse Jacobian, large initial Cartesian error"
    scenario: scenarios/line_admittance.yaml
    runs:
      ik:
        puma_sim: {initial_joint_positions: [0.9, -1.4, -2.0, 1.5, -0.2, 2.0]}
        force_controller: {error_mapping: ik}
        trajectory: {approach_time: 0.05}
      jacobian_inverse:
        puma_sim: {initial_joint_positions: [0.9, -1.4, -2.0, 1.5, -0.2, 2.0]}
        force_controller: {error_mapping: jacobian_inverse}
        trajectory: {approach_time: 0.05}
