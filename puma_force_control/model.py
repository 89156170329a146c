"""The thesis PUMA 560 as one robot model: parameter file -> URDF.

``config/puma560_thesis.yaml`` holds the thesis tables; ``config/puma560.urdf`` is generated from it
(``puma_model_info --write-urdf``) and checked in. The simulator and the controllers' dynamics
(Pinocchio) both load that URDF; the analytic kinematics read the same parameter file.

Conversion of the mass properties (thesis section 4.1.2 and appendix A), stated once here:
the thesis gives centres of mass (chains of q_i* and q_i vectors) and inertia tensors about the
centres of mass in *world* axes at the reference configuration (links 2-6 along u1, joint 3 at
+90 deg). With ``T_i = (R_i, o_i)`` the world pose of URDF link i's frame at that configuration,
the centre of mass in the link frame is ``R_i^T (c_i - o_i)`` and the inertia ``R_i^T I R_i``.
The URDF writes each inertia in its principal axes (diagonal, rotated inertial origin), so
PyBullet and Pinocchio read the same exact tensor without diagonalising it themselves.

URDF link i's frame is DH frame i-1 turned by joint i (standard DH: T_i = Rz(theta_i) Tz(s_i)
Tx(a_i) Rx(alpha_i)), so joint i's origin is the fixed part Tz(s_{i-1}) Tx(a_{i-1}) Rx(alpha_{i-1})
of the previous row and every joint turns about its own z axis.
"""
import argparse
import math
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

import numpy as np
import yaml

from puma_force_control.paths import config_dir
from puma_force_control.rotations import rot_x, rot_z

MM2_TO_M2 = 1e-6  # appendix A gives kg*mm^2
JOINT_NAMES = tuple(f"joint{i}" for i in range(1, 7))


@dataclass(frozen=True)
class RobotParameters:
    alpha: np.ndarray          # DH twist angles (rad)
    s: np.ndarray              # DH offsets along z (m)
    a: np.ndarray              # DH lengths along x (m)
    tool_length: float         # d_p (m)
    ft_sensor_offset: float    # sensor origin along u3 of frame 6 (m)
    base_height: float         # shoulder height above the ground (m)
    q_reference: np.ndarray    # configuration of the appendix-A tables (rad)
    masses: np.ndarray         # (6,) kg
    com_world: np.ndarray      # (6, 3) centres of mass in world at q_reference (m)
    inertia_world: np.ndarray  # (6, 3, 3) about the CoM, world axes at q_reference (kg m^2)
    tool_mass: float           # kg
    tool_com: float            # tool CoM along u3 of frame 6 (m)
    torque_limits: np.ndarray  # N m
    gravity: float             # m/s^2
    name: str = "puma560_thesis"

    @property
    def total_mass(self) -> float:
        return float(self.masses.sum())


def default_parameter_file() -> Path:
    return config_dir() / "puma560_thesis.yaml"


def default_urdf_path() -> Path:
    return config_dir() / "puma560.urdf"


def urdf_path() -> Path:
    """The checked-in URDF that the simulator and the controllers load."""
    return default_urdf_path()


@lru_cache(maxsize=4)
def load_robot_parameters(path=None) -> RobotParameters:
    path = Path(path) if path else default_parameter_file()
    raw = yaml.safe_load(path.read_text())
    dh = raw["denavit_hartenberg"]
    com = _centres_of_mass(np.array(raw["com_vectors"]["q_star"], float),
                           np.array(raw["com_vectors"]["q"], float), float(raw["base_height"]))
    links = raw["links"]
    return RobotParameters(
        alpha=np.radians(np.array(dh["alpha_deg"], float)), s=np.array(dh["s"], float),
        a=np.array(dh["a"], float), tool_length=float(raw["tool"]["length"]),
        ft_sensor_offset=float(raw["ft_sensor_offset"]), base_height=float(raw["base_height"]),
        q_reference=np.radians(np.array(raw["reference_configuration_deg"], float)),
        masses=np.array([link["mass"] for link in links], float), com_world=com,
        inertia_world=np.array([_inertia_tensor(link) for link in links]),
        tool_mass=float(raw["tool"]["mass"]), tool_com=float(raw["tool"]["com_along_tool_axis"]),
        torque_limits=np.array(raw["torque_limits"], float), gravity=float(raw["gravity"]),
        name=str(raw.get("name", "puma560_thesis")))


def _centres_of_mass(q_star, q, base_height):
    """C_i = O*_{i-1} + q_i*, O*_i = C_i + q_i, starting from the base joint on the ground."""
    joint = np.array([0.0, 0.0, -base_height])
    com = []
    for q_star_i, q_i in zip(q_star, q):
        c = joint + q_star_i
        com.append(c)
        joint = c + q_i
    return np.array(com)


def _inertia_tensor(link) -> np.ndarray:
    """Appendix A lists the tensor's elements as entered in the SimMechanics Body block."""
    return MM2_TO_M2 * np.array([
        [link["Ixx"], link["Ixy"], link["Ixz"]],
        [link["Ixy"], link["Iyy"], link["Iyz"]],
        [link["Ixz"], link["Iyz"], link["Izz"]],
    ])


