"""The package is a valid ament_python package and installs the executables where ros2 run looks."""
import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))
from setup import EXECUTABLES  # noqa: E402  (the one list of executables)


def test_package_xml_is_valid_ament_python():
    catkin_pkg = pytest.importorskip("catkin_pkg.package")
    package = catkin_pkg.parse_package(str(REPO / "package.xml"))
    package.validate()
    assert package.name == "puma_force_control"
    assert package.get_build_type() == "ament_python"
    assert all(re.fullmatch(r"[^@\s]+@[^@\s]+\.[a-z]+", m.email) for m in package.maintainers)
    exec_depends = {d.name for d in package.exec_depends}
    assert {"rclpy", "sensor_msgs", "geometry_msgs", "std_msgs", "trajectory_msgs",
            "rosgraph_msgs", "std_srvs", "python3-numpy"} <= exec_depends


@pytest.mark.skipif(shutil.which("colcon", path=os.path.dirname(sys.executable)) is None,
                    reason="colcon-common-extensions not installed")
def test_colcon_sees_and_builds_an_ament_python_package(tmp_path):
    colcon = shutil.which("colcon", path=os.path.dirname(sys.executable))
    listing = subprocess.run([colcon, "list", "--base-paths", str(REPO)], capture_output=True,
                             text=True, check=True, cwd=tmp_path).stdout
    assert "(ros.ament_python)" in listing
    subprocess.run([colcon, "build", "--base-paths", str(REPO), "--build-base", str(tmp_path / "build"),
                    "--install-base", str(tmp_path / "install")], capture_output=True, text=True,
                   check=True, cwd=tmp_path, timeout=300)
    prefix = tmp_path / "install" / "puma_force_control"
    for name in EXECUTABLES:
        assert os.access(prefix / "lib" / "puma_force_control" / name, os.X_OK), name
    assert (prefix / "share/ament_index/resource_index/packages/puma_force_control").is_file()
    assert (prefix / "share/puma_force_control/config/puma560.urdf").is_file()


def test_pip_install_lays_ros2_run_wrappers(tmp_path):
    subprocess.run([sys.executable, "-m", "pip", "install", "-q", "--no-deps", "--ignore-installed", "--prefix",
                    str(tmp_path), str(REPO)], check=True, capture_output=True, timeout=300)
    for name in EXECUTABLES:
        wrapper = tmp_path / "lib" / "puma_force_control" / name
        assert os.access(wrapper, os.X_OK), name
        assert f'bin/{name}"' in wrapper.read_text()
        assert os.access(tmp_path / "bin" / name, os.X_OK), name
    assert (tmp_path / "share/ament_index/resource_index/packages/puma_force_control").is_file()
    assert (tmp_path / "share/puma_force_control/config/puma560_thesis.yaml").is_file()
