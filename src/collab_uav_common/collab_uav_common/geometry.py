"""Rotations and angles in the REP 103 convention (ENU world, FLU body), shared by every package.

Quaternions are ``(x, y, z, w)`` like ``geometry_msgs/Quaternion``; Euler angles are roll, pitch, yaw
(intrinsic Z-Y-X: yaw about world z, then pitch about the new y, then roll about x), in radians.
In FLU a positive pitch lowers the nose and a positive roll lowers the right side.
"""
from __future__ import annotations

import math

import numpy as np


def wrap_angle(angle_rad: float) -> float:
    """Wrap an angle to (-pi, pi]."""
    wrapped = math.remainder(angle_rad, 2.0 * math.pi)
    return math.pi if wrapped == -math.pi else wrapped


def quaternion_from_rpy(roll_rad: float, pitch_rad: float, yaw_rad: float) -> np.ndarray:
    """Quaternion (x, y, z, w) of body→world for Z-Y-X Euler angles."""
    cr, sr = math.cos(roll_rad / 2), math.sin(roll_rad / 2)
    cp, sp = math.cos(pitch_rad / 2), math.sin(pitch_rad / 2)
    cy, sy = math.cos(yaw_rad / 2), math.sin(yaw_rad / 2)
    return np.array([
        sr * cp * cy - cr * sp * sy,
        cr * sp * cy + sr * cp * sy,
        cr * cp * sy - sr * sp * cy,
        cr * cp * cy + sr * sp * sy,
    ])


def rpy_from_quaternion(q_xyzw: np.ndarray | list[float] | tuple[float, ...]) -> tuple[float, float,
                                                                                     float]:
    """Z-Y-X Euler angles (roll, pitch, yaw) [rad] of a body→world quaternion (x, y, z, w)."""
    x, y, z, w = (float(c) for c in q_xyzw)
    norm = math.sqrt(x * x + y * y + z * z + w * w)
    if not math.isfinite(norm) or norm < 1e-12:
        raise ValueError('quaternion must be finite and non-zero')
    x, y, z, w = x / norm, y / norm, z / norm, w / norm
    roll = math.atan2(2.0 * (w * x + y * z), 1.0 - 2.0 * (x * x + y * y))
    sin_pitch = max(-1.0, min(1.0, 2.0 * (w * y - z * x)))
    pitch = math.asin(sin_pitch)
    yaw = math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))
    return roll, pitch, yaw


def rotation_from_quaternion(q_xyzw: np.ndarray | list[float] | tuple[float, ...]) -> np.ndarray:
    """3×3 rotation matrix body→world of a quaternion (x, y, z, w)."""
    x, y, z, w = (float(c) for c in q_xyzw)
    norm = math.sqrt(x * x + y * y + z * z + w * w)
    if not math.isfinite(norm) or norm < 1e-12:
        raise ValueError('quaternion must be finite and non-zero')
    x, y, z, w = x / norm, y / norm, z / norm, w / norm
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
        [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
        [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
    ])


def yaw_rotation(yaw_rad: float) -> np.ndarray:
    """2×2 rotation of the body-yaw frame into the world horizontal plane."""
    c, s = math.cos(yaw_rad), math.sin(yaw_rad)
    return np.array([[c, -s], [s, c]])


def world_to_yaw_frame(vector_xy: np.ndarray, yaw_rad: float) -> np.ndarray:
    """Express a horizontal world vector in the body-yaw frame (rotation by -yaw)."""
    return yaw_rotation(yaw_rad).T @ np.asarray(vector_xy, dtype=float)
