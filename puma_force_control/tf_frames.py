"""The transforms of a robot's links from its URDF and joint positions, as robot_state_publisher
computes them (ROS-free).

Each URDF joint gives one transform, parent link -> child link: the joint's ``origin`` followed by
its motion (a rotation about ``axis`` for revolute and continuous joints, a translation along it
for prismatic ones; a ``mimic`` joint follows its master). Fixed joints are the static transforms
(/tf_static), the moving ones the dynamic transforms (/tf); composed from the root they give every
link's pose, so the frames carry the URDF's link names and a viewer places each link's geometry
on them.

    chain = KinematicChain(urdf_text)
    chain.static_transforms()                        # [(parent, child, T (4, 4))]
    chain.moving_transforms(names, positions)        # [(parent, child, T (N, 4, 4))], N samples
    chain.link_poses(names, q)                       # {link: T (4, 4)} in the root frame
"""
import xml.etree.ElementTree as ET
from dataclasses import dataclass

import numpy as np

from puma_force_control.rotations import rot_x, rot_y, rot_z

MOVING = ("revolute", "continuous", "prismatic")


@dataclass(frozen=True)
class Joint:
    name: str
    type: str
    parent: str
    child: str
    origin: np.ndarray          # (4, 4): child frame at zero motion in the parent frame
    axis: np.ndarray            # (3,) unit, in the joint (child) frame
    mimic: tuple = None         # (master joint, multiplier, offset)


def _floats(text, default):
    return np.array([float(v) for v in text.split()]) if text else np.array(default, float)


def _origin(element) -> np.ndarray:
    T = np.eye(4)
    if element is not None:
        roll, pitch, yaw = _floats(element.get("rpy"), (0.0, 0.0, 0.0))
        T[:3, :3] = rot_z(yaw) @ rot_y(pitch) @ rot_x(roll)
        T[:3, 3] = _floats(element.get("xyz"), (0.0, 0.0, 0.0))
    return T


def parse_joints(urdf_text: str) -> list:
    """The URDF's joints, in file order; ValueError for a joint type no transform is computed for
    (floating, planar)."""
    joints = []
    for element in ET.fromstring(urdf_text).findall("joint"):
        kind = element.get("type")
        if kind not in MOVING + ("fixed",):
            raise ValueError(f"joint {element.get('name')!r}: type {kind!r} is not supported")
        axis_element = element.find("axis")
        axis = _floats(axis_element.get("xyz") if axis_element is not None else None,
                       (1.0, 0.0, 0.0))
        mimic = element.find("mimic")
        joints.append(Joint(
            name=element.get("name"), type=kind, parent=element.find("parent").get("link"),
            child=element.find("child").get("link"), origin=_origin(element.find("origin")),
            axis=axis / np.linalg.norm(axis) if kind in MOVING else axis,
            mimic=None if mimic is None else (mimic.get("joint"),
                                              float(mimic.get("multiplier", 1.0)),
                                              float(mimic.get("offset", 0.0)))))
    return joints


def motion(joint: Joint, values) -> np.ndarray:
    """(N, 4, 4): the joint's motion for N joint values (rad or m), in the joint frame."""
    values = np.asarray(values, float)
    T = np.tile(np.eye(4), (len(values), 1, 1))
    if joint.type == "prismatic":
        T[:, :3, 3] = values[:, None] * joint.axis
        return T
    # Rodrigues: R = I + sin(a) K + (1 - cos(a)) K^2
    x, y, z = joint.axis
    K = np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])
    T[:, :3, :3] += np.sin(values)[:, None, None] * K + \
        (1.0 - np.cos(values))[:, None, None] * (K @ K)
    return T


