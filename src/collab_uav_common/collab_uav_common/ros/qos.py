"""QoS profiles, named by the data they carry, with the reason for each choice.

| profile    | use                                        | settings                                      |
|------------|--------------------------------------------|-----------------------------------------------|
| SENSOR_IN  | subscribing to camera/IMU/mocap streams    | best effort, volatile, depth 5 (REP 2003)     |
| SENSOR_OUT | publishing sensor streams                  | reliable, depth 10: reaches both kinds of sub |
| STATE      | estimator and simulator state              | reliable, depth 10                            |
| COMMAND    | cmd_vel, takeoff/land/reset, references    | reliable, depth 10: a dropped stop matters    |
| LATCHED    | calibration, static info                   | reliable, transient local, depth 1            |
| CLOCK      | /clock                                     | reliable, depth 10 (rclpy's time source uses it)|
"""
from __future__ import annotations

from rclpy.qos import (DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy,
                       qos_profile_sensor_data)

SENSOR_IN = qos_profile_sensor_data
SENSOR_OUT = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10,
                        reliability=ReliabilityPolicy.RELIABLE)
STATE = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10,
                   reliability=ReliabilityPolicy.RELIABLE)
COMMAND = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10,
                     reliability=ReliabilityPolicy.RELIABLE)
LATCHED = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1,
                     reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.TRANSIENT_LOCAL)
CLOCK = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10,
                   reliability=ReliabilityPolicy.RELIABLE)
