"""`collab-uav topic` as a process against a 10 Hz publisher in the test, on a private domain.

All tool processes run at the same time (discovery dominates their run time), each with its own
timeout, and are killed in a finally block.
"""
from __future__ import annotations

import os
import queue
import re
import signal
import subprocess
import sys
import threading
import time

import pytest
from geometry_msgs.msg import PoseStamped
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node

pytestmark = pytest.mark.graph

TOPIC = '/test/pose'
RATE_HZ = 10.0


def tool_env(domain_id: int) -> dict[str, str]:
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain_id), ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST',
               PYTHONUNBUFFERED='1')
    env.pop('ROS_LOCALHOST_ONLY', None)
    return env


def start_tool(domain_id: int, *args: str) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, '-m', 'collab_uav_tools.commands.topic', *args],
                            env=tool_env(domain_id), stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)


@pytest.fixture
def publisher(ros_context):
    """A PoseStamped publisher at 10 Hz (x counts messages, y = 2.5), spun in a thread."""
    node = Node('pose_source', context=ros_context)
    pub = node.create_publisher(PoseStamped, TOPIC, 10)
    count = [0]

    def tick():
        msg = PoseStamped()
        msg.header.frame_id = 'map'
        msg.pose.position.x = float(count[0])
        msg.pose.position.y = 2.5
        pub.publish(msg)
        count[0] += 1

    node.create_timer(1.0 / RATE_HZ, tick)
    executor = SingleThreadedExecutor(context=ros_context)
    executor.add_node(node)
    thread = threading.Thread(target=executor.spin, daemon=True)
    thread.start()
    try:
        yield pub
    finally:
        executor.shutdown()
        thread.join(timeout=5)
        node.destroy_node()


def line_reader(stream) -> queue.Queue:
    lines: queue.Queue = queue.Queue()

    def pump():
        for line in stream:
            lines.put(line)
        lines.put(None)

    threading.Thread(target=pump, daemon=True).start()
    return lines


def test_list_info_echo_hz_and_unknown_topic(publisher, domain_id):
    procs: dict[str, subprocess.Popen] = {}
    try:
        procs['list'] = start_tool(domain_id, 'list', '-t', '--spin-time', '4')
        procs['info'] = start_tool(domain_id, 'info', TOPIC.lstrip('/'), '--timeout', '10')
        procs['echo'] = start_tool(domain_id, 'echo', TOPIC, '--once', '--timeout', '10')
        procs['field'] = start_tool(domain_id, 'echo', TOPIC, '--once', '--field',
                                    'pose.position.y', '--timeout', '10')
        procs['unknown'] = start_tool(domain_id, 'echo', '/no/such/topic', '--timeout', '1')
        procs['hz'] = start_tool(domain_id, 'hz', TOPIC, '--timeout', '10')

        # hz runs until Ctrl-C: wait for three reports, then interrupt it.
        hz_lines = line_reader(procs['hz'].stdout)
        hz_out, reports, deadline = [], 0, time.monotonic() + 20
        while reports < 3 and time.monotonic() < deadline:
            try:
                line = hz_lines.get(timeout=max(0.01, deadline - time.monotonic()))
            except queue.Empty:
                break
            if line is None:
                break
            hz_out.append(line)
            reports += line.startswith('average rate:')
        procs['hz'].send_signal(signal.SIGINT)

        results = {}
        for name, proc in procs.items():
            if name == 'hz':
                proc.wait(timeout=10)
                results[name] = (proc.returncode, ''.join(hz_out), proc.stderr.read())
            else:
                out, err = proc.communicate(timeout=20)
                results[name] = (proc.returncode, out, err)
    finally:
        for proc in procs.values():
            if proc.poll() is None:
                proc.kill()
                proc.wait(timeout=5)
            for stream in (proc.stdout, proc.stderr):
                stream.close()

    rc, out, err = results['list']
    assert rc == 0, err
    assert f'{TOPIC} [geometry_msgs/msg/PoseStamped]' in out.splitlines()

    rc, out, err = results['info']
    assert rc == 0, err
    lines = out.splitlines()
    assert lines[0] == 'Type: geometry_msgs/msg/PoseStamped'
    assert lines[1] == 'Publisher count: 1'
    assert re.fullmatch(r'Subscription count: \d+', lines[2])

    rc, out, err = results['echo']
    assert rc == 0, err
    assert out.endswith('---\n') and out.count('---') == 1
    assert '  frame_id: map\n' in out and '    y: 2.5\n' in out and '    w: 1.0\n' in out
    assert re.search(r'^pose:\n  position:\n    x: \d+\.0\n', out, re.M)

    rc, out, err = results['field']
    assert (rc, out) == (0, '2.5\n---\n'), err

    rc, out, err = results['unknown']
    assert rc == 1 and out == ''
    assert err.strip().count('\n') == 0 and 'unknown topic /no/such/topic' in err

    rc, out, err = results['hz']
    assert rc == 0 and 'Traceback' not in err, err  # Ctrl-C: quiet, status 0
    rates = [float(m) for m in re.findall(r'^average rate: ([\d.]+)$', out, re.M)]
    assert len(rates) == 3, out
    assert rates[-1] == pytest.approx(RATE_HZ, rel=0.2)
    assert re.search(r'^\tmin: [\d.]+s max: [\d.]+s std dev: [\d.]+s window: \d+$', out, re.M)


def test_bad_command_lines_exit_2_with_one_line(capsys):
    from collab_uav_tools.commands.topic import run
    assert run([]) == 2
    assert run(['hz']) == 2
    assert run(['echo', '/x', '--timeout', '-1']) == 2
    errors = capsys.readouterr().err.strip().splitlines()
    assert len(errors) == 3 and all(e.startswith('collab-uav topic') for e in errors)


def test_hz_statistics_match_ros2_topic_hz():
    from collab_uav_tools.commands.topic import format_hz, hz_stats
    assert hz_stats([1.0]) is None
    stats = hz_stats([0.0, 0.1, 0.3, 0.4])
    rate, low, high, std, window = stats
    assert rate == pytest.approx(3 / 0.4) and (low, high, window) == (pytest.approx(0.1),
                                                                     pytest.approx(0.2), 4)
    assert std == pytest.approx(((2 * (0.1 - 0.4 / 3) ** 2 + (0.2 - 0.4 / 3) ** 2) / 3) ** 0.5)
    assert format_hz(stats) == (f'average rate: {rate:.3f}\n'
                                f'\tmin: 0.100s max: 0.200s std dev: {std:.5f}s window: 4')