def link_frames(params: RobotParameters, q) -> list:
    """World poses (R, o) of URDF links 1..6 (DH frame i-1 turned by joint i)."""
    frames = []
    R, o = np.eye(3), np.zeros(3)
    for i in range(6):
        R_link = R @ rot_z(q[i])
        frames.append((R_link, o.copy()))
        o = o + R_link @ np.array([params.a[i], 0.0, params.s[i]])
        R = R_link @ rot_x(params.alpha[i])
    return frames


def link_inertials(params: RobotParameters):
    """Per link: mass, CoM in the link frame, inertia about the CoM in the link frame."""
    out = []
    for i, (R, o) in enumerate(link_frames(params, params.q_reference)):
        com_local = R.T @ (params.com_world[i] - o)
        inertia_local = R.T @ params.inertia_world[i] @ R
        out.append((params.masses[i], com_local, inertia_local))
    return out


def principal_axes(inertia):
    """Eigen-decomposition with a right-handed rotation (columns = principal axes)."""
    values, vectors = np.linalg.eigh(0.5 * (inertia + inertia.T))
    if np.linalg.det(vectors) < 0.0:
        vectors[:, 2] = -vectors[:, 2]
    return values, vectors


def rpy_of(R) -> tuple:
    """URDF roll-pitch-yaw (R = Rz(yaw) Ry(pitch) Rx(roll))."""
    pitch = math.asin(max(-1.0, min(1.0, -R[2, 0])))
    if abs(math.cos(pitch)) > 1e-9:
        roll = math.atan2(R[2, 1], R[2, 2])
        yaw = math.atan2(R[1, 0], R[0, 0])
    else:
        roll, yaw = math.atan2(-R[1, 2], R[1, 1]), 0.0
    return roll, pitch, yaw


def _f(x: float) -> str:
    """Shortest text that parses back to the same double (repr), minus the -0.0."""
    return repr(float(x) + 0.0)


def _vec(v) -> str:
    return " ".join(_f(x) for x in v)


def generate_urdf(params: RobotParameters = None) -> str:
    """The URDF text; deterministic so that the checked-in file can be compared byte for byte."""
    params = params or load_robot_parameters()
    colors = ["0.75 0.75 0.78 1", "0.85 0.45 0.15 1", "0.85 0.45 0.15 1",
              "0.75 0.75 0.78 1", "0.3 0.3 0.35 1", "0.2 0.2 0.25 1"]
    lines = [
        '<?xml version="1.0"?>',
        "<!-- Generated by puma_force_control.model from config/puma560_thesis.yaml: do not edit. -->",
        "<!-- Frame 0 of Dede (2003) = link 'world': origin on the joint-1 axis at shoulder height, z up. -->",
        f'<robot name="{params.name}">',
        '  <link name="world"/>',
        '  <joint name="base_joint" type="fixed">',
        '    <parent link="world"/>', '    <child link="base_link"/>',
        '    <origin xyz="0 0 0" rpy="0 0 0"/>', "  </joint>",
        '  <link name="base_link">',
        _MASSLESS,
        f'    <visual><origin xyz="0 0 {_f(-params.base_height / 2)}" rpy="0 0 0"/>'
        f'<geometry><cylinder radius="0.08" length="{_f(params.base_height - 0.05)}"/></geometry>'
        '<material name="pedestal"><color rgba="0.45 0.45 0.5 1"/></material></visual>',
        "  </link>",
    ]
    parent = "base_link"
    for i, (mass, com, inertia) in enumerate(link_inertials(params)):
        if i == 0:
            xyz, rpy = (0.0, 0.0, 0.0), (0.0, 0.0, 0.0)
        else:
            xyz, rpy = (params.a[i - 1], 0.0, params.s[i - 1]), (params.alpha[i - 1], 0.0, 0.0)
        values, axes = principal_axes(inertia)
        effort = params.torque_limits[i]
        lines += [
            f'  <joint name="{JOINT_NAMES[i]}" type="revolute">',
            f'    <parent link="{parent}"/>', f'    <child link="link{i + 1}"/>',
            f'    <origin xyz="{_vec(xyz)}" rpy="{_vec(rpy)}"/>',
            '    <axis xyz="0 0 1"/>',
            # No stops: the thesis has none; +-2 pi keeps PyBullet's limit constraint inactive.
            f'    <limit lower="{_f(-2 * math.pi)}" upper="{_f(2 * math.pi)}" effort="{_f(effort)}" velocity="10.0"/>',
            '    <dynamics damping="0.0" friction="0.0"/>',
            "  </joint>",
            f'  <link name="link{i + 1}">',
            "    <inertial>",
            f'      <origin xyz="{_vec(com)}" rpy="{_vec(rpy_of(axes))}"/>',
            f'      <mass value="{_f(mass)}"/>',
            f'      <inertia ixx="{_f(values[0])}" ixy="0" ixz="0" iyy="{_f(values[1])}" iyz="0" izz="{_f(values[2])}"/>',
            "    </inertial>",
            *_link_visual(params, i, colors[i]),
            "  </link>",
        ]
        parent = f"link{i + 1}"
    lines += [
        '  <joint name="ft_sensor_joint" type="fixed">',
        '    <parent link="link6"/>', '    <child link="ft_sensor"/>',
        f'    <origin xyz="0 0 {_f(params.ft_sensor_offset)}" rpy="0 0 0"/>', "  </joint>",
        '  <link name="ft_sensor">',
        _MASSLESS,
        '    <visual><geometry><cylinder radius="0.03" length="0.012"/></geometry>'
        '<material name="sensor"><color rgba="0.1 0.5 0.9 1"/></material></visual>',
        "  </link>",
        '  <joint name="tool_tip_joint" type="fixed">',
        '    <parent link="ft_sensor"/>', '    <child link="tool_tip"/>',
        f'    <origin xyz="0 0 {_f(params.tool_length - params.ft_sensor_offset)}" rpy="0 0 0"/>',
        "  </joint>",
        '  <link name="tool_tip">',
        _MASSLESS,
        '    <visual><geometry><sphere radius="0.006"/></geometry>'
        '<material name="tip"><color rgba="0.9 0.1 0.1 1"/></material></visual>',
        "  </link>",
        "</robot>",
        "",
    ]
    return "\n".join(lines)


