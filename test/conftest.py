"""Test setup: every ROS process stays on loopback, each test gets its own ROS_DOMAIN_ID.

The domain ids of one pytest session are a block of ten: from an exported ROS_DOMAIN_ID on (the
user's choice, so that two sessions given different ids never cross-talk), else from a block
chosen by the session's pid (two test runs, or a demo beside the tests, rarely meet). The header
of the pytest output names the block.
"""
import itertools
import os
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(Path(__file__).resolve().parent))

os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
os.environ.setdefault("RMW_IMPLEMENTATION", "rmw_fastrtps_cpp")
# Domain ids 0..101 are safe on Linux (participant ports stay below the ephemeral range).
_BLOCK = 10
_exported = os.environ.get("ROS_DOMAIN_ID", "").strip()
if _exported:
    _first = int(_exported)
    if not 0 <= _first <= 101 - _BLOCK + 1:
        raise pytest.UsageError(f"ROS_DOMAIN_ID={_exported}: the tests use ten domains from it, "
                                f"so it must be 0..{101 - _BLOCK + 1}")
else:
    _first = 1 + (os.getpid() % 9) * _BLOCK
_domains = itertools.cycle(range(_first, _first + _BLOCK))
os.environ["ROS_DOMAIN_ID"] = str(_first)


def pytest_report_header(config):
    origin = "the exported ROS_DOMAIN_ID" if _exported else "the session's pid"
    return f"ROS domains {_first}..{_first + _BLOCK - 1} (from {origin}), loopback only"


@pytest.fixture
def ros_domain() -> int:
    """A fresh ROS_DOMAIN_ID for this test (also set in os.environ for child processes)."""
    domain = next(_domains)
    os.environ["ROS_DOMAIN_ID"] = str(domain)
    return domain


@pytest.fixture
def ros_env(ros_domain):
    """Environment for child processes of this test."""
    env = dict(os.environ)
    env["ROS_DOMAIN_ID"] = str(ros_domain)
    env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    env["PYTHONUNBUFFERED"] = "1"
    return env
