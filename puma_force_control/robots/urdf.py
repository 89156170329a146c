"""UrdfModel: any arm given by its URDF, with a wrist F/T sensor and the tool added (Pinocchio).

The model file names the URDF (under config/, or ``pybullet_data:<path>`` for the ones PyBullet
ships), the flange link the sensor mounts on, the links to drop (a gripper the tool replaces) and
the base's placement in ``world``. ``robot_description`` writes the description both the
simulator and the model load: the URDF with a ``world`` root holding the base, every joint not
named in the model file fixed, friction and damping removed (the thesis' arm has neither), and on
the flange a fixed ``ft_sensor`` frame, a ``tool`` link carrying the tool's mass and a
``tool_tip`` frame; mesh paths made absolute, so it works from any directory.

Kinematics: Pinocchio's frame placement and its LOCAL_WORLD_ALIGNED frame Jacobian of
``tool_tip`` (linear rows first, world axes). Inverse kinematics: damped least squares from
``q_near`` (closed-loop IK, Siciliano et al., Robotics: Modelling, Planning and Control, 2009,
section 3.7; as in Pinocchio's inverse-kinematics example), dq = J' (J J' + lambda^2 I)^-1 e on
the 6-D pose error e. For more than six joints this resolves the redundancy: the inner loop maps
its task-space error through the IK every cycle from the current joints, so each step is the
least-norm one and commands no self-motion; the joint damping K_v damps any, and the arm keeps
the posture it started in (the start is solved with a posture task toward the model file's seed,
dq += (I - J^+ J) k (q_seed - q), section 3.5.3). A posture task in the loop was tried (on the IK,
plain or mass-weighted, and as a torque in the dynamically consistent null space): each moves the
loop's Cartesian compliance off J K_p^-1 J', which implicit force control's open-loop push relies
on (8 to 12 N instead of 15 on the Panda), so it is left out.
"""
import hashlib
import math
import tempfile
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pinocchio as pin

from puma_force_control.model import principal_axes, rpy_of
from puma_force_control.paths import config_dir
from puma_force_control.robots import RobotSpec
from puma_force_control.robots.arm import SENSOR_LINK, TIP_LINK, ArmModel
from puma_force_control.rotations import rot_x, rot_y, rot_z, rotation_error

IK_TOLERANCE = 1e-9      # m and rad: the pose error at which the IK stops
IK_ITERATIONS = 60
IK_DAMPING = 1e-3        # lambda of the damped least squares (m, rad)
IK_POSTURE_GAIN = 0.5    # k of the start solve's posture task (its first step of each call)
IK_MAX_STEP = 0.5        # rad: longest joint step of one iteration


def wrap(d):
    """Joint differences to [-pi, pi)."""
    return (d + math.pi) % (2.0 * math.pi) - math.pi


def source_urdf(reference: str) -> Path:
    """'pybullet_data:xarm/xarm6_robot.urdf' or a name under config/."""
    if reference.startswith("pybullet_data:"):
        import pybullet_data
        return Path(pybullet_data.getDataPath()) / reference.split(":", 1)[1]
    path = Path(reference)
    return path if path.is_absolute() else config_dir() / path


def robot_description(spec: RobotSpec) -> str:
    """The URDF text the simulator and the model load (see the module docstring)."""
    model = spec.raw["model"]
    source = source_urdf(spec.urdf)
    root = ET.parse(source).getroot()
    drop = _with_descendants(root, set(model.get("remove_links") or []))
    for element in list(root):
        if element.tag == "link" and element.get("name") in drop:
            root.remove(element)
        elif element.tag == "joint" and (element.find("child").get("link") in drop
                                         or element.find("parent").get("link") in drop):
            root.remove(element)
        elif element.tag in ("transmission", "gazebo"):
            root.remove(element)
    keep = set(spec.joint_names)
    for joint in root.findall("joint"):
        for tag in ("dynamics", "safety_controller"):
            for child in joint.findall(tag):
                joint.remove(child)
        if joint.get("type") != "fixed" and joint.get("name") not in keep:
            joint.set("type", "fixed")
    for mesh in root.iter("mesh"):
        # relative and package:// paths, resolved as PyBullet does: from the URDF's directory
        filename = mesh.get("filename", "")
        relative = filename.split("package://", 1)[1] if filename.startswith("package://") else \
            filename if filename and "://" not in filename else ""
        if relative and not Path(relative).is_absolute() and (source.parent / relative).exists():
            mesh.set("filename", str((source.parent / relative).resolve()))
    for inertial in root.iter("inertial"):
        _physical_inertia(inertial)
    _place_base(root, model.get("base") or {})
    flange = model["flange"]
    if root.find(f"link[@name='{flange}']") is None:
        raise ValueError(f"{source}: no flange link {flange!r}")
    _fixed(root, f"{SENSOR_LINK}_joint", flange, SENSOR_LINK, (0.0, 0.0, spec.sensor_offset))
    _link(root, SENSOR_LINK)
    _fixed(root, "tool_joint", SENSOR_LINK, "tool", (0.0, 0.0, 0.0))
    _link(root, "tool", spec.tool_mass, spec.tool_com - spec.sensor_offset, spec.tool_length)
    _fixed(root, f"{TIP_LINK}_joint", "tool", TIP_LINK,
           (0.0, 0.0, spec.tool_length - spec.sensor_offset))
    _link(root, TIP_LINK)
    ET.indent(root)
    header = (f"<!-- Generated by puma_force_control.robots.urdf from {spec.path.name} and "
              f"{source.name}: do not edit. -->\n")
    return '<?xml version="1.0"?>\n' + header + ET.tostring(root, encoding="unicode") + "\n"


