"""The only place that knows message field names: messages ↔ numpy arrays and plain values."""
from __future__ import annotations

import math

import numpy as np
from builtin_interfaces.msg import Time as TimeMsg
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import PoseStamped, TwistStamped
from nav_msgs.msg import Odometry
from sensor_msgs.msg import BatteryState, CameraInfo, Image

from collab_uav_common.geometry import rpy_from_quaternion


def stamp_to_seconds(stamp: TimeMsg) -> float:
    """A header stamp as float seconds."""
    return float(stamp.sec) + 1e-9 * float(stamp.nanosec)


def stamp_to_ns(stamp: TimeMsg) -> int:
    """A header stamp as integer nanoseconds (exact: for comparing stamps by equality)."""
    return int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)


def seconds_to_stamp(t_s: float) -> TimeMsg:
    """Float seconds as a header stamp (rounded to the nanosecond)."""
    total_ns = int(round(t_s * 1e9))
    return TimeMsg(sec=total_ns // 1_000_000_000, nanosec=total_ns % 1_000_000_000)


def pose_position(msg: PoseStamped) -> np.ndarray:
    """Position (x, y, z) [m] of a PoseStamped, in its header frame."""
    p = msg.pose.position
    return np.array([p.x, p.y, p.z], dtype=float)


def pose_quaternion(msg: PoseStamped) -> np.ndarray:
    """Orientation (x, y, z, w) of a PoseStamped."""
    q = msg.pose.orientation
    return np.array([q.x, q.y, q.z, q.w], dtype=float)


def pose_rpy(msg: PoseStamped) -> tuple[float, float, float]:
    """Roll, pitch, yaw [rad] of a PoseStamped's orientation (a zero quaternion reads as level)."""
    q = pose_quaternion(msg)
    if not np.all(np.isfinite(q)) or float(np.dot(q, q)) < 1e-12:
        if np.all(q == 0.0):
            return 0.0, 0.0, 0.0
        return math.nan, math.nan, math.nan
    return rpy_from_quaternion(q)


def odometry_arrays(msg: Odometry) -> dict[str, np.ndarray]:
    """Odometry as arrays: position (map), rpy, linear velocity and body rates (child frame)."""
    p = msg.pose.pose.position
    q = msg.pose.pose.orientation
    v = msg.twist.twist.linear
    w = msg.twist.twist.angular
    quat = np.array([q.x, q.y, q.z, q.w], dtype=float)
    rpy = (np.array(rpy_from_quaternion(quat)) if np.all(np.isfinite(quat)) and
           float(np.dot(quat, quat)) > 1e-12 else np.full(3, math.nan))
    return {
        'position': np.array([p.x, p.y, p.z], dtype=float),
        'rpy': rpy,
        'velocity': np.array([v.x, v.y, v.z], dtype=float),
        'rates': np.array([w.x, w.y, w.z], dtype=float),
    }


def twist_command(msg: TwistStamped) -> np.ndarray:
    """A cmd_vel TwistStamped as (x, y, z, yaw) fractions."""
    t = msg.twist
    return np.array([t.linear.x, t.linear.y, t.linear.z, t.angular.z], dtype=float)


def fill_twist_command(msg: TwistStamped, command: np.ndarray) -> TwistStamped:
    """Write (x, y, z, yaw) fractions into a TwistStamped's twist (the header is left alone)."""
    msg.twist.linear.x = float(command[0])
    msg.twist.linear.y = float(command[1])
    msg.twist.linear.z = float(command[2])
    msg.twist.angular.x = 0.0
    msg.twist.angular.y = 0.0
    msg.twist.angular.z = float(command[3])
    return msg


def battery_state(stamp: TimeMsg, frame_id: str, fraction: float,
                  voltage_v: float) -> BatteryState:
    """An AR.Drone 2.0 battery reading (LiPo, discharging; unknown fields NaN), for the vehicle
    interface that the simulator and the bridge both offer."""
    msg = BatteryState()
    msg.header.stamp = stamp
    msg.header.frame_id = frame_id
    msg.percentage = float(fraction)
    msg.voltage = float(voltage_v)
    msg.present = True
    msg.power_supply_technology = BatteryState.POWER_SUPPLY_TECHNOLOGY_LIPO
    msg.power_supply_status = BatteryState.POWER_SUPPLY_STATUS_DISCHARGING
    msg.current = math.nan
    msg.charge = math.nan
    msg.capacity = math.nan
    msg.design_capacity = 1.0  # Ah (AR.Drone 2.0 standard battery)
    msg.temperature = math.nan
    return msg


def bgr8_image(stamp: TimeMsg, frame_id: str, image: np.ndarray) -> Image:
    """An (H, W, 3) uint8 BGR array as a sensor_msgs/Image."""
    msg = Image()
    msg.header.stamp = stamp
    msg.header.frame_id = frame_id
    msg.height, msg.width = int(image.shape[0]), int(image.shape[1])
    msg.encoding = 'bgr8'
    msg.is_bigendian = 0
    msg.step = int(image.shape[1] * 3)
    msg.data = np.ascontiguousarray(image, dtype=np.uint8).tobytes()
    return msg


def camera_info(stamp: TimeMsg, frame_id: str, width: int, height: int,
                camera_matrix: np.ndarray, distortion) -> CameraInfo:
    """CameraInfo of an unrectified plumb-bob camera (intrinsics K [px], distortion k1 k2 p1 p2 k3)."""
    msg = CameraInfo()
    msg.header.stamp = stamp
    msg.header.frame_id = frame_id
    msg.width, msg.height = int(width), int(height)
    msg.distortion_model = 'plumb_bob'
    d = [float(v) for v in np.asarray(distortion, dtype=float).ravel()]
    msg.d = (d + [0.0] * 5)[:5]
    k = np.asarray(camera_matrix, dtype=float)
    msg.k = [float(v) for v in k.ravel()]
    msg.r = [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0]
    msg.p = [float(k[0, 0]), 0.0, float(k[0, 2]), 0.0, 0.0, float(k[1, 1]), float(k[1, 2]), 0.0,
             0.0, 0.0, 1.0, 0.0]
    return msg


def diagnostic_array(stamp: TimeMsg, statuses: list[tuple[str, int, str, dict[str, object]]],
                     hardware_id: str = '') -> DiagnosticArray:
    """Build a DiagnosticArray from (name, level, message, key→value) tuples."""
    array = DiagnosticArray()
    array.header.stamp = stamp
    for name, level, message, values in statuses:
        status = DiagnosticStatus(level=bytes([level]), name=name, message=message,
                                  hardware_id=hardware_id)
        status.values = [KeyValue(key=str(k), value=str(v)) for k, v in values.items()]
        array.status.append(status)
    return array


OK = 0
WARN = 1
ERROR = 2
STALE = 3
