"""Record (recorder process, stopped by SIGINT) → replay (process) → a subscriber gets the same
messages, in order, with the recorded timing scaled by --rate, and /clock from the bag times."""
from __future__ import annotations

import os
import signal
import subprocess
import sys
import threading
import time

import numpy as np
import pytest
from geometry_msgs.msg import PoseStamped
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock

from collab_uav_tools.bag_reader import bag_info, read_bag

pytestmark = pytest.mark.graph

TOPIC = '/test/pose'
N = 15
PERIOD_S = 0.1
RATE = 2.0


def env_for(domain_id: int) -> dict[str, str]:
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain_id), ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST',
               PYTHONUNBUFFERED='1')
    env.pop('ROS_LOCALHOST_ONLY', None)
    return env


def wait_for(condition, timeout_s):
    end = time.monotonic() + timeout_s
    while not condition():
        if time.monotonic() > end:
            return False
        time.sleep(0.02)
    return True


def stop(proc: subprocess.Popen) -> None:
    if proc.poll() is None:
        proc.kill()
        proc.wait(timeout=5)


@pytest.fixture
def spun(ros_context):
    """A test node spun in a background thread."""
    node = Node('test_side', context=ros_context)
    executor = SingleThreadedExecutor(context=ros_context)
    executor.add_node(node)
    thread = threading.Thread(target=executor.spin, daemon=True)
    thread.start()
    try:
        yield node
    finally:
        executor.shutdown()
        thread.join(timeout=5)
        node.destroy_node()


