"""PUMA 560 position/force control after Dede (2003).

Layers (lowest first, each imports only those below it):
model/kinematics/dynamics -> control laws, trajectories -> ROS nodes -> tools.
Everything below ``nodes`` and ``tools`` is ROS-free.
"""
