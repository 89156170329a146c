"""puma_view: the live 3D view in the browser (viser), a thin ROS shell over puma_force_control.view.

    puma_view [--ros-args -p port:=8080 -p robot:=xarm6 ...]     # live, from the topics
    puma_view --bag DIR [--ros-args -p port:=8080]                # a recorded bag, no ROS graph

Live: subscriptions to /joint_states (depth 1: only the newest pose is drawn), /tip_pose,
/contact/wrench, /reference/wrench and /reference/trajectory, all best effort (they match the
loop's reliable publishers, and a slow view never holds a publisher back), in a callback group
no executor serves: the view's loop takes what arrived (ros_common.SubscriptionPoller's take)
at its own rate (``rate_hz``, at most 30 Hz), feeds view.data.RunBuffer and draws the newest frame
(view.scene.ViewScene). No message costs a callback; the executor thread serves only the
parameter and service clients, the latched ~/active_algorithm of the controller, and the page's
controls (the law through the controller's ``algorithm`` parameter, the gains with the ranges of
its parameter descriptors, /puma_sim/reset). The surfaces are those of the running simulator,
built from its parameters (surface, wall_x, centre_y, centre_z, seam_y, read through its
parameter services once it is there) with geometry.surfaces_for. The latched ~/ready announces
the view, so a lockstep puma_sim that names it in lockstep_wait_for (``puma_launch --view``)
starts once the view gets every sample. When the latched /trajectory/done says True (and
``hold``), the page keeps the run: its controls give way to a timeline over the buffer (as in bag
mode; PlaybackStep), later samples are dropped. The first browser prints "puma_view: a browser is
watching" (FirstBrowser; ``puma_launch --view-wait`` starts the run on it). The websocket takes
only the page's own origin (view.origin).

Bag: view.data.load_bag reads the bag once; the timeline (play / pause / scrub / speed) picks the
time drawn; at the end the button offers Replay. The surfaces come from the bag's recorded
parameters if it has them (the simulator's parameter events, or the run's params file beside the
bag), else the robot's task placement with a planar wall; the page says which. The robot is the
bag's /robot_description if recorded.
"""
import sys
import threading
import time
from pathlib import Path

from puma_force_control import geometry
from puma_force_control.parameters import ParameterError
from puma_force_control.robots import ROBOTS, load_robot
from puma_force_control.view.config import (
    NODE_NAME,
    SUMMARY,
    VIEW_PARAMETERS,
    bag_mode_config,
    parse_bag_args,
)
from puma_force_control.view.data import Playback, RunBuffer, add_message, load_bag

DONE_TOPIC = "/trajectory/done"   # latched: the task is done (the trajectory node's)
SIM_SURFACE_PARAMETERS = ("robot", "surface", "wall_x", "centre_y", "centre_z", "seam_y")
SERVICE_TIMEOUT = 2.0   # s: a parameter or reset call that takes longer is reported as failed
SIM_POLL_PERIOD = 1.0   # s between two reads of the simulator's parameters until they come
DEPTH = 100             # best-effort queue per topic: 3 frames of 1 kHz samples


def surfaces_of(values: dict, model):
    """The simulator's surfaces from its parameters (missing placement values: the robot's)."""
    from puma_sim.config import placement

    task = model.task
    config = {"wall_x": task.wall_x, "centre_y": task.centre_y, "centre_z": task.centre_z,
              "seam_y": task.seam_y}
    config.update({k: float(v) for k, v in values.items() if k in config})
    return geometry.surfaces_for(values.get("surface", "planar"), placement(config))


def _loop(period, step, running):
    """Call step() every ``period`` s (no catching up after a slow one) while running()."""
    next_time = time.monotonic()
    while running():
        step()
        next_time = max(next_time + period, time.monotonic())
        time.sleep(max(0.0, next_time - time.monotonic()))


# -- bag mode (no ROS) -------------------------------------------------------------------------------

