"""BagRecorder in-process: it writes standard rosbag2 MCAP bags that rosbags and mcap_ros2 read.

Publishers of several standard types run on a private domain next to the recorder; the bag is
read back with the project's bag_reader and with the independent ``mcap``/``mcap_ros2`` packages.
"""
from __future__ import annotations

import time
from pathlib import Path

import pytest
import yaml
from geometry_msgs.msg import PoseStamped
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, QoSProfile, qos_profile_sensor_data
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import Image, Imu
from std_msgs.msg import Float64, String

from collab_uav_tools.bag_reader import read_bag
from collab_uav_tools.recorder import BagRecorder, RecorderError, _Definitions
from support.ros import spin_until

N = 10
LATCHED = QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL)


def pose(i):
    msg = PoseStamped()
    msg.header.frame_id = 'map'
    msg.header.stamp.sec = 100 + i
    msg.pose.position.x = float(i)
    msg.pose.position.z = 1.5
    return msg


def clock(i):
    msg = Clock()
    msg.clock.sec = 100 + i
    msg.clock.nanosec = 65_000_000
    return msg


@pytest.fixture
def graph(ros_context):
    nodes = []

    def make(name, **kwargs):
        node = Node(name, context=ros_context, **kwargs)
        nodes.append(node)
        executor.add_node(node)
        return node

    executor = SingleThreadedExecutor(context=ros_context)
    try:
        yield make, executor
    finally:
        executor.shutdown()
        for node in nodes:
            node.destroy_node()


def mcap_file(bag: Path) -> Path:
    (file,) = bag.glob('*.mcap')
    return file