def _physical_inertia(inertial):
    """Rewrite an inertia the triangle inequality rules out (a principal moment above the sum of
    the other two, e.g. the xArm's links 2 and 3) with that moment lowered to the sum, in its
    principal axes. PyBullet would set such a tensor to zero and Pinocchio keep it: rewritten,
    both read the same, near the original."""
    tensor = inertial.find("inertia")
    if tensor is None:
        return
    get = lambda k: float(tensor.get(k, 0.0))  # noqa: E731
    inertia = np.array([[get("ixx"), get("ixy"), get("ixz")], [get("ixy"), get("iyy"), get("iyz")],
                        [get("ixz"), get("iyz"), get("izz")]])
    values, axes = principal_axes(inertia)
    a, b, c = np.maximum(values, 0.0)
    if c <= a + b and (values >= 0.0).all():
        return
    values = np.array([a, b, min(c, a + b)])
    origin = inertial.find("origin")
    if origin is None:
        origin = ET.SubElement(inertial, "origin", xyz="0 0 0", rpy="0 0 0")
    rotation = rotation_from_rpy(origin.get("rpy", "0 0 0")) @ axes
    origin.set("rpy", " ".join(repr(float(v)) for v in rpy_of(rotation)))
    for key, value in zip(("ixx", "iyy", "izz"), values):
        tensor.set(key, repr(float(value)))
    for key in ("ixy", "ixz", "iyz"):
        tensor.set(key, "0")


def rotation_from_rpy(text) -> np.ndarray:
    roll, pitch, yaw = (float(v) for v in text.split())
    return rot_z(yaw) @ rot_y(pitch) @ rot_x(roll)


def _with_descendants(root, links) -> set:
    """``links`` and every link below them."""
    children = {}
    for joint in root.findall("joint"):
        children.setdefault(joint.find("parent").get("link"), []).append(
            joint.find("child").get("link"))
    out, todo = set(), list(links)
    while todo:
        link = todo.pop()
        if link not in out:
            out.add(link)
            todo += children.get(link, [])
    return out


def _place_base(root, base):
    """A 'world' root holding the robot's root link at ``base`` (position m, rpy_deg)."""
    children = {j.find("child").get("link") for j in root.findall("joint")}
    roots = [link.get("name") for link in root.findall("link") if link.get("name") not in children]
    xyz = " ".join(repr(float(v)) for v in base.get("position", (0.0, 0.0, 0.0)))
    rpy = " ".join(repr(math.radians(float(v))) for v in base.get("rpy_deg", (0.0, 0.0, 0.0)))
    if roots == ["world"]:
        for joint in root.findall("joint"):
            if joint.find("parent").get("link") == "world":
                origin = joint.find("origin")
                if origin is None:
                    origin = ET.SubElement(joint, "origin")
                origin.set("xyz", xyz)
                origin.set("rpy", rpy)
        return
    (robot_root,) = roots
    root.insert(0, ET.Element("link", name="world"))
    _fixed(root, "world_joint", "world", robot_root, None, xyz=xyz, rpy=rpy, at=1)


def _fixed(root, name, parent, child, offset, xyz=None, rpy="0 0 0", at=None):
    joint = ET.Element("joint", name=name, type="fixed")
    ET.SubElement(joint, "parent", link=parent)
    ET.SubElement(joint, "child", link=child)
    ET.SubElement(joint, "origin", xyz=xyz or " ".join(repr(float(v)) for v in offset), rpy=rpy)
    if at is None:
        root.append(joint)
    else:
        root.insert(at, joint)


TOOL_RADIUS = 0.02  # m: the tool's inertia is a solid cylinder's


