"""Estimator outputs and sensor inputs ↔ ROS messages (this package's only message-field module).

Frames (REP 103/105): odometry pose in ``map``, twist in ``<ns>/base_link``; relative pose and
velocity of the front UAV in the rear body-yaw frame (written ``rear/base_link``, horizontal; the
camera fixes are levelled with the rear IMU); covariances row-major 6×6 in (x, y, z, roll, pitch,
yaw) order. A component that is not estimated gets the variance :data:`UNKNOWN_VARIANCE`.
"""
from __future__ import annotations

import math

import numpy as np
from geometry_msgs.msg import PoseWithCovarianceStamped, TwistWithCovarianceStamped
from nav_msgs.msg import Odometry
from rosgraph_msgs.msg import Clock as ClockMsg
from sensor_msgs.msg import Image, Imu

from collab_uav_common.geometry import quaternion_from_rpy
from collab_uav_common.ros.conversions import seconds_to_stamp, stamp_to_seconds

UNKNOWN_VARIANCE = 1.0e4
"""Variance [m², rad², ...] reported for a component that is not estimated (REP 145 practice)."""


class ImageFormatError(ValueError):
    """An image message that is not an 8-bit BGR/RGB frame of consistent size."""


def header_seconds(msg) -> float:
    """The header stamp of a stamped message as float seconds."""
    return stamp_to_seconds(msg.header.stamp)


def imu_arrays(msg: Imu) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(angular velocity [rad/s], specific force [m/s²], orientation xyzw) of an Imu message."""
    w, a, q = msg.angular_velocity, msg.linear_acceleration, msg.orientation
    return (np.array([w.x, w.y, w.z], dtype=float), np.array([a.x, a.y, a.z], dtype=float),
            np.array([q.x, q.y, q.z, q.w], dtype=float))


def twist_linear_xy(msg) -> tuple[float, float]:
    """Linear x, y [m/s] of a TwistStamped (NaN passes through: the cores reject and count it)."""
    return float(msg.twist.linear.x), float(msg.twist.linear.y)


def image_bgr(msg: Image) -> np.ndarray:
    """The pixels of a bgr8 (or rgb8, converted) Image as an (H, W, 3) uint8 array (a view)."""
    if msg.encoding not in ('bgr8', 'rgb8'):
        raise ImageFormatError(f'unsupported image encoding {msg.encoding!r} (need bgr8)')
    h, w, step = int(msg.height), int(msg.width), int(msg.step)
    buf = np.frombuffer(msg.data, dtype=np.uint8)
    if h <= 0 or w <= 0 or step < 3 * w or buf.size < h * step:
        raise ImageFormatError(f'image {w}x{h} step {step} with {buf.size} bytes is inconsistent')
    image = buf[:h * step].reshape(h, step)[:, :3 * w].reshape(h, w, 3)
    return image[:, :, ::-1] if msg.encoding == 'rgb8' else image


def _cov6(cov: np.ndarray) -> list[float]:
    c = np.asarray(cov, dtype=float).reshape(6, 6)
    c = 0.5 * (c + c.T)
    return [float(v) for v in c.ravel()]


def odometry_msg(t_s: float, child_frame: str, position: np.ndarray,
                 orientation_xyzw: np.ndarray, linear_velocity: np.ndarray,
                 angular_velocity: np.ndarray, pose_covariance: np.ndarray,
                 twist_covariance: np.ndarray) -> Odometry:
    """nav_msgs/Odometry: pose in ``map`` [m], twist in ``child_frame`` [m/s, rad/s]."""
    msg = Odometry()
    msg.header.stamp = seconds_to_stamp(t_s)
    msg.header.frame_id = 'map'
    msg.child_frame_id = child_frame
    p, q = msg.pose.pose.position, msg.pose.pose.orientation
    p.x, p.y, p.z = (float(v) for v in position)
    q.x, q.y, q.z, q.w = (float(v) for v in orientation_xyzw)
    msg.pose.covariance = _cov6(pose_covariance)
    v, w = msg.twist.twist.linear, msg.twist.twist.angular
    v.x, v.y, v.z = (float(x) for x in linear_velocity)
    w.x, w.y, w.z = (float(x) for x in angular_velocity)
    msg.twist.covariance = _cov6(twist_covariance)
    return msg


def relative_pose_msg(t_s: float, frame: str, position: np.ndarray, yaw_rad: float,
                      position_cov: np.ndarray, yaw_var: float) -> PoseWithCovarianceStamped:
    """Front UAV pose in the rear frame: x, y, z [m], yaw [rad]; roll/pitch not estimated."""
    msg = PoseWithCovarianceStamped()
    msg.header.stamp = seconds_to_stamp(t_s)
    msg.header.frame_id = frame
    p, q = msg.pose.pose.position, msg.pose.pose.orientation
    p.x, p.y, p.z = (float(v) for v in position)
    q.x, q.y, q.z, q.w = (float(v) for v in quaternion_from_rpy(0.0, 0.0, float(yaw_rad)))
    cov = np.zeros((6, 6))
    cov[:3, :3] = position_cov
    cov[3, 3] = cov[4, 4] = UNKNOWN_VARIANCE
    cov[5, 5] = yaw_var
    msg.pose.covariance = _cov6(cov)
    return msg


def target_pose_msg(t_s: float, frame: str, xyz: np.ndarray, yaw_rad: float,
                    cov_xyz_yaw: np.ndarray) -> PoseWithCovarianceStamped:
    """One camera measurement: x, y, z [m], yaw [rad] and their 4×4 covariance."""
    c4 = np.asarray(cov_xyz_yaw, dtype=float).reshape(4, 4)
    cov = np.zeros((6, 6))
    cov[:3, :3] = c4[:3, :3]
    cov[:3, 5] = c4[:3, 3]
    cov[5, :3] = c4[3, :3]
    cov[5, 5] = c4[3, 3]
    cov[3, 3] = cov[4, 4] = UNKNOWN_VARIANCE
    msg = relative_pose_msg(t_s, frame, xyz, yaw_rad, np.zeros((3, 3)), 0.0)
    msg.pose.covariance = _cov6(cov)
    return msg


def target_pose_arrays(msg: PoseWithCovarianceStamped) -> tuple[np.ndarray, float, np.ndarray,
                                                                 float]:
    """(x, y [m], yaw [rad], 2×2 x-y covariance [m²], yaw variance [rad²]) of a target_pose."""
    p, q = msg.pose.pose.position, msg.pose.pose.orientation
    cov = np.asarray(msg.pose.covariance, dtype=float).reshape(6, 6)
    yaw = math.atan2(2.0 * (q.w * q.z + q.x * q.y), 1.0 - 2.0 * (q.y * q.y + q.z * q.z))
    return np.array([p.x, p.y], dtype=float), yaw, cov[:2, :2].copy(), float(cov[5, 5])


def relative_twist_msg(t_s: float, frame: str, velocity: np.ndarray,
                       velocity_cov: np.ndarray) -> TwistWithCovarianceStamped:
    """Front-minus-rear velocity [m/s] in the rear frame; angular part not estimated."""
    msg = TwistWithCovarianceStamped()
    msg.header.stamp = seconds_to_stamp(t_s)
    msg.header.frame_id = frame
    v = msg.twist.twist.linear
    v.x, v.y, v.z = (float(x) for x in velocity)
    cov = np.zeros((6, 6))
    cov[:3, :3] = velocity_cov
    cov[3, 3] = cov[4, 4] = cov[5, 5] = UNKNOWN_VARIANCE
    msg.twist.covariance = _cov6(cov)
    return msg
