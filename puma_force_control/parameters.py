"""One parameter schema for every node, ROS-free (the role generate_parameter_library plays for
ros2_controllers).

A node's parameters are a tuple of ParameterSpec: name, default, description (with the unit),
bounds, allowed values, fixed size, element bounds, read-only. From it come the declarations
(ros_common.declare_parameters: descriptors with ranges, start-up values checked), the checks of
live changes, ``--help`` of every executable, the README's parameter tables (a test holds them
equal) and the in-process backend's defaults (tools.inprocess), so a default is written once.

A default may come from the robot's model file (``robot`` parameter, robots/): ``FromRobot``
names the model attribute; the node resolves it once the robot is known.
"""
import math
from dataclasses import dataclass
from typing import Callable, Optional

# Size limits of every list and string parameter (``ParameterSpec.max_length`` overrides): far
# above what any node takes (a joint list, the peers of lockstep_wait_for, a path: PATH_MAX is
# 4096 on Linux), low enough that an absurd value is refused at once instead of being worked
# through (800 000 names in lockstep_wait_for: as many subscriptions).
MAX_LIST_LENGTH = 1024
MAX_STRING_LENGTH = 4096
ROBOT_DESCRIPTION = "the robot's model file in config/ (puma560_thesis | xarm6 | panda, or a path)"


class ParameterError(ValueError):
    """A parameter value a node cannot run with (the message names the parameter)."""


@dataclass(frozen=True)
class FromRobot:
    """A default taken from the robot model: ``pick(model)``; ``text`` says which for --help."""

    text: str
    pick: Callable

    def __call__(self, model):
        value = self.pick(model)
        return [float(v) for v in value] if hasattr(value, "__len__") else float(value)


@dataclass(frozen=True)
class ParameterSpec:
    """A parameter: its type is the default's (bool, int, float, str, list of float or str)."""

    name: str
    default: object
    description: str
    low: Optional[float] = None        # numbers, and each element of a number list
    high: Optional[float] = None
    choices: tuple = ()                # allowed strings
    sizes: tuple = ()                  # allowed list lengths (empty: any); "dof": the robot's
    read_only: bool = False
    kind: str = ""                     # "float_list" / "str_list" where the default is empty
    max_length: Optional[int] = None   # longest list (values) or string (characters); None:
    #                                    MAX_LIST_LENGTH / MAX_STRING_LENGTH

    @property
    def type(self) -> str:
        if self.kind:
            return self.kind
        default = self.default
        if isinstance(default, FromRobot):
            return "float"
        if isinstance(default, bool):
            return "bool"
        if isinstance(default, int):
            return "int"
        if isinstance(default, float):
            return "float"
        if isinstance(default, str):
            return "str"
        if isinstance(default, (list, tuple)):
            return "str_list" if default and isinstance(default[0], str) else "float_list"
        raise TypeError(f"{self.name}: no parameter type for {default!r}")

    def resolved_default(self, model=None):
        if isinstance(self.default, FromRobot):
            if model is None:
                raise ValueError(f"{self.name}: its default comes from the robot model")
            return self.default(model)
        return list(self.default) if isinstance(self.default, tuple) else self.default

    def coerce(self, value):
        """A value as this parameter's type where that is lossless (a params file's 6 for a
        double, a tuple for a list); anything else unchanged, for ``check`` to refuse."""
        kind = self.type
        if kind == "float" and isinstance(value, int) and not isinstance(value, bool):
            return float(value)
        if kind == "float_list" and (isinstance(value, (list, tuple, bytes))
                                     or hasattr(value, "tolist")):
            # rclpy gives arrays as array.array; an empty one declared untyped as bytes
            values = list(value.tolist() if hasattr(value, "tolist") else value)
            return [float(v) if isinstance(v, int) and not isinstance(v, bool) else v
                    for v in values]
        if kind == "str_list" and isinstance(value, (list, tuple)):
            return list(value)
        return value

    def check(self, value, dof: Optional[int] = None) -> Optional[str]:
        """None if ``value`` (after ``coerce``) is acceptable, else why not."""
        kind = self.type
        if kind == "bool":
            return None if isinstance(value, bool) else f"must be true or false, got {value!r}"
        if kind == "int":
            if isinstance(value, bool) or not isinstance(value, int):
                return f"must be an integer, got {value!r}"
            return self._bounds(value)
        if kind == "float":
            if isinstance(value, bool) or not isinstance(value, float):
                return f"must be a number, got {value!r}"
            if math.isnan(value):
                return "must not be NaN"
            return self._bounds(value)
        if kind == "str":
            if not isinstance(value, str):
                return f"must be a string, got {value!r}"
            if self.too_long(value):
                return self.too_long(value)
            if self.choices and value not in self.choices:
                return f"{value!r} is not one of {', '.join(self.choices)}"
            return None
        if not isinstance(value, list):
            return f"must be a list, got {value!r:.200}"
        if self.too_long(value):
            return self.too_long(value)
        sizes = tuple(dof if s == "dof" else s for s in self.sizes)
        if sizes and None not in sizes and len(value) not in sizes:
            wanted = " or ".join(str(s) for s in sizes)
            return f"needs {wanted} values, got {len(value)}"
        for v in value:
            if kind == "str_list":
                if not isinstance(v, str):
                    return f"must be a list of strings, got {v!r}"
                if len(v) > MAX_STRING_LENGTH:
                    return (f"has a string of {len(v)} characters, the limit is "
                            f"{MAX_STRING_LENGTH}")
            elif isinstance(v, bool) or not isinstance(v, float) or not math.isfinite(v):
                return f"must be finite numbers, got {v!r}"
            elif self._bounds(v):
                return self._bounds(v)
        return None

    def too_long(self, value) -> Optional[str]:
        """Why a list or string is too long (its size and the limit), or None."""
        text = isinstance(value, str)
        limit = self.max_length or (MAX_STRING_LENGTH if text else MAX_LIST_LENGTH)
        if len(value) <= limit:
            return None
        return (f"is {len(value)} characters long, the limit is {limit}" if text else
                f"has {len(value)} values, the limit is {limit}")

    def _bounds(self, v) -> Optional[str]:
        low = -math.inf if self.low is None else self.low
        high = math.inf if self.high is None else self.high
        return None if low <= v <= high else f"{v} is outside [{low:g}, {high:g}]"

    def constraints(self) -> str:
        """The constraints in words (descriptor's additional_constraints, --help, README)."""
        parts = []
        if self.choices:
            parts.append("one of " + ", ".join(self.choices))
        if self.sizes:
            parts.append(" or ".join("one per joint" if s == "dof" else str(s)
                                     for s in self.sizes) + " values")
        if self.low is not None or self.high is not None:
            low = "-inf" if self.low is None else f"{self.low:g}"
            high = "inf" if self.high is None else f"{self.high:g}"
            parts.append(("each " if self.type.endswith("_list") else "") + f"in [{low}, {high}]")
        if self.read_only:
            parts.append("read-only")
        return "; ".join(parts)

    def default_text(self) -> str:
        if isinstance(self.default, FromRobot):
            return f"the robot's {self.default.text}"
        value = self.resolved_default()
        if isinstance(value, bool):
            return str(value).lower()
        if isinstance(value, str):
            return f'"{value}"'
        if isinstance(value, list):
            return "[" + ", ".join(f"{v:g}" if isinstance(v, float) else str(v)
                                   for v in value) + "]"
        return f"{value:g}" if isinstance(value, float) else str(value)