def test_records_standard_types_into_a_standard_rosbag2_mcap_bag(graph, tmp_path):
    make, executor = graph
    source = make('source')
    pubs = {
        '/sim/front/pose': source.create_publisher(PoseStamped, '/sim/front/pose', 10),
        '/clock': source.create_publisher(Clock, '/clock', 10),
        '/front/imu': source.create_publisher(Imu, '/front/imu', qos_profile_sensor_data),
        '/front/flight_state': source.create_publisher(String, '/front/flight_state', LATCHED),
        '/rear/front_camera/image_raw': source.create_publisher(
            Image, '/rear/front_camera/image_raw', 10),
    }
    # Published before the recorder exists: only a transient-local subscription gets it.
    pubs['/front/flight_state'].publish(String(data='landed'))

    bag = tmp_path / 'bag'
    recorder = BagRecorder(make('recorder'), bag, discovery_period_s=0.1,
                           exclude=r'^/(rosout|parameter_events)$')
    wanted = ['/clock', '/front/flight_state', '/front/imu', '/sim/front/pose']
    assert spin_until(executor, lambda: recorder.topics == wanted), recorder.topics
    assert spin_until(executor, lambda: all(pubs[t].get_subscription_count() == 1
                                            for t in wanted))
    t_start = time.time()
    for i in range(N):
        pubs['/sim/front/pose'].publish(pose(i))
        pubs['/clock'].publish(clock(i))
        pubs['/front/imu'].publish(Imu())
        pubs['/rear/front_camera/image_raw'].publish(Image(height=2, width=2, encoding='mono8',
                                                           step=2, data=[1, 2, 3, 4]))
        executor.spin_once(timeout_sec=0.01)
    # A topic that appears after recording started is discovered too.
    late = source.create_publisher(Float64, '/late/value', 10)
    assert spin_until(executor, lambda: late.get_subscription_count() == 1)
    late.publish(Float64(data=2.5))
    assert spin_until(executor, lambda: recorder.counts.get('/late/value') == 1
                      and recorder.counts['/sim/front/pose'] == N
                      and recorder.counts['/clock'] == N
                      and recorder.counts['/front/flight_state'] == 1)
    spin_until(executor, lambda: recorder.counts['/front/imu'] == N, timeout_s=1.0)
    t_end = time.time()
    counts = recorder.close()
    assert recorder.close() == counts  # idempotent

    assert counts['/sim/front/pose'] == N and counts['/clock'] == N
    assert counts['/front/flight_state'] == 1  # the latched sample
    assert counts['/late/value'] == 1
    assert 1 <= counts['/front/imu'] <= N  # best effort: loopback normally loses none
    assert '/rear/front_camera/image_raw' not in counts  # images only when asked

    # 1. The project's reader (rosbags) sees the same messages, stamped with receive time.
    data = read_bag(bag)
    assert set(data) == set(counts)
    assert [m.pose.position.x for _, m in data['/sim/front/pose']] == [float(i) for i in range(N)]
    assert [m.clock.sec for _, m in data['/clock']] == [100 + i for i in range(N)]
    assert data['/front/flight_state'][0][1].data == 'landed'
    times = [t for t, _ in data['/sim/front/pose']]
    assert times == sorted(times) and t_start - 0.5 <= times[0] <= times[-1] <= t_end + 0.5

    # 2. The independent mcap_ros2 decoder reads the file as a ros2-profile MCAP.
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory
    with mcap_file(bag).open('rb') as stream:
        reader = make_reader(stream, decoder_factories=[DecoderFactory()])
        assert reader.get_header().profile == 'ros2'
        decoded = list(reader.iter_decoded_messages(topics=['/sim/front/pose', '/clock'],
                                                    log_time_order=True))
    poses = [m for schema, channel, _, m in decoded if channel.topic == '/sim/front/pose']
    assert [p.pose.position.x for p in poses] == [float(i) for i in range(N)]
    assert poses[0].header.frame_id == 'map'
    schemas = {channel.topic: schema for schema, channel, _, _ in decoded}
    assert schemas['/sim/front/pose'].name == 'geometry_msgs/msg/PoseStamped'
    assert schemas['/clock'].encoding == 'ros2msg'
    assert sum(1 for _, channel, _, _ in decoded if channel.topic == '/clock') == N

    # 3. metadata.yaml as rosbag2 (Jazzy) writes it.
    meta = yaml.safe_load((bag / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    assert meta['storage_identifier'] == 'mcap' and meta['version'] == 9
    listed = {t['topic_metadata']['name']: t for t in meta['topics_with_message_count']}
    assert {name: t['message_count'] for name, t in listed.items()} == counts
    assert meta['message_count'] == sum(counts.values())
    pose_meta = listed['/sim/front/pose']['topic_metadata']
    assert pose_meta['type'] == 'geometry_msgs/msg/PoseStamped'
    assert pose_meta['serialization_format'] == 'cdr'
    graph_hash = source.get_publishers_info_by_topic('/sim/front/pose')[0].topic_type_hash
    assert pose_meta['type_description_hash'] == str(graph_hash)
    qos = {name: t['topic_metadata']['offered_qos_profiles'][0] for name, t in listed.items()}
    assert qos['/front/imu']['reliability'] == 'best_effort'
    assert qos['/sim/front/pose']['reliability'] == 'reliable'
    assert qos['/front/flight_state']['durability'] == 'transient_local'
    assert qos['/clock']['deadline'] == {'sec': 9223372036, 'nsec': 854775807}  # infinite


def test_named_topics_and_images_are_recorded_when_asked(graph, tmp_path):
    make, executor = graph
    source = make('source')
    image = source.create_publisher(Image, '/rear/front_camera/image_raw', 10)
    other = source.create_publisher(String, '/other', 10)
    recorder = BagRecorder(make('recorder'), tmp_path / 'bag', discovery_period_s=0.1,
                           topics=['rear/front_camera/image_raw'])
    assert spin_until(executor, lambda: image.get_subscription_count() == 1)
    image.publish(Image(height=1, width=3, encoding='rgb8', step=9, data=list(range(9))))
    other.publish(String(data='not recorded'))
    assert spin_until(executor, lambda: recorder.counts.get('/rear/front_camera/image_raw') == 1)
    assert recorder.close() == {'/rear/front_camera/image_raw': 1}
    (_, msg), = read_bag(tmp_path / 'bag')['/rear/front_camera/image_raw']
    assert list(msg.data) == list(range(9))


def test_log_time_is_the_recorder_clock_in_sim_time(graph, tmp_path):
    make, executor = graph
    source = make('source')
    clock_pub = source.create_publisher(Clock, '/clock', 10)
    pose_pub = source.create_publisher(PoseStamped, '/sim/front/pose', 10)
    node = make('recorder', parameter_overrides=[Parameter('use_sim_time', value=True)])
    recorder = BagRecorder(node, tmp_path / 'bag', topics=['/sim/front/pose'],
                           discovery_period_s=0.1)
    assert spin_until(executor, lambda: pose_pub.get_subscription_count() == 1
                      and clock_pub.get_subscription_count() >= 1)
    clock_pub.publish(clock(0))  # sim time 100.065 s
    assert spin_until(executor, lambda: node.get_clock().now().nanoseconds == 100_065_000_000)
    pose_pub.publish(pose(0))
    assert spin_until(executor, lambda: recorder.counts['/sim/front/pose'] == 1)
    recorder.close()
    (t, _), = read_bag(tmp_path / 'bag')['/sim/front/pose']
    assert t == pytest.approx(100.065, abs=1e-9)


def test_an_existing_bag_path_is_refused(graph, tmp_path):
    make, _ = graph
    with pytest.raises(RecorderError, match='exists already'):
        BagRecorder(make('recorder'), tmp_path)
    with pytest.raises(RecorderError, match='storage'):
        BagRecorder(make('recorder2'), tmp_path / 'new', storage='rosbag1')


def test_definitions_from_msg_files_match_the_jazzy_store():
    """Types missing from rosbags' store are described from the installed .msg files."""
    from rosbags.typesys import Stores, get_typestore
    definitions = _Definitions()
    definitions.store = get_typestore(Stores.EMPTY)
    msgdef, rihs01 = definitions.get('geometry_msgs/msg/PoseStamped')
    assert rihs01 == get_typestore(Stores.ROS2_JAZZY).hash_rihs01('geometry_msgs/msg/PoseStamped')
    assert 'MSG: std_msgs/Header' in msgdef
    with pytest.raises(RecorderError, match='no definition'):
        definitions.get('nonexistent_msgs/msg/Thing')


def test_an_empty_recording_is_a_valid_bag_starting_at_zero(graph, tmp_path):
    make, executor = graph
    recorder = BagRecorder(make('recorder'), tmp_path / 'bag', topics=['/never/published'])
    executor.spin_once(timeout_sec=0.05)
    assert recorder.close() == {}
    meta = yaml.safe_load((tmp_path / 'bag' / 'metadata.yaml').read_text())
    info = meta['rosbag2_bagfile_information']
    assert info['message_count'] == 0
    assert info['starting_time']['nanoseconds_since_epoch'] == 0
    assert read_bag(tmp_path / 'bag') == {}


def test_a_recorder_that_falls_behind_loses_no_reliable_message(graph, tmp_path):
    """The recorder's Python callbacks can lag the graph by seconds (a lockstep mission runs as
    fast as its controllers, two at once on two cores): its reliable subscriptions keep every
    sample received until they are written. With a reader history of 100 (KEEP_LAST), a suite
    run's bag lost 22 periods of /sim poses and a sixth of the velocity samples, and two
    identical lockstep flights then reported different metrics."""
    make, executor = graph
    source = make('source')
    # deep enough that the writer never overwrites: what is tested is the reader side
    pub = source.create_publisher(PoseStamped, '/sim/front/pose', QoSProfile(depth=2000))
    bag = tmp_path / 'bag'
    recorder = BagRecorder(make('recorder'), bag, discovery_period_s=0.1,
                           topics=['/sim/front/pose'])
    assert spin_until(executor, lambda: pub.get_subscription_count() == 1)
    for i in range(1000):  # the recorder's executor does not run meanwhile: it is "behind"
        pub.publish(pose(i))
    time.sleep(0.5)
    assert spin_until(executor, lambda: recorder.counts['/sim/front/pose'] == 1000, 20.0), (
        recorder.counts)
    recorder.close()
    xs = [m.pose.position.x for _, m in read_bag(bag)['/sim/front/pose']]
    assert xs == [float(i) for i in range(1000)]


class _Session:
    """What drain() needs of a RosSession: spin_once."""

    def __init__(self, executor):
        self.executor = executor

    def spin_once(self, timeout_s):
        self.executor.spin_once(timeout_sec=timeout_s)


def test_on_stop_the_recorder_writes_what_it_already_holds_and_a_live_graph_cannot_hold_it(
        graph, tmp_path):
    from collab_uav_tools.recorder import DRAIN_LIMIT_S, drain
    make, executor = graph
    source = make('source')
    pub = source.create_publisher(PoseStamped, '/sim/front/pose', QoSProfile(depth=1000))
    recorder = BagRecorder(make('recorder'), tmp_path / 'bag', discovery_period_s=0.1,
                           topics=['/sim/front/pose'])
    assert spin_until(executor, lambda: pub.get_subscription_count() == 1)
    for i in range(500):  # received, not yet written, when the stop comes
        pub.publish(pose(i))
    time.sleep(0.3)
    assert drain(_Session(executor), recorder) == 500
    assert recorder.counts['/sim/front/pose'] == 500
    # a publisher that goes on (a live graph): the drain ends at its limit all the same
    source.create_timer(0.02, lambda: pub.publish(pose(0)))
    start = time.monotonic()
    drain(_Session(executor), recorder)
    assert time.monotonic() - start < DRAIN_LIMIT_S + 1.0
    recorder.close()


def test_collab_uav_record_without_out_writes_under_runs(tmp_path, domain_id):
    """``collab-uav record`` with no --out leaves its bag in runs/ (git-ignored), not in the
    working folder (issue 18: the repository root collected rosbag2_* folders)."""
    import os
    import subprocess
    import sys
    env = dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST', ROS_DOMAIN_ID=str(domain_id))
    cli = os.path.join(os.path.dirname(sys.executable), 'collab-uav')
    result = subprocess.run([cli, 'record', '--duration', '1'], cwd=tmp_path, env=env,
                            capture_output=True, text=True, timeout=60)
    assert result.returncode == 0, result.stderr
    assert [p.name for p in tmp_path.iterdir()] == ['runs']
    bags = list((tmp_path / 'runs').glob('rosbag2_*'))
    assert len(bags) == 1 and (bags[0] / 'metadata.yaml').is_file()
