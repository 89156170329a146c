"""PyBullet simulation of the thesis PUMA 560 on compliant surfaces (ROS-free world + thin node)."""
