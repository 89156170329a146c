"""Test setup: every ROS process stays on loopback, each test gets its own ROS_DOMAIN_ID.

The domain ids of one pytest session are drawn from a block chosen by the session's pid, so two
test runs on one machine (or a demo running beside the tests) do not cross-talk.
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
_first = 1 + (os.getpid() % 9) * _BLOCK
_domains = itertools.cycle(range(_first, _first + _BLOCK))
os.environ["ROS_DOMAIN_ID"] = str(_first)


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