# Frames without mass of their own (the thesis puts the tool's mass in link 6). Written explicitly:
# PyBullet gives a link without <inertial> a mass of 1 kg.
_MASSLESS = ('    <inertial><mass value="0"/>'
             '<inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/></inertial>')


def _link_visual(params, i, rgba):
    """Simple cylinders along each link, for the GUI only (contact is computed, not collided)."""
    if i == 1:  # upper arm: along x of link 2 from the shoulder to the elbow
        length = params.a[1]
        origin = f'xyz="{_f(length / 2)} 0 {_f(params.s[1])}" rpy="0 {_f(math.pi / 2)} 0"'
        geometry = f'<cylinder radius="0.05" length="{_f(length)}"/>'
    elif i == 2:  # forearm: along z of DH frame 3 = y of link 3 (turned by alpha3 = +90 deg)
        length = params.s[3]
        origin = f'xyz="0 {_f(-length / 2)} 0" rpy="{_f(math.pi / 2)} 0 0"'
        geometry = f'<cylinder radius="0.04" length="{_f(length)}"/>'
    elif i == 5:  # tool: along z of frame 6
        length = params.tool_length
        origin = f'xyz="0 0 {_f(length / 2)}" rpy="0 0 0"'
        geometry = f'<cylinder radius="0.008" length="{_f(length)}"/>'
    else:
        origin = 'xyz="0 0 0" rpy="0 0 0"'
        geometry = '<sphere radius="0.06"/>' if i == 0 else '<sphere radius="0.035"/>'
    return [f"    <visual><origin {origin}/><geometry>{geometry}</geometry>"
            f'<material name="link{i + 1}_color"><color rgba="{rgba}"/></material></visual>']


def summary(params: RobotParameters = None) -> str:
    from puma_force_control.robots.puma import PumaModel

    params = params or load_robot_parameters()
    model = PumaModel()
    q0 = model.initial_joint_positions
    p, R = model.fk(q0)
    rows = [
        f"robot: {params.name}  (URDF: {urdf_path()})",
        f"links: 6, total mass {params.total_mass:.3f} kg (link 6 includes the {params.tool_mass:g} kg tool)",
        "DH (alpha deg, s m, a m): " + ", ".join(
            f"({math.degrees(al):+.0f}, {s:g}, {a:g})" for al, s, a in zip(params.alpha, params.s, params.a)),
        f"tool tip d_p = {params.tool_length} m along u3 of frame 6; ground {params.base_height} m below the shoulder",
        f"initial joints (deg): {np.round(np.degrees(q0), 2).tolist()}",
        f"initial tip position (m): {np.round(p, 4).tolist()}, tool axis: {np.round(R[:, 2], 3).tolist()}",
        f"gravity torque at the initial joints (N m): {np.round(model.gravity_torque(q0), 3).tolist()}",
        f"mass matrix diagonal at the initial joints (kg m^2): "
        f"{np.round(model.mass_matrix_diagonal(q0), 4).tolist()}",
    ]
    return "\n".join(rows)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description="Print the thesis PUMA 560 model, or regenerate its URDF.")
    parser.add_argument("--write-urdf", metavar="PATH", nargs="?", const=str(default_urdf_path()),
                        help="write the URDF generated from config/puma560_thesis.yaml")
    args = parser.parse_args(argv)
    if args.write_urdf:
        Path(args.write_urdf).write_text(generate_urdf())
        print(f"wrote {args.write_urdf}")
        return 0
    print(summary())
    return 0
