"""Read a recorded run (rosbag2 directory) into the time series that the metrics and figures use.

Everything comes from the bag: the ground-truth tip pose and contact wrench of the simulator, the
reference the trajectory node streamed (its horizon points, later messages overriding earlier
ones, interpolated on the tip-pose time base), and as extras the controller's force error
(``extra["force_error"]``, zero where no axis is force-controlled, e.g. the hybrid law before
contact) and the simulator's count of physics divergences (``extra["divergences"]``, from its
latest ~/statistics) and the controller's count of max_contact_force back-offs
(``extra["backoffs"]``, its latched ~/backoffs).
"""
from pathlib import Path

import numpy as np
from rosbags.highlevel import AnyReader
from rosbags.typesys import Stores, get_typestore

from puma_force_control.analysis import RunSeries

TOPICS = ("/tip_pose", "/contact/wrench", "/reference/trajectory", "/reference/wrench",
          "/joint_states", "/force_controller/force_error", "/puma_sim/statistics",
          "/force_controller/backoffs")


def _stamp(header):
    return header.stamp.sec + header.stamp.nanosec * 1e-9


def read_messages(bag_dir, topics=TOPICS):
    """{topic: [message, ...]} in log order, deserialised with the kilted type store."""
    out = {topic: [] for topic in topics}
    with AnyReader([Path(bag_dir)], default_typestore=get_typestore(Stores.ROS2_KILTED)) as reader:
        connections = [c for c in reader.connections if c.topic in out]
        for connection, _, raw in reader.messages(connections=connections):
            out[connection.topic].append(reader.deserialize(raw, connection.msgtype))
    return out


def _reference_points(trajectory_msgs):
    """Time -> desired tip position from the horizons; a later message overrides earlier points."""
    points = {}
    for msg in trajectory_msgs:
        t0 = _stamp(msg.header)
        for point in msg.points:
            t = round(t0 + point.time_from_start.sec + point.time_from_start.nanosec * 1e-9, 9)
            tr = point.transforms[0].translation
            points[t] = (tr.x, tr.y, tr.z)
    times = np.array(sorted(points))
    return times, np.array([points[t] for t in times])


def _interp_columns(t, times, values):
    if len(times) == 0:
        return np.zeros((len(t), 3))
    return np.column_stack([np.interp(t, times, values[:, k]) for k in range(values.shape[1])])


class LateRecording(ValueError):
    """The bag misses the start of a topic: the recorder's subscription was matched after the
    run began (a start-up race of the middleware, seen once in ~100 runs on a loaded machine: a
    volatile reader that matches late starts after the samples already sent). Running it again
    is sound; the bag itself cannot be repaired."""


def load_run(bag_dir, path_start=0.0, path_end=np.inf, switch_time=None, labels=None,
             end_time=np.inf) -> RunSeries:
    """The run's series up to (not including) ``end_time``, the task's end: the launcher stops
    the nodes on done, a state or two later, and an in-process run ends there."""
    msgs = read_messages(bag_dir)
    poses = msgs["/tip_pose"]
    if len(poses) < 2:
        raise ValueError(f"{bag_dir}: fewer than two /tip_pose messages; was the simulator recorded?")
    t = np.array([_stamp(m.header) for m in poses])
    tip = np.array([(m.pose.position.x, m.pose.position.y, m.pose.position.z) for m in poses])
    wrench = {round(_stamp(m.header), 9): (m.wrench.force.x, m.wrench.force.y, m.wrench.force.z)
              for m in msgs["/contact/wrench"]}
    force = np.array([wrench.get(round(ti, 9), (np.nan,) * 3) for ti in t])
    ref_t, ref_p = _reference_points(msgs["/reference/trajectory"])
    if len(ref_t) and ref_t[0] > t[0] + 1e-9:
        # interpolating would hold the first recorded point over the missing start
        raise LateRecording(f"{bag_dir}: the reference is recorded from t = {ref_t[0]:.3f} s "
                            f"only (the recorder joined /reference/trajectory late)")
    wrench_samples = sorted((_stamp(m.header), (m.wrench.force.x, m.wrench.force.y, m.wrench.force.z))
                            for m in msgs["/reference/wrench"])
    if wrench_samples:
        w_t = np.array([s[0] for s in wrench_samples])
        w_f = np.array([s[1] for s in wrench_samples])
        # zero-order hold between samples keeps the u1 -> u2 switch sharp
        idx = np.clip(np.searchsorted(w_t, t, side="right") - 1, 0, len(w_t) - 1)
        desired = w_f[idx]
    else:
        desired = np.zeros((len(t), 3))
    keep = np.all(np.isfinite(force), axis=1) & (t < end_time - 1e-9)
    errors = {round(_stamp(m.header), 9): (m.wrench.force.x, m.wrench.force.y, m.wrench.force.z)
              for m in msgs["/force_controller/force_error"]}
    extra = {}
    if errors:
        extra["force_error"] = np.array([errors.get(round(ti, 9), (0.0,) * 3) for ti in t[keep]])
    if msgs["/joint_states"]:
        extra["max_joint_speed"] = max((max(abs(v) for v in m.velocity) for m in
                                        msgs["/joint_states"] if len(m.velocity)), default=0.0)
    if msgs["/puma_sim/statistics"]:
        values = {kv.key: kv.value for kv in msgs["/puma_sim/statistics"][-1].values}
        extra["divergences"] = int(values.get("divergences", 0))
    if msgs["/force_controller/backoffs"]:
        extra["backoffs"] = int(msgs["/force_controller/backoffs"][-1].data)
    return RunSeries(t=t[keep], tip=tip[keep], force=force[keep],
                     reference=_interp_columns(t[keep], ref_t, ref_p), desired_force=desired[keep],
                     path_start=path_start, path_end=path_end, switch_time=switch_time,
                     labels=labels or {}, extra=extra)
