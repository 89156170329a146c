<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>puma_force_control</name>
  <version>0.1.0</version>
  <description>
    PUMA 560 position/force control suite after Dede (2003): a PyBullet simulation node,
    seven swappable position/force control laws, a trajectory node, a plain-script launcher,
    rosbag2 recording and an experiment runner that reproduces the thesis' chapter 5.
  </description>
  <maintainer email="maintainers@puma-force-control.org">puma_force_control maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>ament_index_python</exec_depend>
  <exec_depend>builtin_interfaces</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>std_srvs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>trajectory_msgs</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>python3-tqdm</exec_depend>
  <exec_depend>python3-pybullet-pip</exec_depend>
  <exec_depend>pinocchio</exec_depend>
  <!-- puma_view: viser (the page) and yourdfpy (the URDF), from PyPI (no rosdep keys) -->
  <exec_depend>python3-viser-pip</exec_depend>
  <exec_depend>python3-yourdfpy-pip</exec_depend>

  <test_depend>python3-pytest</test_depend>
  <test_depend>python3-selenium</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
