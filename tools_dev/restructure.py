"""Issue 21's move: one folder per seam, every module to its seam, every reference rewritten.

    python tools_dev/restructure.py [--dry-run]     # from the repository's root, on a clean tree

Idempotent, and generic: the references are rewritten by the MAPPING below in every file git
tracks (not in a list of files), so it also moves a later tree whose new code uses the old paths.
What it does, in order:

1. creates each seam folder with an ``__init__.py`` holding its one-paragraph docstring (SEAMS);
2. ``git mv``s every module of MAPPING (old dotted path -> new dotted path; a package may become
   a module: ``robots`` -> ``robot.models``), then removes a package left empty (``tools``);
3. rewrites, in every tracked text file: ``from P import n`` where ``P.n`` is a moved module (split
   by target: ``from puma_force_control import geometry, plots`` becomes two imports); every
   dotted name (``import a.b``, ``from a.b import c``, ``python -m a.b``, entry points
   ``a.b:main``, patch targets, import-linter and ruff settings, docs); the short forms of two
   components or more (``tools.inprocess``, ``robots.puma.PumaModel``) in docs and docstrings;
   file paths (``puma_force_control/tools/claims.py``, ``tools/claims.py``); setup.py's
   ``packages=[...]`` (the packages the tree now has);
4. sorts the imports of the rewritten Python files (``ruff check --select I --fix``; no
   ``ruff format``), and prints what it moved and what it could not place (a module of an old
   folder that MAPPING does not name stays where it is, and is listed).
"""
import argparse
import ast
import re
import shutil
import subprocess
import sys
from pathlib import Path

PKG = "puma_force_control"

# old dotted path -> new dotted path (relative to the package). One line per module.
MAPPING = {
    # the robot: models, kinematics, dynamics, frames, URDF
    "robots": "robot.models",
    "robots.arm": "robot.arm",
    "robots.puma": "robot.puma",
    "robots.urdf": "robot.urdf",
    "robots.placement": "robot.placement",
    "model": "robot.puma_description",
    "kinematics": "robot.kinematics",
    "dynamics": "robot.dynamics",
    "tf_frames": "robot.tf_frames",
    # the laws: control/ with force sensing, input matching, the reference buffer they sample and
    # the stability theory
    "force_sensing": "control.force_sensing",
    "input_matching": "control.input_matching",
    "reference_buffer": "control.reference_buffer",
    "stability": "control.stability",
    # the tasks: references, surfaces and placement
    "trajectory": "tasks.trajectory",
    "trajectory_config": "tasks.trajectory_config",
    "geometry": "tasks.geometry",
    # configuration: the nodes' and laws' specs composed into files
    "controller_config": "configuration.controller_config",
    "control.config": "configuration.law_files",
    "parameters_doc": "configuration.parameters_doc",
    "scenario": "configuration.scenario",
    # the nodes: thin rclpy shells, their shared ROS plumbing, the container
    "ros_common": "nodes.ros_common",
    "tools.container": "nodes.container",
    # the experiments: campaign, engines, results log, analysis, claims, report, plots, maps
    "tools.experiment": "experiments.experiment",
    "tools.campaign": "experiments.campaign",
    "tools.engine": "experiments.engine",
    "tools.results_log": "experiments.results_log",
    "analysis": "experiments.analysis",
    "tools.claims": "experiments.claims",
    "tools.report": "experiments.report",
    "plots": "experiments.plots",
    "tools.stability_map": "experiments.stability_map",
    "tools.inprocess": "experiments.inprocess",
    "tools.run_data": "experiments.run_data",
    # the ROS tools: launcher, puma_ros, recorder, player
    "tools.launch": "ros_tools.launch",
    "tools.ros_cli": "ros_tools.ros_cli",
    "tools.recorder": "ros_tools.recorder",
    "tools.player": "ros_tools.player",
    "tools.robot_topics": "ros_tools.robot_topics",
    "tools.introspection": "ros_tools.introspection",
}
# packages emptied by the move (removed when nothing unmapped is left in them)
EMPTIED = ("tools", "robots")
# folders renamed as a whole in docs' paths
FOLDERS = {"robots": "robot", "tools": None}

