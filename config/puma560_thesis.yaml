# The PUMA 560 of Dede (2003), section 4.1 and appendix A: the single source of truth for the robot.
# config/puma560.urdf is generated from this file (puma_model_info --write-urdf); the simulator and
# the controllers' model both load that URDF. Units: SI (m, kg, rad) unless a key says otherwise.
# It is also the robot's model file (robots/__init__.py), as config/xarm6.yaml and panda.yaml are.
name: puma560_thesis

# The model file's part (every robot has it): the thesis' closed-form kinematics, the URDF.
model:
  kind: puma_analytic
  urdf: puma560.urdf
joint_names: [joint1, joint2, joint3, joint4, joint5, joint6]
# The start of every task: tip at (0.45, 0, 0), 0.15 m in front of the wall, elbow up, the tool axis
# 20 deg off the wall normal toward -u2 (R = Rz(-20 deg) Ry(90 deg)). The thesis' start is
# misoriented too (fig. 5.12: "not set along the surface normal") but not given: the yaw is added
# here, toward -u2 so that the orientation correction moves the tip against the circle's first
# direction, as fig. 5.12 describes. `near` picks the IK branch.
start:
  position: [0.45, 0.0, 0.0]
  rpy_deg: [0.0, 90.0, -20.0]
  near: [-0.25, -1.0, -2.7, -0.3, -1.0, 0.15]
# Where the tasks go: the thesis' wall 0.6 m along u1 (chapter 5), the paths centred on it.
task:
  wall_x: 0.6
  centre_y: 0.0
  centre_z: 0.0
  seam_y: 0.1

# Table 4.1, standard Denavit-Hartenberg (T_i = Rz(theta) Tz(s) Tx(a) Rx(alpha)).
# Joint 3's origin was moved along u3 of frame 2 (d3 = 93.5 mm -> 0, d2 = 175 -> 81.5 mm).
denavit_hartenberg:
  alpha_deg: [-90.0, 0.0, 90.0, -90.0, 90.0, 0.0]
  s: [0.0, 0.0815, 0.0, 0.3045, 0.0, 0.0]
  a: [0.0, 0.300, 0.0, 0.0, 0.0, 0.0]

# The F/T sensor sits at the wrist flange, the origin of frame 6.
ft_sensor_offset: 0.0
# The ground is 0.6 m below the shoulder (q1* + q1 of section 4.1.2).
base_height: 0.600

# Reference configuration of appendix A and section 4.1.2: links 2-6 along u1 (joint 3 at +90 deg).
reference_configuration_deg: [0.0, 0.0, 90.0, 0.0, 0.0, 0.0]

# Section 4.1.2, world axes at the reference configuration, metres:
#   q_star[i]: from O*_{i-1} (the joint before link i) to the centre of mass C_i,
#   q[i]:      from C_i to O*_i (the joint after link i).
# O*_0 is the base joint on the ground, O*_1 the shoulder (world origin).
com_vectors:
  q_star:
    - [-0.0430, -0.0460, 0.5850]
    - [-0.0400, 0.1420, -0.0010]
    - [-0.0160, -0.0855, 0.0010]
    - [0.0020, 0.0, 0.0]
    - [0.0050, 0.0010, 0.0]
    - [0.1160, 0.0, 0.0]
  q:
    - [0.0430, 0.0460, 0.0150]
    - [0.3400, 0.0330, 0.0010]
    - [0.2645, -0.0080, -0.0010]
    - [0.0540, 0.0, 0.0]
    - [-0.0050, -0.0010, 0.0]
    - [0.0040, 0.0, 0.0]

# Appendix A, tables A.1-A.6: mass (kg) and inertia tensor elements (kg*mm^2) about the centre of
# mass in world axes at the reference configuration. Link 6 includes the 1 kg tool.
links:
  - {mass: 5.146, Ixx: 60933.08, Iyy: 29610.15, Izz: 49565.34, Ixy: 5727.84, Iyz: 4985.18, Ixz: 1415.95}
  - {mass: 4.327, Ixx: 27076.77, Iyy: 95648.93, Izz: 118618.30, Ixy: -6443.52, Iyz: -218.09, Ixz: 266.00}
  - {mass: 3.296, Ixx: 5713.91, Iyy: 45005.99, Izz: 45668.94, Ixy: 170.86, Iyz: 93.90, Ixz: 685.60}
  - {mass: 0.297, Ixx: 233.98, Iyy: 796.61, Izz: 829.95, Ixy: 0.00, Iyz: 0.00, Ixz: -0.02}
  - {mass: 0.111, Ixx: 33.33, Iyy: 13.14, Izz: 39.55, Ixy: -0.45, Iyz: 0.00, Ixz: 0.00}
  - {mass: 1.086, Ixx: 94.51, Iyy: 353.39, Izz: 395.34, Ixy: 0.00, Iyz: 0.00, Ixz: 0.06}

# The tool (1 kg of link 6's 1.086 kg): its own mass and centre of mass along u3 of frame 6, used for
# the F/T sensor's tool gravity compensation. The thesis gives only the total; the tool's CoM is
# taken at link 6's CoM (q6* = 0.116 m from the wrist centre = 0.116 m along u3 of frame 6).
tool:
  mass: 1.0
  com_along_tool_axis: 0.116
  length: 0.120     # d_p = O6P, tool tip along u3 of frame 6 (eq. 4.9)

# Peak joint torques of a real PUMA 560 (N*m; not in the thesis, which has no actuator model):
# the simulator's default torque_limits. Joints are not position-limited (the thesis has no stops).
torque_limits: [97.6, 186.4, 89.4, 24.2, 20.1, 21.3]
gravity: 9.81