def test_record_then_replay_gives_the_same_messages_with_their_timing(spun, domain_id, tmp_path):
    bag = tmp_path / 'bag'
    env = env_for(domain_id)
    pose_pub = spun.create_publisher(PoseStamped, TOPIC, 10)

    # 1. Record with the recorder process; SIGINT must leave a complete, readable bag.
    recorder = subprocess.Popen(
        [sys.executable, '-m', 'collab_uav_tools.recorder', '--out', str(bag),
         '--topics', TOPIC, '--discovery-period', '0.1'],
        env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        assert wait_for(lambda: pose_pub.get_subscription_count() > 0, 15), 'recorder not seen'
        time.sleep(0.2)
        for i in range(N):
            msg = PoseStamped()
            msg.header.frame_id = 'map'
            msg.pose.position.x = float(i)
            pose_pub.publish(msg)
            time.sleep(PERIOD_S * (1 + (i % 3 == 0)))  # uneven gaps, to see them replayed
        time.sleep(0.3)
        recorder.send_signal(signal.SIGINT)
        out, err = recorder.communicate(timeout=10)
    finally:
        stop(recorder)
    assert recorder.returncode == 0, err
    assert f'recorded {N} messages on 1 topics' in out
    recorded = read_bag(bag)[TOPIC]
    assert [m.pose.position.x for _, m in recorded] == [float(i) for i in range(N)]
    recorded_t = np.array([t for t, _ in recorded])
    spun.destroy_publisher(pose_pub)

    # 2. Replay at twice the speed, with /clock; collect what arrives.
    received: list[tuple[float, float]] = []
    clocks: list[float] = []
    spun.create_subscription(PoseStamped, TOPIC, lambda m: received.append(
        (time.monotonic(), m.pose.position.x)), 10)
    best_effort = QoSProfile(depth=10, reliability=ReliabilityPolicy.BEST_EFFORT)
    spun.create_subscription(Clock, '/clock', lambda m: clocks.append(
        m.clock.sec + 1e-9 * m.clock.nanosec), best_effort)
    replay = subprocess.Popen(
        [sys.executable, '-m', 'collab_uav_tools.commands.replay', str(bag), '--rate', str(RATE),
         '--clock', '50', '--delay', '0', '--wait-for-subscribers'],
        env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        out, err = replay.communicate(timeout=30)
    finally:
        stop(replay)
    assert replay.returncode == 0, err
    assert f'replayed {N} messages on 1 topics' in out
    assert wait_for(lambda: len(received) == N, 2)

    assert [x for _, x in received] == [float(i) for i in range(N)]  # same messages, in order
    expected = np.diff(recorded_t) / RATE
    got = np.diff([t for t, _ in received])
    assert np.median(np.abs(got - expected)) < 0.015, (got, expected)
    assert np.max(np.abs(got - expected)) < 0.1, (got, expected)
    assert got.sum() == pytest.approx(expected.sum(), rel=0.1)

    # /clock followed the bag time, forwards, over the recorded span.
    info = bag_info(bag)
    assert len(clocks) > 10
    assert np.all(np.diff(clocks) >= 0)
    assert clocks[0] >= info.start_ns * 1e-9 - 1e-6
    assert clocks[-1] <= info.end_ns * 1e-9 + 0.1


def test_bad_arguments_or_a_missing_bag_exit_2_with_one_line(tmp_path, capsys):
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.typesys import Stores, get_typestore

    from collab_uav_tools.commands.replay import run
    bag = tmp_path / 'bag'
    store = get_typestore(Stores.ROS2_JAZZY)
    with Writer(bag, version=9, storage_plugin=StoragePlugin.MCAP) as writer:
        conn = writer.add_connection('/x', 'std_msgs/msg/String', typestore=store)
        writer.write(conn, 1, store.serialize_cdr(store.types['std_msgs/msg/String'](data='a'),
                                                  'std_msgs/msg/String'))
    cases = [[str(tmp_path / 'missing')], [str(tmp_path)], [str(bag), '--rate', '0'],
             [str(bag), '--topics', '/nope'], [str(bag), '--bogus'], []]
    for argv in cases:
        assert run(argv) == 2, argv
    errors = capsys.readouterr().err.strip().splitlines()
    assert len(errors) == len(cases), errors
    assert all(e.startswith('collab-uav replay: error: ') for e in errors), errors
    assert 'no bag at' in errors[0] and 'not a rosbag2 bag' in errors[1]
    assert '/nope not in the bag' in errors[3]


def test_playback_keeps_the_recorded_reliability_and_latching():
    from rosbags.interfaces import Qos, QosDurability, QosHistory, QosLiveliness, QosReliability
    from rosbags.interfaces import QosTime

    from collab_uav_tools.commands.replay import playback_qos

    def offered(reliability, durability):
        forever = QosTime(9223372036, 854775807)
        return Qos(QosHistory.UNKNOWN, 0, reliability, durability, forever, forever,
                   QosLiveliness.AUTOMATIC, forever, False)

    latched = playback_qos([offered(QosReliability.RELIABLE, QosDurability.TRANSIENT_LOCAL)])
    assert latched.reliability == ReliabilityPolicy.RELIABLE
    assert latched.durability == DurabilityPolicy.TRANSIENT_LOCAL
    mixed = playback_qos([offered(QosReliability.RELIABLE, QosDurability.TRANSIENT_LOCAL),
                          offered(QosReliability.BEST_EFFORT, QosDurability.VOLATILE)])
    assert mixed.reliability == ReliabilityPolicy.BEST_EFFORT
    assert mixed.durability == DurabilityPolicy.VOLATILE
    assert playback_qos([]).reliability == ReliabilityPolicy.RELIABLE


def test_loop_replays_again_until_ctrl_c(spun, domain_id, tmp_path):
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.typesys import Stores, get_typestore
    from std_msgs.msg import String

    bag = tmp_path / 'bag'
    store = get_typestore(Stores.ROS2_JAZZY)
    string = store.types['std_msgs/msg/String']
    with Writer(bag, version=9, storage_plugin=StoragePlugin.MCAP) as writer:
        conn = writer.add_connection('/loop', 'std_msgs/msg/String', typestore=store)
        for i, text in enumerate('abc'):
            writer.write(conn, 10**9 + i * 100_000_000,
                         store.serialize_cdr(string(data=text), 'std_msgs/msg/String'))
    received: list[str] = []
    spun.create_subscription(String, '/loop', lambda m: received.append(m.data), 10)
    replay = subprocess.Popen(
        [sys.executable, '-m', 'collab_uav_tools.commands.replay', str(bag), '--loop', '--rate', '4',
         '--delay', '0', '--wait-for-subscribers'],
        env=env_for(domain_id), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        assert wait_for(lambda: len(received) >= 9, 20), received
        replay.send_signal(signal.SIGINT)
        _, err = replay.communicate(timeout=10)
    finally:
        stop(replay)
    assert replay.returncode == 0 and 'Traceback' not in err, err
    assert ''.join(received[:9]) == 'abcabcabc'
