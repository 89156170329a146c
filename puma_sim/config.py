"""puma_sim's parameters (one ParameterSpec each) and the SimWorld they build, ROS-free: the node
and the in-process backend (tools.inprocess) build the same world from the same values.

The surfaces go where the robot's model file places the tasks (its ``task`` section): wall_x,
centre_y, centre_z and seam_y default to it, and the trajectory node takes the same defaults
from the same file, so the two cannot disagree unless a scenario sets one of them on one node
only (set them in the params file's ``/**`` section, which every node reads).
"""
from puma_force_control import geometry
from puma_force_control.parameters import FromRobot, ParameterError, ParameterSpec, robot_parameter
from puma_sim.world import (
    PHYSICS_SUBSTEPS,
    ContactParameters,
    SensorParameters,
    SimWorld,
    steps_per_control,
)

MODES = ("lockstep", "realtime")
PUBLISHED_TOPICS = ("/clock", "/ft_sensor/wrench", "/contact/wrench", "/tip_pose", "/joint_states")
SUMMARY = ("puma_sim: the PyBullet world of the robot and its surfaces; publishes /joint_states, "
           "/ft_sensor/wrench, /contact/wrench, /tip_pose and /clock, takes "
           "/effort_controller/commands (one torque per joint, N m).")


def _placement(field):
    return FromRobot(f"task.{field} (model file)", lambda model: getattr(model.task, field))


SIM_PARAMETERS = (
    robot_parameter(),
    ParameterSpec("mode", "realtime", "lockstep (deterministic, as fast as the loop allows) | "
                  "realtime", choices=MODES, read_only=True),
    ParameterSpec("rate_hz", 1000.0, "step rate (Hz): the grid of the states' stamps; the "
                  "control period is a whole number of steps", 10.0, 10000.0,
                  read_only=True),
    ParameterSpec("physics_substeps", PHYSICS_SUBSTEPS, "PyBullet integration steps per step of 1/rate_hz (the "
                  "physics substep is 1 / (rate_hz physics_substeps)); the default is the "
                  "convergence study's choice (docs/convergence.md)", 1, 1000, read_only=True),
    ParameterSpec("clock_rate_hz", 100.0, "/clock publishing rate (Hz); rate_hz must be a whole "
                  "multiple of it", 0.1, 10000.0, read_only=True),
    ParameterSpec("control_period", 0.0, "the controller's sample time (s): the state is "
                  "published and a command taken once per period, the torque held in between "
                  "(zero-order hold); a whole number of physics steps; 0 = every step (1/rate_hz)",
                  0.0, 1.0, read_only=True),
    ParameterSpec("duration", 0.0, "stop after this much sim time and exit 0 (s); 0 = run until "
                  "SIGINT", 0.0, 1e9, read_only=True),
    ParameterSpec("gui", False, "open the PyBullet window (surfaces and a contact trace)",
                  read_only=True),
    ParameterSpec("initial_joint_positions",
                  FromRobot("start pose (model file: start)", lambda m: m.initial_joint_positions),
                  "start and reset pose (rad, one per joint)", sizes=("dof",), read_only=True,
                  kind="float_list"),
    ParameterSpec("surface", "planar", "none | planar (the wall x = wall_x) | discontinuous (wall "
                  "+ corner wall y = seam_y) | planar_slot (the wall with a 3 cm through-slot)",
                  choices=geometry.SURFACES, read_only=True),
    ParameterSpec("wall_x", _placement("wall_x"), "position of the wall along u1 (m)", -2.0, 2.0,
                  read_only=True),
    ParameterSpec("centre_y", _placement("centre_y"), "the surfaces' centre along u2 (m), where "
                  "the tasks' paths are centred", -2.0, 2.0, read_only=True),
    ParameterSpec("centre_z", _placement("centre_z"), "the surfaces' centre along u3 (m)", -2.0,
                  2.0, read_only=True),
    ParameterSpec("seam_y", _placement("seam_y"), "discontinuous surface: the corner wall's "
                  "plane y = seam_y (m)", -2.0, 2.0, read_only=True),
    ParameterSpec("sensor_stiffness", geometry.SENSOR_STIFFNESS, "k_S of eq. 4.16 (N/m)", 1e-3,
                  1e12, read_only=True),
    ParameterSpec("environment_stiffness", geometry.ENVIRONMENT_STIFFNESS,
                  "k_E of eq. 4.16 (N/m)", 1e-3, 1e12, read_only=True),
    ParameterSpec("contact_damping", 0.0, "damping on the interference rate (N s/m)", 0.0, 1e9,
                  read_only=True),
    ParameterSpec("friction_coefficient", 0.0, "Coulomb friction coefficient (the thesis has "
                  "none)", 0.0, 10.0, read_only=True),
    ParameterSpec("ft_noise_std", 0.0, "Gaussian noise of the F/T reading, per component (N, "
                  "N m)", 0.0, 1e3, read_only=True),
    ParameterSpec("ft_lowpass_hz", 0.0, "first-order low-pass of the F/T reading (Hz); 0 = off",
                  0.0, 1e5, read_only=True),
    ParameterSpec("ft_noise_seed", 0, "seed of the F/T noise (a seeded run is reproducible)", 0,
                  2 ** 31 - 1, read_only=True),
    ParameterSpec("ft_bias", [0.0] * 6, "constant offset of the F/T reading (fx, fy, fz in N, "
                  "tx, ty, tz in N m, sensor frame), as a real sensor's after mounting; the "
                  "thesis' sensor has none", -1e4, 1e4, sizes=(6,), read_only=True, kind="float_list"),
    ParameterSpec("ft_drift_rate", [0.0] * 6, "linear drift of that offset (N/s, N m/s per "
                  "component, sensor frame): offset(t) = ft_bias + ft_drift_rate t", -1e3, 1e3,
                  sizes=(6,),
                  read_only=True, kind="float_list"),
    ParameterSpec("torque_limits",
                  FromRobot("torque limits (model file: torque_limits)", lambda m: m.torque_limits),
                  "commands are clamped to +- these (N m, one per joint)", 0.0, 1e6,
                  sizes=("dof",), read_only=True, kind="float_list"),
    ParameterSpec("command_timeout", 0.02, "realtime: sim time without a fresh command before "
                  "the watchdog holds the arm (s)", 1e-4, 1e3, read_only=True),
    ParameterSpec("max_contact_force", 200.0, "the simulator's bound on |F| (N): from 90 % of "
                  "it (or with stale commands) it holds the arm and backs off along the surface "
                  "normal to 80 % (puma_sim/force_guard.py); a run above it is reported; 0 = no "
                  "bound", 0.0, 1e6, read_only=True),
    ParameterSpec("allowed_command_publishers", [], "nodes whose /effort_controller/commands "
                  "are taken besides the controller's (the one of the lockstep handshake, else the "
                  "first to send): others are refused and named", read_only=True, kind="str_list"),
    ParameterSpec("accept_any_command_publisher", False, "take /effort_controller/commands "
                  "from any publisher on the domain (off: only the controller's and "
                  "allowed_command_publishers')", read_only=True),
    ParameterSpec("thread_priority", 0, "SCHED_FIFO priority of the physics loop and the "
                  "process's other threads, the middleware's (1-99, needs CAP_SYS_NICE or an "
                  "rtprio limit); 0 = normal scheduling", 0, 99, read_only=True),
    ParameterSpec("lockstep_timeout", 1.0, "lockstep: wall time without an answer before "
                  "reporting it (s)", 1e-3, 1e3, read_only=True),
    ParameterSpec("lockstep_wait_for", [], "publish state 0 only once these nodes are ready "
                  "(their latched ~/ready names their subscriptions; those on this node's topics "
                  "must be matched), e.g. force_controller, trajectory, recorder; in realtime too "
                  "(its clock starts then)",
                  read_only=True, kind="str_list"),
)