SEAMS = {
    "robot": """The robot: one contract, RobotModel (models.py), and its implementations chosen by
a model file in config/ (puma.py: the thesis PUMA 560 with its analytic kinematics, its parameters
and generated URDF in puma_description.py; urdf.py: any URDF through Pinocchio), with dynamics,
TF frames and the task placement a model file gives. ROS-free; imports only the shared top-level
modules (paths, rotations).""",
    "tasks": """The tasks: the references the trajectory node streams (line, circle, discontinuous
circle; trajectory.py and its node's parameters, trajectory_config.py) and the thesis' surfaces and
contact defaults shared by the simulator and the tasks (geometry.py). ROS-free; imports the robot
seam and the shared top-level modules.""",
    "configuration": """Configuration: everything composed from the one parameter schema
(puma_force_control.parameters): the force_controller node's specs and builders
(controller_config.py), the per-law files config/controller_<law>.yaml (law_files.py), a task's
scenario composed with a law and a robot (scenario.py) and the generated parameter tables
(parameters_doc.py). ROS-free; imports the laws, the tasks, the view's specs, the robot and the
shared top-level modules.""",
    "experiments": """The experiments: a campaign's runs (campaign.py: RunSpec, RunResult, loading,
overrides, one run on either backend), the engines that run them (engine.py) and log them
(results_log.py), the in-process backend (inprocess.py), the data of a recorded run (run_data.py),
the metrics (analysis.py), the thesis' claims (claims.py), the report and its figures (report.py,
plots.py), the stability maps (stability_map.py) and the puma_experiment command (experiment.py).
Imports every seam below it (configuration, laws, tasks, robot), never the nodes, the ROS tools or
the view; runs the nodes only as processes (puma_launch).""",
    "ros_tools": """The ROS command-line tools: puma_launch (launch.py), puma_ros (ros_cli.py) with
its recorder and player, the robot's extra topics (robot_topics.py) and the graph introspection
they share. The top layer: may import every seam (the launcher's result line uses the
experiments' analysis); nothing imports it.""",
}

TEXT_SUFFIXES = {".py", ".md", ".txt", ".cfg", ".toml", ".yaml", ".yml", ".xml", ".urdf", ".ini",
                 ".json", ".sh", ".rst", ".in", ""}
SELF = Path(__file__).resolve()


def full(name: str) -> str:
    return f"{PKG}.{name}"


FULL = {full(old): full(new) for old, new in MAPPING.items()}
DOTTED = re.compile(r"(?<![\w.])" + re.escape(PKG) + r"(?:\.\w+)+")


def map_dotted(name: str) -> str:
    """The new name of a dotted name: its longest moved prefix replaced."""
    parts = name.split(".")
    for k in range(len(parts), 1, -1):
        prefix = ".".join(parts[:k])
        if prefix in FULL:
            return ".".join([FULL[prefix]] + parts[k:])
    return name


def _short_pattern():
    # two components or more, as docs and docstrings write them (tools.inprocess): not inside a
    # longer dotted name or a path
    shorts = sorted((old for old in MAPPING if "." in old), key=len, reverse=True)
    return re.compile(r"(?<![\w./])(" + "|".join(re.escape(s) for s in shorts) + r")(?![\w])")


SHORT = _short_pattern()


def _path_of(dotted: str, root: Path, package: bool) -> str:
    rel = dotted.replace(".", "/")
    return rel + ("/__init__.py" if package else ".py")


def path_map(root: Path) -> dict:
    """'puma_force_control/tools/claims.py' -> 'puma_force_control/experiments/claims.py'."""
    out = {}
    for old, new in MAPPING.items():
        old_is_package = (root / PKG / old.replace(".", "/") / "__init__.py").exists() or old in EMPTIED
        out[f"{PKG}/{_path_of(old, root, old_is_package)}"] = f"{PKG}/{_path_of(new, root, False)}"
    for old, new in FOLDERS.items():
        if new:
            out[f"{PKG}/{old}/"] = f"{PKG}/{new}/"
    # paths within the package, as docs write them (tools/recorder.py): two components or more
    for old, new in list(out.items()):
        short = old[len(PKG) + 1:]
        if "/" in short.rstrip("/") and not short.endswith("/__init__.py"):
            out[short] = new[len(PKG) + 1:]
    return out