def robot_of_description(description, fallback):
    """The robot model named by a recorded URDF (<robot name=...>), else ``fallback``."""
    import re

    if description:
        found = re.search(r'<robot\s+name="([^"]+)"', description)
        if found and found.group(1) in ROBOTS:
            return found.group(1)
    return fallback


def run_bag(bag, config) -> int:
    from puma_force_control.view.scene import ViewScene, load_urdf

    try:
        timeline = load_bag(bag, config["sim"])
    except (OSError, ValueError) as exc:
        print(f"puma_view: cannot read the bag {bag}: {exc}", file=sys.stderr)
        return 1
    robot = robot_of_description(timeline.description, config["robot"])
    model = load_robot(robot)
    urdf = load_urdf(timeline.description) if timeline.description else load_urdf(model.urdf)
    if timeline.sim_parameters:
        surfaces = surfaces_of(timeline.sim_parameters, model)
        source = f"from {timeline.parameters_source}"
    else:
        surfaces = geometry.surfaces_for("planar", model.task)
        source = (f"assumed: {timeline.parameters_source}, so a planar wall at {robot}'s task "
                  "placement")
    playback = Playback(timeline.start, timeline.end, playing=False)   # plays once watched
    scene = ViewScene(config, urdf, model.task, [
        f"**puma_view** · bag `{Path(bag).name}` · robot `{robot}`",
        f"{timeline.end - timeline.start:.2f} s of sim time, from {timeline.start:.3f} s"],
        timeline=playback)
    scene.set_surfaces(surfaces, source)
    print(f"puma_view: open {scene.url} in a browser (bag {bag}, {robot}); Ctrl-C to stop",
          flush=True)
    step = PlaybackStep(scene, playback, timeline.buffer, config["window"], autoplay=True)
    watcher = FirstBrowser(scene)

    def both():
        watcher.check()
        step()

    try:
        _loop(1.0 / config["rate_hz"], both, lambda: True)
    except KeyboardInterrupt:
        pass
    finally:
        scene.close()
    return 0


class FirstBrowser:
    """Says once, on stdout, that a browser has the page open (``puma_launch --view-wait``
    starts the run on this line)."""

    LINE = "puma_view: a browser is watching"

    def __init__(self, scene):
        self.scene, self.seen = scene, False

    def check(self):
        if not self.seen and self.scene.watched:
            self.seen = True
            print(self.LINE, flush=True)


class PlaybackStep:
    """One step of a timeline's view (a bag, a finished live run): draw the frame at the
    playback's time when it changed; ``autoplay``: play from the start once a browser watches
    (so that the first one sees the run from its beginning)."""

    def __init__(self, scene, playback, buffer, window, autoplay):
        self.scene, self.playback, self.buffer, self.window = scene, playback, buffer, window
        self.autoplay = autoplay
        self.shown = None

    def __call__(self):
        if self.autoplay and self.scene.watched:
            self.autoplay = False
            self.playback.seek(self.playback.start)
            self.playback.play()
        t = self.playback.time()
        if t != self.shown and self.scene.due():
            self.scene.render(self.buffer.frame(t, self.window))
            self.shown = t


# -- live mode (ROS) ---------------------------------------------------------------------------------

