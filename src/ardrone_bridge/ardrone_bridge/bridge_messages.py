"""Navdata and video → ROS messages for the bridge (the bridge's only message-field module).

Every unit and frame conversion goes through :mod:`ardrone_bridge.frames`; this module only
fills message fields. Frames (REP 103): ``<ns>/base_link`` FLU for the IMU, the heading frame
``<ns>/base_footprint`` for the optical-flow velocity, ``<ns>/sonar`` for the ultrasound range,
``<ns>/front_camera_optical`` for the camera.
"""
from __future__ import annotations

import math

import numpy as np
from builtin_interfaces.msg import Time as TimeMsg
from geometry_msgs.msg import TwistStamped
from sensor_msgs.msg import BatteryState, CameraInfo, Image, Imu, Range

from collab_uav_common.geometry import quaternion_from_rpy
from collab_uav_common.ros.conversions import battery_state, bgr8_image, camera_info

from . import frames
from .navdata import (AltitudeOption, ControlState, NavdataPacket, PhysMeasuresOption,
                      RawMeasuresOption)

#: ultrasound limits of the AR.Drone 2.0 [m] (the simulator's sensor config uses the same)
SONAR_MIN_RANGE_M = 0.2
SONAR_MAX_RANGE_M = 6.0


def flight_state_name(packet: NavdataPacket) -> str | None:
    """The vehicle-interface flight state (landed, taking_off, hovering, flying, landing,
    emergency) from the state word and demo ctrl_state; None without a demo option."""
    if packet.state.emergency:
        return 'emergency'
    demo = packet.demo
    if demo is None:
        return None
    major = demo.control_state
    if major == ControlState.TRANS_TAKEOFF:
        return 'taking_off'
    if major == ControlState.HOVERING:
        return 'hovering'
    if major in (ControlState.FLYING, ControlState.TRANS_GOTOFIX, ControlState.TRANS_LOOPING):
        return 'flying'
    if major == ControlState.TRANS_LANDING:
        return 'landing'
    return 'flying' if packet.state.fly else 'landed'


def imu_msg(stamp: TimeMsg, frame_id: str, packet: NavdataPacket,
            yaw_offset_rad: float = 0.0) -> Imu | None:
    """Attitude from the demo option; rates and specific force from phys_measures when sent
    (else their covariance[0] is -1: "not provided", sensor_msgs/Imu convention)."""
    demo = packet.demo
    if demo is None:
        return None
    msg = Imu()
    msg.header.stamp = stamp
    msg.header.frame_id = frame_id
    roll, pitch, yaw = frames.navdata_attitude_to_flu(demo.theta, demo.phi, demo.psi,
                                                      yaw_offset_rad)
    q = quaternion_from_rpy(roll, pitch, yaw)
    msg.orientation.x, msg.orientation.y, msg.orientation.z, msg.orientation.w = (
        float(v) for v in q)
    phys = packet.get(PhysMeasuresOption)
    if phys is not None:
        wx, wy, wz = frames.phys_gyros_to_flu_rates(*phys.phys_gyros)
        fx, fy, fz = frames.phys_accs_to_flu_specific_force(*phys.phys_accs)
        msg.angular_velocity.x, msg.angular_velocity.y, msg.angular_velocity.z = wx, wy, wz
        msg.linear_acceleration.x, msg.linear_acceleration.y, msg.linear_acceleration.z = (
            fx, fy, fz)
    else:
        msg.angular_velocity_covariance[0] = -1.0
        msg.linear_acceleration_covariance[0] = -1.0
    return msg


def velocity_msg(stamp: TimeMsg, frame_id: str, packet: NavdataPacket) -> TwistStamped | None:
    """Optical-flow velocity (FLU heading frame, m/s); NaN while the drone is on the ground (the
    bottom camera's flow is not a measurement there)."""
    demo = packet.demo
    if demo is None:
        return None
    msg = TwistStamped()
    msg.header.stamp = stamp
    msg.header.frame_id = frame_id
    if packet.state.fly:
        vx, vy, vz = frames.navdata_velocity_to_flu(demo.vx, demo.vy, demo.vz)
    else:
        vx = vy = vz = math.nan
    msg.twist.linear.x, msg.twist.linear.y, msg.twist.linear.z = vx, vy, vz
    return msg


def range_msg(stamp: TimeMsg, frame_id: str, packet: NavdataPacket) -> Range | None:
    """Ultrasound range [m]: altitude.altitude_raw when sent, else the demo altitude."""
    altitude = packet.get(AltitudeOption)
    if altitude is not None:
        value_mm: float = altitude.altitude_raw
    elif packet.demo is not None:
        value_mm = packet.demo.altitude
    else:
        return None
    msg = Range()
    msg.header.stamp = stamp
    msg.header.frame_id = frame_id
    msg.radiation_type = Range.ULTRASOUND
    msg.field_of_view = 0.44  # rad, about 25 deg: an ultrasound cone
    msg.min_range = SONAR_MIN_RANGE_M
    msg.max_range = SONAR_MAX_RANGE_M
    msg.range = float(frames.altitude_mm_to_m(value_mm))
    return msg


def battery_msg(stamp: TimeMsg, frame_id: str, packet: NavdataPacket) -> BatteryState | None:
    """Battery fraction from demo; voltage from raw_measures.vbat_raw [mV] when sent."""
    demo = packet.demo
    if demo is None:
        return None
    raw = packet.get(RawMeasuresOption)
    voltage = raw.vbat_raw / 1000.0 if raw is not None and raw.vbat_raw else math.nan
    return battery_state(stamp, frame_id,
                         float(frames.battery_percent_to_fraction(demo.vbat_flying_percentage)),
                         voltage)


def image_msg(stamp: TimeMsg, frame_id: str, image: np.ndarray) -> Image:
    return bgr8_image(stamp, frame_id, image)


def camera_info_msg(stamp: TimeMsg, frame_id: str, width: int, height: int,
                    camera_matrix: np.ndarray, distortion: list[float]) -> CameraInfo:
    return camera_info(stamp, frame_id, width, height, camera_matrix, distortion)