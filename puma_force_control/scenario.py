"""Scenario files: one standard ros2 params file per task, the law and the robot chosen on top
(ROS-free; puma_launch, puma_experiment and the in-process backend all compose through here).

    scenarios/circle.yaml   sections puma_sim, force_controller, trajectory (and /** for all);
                            optionally recorder and puma_view (for --record and --view)

``compose(raw, algorithm, robot)`` gives the params file a run uses:

1. the law: ``algorithm`` (else the file's force_controller.algorithm, else admittance); its
   config/controller_<law>.yaml (generated from the law's specs: its gains and the trajectory
   settings its reference needs, e.g. the path behind the wall) goes beneath the file's values;
2. the robot: ``robot`` (else the file's) goes into the ``/**`` section, which every node reads,
   so the simulator, the controller and the trajectory node cannot run different robots.

Every parameter name is checked against the nodes' specs (a typo is refused with the closest
name), since a ROS node silently ignores a parameter it does not declare, and so is the size of
every list and string (parameters.MAX_LIST_LENGTH, MAX_STRING_LENGTH). A scenario file larger than
MAX_SCENARIO_BYTES is refused before it is parsed.
"""
import copy
import difflib
import functools
import os
from pathlib import PurePosixPath

import yaml

from puma_force_control.paths import config_dir, config_file

NODES = ("puma_sim", "force_controller", "trajectory")
RECORDER = "recorder"
VIEW = "puma_view"          # puma_launch --view's node; its section is optional
OPTIONAL = (RECORDER, VIEW)
WILDCARD = "/**"  # a ros2 params file's section for every node
DEFAULT_ALGORITHM = "admittance"
STANDARD_PARAMETERS = ("use_sim_time",)   # every rclpy node has it; no spec lists it
# the largest scenario file read (bytes): ~100 times the largest real one; a bigger one is refused
# before it is parsed (PyYAML takes about a minute for 12 MB)
MAX_SCENARIO_BYTES = 1 << 20


def read_yaml(path):
    """A scenario (or params) file's YAML content; ValueError for a file above
    MAX_SCENARIO_BYTES, naming its size and the limit."""
    size = os.path.getsize(path)
    if size > MAX_SCENARIO_BYTES:
        raise ValueError(f"{path}: {size} bytes, the limit of a scenario file is "
                         f"{MAX_SCENARIO_BYTES} (scenario.MAX_SCENARIO_BYTES)")
    with open(path, encoding="utf-8") as f:
        return yaml.safe_load(f) or {}


def task_and_law(name):
    """('scenarios/<task>.yaml', law) for a name of the form ``scenarios/<task>_<law>.yaml``
    (a task's scenario with the law chosen, as the scenario files were once named per law), else
    None."""
    from puma_force_control.control.registry import BUILTIN_LAWS
    from puma_force_control.trajectory import TASKS

    path = PurePosixPath(str(name))
    for task in sorted(TASKS, key=len, reverse=True):   # discontinuous_circle before circle
        prefix = f"{task}_"
        if path.suffix == ".yaml" and path.stem.startswith(prefix) \
                and path.stem[len(prefix):] in BUILTIN_LAWS:
            return str(path.with_name(f"{task}.yaml")), path.stem[len(prefix):]
    return None


def check_sections(sections, source) -> dict:
    """The sections of a scenario, {node: section}, or ValueError naming a bad one."""
    if not isinstance(sections, dict):
        raise ValueError(f"{source}: expected node sections (puma_sim: ..., force_controller: "
                         f"...), got {type(sections).__name__}")
    known = (*NODES, *OPTIONAL)
    for name, section in sections.items():
        node = str(name).lstrip("/") if name != WILDCARD else name
        if node not in known and name != WILDCARD:
            close = difflib.get_close_matches(str(node), known, n=1)
            hint = f" (did you mean {close[0]}?)" if close else ""
            raise ValueError(f"{source}: section {name!r} names no node of a scenario{hint}: "
                             f"expected {', '.join(known)} or {WILDCARD}")
        parameters = section.get("ros__parameters") if isinstance(section, dict) else None
        if not isinstance(parameters, dict):
            got = "null" if section is None else repr(section)[:60]
            raise ValueError(f"{source}: section {name!r} must be a mapping with "
                             f"ros__parameters (a mapping of parameters), got {got}")
    missing = [name for name in NODES if not any(str(k).lstrip("/") == name for k in sections)]
    if missing:
        raise ValueError(f"{source}: no section for {', '.join(missing)}")
    return {str(k).lstrip("/") if k != WILDCARD else k: v for k, v in sections.items()}


def load(name) -> dict:
    """A scenario file's content (a path, or a name under config/ such as
    ``scenarios/line.yaml``)."""
    path = config_file(name)
    return check_sections(read_yaml(path), path)


