"""A short bag for the view's tests, written as puma_launch --record writes it."""
import numpy as np

from puma_force_control.robots import load_robot


def write_bag(path, seconds=30.0, rate=50.0):
    """A short bag as puma_launch --record writes it (rosbags writer, kilted types): the PUMA's
    joints swinging, the tip along y, the contact force ramping up from 0 to 20 N along x."""
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.typesys import Stores, get_typestore

    store = get_typestore(Stores.ROS2_KILTED)
    types = store.types
    Time, Header = types["builtin_interfaces/msg/Time"], types["std_msgs/msg/Header"]
    Vector3, Point = types["geometry_msgs/msg/Vector3"], types["geometry_msgs/msg/Point"]
    model = load_robot("puma560_thesis")
    q0 = model.initial_joint_positions
    times = np.arange(int(seconds * rate)) / rate

    def header(t):
        ns = int(round(t * 1e9))
        return Header(stamp=Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000),
                      frame_id="world")

    def force(t):
        return 20.0 * t / seconds

    with Writer(path, version=9, storage_plugin=StoragePlugin.MCAP) as writer:
        connections = {topic: writer.add_connection(topic, msgtype, typestore=store) for topic,
                       msgtype in (("/joint_states", "sensor_msgs/msg/JointState"),
                                   ("/tip_pose", "geometry_msgs/msg/PoseStamped"),
                                   ("/contact/wrench", "geometry_msgs/msg/WrenchStamped"),
                                   ("/reference/wrench", "geometry_msgs/msg/WrenchStamped"))}
        for k, t in enumerate(times):
            log = 1_000_000_000 + int(t * 1e9)
            q = q0 + 0.6 * np.sin(2.0 * t) * np.ones(len(q0))
            p, R = model.fk(q)
            messages = {
                "/joint_states": types["sensor_msgs/msg/JointState"](
                    header=header(t), name=list(model.joint_names), position=q,
                    velocity=np.zeros(len(q)), effort=np.zeros(len(q))),
                "/tip_pose": types["geometry_msgs/msg/PoseStamped"](
                    header=header(t), pose=types["geometry_msgs/msg/Pose"](
                        position=Point(x=p[0], y=p[1], z=p[2]),
                        orientation=types["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=0.0,
                                                                          w=1.0))),
                "/contact/wrench": types["geometry_msgs/msg/WrenchStamped"](
                    header=header(t), wrench=types["geometry_msgs/msg/Wrench"](
                        force=Vector3(x=force(t), y=0.0, z=0.0),
                        torque=Vector3(x=0.0, y=0.0, z=0.0)))}
            if k % 10 == 0:
                messages["/reference/wrench"] = types["geometry_msgs/msg/WrenchStamped"](
                    header=header(t), wrench=types["geometry_msgs/msg/Wrench"](
                        force=Vector3(x=15.0, y=0.0, z=0.0), torque=Vector3(x=0.0, y=0.0,
                                                                            z=0.0)))
            for topic, msg in messages.items():
                writer.write(connections[topic], log, store.serialize_cdr(msg, msg.__msgtype__))
    return force
