"""Simulator samples and truth → ROS messages (the sim's only message-conversion module)."""
from __future__ import annotations

import math

import numpy as np
from geometry_msgs.msg import PoseStamped, TwistStamped
from sensor_msgs.msg import BatteryState, CameraInfo, Image, Imu, Range

from collab_uav_common.ros.conversions import (battery_state, bgr8_image, camera_info,
                                              seconds_to_stamp)


def _fill_pose(msg: PoseStamped, t_s: float, frame: str, position, quaternion) -> PoseStamped:
    msg.header.stamp = seconds_to_stamp(t_s)
    msg.header.frame_id = frame
    p, q = msg.pose.position, msg.pose.orientation
    p.x, p.y, p.z = (float(v) for v in position)
    q.x, q.y, q.z, q.w = (float(v) for v in quaternion)
    return msg


def pose_msg(t_s: float, frame: str, position, quaternion) -> PoseStamped:
    return _fill_pose(PoseStamped(), t_s, frame, position, quaternion)


def imu_msg(t_s: float, frame: str, data: dict, attitude_var: float, gyro_var: float,
            accel_var: float) -> Imu:
    msg = Imu()
    msg.header.stamp = seconds_to_stamp(t_s)
    msg.header.frame_id = frame
    q = data['orientation']
    msg.orientation.x, msg.orientation.y, msg.orientation.z, msg.orientation.w = (
        float(v) for v in q)
    w = data['angular_velocity']
    msg.angular_velocity.x, msg.angular_velocity.y, msg.angular_velocity.z = (float(v) for v in w)
    a = data['linear_acceleration']
    msg.linear_acceleration.x, msg.linear_acceleration.y, msg.linear_acceleration.z = (
        float(v) for v in a)
    msg.orientation_covariance = _diag3(attitude_var)
    msg.angular_velocity_covariance = _diag3(gyro_var)
    msg.linear_acceleration_covariance = _diag3(accel_var)
    return msg


def velocity_msg(t_s: float, frame: str, data: dict) -> TwistStamped:
    msg = TwistStamped()
    msg.header.stamp = seconds_to_stamp(t_s)
    msg.header.frame_id = frame
    v = data['linear']
    msg.twist.linear.x, msg.twist.linear.y, msg.twist.linear.z = (float(x) for x in v)
    if not data.get('valid', True):
        # No valid optical flow (on the ground or too low): say so with NaN, as a driver should,
        # instead of a zero that looks like a measurement.
        msg.twist.linear.x = msg.twist.linear.y = msg.twist.linear.z = math.nan
    return msg


def range_msg(t_s: float, frame: str, data: dict) -> Range:
    msg = Range()
    msg.header.stamp = seconds_to_stamp(t_s)
    msg.header.frame_id = frame
    msg.radiation_type = Range.ULTRASOUND
    msg.field_of_view = 0.44  # rad, about 25 deg: an ultrasound cone
    msg.min_range = float(data['min_range'])
    msg.max_range = float(data['max_range'])
    msg.range = float(data['range'])
    return msg


def battery_msg(t_s: float, frame: str, data: dict) -> BatteryState:
    return battery_state(seconds_to_stamp(t_s), frame, float(data['percent']) / 100.0,
                         float(data['voltage']))


def image_msg(t_s: float, frame: str, image: np.ndarray) -> Image:
    return bgr8_image(seconds_to_stamp(t_s), frame, image)


def camera_info_msg(t_s: float, frame: str, width: int, height: int, camera_matrix: np.ndarray,
                    distortion: np.ndarray) -> CameraInfo:
    return camera_info(seconds_to_stamp(t_s), frame, width, height, camera_matrix, distortion)


def _diag3(var: float) -> list[float]:
    return [float(var), 0.0, 0.0, 0.0, float(var), 0.0, 0.0, 0.0, float(var)]
