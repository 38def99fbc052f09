"""Test-suite wide isolation: every ROS 2 process stays on loopback and on a private DDS domain."""
from __future__ import annotations

import itertools
import os
from pathlib import Path

import pytest

os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
os.environ.pop('ROS_LOCALHOST_ONLY', None)  # deprecated in Jazzy; it would only warn
os.environ.setdefault('ROS_DOMAIN_ID', str(1 + os.getpid() % 100))
os.environ.setdefault('RCUTILS_LOGGING_BUFFERED_STREAM', '0')
# The project's Fast DDS profile for this process's own participants and every process a test
# starts (missions set it themselves): loopback transports and a 4 s participant lease, so that
# a peer a test SIGKILLs leaves discovery within 4 s (config/fastdds_shm.xml).
os.environ.setdefault('FASTRTPS_DEFAULT_PROFILES_FILE', str(
    Path(__file__).resolve().parents[1] / 'src' / 'collab_uav_common' / 'collab_uav_common'
    / 'config' / 'fastdds_shm.xml'))

# Domain ids for tests that each need a graph of their own (valid Linux DDS ports: ids 0-101).
_DOMAIN_BASE = int(os.environ['ROS_DOMAIN_ID'])
_domain_ids = itertools.cycle(range(1, 100))
_given: list[int] = []  # ids handed out this session, oldest first
_RECENT_KEPT = 20       # never reuse one of the last 20: their processes may still be leaving


def next_domain_id() -> int:
    """A DDS domain id that no recent test of this session is using.

    Ids are handed out once each; when the 99 of them are used up (the suite has more graph tests
    than that), the oldest ones are reused, never the last 20 nor the session's own."""
    if len(set(_given)) >= 98:
        del _given[:len(_given) - _RECENT_KEPT]
    while True:
        candidate = (next(_domain_ids) + os.getpid()) % 100 + 1
        if candidate != _DOMAIN_BASE and candidate not in _given:
            _given.append(candidate)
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


@pytest.fixture(scope='session')
def step_x_runs(tmp_path_factory):
    """Two full step_x missions with one seed (30 s, the paper's Table 5 step), flown side by side
    on two domains, once per session: the mission tests read the first bag and compare the two
    (determinism), the bag-standard tests read the first bag with the mcap libraries."""
    from support.missions import fly_side_by_side
    base = tmp_path_factory.mktemp('missions')
    outs = [base / f'run{i}' for i in range(2)]
    results = fly_side_by_side(outs, [next_domain_id(), next_domain_id()],
                               '--scenario', 'step_x', '--seed', '3')
    for result in results:
        assert result.returncode == 0, result.stderr[-3000:]
    return list(zip(outs, results))