def quaternions(R) -> np.ndarray:
    """(N, 4) unit quaternions x, y, z, w (w >= 0) of (N, 3, 3) rotations (Shepperd's method:
    from the largest of the four squared components, safe for every rotation)."""
    R = np.asarray(R, float).reshape(-1, 3, 3)
    r00, r11, r22 = R[:, 0, 0], R[:, 1, 1], R[:, 2, 2]
    squares = np.stack([1.0 + r00 - r11 - r22, 1.0 - r00 + r11 - r22, 1.0 - r00 - r11 + r22,
                        1.0 + r00 + r11 + r22], axis=1)  # 4 x^2, 4 y^2, 4 z^2, 4 w^2
    largest = np.argmax(squares, axis=1)
    s = 2.0 * np.sqrt(np.maximum(squares[np.arange(len(R)), largest], 1e-300))
    sums = (R[:, 2, 1] + R[:, 1, 2], R[:, 0, 2] + R[:, 2, 0], R[:, 1, 0] + R[:, 0, 1])
    diffs = (R[:, 2, 1] - R[:, 1, 2], R[:, 0, 2] - R[:, 2, 0], R[:, 1, 0] - R[:, 0, 1])
    q = np.empty((len(R), 4))
    for k, (a, b, c, d) in enumerate((  # the columns x, y, z, w for each largest component
            (0.25 * s, sums[2] / s, sums[1] / s, diffs[0] / s),
            (sums[2] / s, 0.25 * s, sums[0] / s, diffs[1] / s),
            (sums[1] / s, sums[0] / s, 0.25 * s, diffs[2] / s),
            (diffs[0] / s, diffs[1] / s, diffs[2] / s, 0.25 * s))):
        rows = largest == k
        q[rows] = np.stack([a, b, c, d], axis=1)[rows]
    q *= np.where(q[:, 3:] < 0.0, -1.0, 1.0)
    return q / np.linalg.norm(q, axis=1, keepdims=True)


class KinematicChain:
    """The joints of one URDF, split into static and moving transforms (module docstring)."""

    def __init__(self, urdf_text: str):
        self.joints = parse_joints(urdf_text)
        children = {j.child for j in self.joints}
        links = [link.get("name") for link in ET.fromstring(urdf_text).findall("link")]
        roots = [name for name in links if name not in children]
        if len(roots) != 1:
            raise ValueError(f"the URDF must have one root link, has {roots}")
        self.root = roots[0]
        self.links = links
        self.fixed = [j for j in self.joints if j.type == "fixed"]
        self.moving = [j for j in self.joints if j.type in MOVING]
        self._by_child = {j.child: j for j in self.joints}

    def static_transforms(self) -> list:
        """[(parent, child, T (4, 4))] of the fixed joints: /tf_static."""
        return [(j.parent, j.child, j.origin.copy()) for j in self.fixed]

    def moving_transforms(self, names, positions) -> list:
        """[(parent, child, T (N, 4, 4))] of the moving joints whose position (or mimic master's)
        is among ``names``, for N samples of ``positions`` (N, len(names)): /tf. The others are
        left out, as robot_state_publisher leaves out joints a JointState does not name."""
        positions = np.atleast_2d(np.asarray(positions, float))
        column = {name: k for k, name in enumerate(names)}
        out = []
        for joint in self.moving:
            master, multiplier, offset = joint.mimic or (joint.name, 1.0, 0.0)
            if master not in column:
                continue
            values = multiplier * positions[:, column[master]] + offset
            out.append((joint.parent, joint.child, joint.origin @ motion(joint, values)))
        return out

    def link_poses(self, names, q) -> dict:
        """{link: T (4, 4)}: every link reachable through the given joints, in the root frame
        (the static and moving transforms composed along the tree)."""
        relative = {child: (parent, T) for parent, child, T in self.static_transforms()}
        relative.update({child: (parent, T[0]) for parent, child, T in
                         self.moving_transforms(names, np.asarray(q, float)[None, :])})
        poses = {self.root: np.eye(4)}

        def pose(link):  # None where a joint on the way has no position
            if link not in poses:
                parent, T = relative.get(link, (None, None))
                above = pose(parent) if parent is not None else None
                poses[link] = None if above is None else above @ T
            return poses[link]

        for link in self.links:
            pose(link)
        return {link: T for link, T in poses.items() if T is not None}
