"""puma_view's parameters (one ParameterSpec each), ROS-free; and the command line of its bag mode,
which starts no node: ``puma_view --bag DIR [--ros-args -p NAME:=VALUE ... --params-file F]``
reads the same parameters from the same arguments without rclpy."""
import yaml

from puma_force_control.parameters import ParameterSpec, resolve, robot_parameter

NODE_NAME = "puma_view"
SUMMARY = ("puma_view: a live 3D view of the run in the browser (viser): the arm from the robot's "
           "URDF posed by /joint_states, the sim's surfaces, the contact force as an arrow at the "
           "tip, the reference and the drawn path (coloured by the force), a live plot of the "
           "force against F_D and of the tip position error, and controls (the law, its gains, "
           "the sim's reset). `puma_view --bag DIR` plays a recorded bag into the same view with "
           "a timeline, no ROS graph needed.")
MAX_RATE_HZ = 30.0

VIEW_PARAMETERS = (
    robot_parameter(),
    ParameterSpec("port", 8080, "TCP port of the page (http://HOST:PORT); 0 = any free port",
                  0, 65535, read_only=True),
    ParameterSpec("host", "127.0.0.1", "address the page is served on (0.0.0.0: every "
                  "interface; safer: keep 127.0.0.1 and forward the port over SSH)",
                  read_only=True),
    ParameterSpec("allowed_origins", [], "page origins (http://name:port) whose websocket is "
                  "accepted besides the page's own on a loopback address (or on host); any "
                  "other browser page is refused", read_only=True, kind="str_list"),
    ParameterSpec("hold", True, "live: when /trajectory/done says the task is done, keep "
                  "serving the finished run with a timeline (as --bag does) until stopped",
                  read_only=True),
    ParameterSpec("rate_hz", MAX_RATE_HZ, "scene updates per second (the plots get a third "
                  "of them)", 1.0, MAX_RATE_HZ, read_only=True),
    ParameterSpec("window", 5.0, "length of the live plots' sliding window (s of sim time)", 0.5,
                  120.0, read_only=True),
    ParameterSpec("force_scale", 0.01, "length of the force arrow per newton (m/N)", 1e-4, 1.0,
                  read_only=True),
    ParameterSpec("force_colour_max", 30.0, "the force at the top of the drawn path's colour "
                  "scale (N); 0 N is at the bottom", 0.1, 1e4, read_only=True),
    ParameterSpec("controller", "/force_controller", "the controller node whose law and gains "
                  "the controls set", read_only=True),
    ParameterSpec("sim", "/puma_sim", "the simulator node whose surfaces are drawn and whose "
                  "~/reset the button calls", read_only=True),
)


def parse_bag_args(argv) -> tuple:
    """(bag directory or None, {parameter: value}) from ``argv`` (argv[0] the program): ``--bag
    DIR`` and, after ``--ros-args``, ``-p NAME:=VALUE`` (the value read as YAML, as ROS does) and
    ``--params-file FILE`` (its ``/**`` and ``puma_view`` sections). ValueError if malformed."""
    args = list(argv[1:])
    bag, values = None, {}
    ros = args.index("--ros-args") if "--ros-args" in args else len(args)
    plain, ros_args = args[:ros], args[ros + 1:]
    i = 0
    while i < len(plain):
        if plain[i] == "--bag" and i + 1 < len(plain):
            bag = plain[i + 1]
            i += 2
        elif plain[i].startswith("--bag="):
            bag = plain[i].split("=", 1)[1]
            i += 1
        else:
            raise ValueError(f"unexpected argument {plain[i]!r} (usage: puma_view [--bag DIR] "
                             "[--ros-args -p NAME:=VALUE ...])")
    i = 0
    while i < len(ros_args):
        flag = ros_args[i]
        if flag == "--":
            break
        if flag in ("-p", "--param", "--params-file") and i + 1 < len(ros_args):
            if flag == "--params-file":
                values.update(params_file_values(ros_args[i + 1]))
            else:
                name, sep, text = ros_args[i + 1].partition(":=")
                if not sep:
                    raise ValueError(f"-p {ros_args[i + 1]!r}: expected NAME:=VALUE")
                values[name] = yaml.safe_load(text) if text else ""
            i += 2
        else:
            i += 1   # other ROS arguments (remappings, log levels) mean nothing here
    return bag, values


def params_file_values(path) -> dict:
    """The view's values in a ros2 params file: its ``/**`` section, then ``puma_view``'s; only
    the view's parameters (``/**`` holds the other nodes' too, which a node ignores)."""
    with open(path, encoding="utf-8") as f:
        sections = yaml.safe_load(f) or {}
    known = {spec.name for spec in VIEW_PARAMETERS}
    out = {}
    for name in ("/**", NODE_NAME, "/" + NODE_NAME):
        section = sections.get(name) or {}
        out.update({k: v for k, v in (section.get("ros__parameters") or {}).items()
                    if k in known})
    return out


def bag_mode_config(values: dict) -> dict:
    """Every parameter's value in bag mode, ``values`` over the defaults, each checked
    (ParameterError names a bad or unknown one)."""
    return resolve(VIEW_PARAMETERS, values)