def _link(root, name, mass=0.0, com=0.0, length=0.0):
    """A frame link: massless (written explicitly: PyBullet gives a link without <inertial> 1 kg),
    or the tool: its mass at ``com`` along z with a solid cylinder's inertia (TOOL_RADIUS, its
    length), drawn as a rod."""
    link = ET.SubElement(root, "link", name=name)
    inertial = ET.SubElement(link, "inertial")
    ET.SubElement(inertial, "origin", xyz=f"0 0 {com!r}", rpy="0 0 0")
    ET.SubElement(inertial, "mass", value=repr(float(mass)))
    across = mass * (3.0 * TOOL_RADIUS ** 2 + length ** 2) / 12.0
    ET.SubElement(inertial, "inertia", ixx=repr(across), ixy="0", ixz="0", iyy=repr(across),
                  iyz="0", izz=repr(mass * TOOL_RADIUS ** 2 / 2.0))
    if length:
        visual = ET.SubElement(link, "visual")
        ET.SubElement(visual, "origin", xyz=f"0 0 {length / 2.0!r}", rpy="0 0 0")
        geometry = ET.SubElement(visual, "geometry")
        ET.SubElement(geometry, "cylinder", radius="0.008", length=repr(float(length)))


def description_path(spec: RobotSpec) -> Path:
    """The generated description, written once per content in the temporary directory."""
    text = robot_description(spec)
    digest = hashlib.sha1(text.encode()).hexdigest()[:12]
    folder = Path(tempfile.gettempdir()) / "puma_force_control_robots"
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / f"{spec.name}-{digest}.urdf"
    if not path.is_file():
        partial = path.with_suffix(f".{digest}.part")
        partial.write_text(text)
        partial.replace(path)  # atomic: concurrent processes write the same text
    return path


class UrdfModel(ArmModel):
    """A robot given by its URDF: Pinocchio kinematics and dynamics, damped least-squares IK."""

    def __init__(self, spec: RobotSpec):
        urdf = description_path(spec)
        self._pin = pin.buildModelFromUrdf(str(urdf))
        self._data = self._pin.createData()
        self._tip = self._pin.getFrameId(TIP_LINK)
        self._sensor = self._pin.getFrameId(SENSOR_LINK)
        super().__init__(spec, urdf)

    def start_pose(self, p, R, near):
        """The IK with the posture task run to convergence toward the seed (one posture step
        per call, as in the loop): the start is the pose's configuration nearest the seed."""
        q = self.ik(p, R, near, posture=near)
        for _ in range(200):
            q_next = self.ik(p, R, q, posture=near)
            if float(np.abs(q_next - q).max()) < 1e-9:
                break
            q = q_next
        return q

    def _q(self, q):
        q = np.asarray(q, float)
        if q.shape != (self.dof,) or not np.isfinite(q).all():
            raise ValueError(f"q must be {self.dof} finite values, got {q.tolist()}")
        return q

    def fk(self, q):
        pin.framesForwardKinematics(self._pin, self._data, self._q(q))
        placement = self._data.oMf[self._tip]
        return placement.translation.copy(), placement.rotation.copy()

    def sensor_pose(self, q):
        pin.framesForwardKinematics(self._pin, self._data, self._q(q))
        placement = self._data.oMf[self._sensor]
        return placement.translation.copy(), placement.rotation.copy()

    def jacobian(self, q):
        return pin.computeFrameJacobian(self._pin, self._data, self._q(q), self._tip,
                                        pin.LOCAL_WORLD_ALIGNED).copy()

    def ik(self, p, R, q_near, posture=None):
        """Damped least squares from ``q_near`` (module docstring); ValueError if the pose error
        does not converge (out of reach). With ``posture`` (more than six joints) the first step
        also moves toward it in the task's null space (the start's solve)."""
        p = np.asarray(p, float)
        R = np.asarray(R, float)
        if p.shape != (3,) or R.shape != (3, 3) or not (np.isfinite(p).all()
                                                        and np.isfinite(R).all()):
            raise ValueError("ik needs a finite position (3,) and rotation (3, 3)")
        q = self._q(q_near).copy()
        posture = None if posture is None else self._q(posture)
        identity = np.eye(self.dof)
        for iteration in range(IK_ITERATIONS):
            p_q, R_q = self.fk(q)
            error = np.concatenate((p - p_q, rotation_error(R, R_q)))
            if float(np.abs(error).max()) < IK_TOLERANCE:
                return q
            J = self.jacobian(q)
            step = J.T @ np.linalg.solve(J @ J.T + IK_DAMPING ** 2 * np.eye(6), error)
            if self.dof > 6 and posture is not None and iteration == 0:
                # the exact projector (SVD pseudo-inverse): the posture step leaves the task alone
                null = identity - np.linalg.pinv(J) @ J
                step = step + null @ (IK_POSTURE_GAIN * wrap(posture - q))
            longest = float(np.abs(step).max())
            if longest > IK_MAX_STEP:
                step *= IK_MAX_STEP / longest
            q = q + step
        raise ValueError(f"no configuration reaches ({p[0]:.4f}, {p[1]:.4f}, {p[2]:.4f}) from "
                         f"q_near (pose error {float(np.abs(error).max()):.2e} after "
                         f"{IK_ITERATIONS} iterations): out of reach")
