"""ament_python package that also installs with plain pip.

* ``colcon build`` uses setup.cfg to lay the console scripts under lib/puma_force_control/,
  which is where ``ros2 run puma_force_control <node>`` looks.
* ``pip install .`` puts the console scripts on PATH (bin/) and, as data files, small wrapper
  scripts under <prefix>/lib/puma_force_control/ plus the ament index marker, so the ament index
  of the venv serves ``ros2 run`` as well.
"""
import os
import sys
from glob import glob

from setuptools import setup

PACKAGE = "puma_force_control"


def _registered_laws():
    """The law names of puma_force_control/control/registry.py, read without importing the
    package (its dependencies need not be installed while setup.py runs)."""
    namespace = {}
    path = os.path.join(os.path.dirname(os.path.abspath(__file__)), PACKAGE, "control", "registry.py")
    with open(path, encoding="utf-8") as f:
        exec(compile(f.read(), path, "exec"), namespace)  # imports only importlib
    return list(namespace["BUILTIN_LAWS"])


# name -> "module:function"; one entry per executable (ros2 run name == console script name).
EXECUTABLES = {
    "puma_sim": "puma_sim.node:main",
    "force_controller": "puma_force_control.nodes.force_controller:main",
    # one per law: the same node starting with it (force_controller.__getattr__)
    **{f"{law}_controller": f"puma_force_control.nodes.force_controller:main_{law}"
       for law in _registered_laws()},
    "trajectory": "puma_force_control.nodes.trajectory:main",
    "puma_container": "puma_force_control.tools.container:main",
    "puma_view": "puma_force_control.nodes.view:main",
    "puma_launch": "puma_force_control.tools.launch:main",
    "puma_ros": "puma_force_control.tools.ros_cli:main",
    "puma_experiment": "puma_force_control.tools.experiment:main",
    "puma_model_info": "puma_force_control.model:main",
}


def _wrapper_scripts():
    """lib/<pkg>/<exe> wrappers for wheel builds (pip); colcon lays its own console scripts there.

    Each one hands over to the console script pip generated in <prefix>/bin, whose shebang names
    the right interpreter (the venv's), so ``ros2 run`` works without activating the venv.
    """
    out_dir = os.path.join("build", "ros2_run_wrappers")
    os.makedirs(out_dir, exist_ok=True)
    paths = []
    for name in EXECUTABLES:
        path = os.path.join(out_dir, name)
        with open(path, "w", encoding="utf-8") as f:
            f.write(f'#!/bin/sh\n# ros2 run {PACKAGE} {name}\nexec "$(dirname "$0")/../../bin/{name}" "$@"\n')
        os.chmod(path, 0o755)
        paths.append(path)
    return paths


if __name__ == "__main__":  # the list above is importable by the packaging test
    data_files = [
        ("share/ament_index/resource_index/packages", ["resource/" + PACKAGE]),
        ("share/" + PACKAGE, ["package.xml"]),
        ("share/" + PACKAGE + "/config", sorted(glob("config/*.yaml") + glob("config/*.urdf"))),
        ("share/" + PACKAGE + "/config/scenarios", sorted(glob("config/scenarios/*.yaml"))),
        ("share/" + PACKAGE + "/config/experiments", sorted(glob("config/experiments/*.yaml"))),
        # the physics convergence study, which the campaign report quotes
        ("share/" + PACKAGE + "/docs", sorted(glob("docs/convergence.md"))),
    ]
    if any(cmd in sys.argv for cmd in ("bdist_wheel", "editable_wheel")):
        data_files.append(("lib/" + PACKAGE, _wrapper_scripts()))

    setup(
        name=PACKAGE,
        version="0.1.0",
        packages=[
            "puma_force_control",
            "puma_force_control.control",
            "puma_force_control.nodes",
            "puma_force_control.robots",
            "puma_force_control.tools",
            "puma_force_control.view",
            "puma_sim",
        ],
        data_files=data_files,
        python_requires=">=3.10",
        install_requires=[
            # ROS 2 kilted from PyPI wheels (on a full ROS install colcon uses the system ones)
            "ros-rclpy", "ros-common-interfaces", "ros-rmw-fastrtps-cpp",
            "numpy", "scipy", "pyyaml", "pybullet", "pin", "matplotlib", "rosbags", "mcap", "mcap-ros2-support",
            "tqdm",   # progress over a campaign's, sweep's or map's runs
            "viser", "yourdfpy",   # puma_view: the 3D view in the browser, the URDF's meshes
        ],
        extras_require={
            "test": ["pytest", "hypothesis", "colcon-common-extensions", "ruff", "ray[default]", "selenium"],
            "ray": ["ray[default]"],   # puma_experiment --engine ray
        },
        zip_safe=True,
        maintainer="puma_force_control maintainers",
        maintainer_email="maintainers@puma-force-control.org",
        description="PUMA 560 position/force control suite (ROS 2, PyBullet) after Dede (2003).",
        license="Apache-2.0",
        entry_points={"console_scripts": [f"{n} = {t}" for n, t in EXECUTABLES.items()]},
    )