def flatten(section, prefix="") -> dict:
    """A ros2 params section with nested dicts -> {'inner_loop.wn': 50.0, ...}."""
    out = {}
    for key, value in (section or {}).items():
        name = f"{prefix}{key}"
        if isinstance(value, dict):
            out.update(flatten(value, name + "."))
        else:
            out[name] = value
    return out


def _parameters(raw, node) -> dict:
    return flatten((raw.get(node) or {}).get("ros__parameters"))


def algorithm_of(raw) -> str:
    return _parameters(raw, "force_controller").get("algorithm", DEFAULT_ALGORITHM)


def law_file(algorithm):
    """config/controller_<algorithm>.yaml, or None for a law without one (a plugin's)."""
    path = config_dir() / f"controller_{algorithm}.yaml"
    return path if path.is_file() else None


@functools.lru_cache(maxsize=64)
def _law_sections(path: str, mtime_ns: int) -> dict:
    """A law file's YAML, parsed once per version of the file (a campaign composes each of its
    runs' params several times: parsing them again was a fifth of a resumed report's time)."""
    with open(path, encoding="utf-8") as f:
        return yaml.safe_load(f) or {}


def compose(raw: dict, algorithm=None, robot=None, source="scenario") -> dict:
    """The params file a run uses (module docstring); ``raw`` is not changed."""
    out = check_sections(copy.deepcopy(raw), source)
    algorithm = algorithm or algorithm_of(out)
    path = law_file(algorithm)
    if path is not None:
        law = copy.deepcopy(_law_sections(str(path), path.stat().st_mtime_ns))
        for node, section in law.items():
            below = flatten(section.get("ros__parameters"))
            above = _parameters(out, node)
            out.setdefault(node, {})["ros__parameters"] = {**below, **above}
    controller = out["force_controller"].setdefault("ros__parameters", {})
    controller["algorithm"] = algorithm
    robot = robot or robot_of(out, source)
    if robot:
        out.setdefault(WILDCARD, {}).setdefault("ros__parameters", {})["robot"] = robot
        for node in (*NODES, *OPTIONAL):  # a node's own value would beat the wildcard
            if node in out:
                out[node]["ros__parameters"].pop("robot", None)
    check_names(out, source)
    return out


def robot_of(raw: dict, source="scenario"):
    """The robot a params file names (in /** or in node sections: one), or None (the default)."""
    names = {_parameters(raw, node).get("robot") for node in (*NODES, WILDCARD, *OPTIONAL)}
    names.discard(None)
    if len(names) > 1:
        raise ValueError(f"{source}: the nodes name different robots ({', '.join(sorted(names))})"
                         ": set robot once, in the /** section or with --robot")
    return names.pop() if names else None


def node_parameters(raw: dict) -> dict:
    """{node: flat parameters} as each node reads a params file: the ``/**`` values it declares,
    then its own section's."""
    specs = node_specs()
    common = _parameters(raw, WILDCARD)
    out = {}
    for node in NODES:
        names = {spec.name for spec in specs[node]}
        out[node] = {**{k: v for k, v in common.items() if k in names},
                     **_parameters(raw, node)}
    return out


def node_specs() -> dict:
    """{node: its ParameterSpecs} (imported here: puma_sim's pulls in the physics engine)."""
    from puma_force_control.controller_config import controller_parameters
    from puma_force_control.trajectory_config import TRAJECTORY_PARAMETERS
    from puma_force_control.view.config import VIEW_PARAMETERS
    from puma_sim.config import SIM_PARAMETERS
    return {"puma_sim": SIM_PARAMETERS, "force_controller": controller_parameters(),
            "trajectory": TRAJECTORY_PARAMETERS, VIEW: VIEW_PARAMETERS}


def check_names(raw: dict, source="scenario"):
    """ValueError for a parameter no node declares (with the closest declared name)."""
    specs = node_specs()
    every = set(STANDARD_PARAMETERS).union(*({s.name for s in v} for v in specs.values()))
    for node in (*NODES, VIEW, WILDCARD):
        names = every if node == WILDCARD else \
            {s.name for s in specs[node]} | set(STANDARD_PARAMETERS)
        for name, value in _parameters(raw, node).items():
            if name not in names:
                close = difflib.get_close_matches(name, names, n=1)
                hint = f" (did you mean {close[0]}?)" if close else ""
                raise ValueError(f"{source}: {node} has no parameter {name!r}{hint}; "
                                 f"`{node if node != WILDCARD else 'puma_sim'} --help` lists them")
            for spec in (s for v in specs.values() for s in v if s.name == name):
                if isinstance(value, (list, str)) and spec.too_long(value):
                    raise ValueError(f"{source}: {node}'s {name} {spec.too_long(value)}")
