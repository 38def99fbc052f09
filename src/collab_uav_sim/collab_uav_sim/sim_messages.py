"""Simulator samples and truth → ROS messages (the sim's only message-conversion module)."""
from __future__ import annotations

import math

import numpy as np
from geometry_msgs.msg import PoseStamped, TwistStamped
from sensor_msgs.msg import BatteryState, CameraInfo, Image, Imu, Range

from collab_uav_common.ros.conversions import seconds_to_stamp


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
    msg = BatteryState()
    msg.header.stamp = seconds_to_stamp(t_s)
    msg.header.frame_id = frame
    msg.voltage = float(data['voltage'])
    msg.percentage = float(data['percent']) / 100.0
    msg.present = True
    msg.power_supply_technology = BatteryState.POWER_SUPPLY_TECHNOLOGY_LIPO
    msg.power_supply_status = BatteryState.POWER_SUPPLY_STATUS_DISCHARGING
    msg.current = math.nan
    msg.charge = math.nan
    msg.capacity = math.nan
    msg.design_capacity = 1.0  # Ah (AR.Drone 2.0 standard battery)
    msg.temperature = math.nan
    return msg


def image_msg(t_s: float, frame: str, image: np.ndarray) -> Image:
    msg = Image()
    msg.header.stamp = seconds_to_stamp(t_s)
    msg.header.frame_id = frame
    msg.height, msg.width = int(image.shape[0]), int(image.shape[1])
    msg.encoding = 'bgr8'
    msg.is_bigendian = 0
    msg.step = int(image.shape[1] * 3)
    msg.data = np.ascontiguousarray(image, dtype=np.uint8).tobytes()
    return msg


def camera_info_msg(t_s: float, frame: str, width: int, height: int, camera_matrix: np.ndarray,
                    distortion: np.ndarray) -> CameraInfo:
    msg = CameraInfo()
    msg.header.stamp = seconds_to_stamp(t_s)
    msg.header.frame_id = frame
    msg.width, msg.height = int(width), int(height)
    msg.distortion_model = 'plumb_bob'
    d = [float(v) for v in np.asarray(distortion).ravel()]
    msg.d = (d + [0.0] * 5)[:5]
    k = np.asarray(camera_matrix, dtype=float)
    msg.k = [float(v) for v in k.ravel()]
    msg.r = [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0]
    msg.p = [float(k[0, 0]), 0.0, float(k[0, 2]), 0.0, 0.0, float(k[1, 1]), float(k[1, 2]), 0.0,
             0.0, 0.0, 1.0, 0.0]
    return msg


def _diag3(var: float) -> list[float]:
    return [float(var), 0.0, 0.0, 0.0, float(var), 0.0, 0.0, 0.0, float(var)]