def parse_wait_for(entries) -> list:
    """['force_controller', '/ns/node', ...] -> absolute node names (empty entries dropped)."""
    out = []
    for entry in entries:
        entry = entry.strip()
        if not entry:
            continue
        if "=" in entry or entry.rstrip("/") in PUBLISHED_TOPICS:
            raise ParameterError(
                f"lockstep_wait_for entry {entry!r}: it names the nodes to wait for (e.g. "
                "force_controller, trajectory), which announce themselves on their ~/ready; "
                "the subscriber counts 'topic=count' are gone")
        out.append(entry if entry.startswith("/") else "/" + entry)
    return out


def check_config(config: dict) -> dict:
    """The checks across parameters; returns the config with derived values (clock_every, the
    parsed lockstep_wait_for). ParameterError names what is wrong."""
    config = dict(config)
    config["lockstep_wait_for"] = parse_wait_for(config["lockstep_wait_for"])
    ratio = config["rate_hz"] / config["clock_rate_hz"]
    if round(ratio) < 1 or abs(ratio - round(ratio)) > 1e-9 * ratio:
        raise ParameterError(f"clock_rate_hz {config['clock_rate_hz']:g} must divide rate_hz "
                             f"{config['rate_hz']:g} (e.g. {config['rate_hz'] / 10:g})")
    config["clock_every"] = round(ratio)
    try:
        steps = steps_per_control(config["control_period"], config["rate_hz"])
    except ValueError as exc:
        raise ParameterError(str(exc)) from exc
    if config["mode"] == "realtime" and config["command_timeout"] < steps / config["rate_hz"]:
        raise ParameterError(f"command_timeout {config['command_timeout']:g} s is shorter than "
                             f"control_period {steps / config['rate_hz']:g} s")
    if not all(v > 0.0 for v in config["torque_limits"]):
        raise ParameterError(f"torque_limits must be positive, got {config['torque_limits']}")
    return config


def placement(config: dict) -> geometry.TaskPlacement:
    return geometry.TaskPlacement(wall_x=config["wall_x"], centre_y=config["centre_y"],
                                  centre_z=config["centre_z"], seam_y=config["seam_y"])


def make_world(config: dict, model) -> SimWorld:
    """The world of a full config (every SIM_PARAMETERS value) for ``model``."""
    try:
        surfaces = geometry.surfaces_for(config["surface"], placement(config))
        contact = ContactParameters(
            sensor_stiffness=config["sensor_stiffness"],
            environment_stiffness=config["environment_stiffness"],
            damping=config["contact_damping"],
            friction_coefficient=config["friction_coefficient"])
        sensor = SensorParameters(noise_std=config["ft_noise_std"],
                                  lowpass_hz=config["ft_lowpass_hz"],
                                  seed=config["ft_noise_seed"], bias=config["ft_bias"],
                                  drift_rate=config["ft_drift_rate"])
        return SimWorld(model, rate_hz=config["rate_hz"],
                        control_period=config["control_period"] or None,
                        physics_substeps=config["physics_substeps"], surfaces=surfaces,
                        contact=contact, sensor=sensor, torque_limits=config["torque_limits"],
                        initial_joint_positions=config["initial_joint_positions"],
                        gui=config["gui"])
    except ValueError as exc:
        raise ParameterError(str(exc)) from exc

