"""bag_reader reads rosbag2 bags (MCAP and sqlite3) written by rosbags back into time series."""
from __future__ import annotations

import numpy as np
import pytest
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.typesys import Stores, get_typestore

from collab_uav_tools.bag_reader import (BagError, BagNotFoundError, BagTopicError, bag_info,
                                       field_series, iter_raw, pose_series, read_bag,
                                       twist_series)

TS = get_typestore(Stores.ROS2_JAZZY)
T = TS.types
N = 5
T0_NS = 1_700_000_000_000_000_000
DT_NS = 65_000_000  # the control period, 0.065 s


def header(i: int, frame: str = 'map'):
    stamp_ns = T0_NS + i * DT_NS - 1_000_000  # header 1 ms before the log time
    return T['std_msgs/msg/Header'](
        stamp=T['builtin_interfaces/msg/Time'](sec=stamp_ns // 10**9, nanosec=stamp_ns % 10**9),
        frame_id=frame)


def pose_msg(i: int):
    q = np.array([0.0, 0.0, np.sin(0.05 * i), np.cos(0.05 * i)])
    return T['geometry_msgs/msg/PoseStamped'](
        header=header(i), pose=T['geometry_msgs/msg/Pose'](
            position=T['geometry_msgs/msg/Point'](x=1.0 * i, y=-0.5 * i, z=1.2),
            orientation=T['geometry_msgs/msg/Quaternion'](x=q[0], y=q[1], z=q[2], w=q[3])))


def twist_msg(i: int):
    return T['geometry_msgs/msg/TwistStamped'](
        header=header(i, 'front/base_link'), twist=T['geometry_msgs/msg/Twist'](
            linear=T['geometry_msgs/msg/Vector3'](x=0.1 * i, y=0.0, z=-0.1),
            angular=T['geometry_msgs/msg/Vector3'](x=0.0, y=0.0, z=0.01 * i)))


def odom_msg(i: int):
    cov = np.zeros(36)
    return T['nav_msgs/msg/Odometry'](
        header=header(i), child_frame_id='rear/base_link',
        pose=T['geometry_msgs/msg/PoseWithCovariance'](pose=pose_msg(i).pose, covariance=cov),
        twist=T['geometry_msgs/msg/TwistWithCovariance'](twist=twist_msg(i).twist,
                                                         covariance=cov))


def range_msg(i: int):
    return T['sensor_msgs/msg/Range'](header=header(i, 'front/sonar'), radiation_type=0,
                                      field_of_view=0.5, min_range=0.2, max_range=6.0,
                                      range=0.5 + 0.1 * i, variance=0.0)


TOPICS = {
    '/sim/front/pose': ('geometry_msgs/msg/PoseStamped', pose_msg),
    '/front/velocity': ('geometry_msgs/msg/TwistStamped', twist_msg),
    '/rear/odom': ('nav_msgs/msg/Odometry', odom_msg),
    '/front/sonar_height': ('sensor_msgs/msg/Range', range_msg),
}


def write_bag(path, storage=StoragePlugin.MCAP, topics=TOPICS):
    with Writer(path, version=9, storage_plugin=storage) as writer:
        conns = {topic: writer.add_connection(topic, msgtype, typestore=TS)
                 for topic, (msgtype, _) in topics.items()}
        for i in range(N):
            for topic, (msgtype, make) in topics.items():
                writer.write(conns[topic], T0_NS + i * DT_NS,
                             TS.serialize_cdr(make(i), msgtype))
    return path


@pytest.fixture(params=[StoragePlugin.MCAP, StoragePlugin.SQLITE3], ids=['mcap', 'sqlite3'])
def bag(request, tmp_path):
    return write_bag(tmp_path / 'bag', request.param)


def test_read_bag_returns_every_message_in_log_time_order(bag):
    data = read_bag(bag)
    assert set(data) == set(TOPICS)
    for topic, messages in data.items():
        assert len(messages) == N
        times = [t for t, _ in messages]
        np.testing.assert_allclose(times, [(T0_NS + i * DT_NS) * 1e-9 for i in range(N)],
                                   rtol=0, atol=1e-9)
    assert [m.range for _, m in data['/front/sonar_height']] == pytest.approx(
        [0.5 + 0.1 * i for i in range(N)])


def test_read_bag_can_select_topics(bag):
    data = read_bag(bag, topics=['/front/velocity'])
    assert list(data) == ['/front/velocity']
    assert read_bag(bag, topics=[]) == {}


def test_pose_series_gives_positions_and_xyzw_quaternions(bag):
    t, xyz, quat = pose_series(bag, '/sim/front/pose')
    assert t.shape == (N,) and xyz.shape == (N, 3) and quat.shape == (N, 4)
    np.testing.assert_allclose(xyz[:, 0], np.arange(N) * 1.0)
    np.testing.assert_allclose(xyz[:, 1], np.arange(N) * -0.5)
    np.testing.assert_allclose(quat[:, 3], np.cos(0.05 * np.arange(N)))  # w last: ROS order
    np.testing.assert_allclose(np.linalg.norm(quat, axis=1), 1.0)


def test_pose_series_reads_odometry_and_header_stamps(bag):
    data = read_bag(bag)
    t_log, xyz, _ = pose_series(data, '/rear/odom')
    t_hdr, xyz_hdr, _ = pose_series(data, '/rear/odom', stamp='header')
    np.testing.assert_allclose(xyz, xyz_hdr)
    np.testing.assert_allclose(t_log - t_hdr, 1e-3, atol=1e-6)


def test_twist_series_reads_twist_stamped_and_odometry(bag):
    data = read_bag(bag)
    for topic in ('/front/velocity', '/rear/odom'):
        t, linear, angular = twist_series(data, topic)
        np.testing.assert_allclose(linear[:, 0], 0.1 * np.arange(N))
        np.testing.assert_allclose(angular[:, 2], 0.01 * np.arange(N))


def test_field_series_reads_a_numeric_field(bag):
    t, values = field_series(bag, '/front/sonar_height', 'range')
    np.testing.assert_allclose(values, 0.5 + 0.1 * np.arange(N))
    with pytest.raises(BagTopicError, match='no field'):
        field_series(bag, '/front/sonar_height', 'nope')
    with pytest.raises(BagTopicError, match='not numeric'):
        field_series(bag, '/front/sonar_height', 'header.frame_id')


def test_helpers_reject_topics_without_the_needed_fields(bag):
    data = read_bag(bag)
    with pytest.raises(BagTopicError, match='carries no pose'):
        pose_series(data, '/front/sonar_height')
    with pytest.raises(BagTopicError, match='carries no twist'):
        twist_series(data, '/sim/front/pose')
    with pytest.raises(BagTopicError, match='not read'):
        pose_series(data, '/nope')


def test_bag_info_lists_topics_types_counts_and_span(bag):
    info = bag_info(bag)
    assert {name: (t.msgtype, t.count) for name, t in info.topics.items()} == {
        topic: (msgtype, N) for topic, (msgtype, _) in TOPICS.items()}
    assert info.message_count == N * len(TOPICS)
    assert info.start_ns == T0_NS
    assert info.end_ns == T0_NS + (N - 1) * DT_NS
    assert info.duration_s == pytest.approx((N - 1) * DT_NS * 1e-9)


def test_iter_raw_yields_cdr_bytes_that_deserialize(bag):
    raw = list(iter_raw(bag, ['/sim/front/pose']))
    assert [r.log_time_ns for r in raw] == [T0_NS + i * DT_NS for i in range(N)]
    msg = TS.deserialize_cdr(raw[2].data, raw[2].msgtype)
    assert msg.pose.position.x == 2.0


def test_unknown_topic_is_a_clear_error(bag):
    with pytest.raises(BagTopicError, match=r'/nope.*not in the bag.*/front/velocity'):
        read_bag(bag, ['/nope'])


def test_missing_path_is_a_clear_error(tmp_path):
    with pytest.raises(BagNotFoundError, match='no bag at'):
        read_bag(tmp_path / 'missing')


def test_a_directory_that_is_not_a_bag_is_a_clear_error(tmp_path):
    (tmp_path / 'notes.txt').write_text('hello')
    with pytest.raises(BagError, match='not a rosbag2 bag'):
        read_bag(tmp_path)
    with pytest.raises(BagError, match='not a rosbag2 bag'):
        bag_info(tmp_path / 'notes.txt')


def test_a_corrupt_storage_file_is_a_bag_error(tmp_path):
    (tmp_path / 'broken.mcap').write_bytes(b'not an mcap file at all')
    with pytest.raises(BagError, match='cannot read bag'):
        read_bag(tmp_path / 'broken.mcap')


def test_a_bag_without_metadata_is_read_from_its_storage_file(tmp_path):
    path = write_bag(tmp_path / 'bag')
    (path / 'metadata.yaml').unlink()
    assert len(read_bag(path)['/front/velocity']) == N