def rewrite_import_froms(text: str) -> str:
    """``from P import a, b`` where some ``P.a`` is a moved module: one import per target."""
    try:
        tree = ast.parse(text)
    except SyntaxError:
        return text
    lines = text.splitlines(keepends=True)
    edits = []
    for node in ast.walk(tree):
        if not (isinstance(node, ast.ImportFrom) and node.module and node.level == 0
                and (node.module == PKG or node.module.startswith(PKG + "."))):
            continue
        if not any(f"{node.module}.{a.name}" in FULL for a in node.names):
            continue   # the dotted rewrite handles it
        groups = {}
        for alias in node.names:
            moved = FULL.get(f"{node.module}.{alias.name}")
            if moved:
                parent, leaf = moved.rsplit(".", 1)
                bound = alias.asname or alias.name
                groups.setdefault(parent, []).append(leaf if bound == leaf else f"{leaf} as {bound}")
            else:
                bound = f"{alias.name} as {alias.asname}" if alias.asname else alias.name
                groups.setdefault(map_dotted(node.module), []).append(bound)
        first, last = node.lineno - 1, node.end_lineno - 1
        original = "".join(lines[first:last + 1])
        comment = re.findall(r"#[^\n]*", original)
        indent = " " * node.col_offset
        new = [f"{indent}from {parent} import {', '.join(names)}" for parent, names in groups.items()]
        if comment:
            new[0] += "  " + comment[0]
        edits.append((first, last, "\n".join(new) + "\n"))
    for first, last, new in sorted(edits, reverse=True):
        lines[first:last + 1] = [new]
    return "".join(lines)


FROM_LINE = re.compile(r"(?m)^([ \t]*)from (" + re.escape(PKG) + r"(?:\.\w+)*) import ([\w ,]+?)[ \t]*$")


def _split_from_line(match) -> str:
    """The one-line form of rewrite_import_froms, for imports in strings and docs."""
    indent, module, names = match.group(1), match.group(2), match.group(3)
    aliases = [n.strip() for n in names.split(",") if n.strip()]
    if not any(f"{module}.{a.split(' as ')[0].strip()}" in FULL for a in aliases):
        return match.group(0)
    groups = {}
    for alias in aliases:
        name, _, bound = (part.strip() for part in alias.partition(" as "))
        moved = FULL.get(f"{module}.{name}")
        if moved:
            parent, leaf = moved.rsplit(".", 1)
            bound = bound or name
            groups.setdefault(parent, []).append(leaf if bound == leaf else f"{leaf} as {bound}")
        else:
            groups.setdefault(map_dotted(module), []).append(alias)
    return "\n".join(f"{indent}from {parent} import {', '.join(names)}"
                     for parent, names in groups.items())


def rewrite_text(text: str, paths: dict, python: bool) -> str:
    if python:
        text = rewrite_import_froms(text)
    text = FROM_LINE.sub(_split_from_line, text)
    text = DOTTED.sub(lambda m: map_dotted(m.group(0)), text)
    text = SHORT.sub(lambda m: MAPPING[m.group(1)], text)
    for old in sorted(paths, key=len, reverse=True):
        text = re.sub(r"(?<![\w/])" + re.escape(old), paths[old], text)
    return text


def packages(root: Path) -> list:
    found = [".".join(p.parent.relative_to(root).parts) for p in root.glob(f"{PKG}/**/__init__.py")]
    found += [".".join(p.parent.relative_to(root).parts) for p in root.glob("puma_sim/**/__init__.py")]
    return sorted(found, key=lambda n: (n.split(".")[0] != PKG, n))