def run_live(args) -> int:
    import rclpy
    from geometry_msgs.msg import PoseStamped, WrenchStamped
    from rclpy.node import Node
    from rclpy.parameter import Parameter
    from rclpy.parameter_client import AsyncParameterClient
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Bool, String
    from std_srvs.srv import Trigger
    from trajectory_msgs.msg import MultiDOFJointTrajectory

    from puma_force_control.control import ALGORITHMS
    from puma_force_control.ros_common import (
        LATCHED_QOS,
        CallerPolled,
        SubscriptionPoller,
        announce_ready,
        declare_parameters,
        polled_callback,
        run_with_spinner,
    )
    from puma_force_control.view.scene import Controls, Gain, ViewScene, load_urdf

    def best_effort(depth):
        return QoSProfile(depth=depth, reliability=ReliabilityPolicy.BEST_EFFORT)

    def wait(future, timeout=SERVICE_TIMEOUT):
        done = threading.Event()
        future.add_done_callback(lambda _: done.set())
        if not done.wait(timeout):
            future.cancel()
            return None
        return future.result()

    class RosControls(Controls):
        laws = tuple(ALGORITHMS)

        def __init__(self, node, controller, sim):
            self.node, self.controller = node, controller
            self.client = AsyncParameterClient(node, controller)
            self.reset_client = node.create_client(Trigger, f"{sim}/reset")

        def _set(self, name, value) -> str:
            if not self.client.services_are_ready():
                return f"{self.controller} is not running (no parameter services)"
            result = wait(self.client.set_parameters([Parameter(name, value=value)]))
            if result is None:
                return f"{self.controller} did not answer within {SERVICE_TIMEOUT:g} s"
            outcome = result.results[0]
            return "" if outcome.successful else f"refused: {outcome.reason}"

        def set_algorithm(self, name):
            return self._set("algorithm", name)

        def set_gain(self, name, value):
            return self._set(name, float(value))

        def gains(self, law):
            if not self.client.services_are_ready():
                return []
            listed = wait(self.client.list_parameters(prefixes=[law], depth=1))
            names = sorted(listed.result.names) if listed is not None else []
            if not names:
                return []
            described = wait(self.client.describe_parameters(names))
            values = wait(self.client.get_parameters(names))
            if described is None or values is None:
                return []
            out = []
            for name, descriptor, value in zip(names, described.descriptors, values.values):
                ranges = descriptor.floating_point_range
                if ranges and not descriptor.read_only:   # the numbers with a declared range
                    out.append(Gain(name, float(value.double_value), float(ranges[0].from_value),
                                    float(ranges[0].to_value), descriptor.description))
            return out

        def reset(self):
            if not self.reset_client.service_is_ready():
                return f"{self.reset_client.srv_name} is not available"
            response = wait(self.reset_client.call_async(Trigger.Request()), RESET_TIMEOUT)
            if response is None:
                return f"{self.reset_client.srv_name} did not answer"
            return "" if response.success else f"reset: {response.message}"

    rclpy.init(args=args)
    node = Node(NODE_NAME)
    try:
        config = declare_parameters(node, VIEW_PARAMETERS)
        model = load_robot(config["robot"])
    except (ParameterError, FileNotFoundError, ValueError) as exc:
        node.get_logger().fatal(str(exc))
        node.destroy_node()
        rclpy.try_shutdown()
        return 1
    buffer = RunBuffer(joint_history=True)   # the poses drawn (one per view update): a replay
    polled = CallerPolled()
    subscriptions = {
        topic: node.create_subscription(msg_type, topic, polled_callback, best_effort(depth),
                                        callback_group=polled)
        for topic, msg_type, depth in (
            ("/joint_states", JointState, 1), ("/tip_pose", PoseStamped, DEPTH),
            ("/contact/wrench", WrenchStamped, DEPTH), ("/reference/wrench", WrenchStamped, DEPTH),
            ("/reference/trajectory", MultiDOFJointTrajectory, DEPTH))}
    poller = SubscriptionPoller(node, subscriptions.values())
    node.create_subscription(String, f"{config['controller']}/active_algorithm",
                             lambda msg: buffer.set_algorithm(msg.data), LATCHED_QOS)
    done = threading.Event()
    node.create_subscription(Bool, DONE_TOPIC, lambda msg: msg.data and done.set(), LATCHED_QOS)
    controls = RosControls(node, config["controller"], config["sim"])
    scene = ViewScene(config, load_urdf(model.urdf), model.task, [
        f"**puma_view** · live · robot `{model.name}`",
        f"controller `{config['controller']}`, simulator `{config['sim']}`"], controls=controls)
    announce_ready(node)
    print(f"puma_view: open {scene.url} in a browser (live, {model.name}); Ctrl-C to stop",
          flush=True)

    def drain_away():
        """A finished run's view takes no more samples (the nodes stop; a new run needs a new
        view): drop what still arrives."""
        for subscription in subscriptions.values():
            while poller.take(subscription) is not None:
                pass

    def drain():
        got = False
        for topic, subscription in subscriptions.items():
            while (msg := poller.take(subscription)) is not None:
                add_message(buffer, topic, msg)
                got = True
        return got

    sim = SimParameters(AsyncParameterClient(node, config["sim"]))
    law_shown, fresh = [None], [False]
    watcher = FirstBrowser(scene)
    finished = []   # the PlaybackStep of the finished run, once the task is done

    def finish():
        """The task is done: the page keeps the run, with a timeline, until the view stops."""
        start, end = buffer.start_time, buffer.latest_time
        playback = Playback(start, end, playing=False)
        playback.seek(end)   # the whole run drawn; Replay (or the slider) goes through it again
        scene.show_timeline(playback, f"the task is done: the run's {end - start:.2f} s with a "
                            "timeline; the controls are gone with the run's nodes")
        print(f"puma_view: the task is done; {scene.url} keeps showing the finished run with a "
              "timeline; Ctrl-C to stop", flush=True)
        # a browser that comes only now sees the run played from its start
        finished.append(PlaybackStep(scene, playback, buffer, config["window"],
                                     autoplay=not watcher.seen))

    def step():
        watcher.check()
        if finished:
            drain_away()
            finished[0]()
            return
        if done.is_set() and config["hold"] and buffer.start_time is not None:
            drain()   # what came before the done message
            finish()
            return
        if sim.poll():
            values = sim.values
            note = f"from {config['sim']}'s parameters"
            if values.get("robot") and values["robot"] != model.name:
                note += (f"; the simulator runs {values['robot']}, this view shows "
                         f"{model.name} (set the view's robot parameter)")
            scene.set_surfaces(surfaces_of(values, model), note)
        fresh[0] |= drain() or buffer.algorithms[-1:] != law_shown[0]
        if fresh[0] and scene.due():
            law_shown[0], fresh[0] = buffer.algorithms[-1:], False
            scene.render(buffer.frame(None, config["window"]))

    def loop():
        _loop(1.0 / config["rate_hz"], step, node.context.ok)

    return run_with_spinner(node, loop, on_exit=scene.close)


