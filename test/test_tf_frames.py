"""The link frames of the bags' /tf (tf_frames, tools/robot_topics): ROS-free, milliseconds.

The frames are checked against each robot model's own forward kinematics (the thesis PUMA's
closed form, Pinocchio for the URDF arms), after a CDR round trip through the rosbags type store,
and the description against an independent URDF parser (Pinocchio's urdfdom)."""
import math
import re
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
from rosbags.typesys import Stores, get_typestore

from puma_force_control.robots import ROBOTS, load_robot
from puma_force_control.rotations import matrix_to_quaternion, quaternion_to_matrix
from puma_force_control.tf_frames import KinematicChain, parse_joints, quaternions
from puma_force_control.tools.robot_topics import TF_MESSAGE, RobotTopics

TYPESTORE = get_typestore(Stores.ROS2_KILTED)
JointState = TYPESTORE.types["sensor_msgs/msg/JointState"]
Header = TYPESTORE.types["std_msgs/msg/Header"]
Time = TYPESTORE.types["builtin_interfaces/msg/Time"]


@pytest.fixture(scope="module", params=ROBOTS)
def robot(request):
    model = load_robot(request.param)
    return model, RobotTopics(request.param, TYPESTORE)


def joint_state(names, q, sec=3, nanosec=250_000_000) -> bytes:
    msg = JointState(header=Header(stamp=Time(sec=sec, nanosec=nanosec), frame_id=""),
                     name=list(names), position=np.asarray(q, float),
                     velocity=np.zeros(len(q)), effort=np.zeros(len(q)))
    return TYPESTORE.serialize_cdr(msg, "sensor_msgs/msg/JointState")


def transforms_of(payload) -> dict:
    """child -> (parent, T (4, 4), stamp ns) of a serialised TFMessage."""
    msg = TYPESTORE.deserialize_cdr(payload, TF_MESSAGE)
    out = {}
    for t in msg.transforms:
        T = np.eye(4)
        r, p = t.transform.rotation, t.transform.translation
        T[:3, :3] = quaternion_to_matrix([r.x, r.y, r.z, r.w])
        T[:3, 3] = (p.x, p.y, p.z)
        out[t.child_frame_id] = (t.header.frame_id, T,
                                 t.header.stamp.sec * 1_000_000_000 + t.header.stamp.nanosec)
    return out


def compose(transforms, link, root="world"):
    """The pose of ``link`` in ``root`` along the parent chain of {child: (parent, T, ...)}."""
    T = np.eye(4)
    while link != root:
        parent, step = transforms[link][:2]
        T = step @ T
        link = parent
    return T


def test_tool_tip_from_the_decoded_tf_matches_the_forward_kinematics(robot):
    model, topics = robot
    rng = np.random.default_rng(7)
    configurations = [model.initial_joint_positions,
                      *rng.uniform(-math.pi, math.pi, (20, model.dof))]
    payloads = topics.tf_messages([joint_state(model.joint_names, q) for q in configurations])
    static = transforms_of(topics.static_message())
    for q, payload in zip(configurations, payloads):
        moving = transforms_of(payload)
        assert {stamp for _, _, stamp in moving.values()} == {3_250_000_000}
        assert set(moving).isdisjoint(static)
        T = compose({**static, **moving}, "tool_tip")
        p, R = model.fk(q)
        np.testing.assert_allclose(T[:3, 3], p, atol=1e-9, rtol=0)
        np.testing.assert_allclose(T[:3, :3], R, atol=1e-9, rtol=0)
        p_s, R_s = model.sensor_pose(q)
        np.testing.assert_allclose(compose({**static, **moving}, "ft_sensor")[:3, 3], p_s,
                                   atol=1e-9, rtol=0)


def test_the_frames_are_the_urdf_links_and_it_parses_with_the_model_joints(robot):
    model, topics = robot
    urdf = pin.buildModelFromXML(topics.description)  # urdfdom: an independent parser
    assert set(model.joint_names) <= set(urdf.names)
    links = {f.name for f in urdf.frames if f.type == pin.FrameType.BODY}
    payload = topics.tf_messages([joint_state(model.joint_names, model.initial_joint_positions)])
    frames = {**transforms_of(topics.static_message()), **transforms_of(payload[0])}
    assert {"world", "ft_sensor", "tool_tip"} <= links
    assert set(frames) | {"world"} <= links
    assert {parent for parent, _, _ in frames.values()} <= links
    assert {model.sensor_link, model.tip_link} <= set(frames)


