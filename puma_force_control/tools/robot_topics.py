"""The topics a bag needs for a 3D view of the arm, as robot_state_publisher would publish them:
``/robot_description`` (std_msgs/String, the URDF), ``/tf_static`` and ``/tf``
(tf2_msgs/TFMessage), serialised through the rosbags type store (no rclpy: the wheels here have no
tf2_msgs).

``/tf`` holds one message per joint state: the moving joints' transforms (parent link -> child
link, puma_force_control.tf_frames) stamped with the joint state's header stamp. ``/tf_static``
holds the fixed joints' transforms once (stamp 0: static transforms hold at every time). The
frames are the URDF's links, so Foxglove's 3D panel or RViz place each link's geometry from the
bag alone. The description is the URDF the simulator loads with its absolute mesh paths written
as file:// URLs (``viewer_description``), the form viewers resolve.

    topics = RobotTopics("puma560_thesis", typestore)
    topics.description                          # the URDF text
    topics.static_message()                     # /tf_static payload (CDR bytes)
    topics.tf_messages([joint_state_bytes, ...])  # /tf payloads, None where a state lacks joints
"""
import re

import numpy as np
from rosbags.interfaces import (
    Qos,
    QosDurability,
    QosHistory,
    QosLiveliness,
    QosReliability,
    QosTime,
)

from puma_force_control.robots import load_robot
from puma_force_control.tf_frames import KinematicChain, quaternions

DESCRIPTION_TOPIC, TF_TOPIC, TF_STATIC_TOPIC = "/robot_description", "/tf", "/tf_static"
TOPICS = (DESCRIPTION_TOPIC, TF_STATIC_TOPIC, TF_TOPIC)
JOINT_STATES_TOPIC = "/joint_states"
STRING, TF_MESSAGE = "std_msgs/msg/String", "tf2_msgs/msg/TFMessage"
JOINT_STATE = "sensor_msgs/msg/JointState"


def _qos(durability, depth) -> Qos:
    """The offered QoS of robot_state_publisher and tf2_ros' broadcasters: reliable, keep last."""
    infinite = QosTime(0x7FFFFFFF, 0xFFFFFFFF)
    return Qos(history=QosHistory.KEEP_LAST, depth=depth, reliability=QosReliability.RELIABLE,
               durability=durability, deadline=infinite, lifespan=infinite,
               liveliness=QosLiveliness.AUTOMATIC, liveliness_lease_duration=infinite,
               avoid_ros_namespace_conventions=False)


# robot_state_publisher: robot_description QoS(1).transient_local(); tf2_ros:
# StaticBroadcasterQoS (depth 1, transient local), DynamicBroadcasterQoS (depth 100, volatile)
OFFERED_QOS = {
    DESCRIPTION_TOPIC: _qos(QosDurability.TRANSIENT_LOCAL, 1),
    TF_STATIC_TOPIC: _qos(QosDurability.TRANSIENT_LOCAL, 1),
    TF_TOPIC: _qos(QosDurability.VOLATILE, 100),
}
MESSAGE_TYPES = {DESCRIPTION_TOPIC: STRING, TF_STATIC_TOPIC: TF_MESSAGE, TF_TOPIC: TF_MESSAGE}


def viewer_description(urdf: str) -> str:
    """The URDF with every absolute mesh ``filename="/..."`` as ``file:///...`` (RViz's resource
    retriever and Foxglove take URLs; package:// and relative paths are left as they are)."""
    return re.sub(r'(<mesh\b[^>]*\bfilename=")(/[^"]*)"', r'\1file://\2"', urdf)


class RobotTopics:
    """The three topics' payloads for one robot model (``robots.load_robot(name)``)."""

    def __init__(self, robot: str, typestore):
        model = load_robot(robot)
        self.robot = robot
        self.joint_names = list(model.joint_names)
        self.description = viewer_description(model.urdf.read_text())
        self.chain = KinematicChain(self.description)
        self._typestore = typestore
        types = typestore.types
        self._time, self._header = types["builtin_interfaces/msg/Time"], types["std_msgs/msg/Header"]
        self._stamped = types["geometry_msgs/msg/TransformStamped"]
        self._transform = types["geometry_msgs/msg/Transform"]
        self._vector = types["geometry_msgs/msg/Vector3"]
        self._quaternion = types["geometry_msgs/msg/Quaternion"]
        self._tf = types[TF_MESSAGE]
        self._messages = {}  # frames -> (its shared stamp, a TFMessage to fill in)

    def description_message(self) -> bytes:
        return self._typestore.serialize_cdr(self._typestore.types[STRING](data=self.description),
                                             STRING)

    def static_message(self) -> bytes:
        transforms = self.chain.static_transforms()
        T = np.array([t for _, _, t in transforms]).reshape(-1, 4, 4)
        return self._serialize([(parent, child, T[k:k + 1]) for k, (parent, child, _) in
                                enumerate(transforms)], [(0, 0)])[0]

    def tf_messages(self, joint_states) -> list:
        """One /tf payload per serialised JointState (CDR bytes), in order: the moving joints at
        its positions, stamped with its header stamp; None for a state that does not name every
        joint of the model with a position."""
        stamps, rows, index = [], [], []
        for k, data in enumerate(joint_states):
            msg = self._typestore.deserialize_cdr(data, JOINT_STATE)
            position = dict(zip(msg.name, np.asarray(msg.position, float)))
            if len(msg.position) != len(msg.name) or any(n not in position for n in
                                                         self.joint_names):
                continue
            stamps.append((msg.header.stamp.sec, msg.header.stamp.nanosec))
            rows.append([position[n] for n in self.joint_names])
            index.append(k)
        out = [None] * len(joint_states)
        if rows:
            moving = self.chain.moving_transforms(self.joint_names, np.array(rows))
            for k, payload in zip(index, self._serialize(moving, stamps)):
                out[k] = payload
        return out

    def _serialize(self, transforms, stamps) -> list:
        """TFMessage payloads, one per stamp, of [(parent, child, T (N, 4, 4))]: one message
        per set of frames, filled in place for each stamp (a third of the cost of building
        each)."""
        frames = tuple((parent, child) for parent, child, _ in transforms)
        if frames not in self._messages:
            stamp = self._time(sec=0, nanosec=0)  # shared by every transform's header
            self._messages[frames] = stamp, self._tf(transforms=[self._stamped(
                header=self._header(stamp=stamp, frame_id=parent), child_frame_id=child,
                transform=self._transform(translation=self._vector(x=0.0, y=0.0, z=0.0),
                                          rotation=self._quaternion(x=0.0, y=0.0, z=0.0, w=1.0)))
                for parent, child in frames])
        stamp, message = self._messages[frames]
        n = len(stamps)
        every = np.concatenate([T for _, _, T in transforms]) if transforms else np.zeros((0, 4, 4))
        positions, rotations = every[:, :3, 3].tolist(), quaternions(every[:, :3, :3]).tolist()
        columns = [(t.transform.translation, t.transform.rotation, positions[k * n:(k + 1) * n],
                    rotations[k * n:(k + 1) * n]) for k, t in enumerate(message.transforms)]
        out = []
        for i, (sec, nanosec) in enumerate(stamps):
            stamp.sec, stamp.nanosec = int(sec), int(nanosec)
            for translation, rotation, p, q in columns:
                translation.x, translation.y, translation.z = p[i]
                rotation.x, rotation.y, rotation.z, rotation.w = q[i]
            out.append(self._typestore.serialize_cdr(message, TF_MESSAGE))
        return out
