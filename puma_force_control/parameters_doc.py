"""The README's parameter tables, generated from the nodes' specs (parameters.py); a test holds
the README equal to them.

    python -m puma_force_control.parameters_doc           # print the tables
    python -m puma_force_control.parameters_doc --write   # update README.md between its markers
"""
import argparse
import re
import sys
from pathlib import Path

from puma_force_control.control import ALGORITHMS
from puma_force_control.parameters import markdown_table
from puma_force_control.scenario import node_specs
from puma_force_control.view.config import VIEW_PARAMETERS

# a marker pair and what is between them (nothing, or a table and its newline)
MARKER = re.compile(r"(<!-- parameters: (\w+) -->\n)((?:(?!<!--).)*?)(<!-- /parameters -->)", re.S)


def _is_gain(spec) -> bool:
    return spec.name.split(".", 1)[0] in ALGORITHMS


def tables() -> dict:
    """{marker name: table}: each node's parameters, the controller's law gains apart."""
    specs = node_specs()
    controller = specs["force_controller"]
    return {"puma_sim": markdown_table(specs["puma_sim"]),
            "force_controller": markdown_table([s for s in controller if not _is_gain(s)]),
            "force_controller_gains": markdown_table([s for s in controller if _is_gain(s)]),
            "trajectory": markdown_table(specs["trajectory"]),
            "puma_view": markdown_table(VIEW_PARAMETERS)}


def update(text: str) -> str:
    generated = tables()
    return MARKER.sub(lambda m: m.group(1) + generated[m.group(2)] + "\n" + m.group(4), text)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--write", action="store_true", help="update README.md in place")
    args = parser.parse_args(argv)
    if not args.write:
        for name, table in tables().items():
            print(f"<!-- parameters: {name} -->\n{table}\n<!-- /parameters -->\n")
        return 0
    readme = Path(__file__).resolve().parent.parent / "README.md"
    readme.write_text(update(readme.read_text()))
    return 0


if __name__ == "__main__":
    sys.exit(main())
