"""config/controller_<law>.yaml, generated from the laws' gain specs (one source of truth).

Each file is a ros2 params file that starts force_controller with that law and its defaults, and
gives the trajectory node the settings the law's reference needs (ControlLaw.TASK_SETTINGS), every
value labelled ``thesis`` (with the thesis' words) or ``added here`` (with the reason). A scenario
is composed over it (puma_force_control.scenario), so the scenario's values override it. A test holds the
committed files equal to what this module writes:

    python -m puma_force_control.control.config --write   # regenerate config/controller_*.yaml
"""
import argparse
import sys

from puma_force_control.control import ALGORITHMS
from puma_force_control.control.base import INNER_LOOP_GAINS, THESIS
from puma_force_control.paths import config_dir


def _value(value) -> str:
    if isinstance(value, (tuple, list)):
        return "[" + ", ".join(_value(v) for v in value) + "]"
    return repr(float(value)) if isinstance(value, (int, float)) else repr(value)


def _label(spec) -> str:
    label = "thesis" if spec.origin == THESIS else "added here"
    return f"{label}: {spec.note}" if spec.note else label


def law_config(name: str) -> str:
    """The text of config/controller_<name>.yaml."""
    law = ALGORITHMS[name]
    doc = (law.__module__ and sys.modules[law.__module__].__doc__ or "").strip().splitlines()
    lines = [f"# force_controller with {name}: {doc[0] if doc else ''}",
             "# Generated from the law's gain specs (python -m puma_force_control.control.config "
             "--write);",
             "# each default is labelled: 'thesis' (its value in Dede 2003) or 'added here' (why).",
             "force_controller:", "  ros__parameters:", f"    algorithm: {name}", "    inner_loop:"]
    for key, spec in INNER_LOOP_GAINS.items():
        lines.append(f"      {key}: {_value(spec.default)}  # {_label(spec)}")
    lines.append(f"    {name}:")
    for key, spec in law.GAINS.items():
        if spec.per_axis:
            continue  # empty by default: the scalar gain on every axis
        lines.append(f"      {key}: {_value(spec.default)}  # {spec.description}; {_label(spec)}")
    lines += ["trajectory:", "  ros__parameters:"]
    for key, spec in law.TASK_SETTINGS.items():
        lines.append(f"    {key}: {_value(spec.default)}  # {spec.description}; {_label(spec)}")
    return "\n".join(lines) + "\n"


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--write", action="store_true", help="write config/controller_*.yaml")
    args = parser.parse_args(argv)
    for name in ALGORITHMS:
        text = law_config(name)
        if args.write:
            (config_dir() / f"controller_{name}.yaml").write_text(text)
        else:
            print(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