def rewrite_setup_packages(root: Path):
    setup = root / "setup.py"
    text = setup.read_text(encoding="utf-8")
    match = re.search(r"( *)packages=\[\n(.*?)\n\1\],", text, re.S)
    if not match:
        return
    indent = match.group(1)
    body = "\n".join(f'{indent}    "{name}",' for name in packages(root))
    setup.write_text(text[:match.start()] + f"{indent}packages=[\n{body}\n{indent}]," + text[match.end():],
                     encoding="utf-8")


def git(root, *args, check=True):
    return subprocess.run(["git", *args], cwd=root, check=check, capture_output=True, text=True)


def move_modules(root: Path, dry_run: bool) -> list:
    moved = []
    for seam, doc in SEAMS.items():
        init = root / PKG / seam / "__init__.py"
        if not init.exists():
            moved.append(f"create {init.relative_to(root)}")
            if not dry_run:
                init.parent.mkdir(parents=True, exist_ok=True)
                init.write_text(f'"""{doc}\n"""\n', encoding="utf-8")
                git(root, "add", str(init))
    for old, new in MAPPING.items():
        base = root / PKG / old.replace(".", "/")
        source = base / "__init__.py" if base.is_dir() else base.with_suffix(".py")
        target = (root / PKG / new.replace(".", "/")).with_suffix(".py")
        if not source.exists():
            continue   # moved already (or never there)
        if target.exists():
            sys.exit(f"restructure: both {source} and {target} exist")
        moved.append(f"git mv {source.relative_to(root)} {target.relative_to(root)}")
        if not dry_run:
            target.parent.mkdir(parents=True, exist_ok=True)
            git(root, "mv", str(source), str(target))
    return moved


def remove_emptied(root: Path, dry_run: bool) -> list:
    left = []
    for old in EMPTIED:
        folder = root / PKG / old
        if not folder.is_dir():
            continue
        modules = [p for p in folder.glob("*.py") if p.name != "__init__.py"]
        if modules:
            left += [str(p.relative_to(root)) for p in modules]
            continue
        init = folder / "__init__.py"
        if init.exists() and not dry_run:
            git(root, "rm", "-q", str(init))
        if not dry_run:
            for cache in folder.glob("__pycache__/*"):
                cache.unlink()
            for sub in (folder / "__pycache__", folder):
                if sub.is_dir() and not any(sub.iterdir()):
                    sub.rmdir()
    return left


def tracked_text_files(root: Path) -> list:
    files = []
    for name in git(root, "ls-files").stdout.splitlines():
        path = root / name
        if path.resolve() == SELF or not path.is_file() or path.suffix not in TEXT_SUFFIXES:
            continue
        files.append(path)
    return files


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--dry-run", action="store_true", help="print the moves, change nothing")
    parser.add_argument("--root", default=".", help="the repository (default: here)")
    args = parser.parse_args(argv)
    root = Path(args.root).resolve()
    paths = path_map(root)   # before the move: which old names were packages
    for line in move_modules(root, args.dry_run):
        print(line)
    left = remove_emptied(root, args.dry_run)
    if args.dry_run:
        return 0
    rewritten = []
    for path in tracked_text_files(root):
        try:
            text = path.read_text(encoding="utf-8")
        except UnicodeDecodeError:
            continue
        new = rewrite_text(text, paths, path.suffix == ".py")
        if new != text:
            path.write_text(new, encoding="utf-8")
            rewritten.append(path)
    rewrite_setup_packages(root)
    python = [str(p) for p in rewritten if p.suffix == ".py"]
    if python:
        beside = Path(sys.executable).parent / "ruff"
        ruff = str(beside) if beside.exists() else shutil.which("ruff")
        if ruff:
            subprocess.run([ruff, "check", "--select", "I", "--fix", "--quiet", *python], cwd=root,
                           check=False)
        else:
            print("ruff not found: the imports are not sorted (run `ruff check --select I --fix`)")
    git(root, "add", "-A", *[str(p) for p in rewritten], "setup.py")
    print(f"rewrote references in {len(rewritten)} file(s)")
    if left:
        print("not in MAPPING, left where they are:", *left, sep="\n  ")
    return 0


if __name__ == "__main__":
    sys.exit(main())
