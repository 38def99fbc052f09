"""tools.format: messages → the YAML text `ros2 topic echo` prints (rosbags messages here)."""
from __future__ import annotations

import numpy as np
import pytest
import yaml
from rosbags.typesys import Stores, get_typestore

from collab_uav_tools.format import (FieldPathError, get_field, message_to_dict,
                                         message_to_yaml, value_to_yaml)

T = get_typestore(Stores.ROS2_JAZZY).types


def pose_stamped():
    return T['geometry_msgs/msg/PoseStamped'](
        header=T['std_msgs/msg/Header'](stamp=T['builtin_interfaces/msg/Time'](sec=3, nanosec=5),
                                        frame_id='map'),
        pose=T['geometry_msgs/msg/Pose'](
            position=T['geometry_msgs/msg/Point'](x=1.5, y=-2.0, z=0.25),
            orientation=T['geometry_msgs/msg/Quaternion'](x=0.0, y=0.0, z=0.0, w=1.0)))


def test_nested_message_prints_as_block_yaml_in_field_order():
    assert message_to_yaml(pose_stamped()) == (
        'header:\n  stamp:\n    sec: 3\n    nanosec: 5\n  frame_id: map\n'
        'pose:\n  position:\n    x: 1.5\n    y: -2.0\n    z: 0.25\n'
        '  orientation:\n    x: 0.0\n    y: 0.0\n    z: 0.0\n    w: 1.0\n')


def test_arrays_print_as_lists_or_as_a_summary_with_no_arr():
    imu = T['sensor_msgs/msg/Imu'](
        header=pose_stamped().header, orientation=pose_stamped().pose.orientation,
        orientation_covariance=np.arange(9.0),
        angular_velocity=T['geometry_msgs/msg/Vector3'](x=0.0, y=0.0, z=0.0),
        angular_velocity_covariance=np.zeros(9),
        linear_acceleration=T['geometry_msgs/msg/Vector3'](x=0.0, y=0.0, z=9.81),
        linear_acceleration_covariance=np.zeros(9))
    data = yaml.safe_load(message_to_yaml(imu))
    assert data['orientation_covariance'] == list(np.arange(9.0))
    assert data['linear_acceleration']['z'] == 9.81
    assert message_to_dict(imu, no_arr=True)['orientation_covariance'] == (
        '<array type: float64[9]>')


def test_long_strings_and_arrays_are_truncated():
    msg = T['std_msgs/msg/String'](data='x' * 200)
    assert message_to_dict(msg, truncate_length=10)['data'] == 'x' * 10 + '...'
    assert message_to_dict(msg, truncate_length=None)['data'] == 'x' * 200
    assert message_to_dict(msg, no_str=True)['data'] == '<string length: <200>>'
    image = T['sensor_msgs/msg/Image'](header=pose_stamped().header, height=1, width=4,
                                       encoding='mono8', is_bigendian=0, step=4,
                                       data=np.arange(4, dtype=np.uint8))
    assert message_to_dict(image, truncate_length=2)['data'] == [0, 1, '...']


def test_flow_style_is_one_line():
    text = message_to_yaml(pose_stamped(), flow_style=True)
    assert text.count('\n') == 1 and text.startswith('{header: {stamp: {sec: 3')


def test_fields_select_submessages_and_scalars():
    msg = pose_stamped()
    assert value_to_yaml(get_field(msg, 'pose.position.x')) == '1.5\n'
    assert value_to_yaml(get_field(msg, 'header.frame_id')) == 'map\n'
    assert value_to_yaml(get_field(msg, 'pose.position')) == 'x: 1.5\ny: -2.0\nz: 0.25\n'
    with pytest.raises(FieldPathError, match=r"'velocity' is not a field \(fields: position, "):
        get_field(msg, 'pose.velocity')
    with pytest.raises(FieldPathError, match='not a message'):
        get_field(msg, 'pose.position.x.y')
