"""Where the package's data files (config/, URDF, scenarios) live, whatever the install."""
import os
import sys
from pathlib import Path

PACKAGE = "puma_force_control"


def share_dir() -> Path:
    """Directory that holds ``config/``.

    Order: $PUMA_FORCE_CONTROL_SHARE, the source tree (editable install, tests),
    <sys.prefix>/share/puma_force_control (pip install), then the ament index (colcon).
    """
    env = os.environ.get("PUMA_FORCE_CONTROL_SHARE")
    if env:
        return Path(env)
    source_tree = Path(__file__).resolve().parent.parent
    if (source_tree / "config" / "puma560_thesis.yaml").is_file():
        return source_tree
    prefixed = Path(sys.prefix) / "share" / PACKAGE
    if (prefixed / "config").is_dir():
        return prefixed
    try:
        from ament_index_python.packages import get_package_share_directory

        return Path(get_package_share_directory(PACKAGE))
    except Exception as exc:  # pragma: no cover - only on a broken install
        raise FileNotFoundError(
            f"cannot find the {PACKAGE} data files; set PUMA_FORCE_CONTROL_SHARE"
        ) from exc


def config_dir() -> Path:
    return share_dir() / "config"


def config_file(name: str) -> Path:
    """A file of config/ by name (e.g. 'puma560_thesis.yaml', 'scenarios/line.yaml'):
    ``locate_config``'s path."""
    return locate_config(name)[0]


def locate_config(name: str) -> tuple:
    """(path, where it was found) of a config file given by path or by name: the path itself if
    it is a file, else ``config/<name>`` of the current directory (a checkout's edits count
    without a reinstall), else ``<name>`` in the installed share's config/ (``config_dir``)."""
    path = Path(name)
    if path.is_file():
        return path, "as given"
    local = Path.cwd() / "config" / name
    if local.is_file():
        return local, "the current directory's config/"
    candidate = config_dir() / name
    if candidate.is_file():
        return candidate, f"the installed share ({config_dir()})"
    raise FileNotFoundError(f"no config file {name!r} (looked in {Path.cwd() / 'config'} and "
                            f"{config_dir()})")
