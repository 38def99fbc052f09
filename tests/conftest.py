"""Test-suite wide isolation: every ROS 2 process stays on loopback and on a private DDS domain."""
from __future__ import annotations

import itertools
import os

import pytest

os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
os.environ.pop('ROS_LOCALHOST_ONLY', None)  # deprecated in Jazzy; it would only warn
os.environ.setdefault('ROS_DOMAIN_ID', str(1 + os.getpid() % 100))
os.environ.setdefault('RCUTILS_LOGGING_BUFFERED_STREAM', '0')

# Domain ids for tests that each need a graph of their own (valid Linux DDS ports: ids 0-101).
_DOMAIN_BASE = int(os.environ['ROS_DOMAIN_ID'])
_domain_ids = itertools.cycle(range(1, 100))
_skip = {_DOMAIN_BASE}


def next_domain_id() -> int:
    """A DDS domain id that no other test of this session is using."""
    while True:
        candidate = (next(_domain_ids) + os.getpid()) % 100 + 1
        if candidate not in _skip:
            _skip.add(candidate)
            return candidate


@pytest.fixture
def domain_id() -> int:
    """A private ROS_DOMAIN_ID for one test."""
    return next_domain_id()


@pytest.fixture
def ros_context(domain_id):
    """A private rclpy context on its own domain (rclpy's own test_time_source pattern)."""
    import rclpy
    from rclpy.context import Context

    context = Context()
    rclpy.init(context=context, domain_id=domain_id)
    try:
        yield context
    finally:
        rclpy.try_shutdown(context=context)
