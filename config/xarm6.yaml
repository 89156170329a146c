# The uFactory xArm6 (6 joints) as shipped with pybullet_data, a wrist F/T sensor on its flange
# (link6) and the thesis' 1 kg tool (centre of mass 0.116 m, tip 0.12 m along the flange's z).
# A robot's model file (puma_force_control/robots/__init__.py): the simulator, the controller,
# the trajectory node and the tools all read it (`robot: xarm6`). Units SI.
name: xarm6
model:
  kind: urdf
  urdf: "pybullet_data:xarm/xarm6_robot.urdf"
  flange: link6
  base: {position: [0.0, 0.0, 0.0], rpy_deg: [0.0, 0.0, 0.0]}
joint_names: [joint1, joint2, joint3, joint4, joint5, joint6]
ft_sensor_offset: 0.0
tool: {mass: 1.0, com_along_tool_axis: 0.116, length: 0.12}
# the URDF's effort limits (N m)
torque_limits: [50.0, 50.0, 32.0, 32.0, 32.0, 20.0]
gravity: 9.81
start:
  # 0.15 m in front of the wall centre, the tool 20 deg off the normal as the PUMA's; `near`
  # picks the branch the tasks' paths follow without a jump (checked along every path)
  position: [0.40, 0.0, 0.2]
  rpy_deg: [0.0, 90.0, -20.0]
  near: [0.29, -0.22, -0.19, -2.46, 1.24, -0.25]
# where the tasks go in its workspace: every path reachable on one IK branch, away from
# singularities (the joint limits are not modelled, as for the thesis PUMA)
task:
  wall_x: 0.55
  centre_y: 0.0
  centre_z: 0.2
  seam_y: 0.1