def test_mesh_paths_are_file_urls_of_existing_files(robot):
    model, topics = robot
    meshes = re.findall(r'<mesh[^>]*filename="([^"]*)"', topics.description)
    assert len(meshes) == model.urdf.read_text().count("<mesh")
    for url in meshes:
        assert url.startswith("file:///") and Path(url[len("file://"):]).is_file(), url


def test_the_puma_chain_is_world_base_link_link1_to_link6_ft_sensor_tool_tip():
    chain = KinematicChain(load_robot("puma560_thesis").urdf.read_text())
    order, link = [], "tool_tip"
    parents = {j.child: j.parent for j in chain.joints}
    while link in parents:
        order.append(link)
        link = parents[link]
    assert order[::-1] == ["base_link", *(f"link{i}" for i in range(1, 7)), "ft_sensor",
                           "tool_tip"]
    assert link == chain.root == "world"
    assert [j.name for j in chain.moving] == [f"joint{i}" for i in range(1, 7)]


def test_a_joint_state_without_every_joint_gets_no_tf():
    model = load_robot("puma560_thesis")
    topics = RobotTopics("puma560_thesis", TYPESTORE)
    good = joint_state(model.joint_names, np.zeros(6))
    short = joint_state(model.joint_names[:5], np.zeros(5))
    renamed = joint_state([f"j{i}" for i in range(6)], np.zeros(6))
    out = topics.tf_messages([short, good, renamed])
    assert out[0] is None and out[2] is None and out[1] is not None


def test_quaternions_match_shepperd_on_every_branch():
    rng = np.random.default_rng(3)
    rotations = [quaternion_to_matrix(q) for q in rng.normal(size=(200, 4))]
    rotations += [np.diag([1.0, -1.0, -1.0]), np.diag([-1.0, 1.0, -1.0]),
                  np.diag([-1.0, -1.0, 1.0]), np.eye(3)]  # 180 deg turns, identity
    q = quaternions(np.array(rotations))
    for R, qk in zip(rotations, q):
        expected = matrix_to_quaternion(R)
        assert np.allclose(qk, expected, atol=1e-12) or np.allclose(qk, -expected, atol=1e-12)
        np.testing.assert_allclose(quaternion_to_matrix(qk), R, atol=1e-12)


URDF = """<robot name="r">
  <link name="a"/><link name="b"/><link name="c"/><link name="d"/>
  <joint name="slide" type="prismatic"><parent link="a"/><child link="b"/>
    <origin xyz="1 0 0" rpy="0 0 1.5707963267948966"/><axis xyz="0 0 2"/></joint>
  <joint name="turn" type="continuous"><parent link="b"/><child link="c"/>
    <axis xyz="1 0 0"/></joint>
  <joint name="follow" type="revolute"><parent link="c"/><child link="d"/>
    <mimic joint="turn" multiplier="-1" offset="0.5"/><axis xyz="1 0 0"/></joint>
</robot>"""


def test_prismatic_continuous_and_mimic_joints():
    chain = KinematicChain(URDF)
    poses = chain.link_poses(["slide", "turn"], [0.25, 0.3])
    np.testing.assert_allclose(poses["b"][:3, 3], [1.0, 0.0, 0.25], atol=1e-15)  # axis unit
    np.testing.assert_allclose(poses["b"][:3, 0], [0.0, 1.0, 0.0], atol=1e-15)  # yaw 90 deg
    # d turns by -0.3 + 0.5 about the same axis as c's 0.3: 0.5 in all from b
    rotation = np.linalg.inv(poses["b"][:3, :3]) @ poses["d"][:3, :3]
    np.testing.assert_allclose(rotation[1:, 1:], [[math.cos(0.5), -math.sin(0.5)],
                                                  [math.sin(0.5), math.cos(0.5)]], atol=1e-15)
    assert set(chain.link_poses(["slide"], [0.0])) == {"a", "b"}  # no position: no frame


def test_floating_joints_are_refused():
    with pytest.raises(ValueError, match="floating"):
        parse_joints('<robot name="r"><link name="a"/><link name="b"/><joint name="f" '
                     'type="floating"><parent link="a"/><child link="b"/></joint></robot>')
