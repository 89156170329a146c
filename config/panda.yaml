# The Franka Emika Panda (7 joints) as shipped with pybullet_data, its hand and fingers replaced by
# a wrist F/T sensor on the flange (panda_link8) and the thesis' 1 kg tool (centre of mass 0.116 m,
# tip 0.12 m along the flange's z). The seventh joint is redundant for the tasks: the IK resolves it
# toward the start posture (robots/urdf.py). Units SI.
name: panda
model:
  kind: urdf
  urdf: "pybullet_data:franka_panda/panda.urdf"
  flange: panda_link8
  remove_links: [panda_hand, panda_leftfinger, panda_rightfinger]
  base: {position: [0.0, 0.0, 0.0], rpy_deg: [0.0, 0.0, 0.0]}
joint_names: [panda_joint1, panda_joint2, panda_joint3, panda_joint4, panda_joint5, panda_joint6,
              panda_joint7]
ft_sensor_offset: 0.0
tool: {mass: 1.0, com_along_tool_axis: 0.116, length: 0.12}
# the URDF's effort limits (N m)
torque_limits: [87.0, 87.0, 87.0, 87.0, 12.0, 12.0, 12.0]
gravity: 9.81
start:
  # 0.15 m in front of the wall centre, the tool 20 deg off the normal as the PUMA's; `near`
  # picks the branch the tasks' paths follow without a jump (checked along every path)
  position: [0.40, 0.0, 0.55]
  rpy_deg: [0.0, 90.0, -20.0]
  near: [1.06, -0.65, -0.38, -2.74, 1.14, 4.43, 2.13]
# where the tasks go in its workspace: every path reachable on one IK branch, away from
# singularities (the joint limits are not modelled, as for the thesis PUMA)
task:
  wall_x: 0.55
  centre_y: 0.0
  centre_z: 0.55
  seam_y: 0.1