class SimParameters:
    """The running simulator's surface parameters, read through its parameter services once it
    is there: ``poll()`` (from the view's loop; never waits) is True once, when they came."""

    def __init__(self, client):
        self.client = client
        self.values = None
        self._pending = False
        self._next = 0.0
        self._reported = False

    def poll(self) -> bool:
        if self.values is not None:
            if self._reported:
                return False
            self._reported = True
            return True
        now = time.monotonic()
        if not self._pending and now >= self._next and self.client.services_are_ready():
            self._pending, self._next = True, now + SIM_POLL_PERIOD
            self.client.get_parameters(list(SIM_SURFACE_PARAMETERS)).add_done_callback(
                self._answer)
        return False

    def _answer(self, future):
        from rclpy.parameter import parameter_value_to_python

        self._pending = False
        result = future.result()
        if result is not None and len(result.values) == len(SIM_SURFACE_PARAMETERS):
            values = {name: parameter_value_to_python(value)
                      for name, value in zip(SIM_SURFACE_PARAMETERS, result.values)}
            self.values = {k: v for k, v in values.items() if v is not None}


RESET_TIMEOUT = 10.0   # s: the sim answers a reset at its next step


def main(args=None) -> int:
    from puma_force_control.ros_common import main_with_help

    argv = list(sys.argv if args is None else args)
    if main_with_help(argv, NODE_NAME, SUMMARY, VIEW_PARAMETERS):
        return 0
    try:
        bag, values = parse_bag_args(argv)
        if bag is not None:
            return run_bag(bag, bag_mode_config(values))
    except (ValueError, OSError) as exc:
        print(f"puma_view: {exc}", file=sys.stderr)
        return 1
    return run_live(argv)


if __name__ == "__main__":
    sys.exit(main())