def robot_parameter() -> ParameterSpec:
    return ParameterSpec("robot", "puma560_thesis", ROBOT_DESCRIPTION, read_only=True)


def index(specs) -> dict:
    out = {}
    for spec in specs:
        if spec.name in out:
            raise ValueError(f"parameter {spec.name} declared twice")
        out[spec.name] = spec
    return out


def resolve(specs, values: dict, model=None, dof: Optional[int] = None) -> dict:
    """Every parameter's value: ``values`` (a params section, flat) over the defaults, each
    checked; ParameterError naming the first bad one or an unknown name."""
    by_name = index(specs)
    unknown = sorted(set(values) - set(by_name))
    if unknown:
        raise ParameterError(f"unknown parameter(s) {', '.join(unknown)}")
    config = {}
    for name, spec in by_name.items():
        value = spec.coerce(values[name]) if name in values else spec.resolved_default(model)
        reason = spec.check(value, dof)
        if reason:
            raise ParameterError(f"{name}: {reason} ({spec.description})")
        config[name] = value
    return config


def help_text(executable: str, summary: str, specs) -> str:
    """What ``<executable> --help`` prints: usage, then every parameter."""
    lines = [f"usage: {executable} [--ros-args -p NAME:=VALUE ... | --params-file FILE]", "",
             summary, "", "parameters:"]
    for spec in specs:
        lines.append(f"  {spec.name} ({spec.type}, default {spec.default_text()})")
        lines.append(f"      {spec.description}")
        constraints = spec.constraints()
        if constraints:
            lines.append(f"      {constraints}")
    return "\n".join(lines)


def markdown_table(specs) -> str:
    """The README's table of a node's parameters."""
    rows = ["| parameter | type | default | description |", "|---|---|---|---|"]
    for spec in specs:
        constraints = spec.constraints()
        text = spec.description + (f" ({constraints})" if constraints else "")
        rows.append(f"| `{spec.name}` | {spec.type} | {spec.default_text()} | "
                    f"{text.replace('|', '/')} |")
    return "\n".join(rows)


def wants_help(argv) -> bool:
    """-h / --help before any --ros-args: print the parameters, start no node."""
    args = list(argv or [])
    before = args[:args.index("--ros-args")] if "--ros-args" in args else args
    return any(a in ("-h", "--help") for a in before[1:] if a)
