"""Reliability case 24: the ROS graph stays on this machine, and DDS security fails closed."""
from __future__ import annotations

import os
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

from collab_uav_common.ros.entry import discovery_warning, security_error

pytestmark = pytest.mark.graph
BIN = Path(sys.executable).parent

TALKER = textwrap.dedent('''
    import time, rclpy
    from std_msgs.msg import String
    rclpy.init()
    node = rclpy.create_node('exposure_talker')
    pub = node.create_publisher(String, '/exposure', 10)
    end = time.monotonic() + 6.0
    while time.monotonic() < end:
        pub.publish(String(data='hello'))
        rclpy.spin_once(node, timeout_sec=0.05)
''')
LISTENER = textwrap.dedent('''
    import time, rclpy
    from std_msgs.msg import String
    rclpy.init()
    node = rclpy.create_node('exposure_listener')
    got = []
    node.create_subscription(String, '/exposure', got.append, 10)
    end = time.monotonic() + 5.0
    while time.monotonic() < end:
        rclpy.spin_once(node, timeout_sec=0.05)
    print(len(got))
''')


def count_received(discovery_range: str, domain_id: int) -> int:
    env = dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE=discovery_range,
               ROS_DOMAIN_ID=str(domain_id))
    talker = subprocess.Popen([sys.executable, '-c', TALKER], env=env,
                              stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        listener = subprocess.run([sys.executable, '-c', LISTENER], env=env,
                                  capture_output=True, text=True, timeout=60)
        assert listener.returncode == 0, listener.stderr
        return int(listener.stdout.strip().splitlines()[-1])
    finally:
        talker.kill()
        talker.wait(timeout=10)


def test_discovery_off_isolates_processes_and_localhost_connects_them(domain_id):
    assert count_received('OFF', domain_id) == 0
    assert count_received('LOCALHOST', domain_id) > 0


def test_unsafe_discovery_range_warns_loudly():
    assert discovery_warning({'ROS_AUTOMATIC_DISCOVERY_RANGE': 'LOCALHOST'}) is None
    assert discovery_warning({'ROS_AUTOMATIC_DISCOVERY_RANGE': 'OFF'}) is None
    for env in ({}, {'ROS_AUTOMATIC_DISCOVERY_RANGE': 'SUBNET'}):
        assert 'every ROS 2 machine on the network' in discovery_warning(env)


def test_permissive_security_is_refused():
    assert security_error({}) is None
    assert security_error({'ROS_SECURITY_ENABLE': 'true'}) is not None
    assert security_error({'ROS_SECURITY_ENABLE': 'true',
                           'ROS_SECURITY_STRATEGY': 'Permissive'}) is not None
    assert security_error({'ROS_SECURITY_ENABLE': 'true',
                           'ROS_SECURITY_STRATEGY': 'Enforce'}) is None


@pytest.mark.parametrize('strategy, status, words', [
    ('', 2, 'ROS_SECURITY_STRATEGY=Enforce'),
    ('Permissive', 2, 'runs unsecured'),
    # the PyPI wheels have no DDS security: Enforce must fail closed, with a clear message
    ('Enforce', 3, 'cannot be initialised'),
])
def test_a_node_with_security_enabled_fails_closed(domain_id, strategy, status, words):
    env = dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST',
               ROS_DOMAIN_ID=str(domain_id), ROS_SECURITY_ENABLE='true',
               ROS_SECURITY_STRATEGY=strategy)
    result = subprocess.run([str(BIN / 'front_autopilot'), '--ros-args', '-r', '__ns:=/front'],
                            env=env, capture_output=True, text=True, timeout=60)
    assert result.returncode == status, result.stderr[-1500:]
    assert words in result.stderr
    assert 'Traceback' not in result.stderr
