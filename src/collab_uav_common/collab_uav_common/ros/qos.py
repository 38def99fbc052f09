"""QoS profiles, named by the data they carry, with the reason for each choice.

| profile    | use                                        | settings                                      |
|------------|--------------------------------------------|-----------------------------------------------|
| SENSOR_IN  | subscribing to camera/IMU/mocap streams    | best effort, volatile, depth 5 (REP 2003)     |
| SENSOR_OUT | publishing sensor streams                  | reliable, depth 100, offers a 0.1 s deadline  |
| IMAGE_OUT  | publishing camera images                   | reliable, depth 10, offers a 0.1 s deadline   |
| STATE      | estimator and simulator state              | reliable, depth 100                           |
| STATE_OUT  | publishing a controller's state input      | STATE, offers a 0.1 s deadline                |
| COMMAND    | cmd_vel, takeoff/land/reset, references    | reliable, depth 100: a dropped stop matters   |
| COMMAND_STREAM | publishing cmd_vel from a controller   | COMMAND + automatic liveliness, lease 0.25 s  |
| LIVELINESS_WATCH | the supervisor's liveliness watch    | COMMAND + requested lease 0.25 s              |
| LATCHED    | calibration, static info                   | reliable, transient local, depth 1            |
| CLOCK      | /clock                                     | reliable, depth 10 (rclpy's time source uses it)|
"""
from __future__ import annotations

from rclpy.duration import Duration
from rclpy.qos import (DurabilityPolicy, HistoryPolicy, LivelinessPolicy, QoSProfile,
                       ReliabilityPolicy, qos_profile_sensor_data)

# Deadlines (reliability case 16). DDS matches a reader that requests a deadline D only with
# writers that offer one <= D; a writer offering none is incompatible (and the reader hears
# nothing). So every writer of a stream a controller may watch (sensors, motion capture,
# odometry, relative pose) offers OFFERED_DEADLINE_S, and a controller requests its
# input_deadline_s >= that; readers that request none (recorder, tools) match anyway. An offered
# deadline is only a promise: a writer that misses it (a slow lockstep run) loses nothing.
OFFERED_DEADLINE_S = 0.1


_POLICIES = ('history', 'depth', 'reliability', 'durability', 'lifespan', 'deadline',
             'liveliness', 'liveliness_lease_duration')


def derived(profile: QoSProfile, **changes) -> QoSProfile:
    """A copy of ``profile`` with the given policies changed (``depth=1``, ``deadline=...``)."""
    return QoSProfile(**{**{k: getattr(profile, k) for k in _POLICIES}, **changes})


def requesting_deadline(profile: QoSProfile, seconds: float) -> QoSProfile:
    """A copy of ``profile`` that requests (reader) or offers (writer) a ``seconds`` deadline."""
    return derived(profile, deadline=Duration(seconds=seconds))


offering_deadline = requesting_deadline  # the same policy, read from the writer's side

# History depth of the small-message profiles. A reliable KEEP_LAST writer overwrites what a slow
# reader has not acknowledged once its history is full, so the bag recorder of a lockstep mission
# (which runs as fast as the graph, 120 commands/s and more) lost 7 cmd_vel messages on a loaded
# machine with depth 10: 100 holds about a second of any stream. Images keep 10 (IMAGE_OUT).
HISTORY_DEPTH = 100

SENSOR_IN = qos_profile_sensor_data
SENSOR_OUT = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=HISTORY_DEPTH,
                        reliability=ReliabilityPolicy.RELIABLE,
                        deadline=Duration(seconds=OFFERED_DEADLINE_S))
IMAGE_OUT = derived(SENSOR_OUT, depth=10)
STATE = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=HISTORY_DEPTH,
                   reliability=ReliabilityPolicy.RELIABLE)
STATE_OUT = offering_deadline(STATE, OFFERED_DEADLINE_S)
COMMAND = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=HISTORY_DEPTH,
                     reliability=ReliabilityPolicy.RELIABLE)
# A controller's command stream carries a DDS liveliness lease: when its process dies (kill -9,
# an exception that ends it), the middleware itself tells the safety supervisor within about one
# lease (measured with the Jazzy wheels: 0.15-0.22 s after SIGKILL for a 0.3 s lease; none lost
# in 40 s with four CPU hogs on two cores), long before the 1 Hz diagnostics heartbeat would
# (case 17). 0.25 s leaves the supervisor's confirmation (lease_confirm_s) and its 2 s land inside
# the case's bounds.
# AUTOMATIC liveliness is asserted by the DDS threads, so a busy Python thread does not lose it;
# a hung node is the heartbeat's job. Subscribers that request no lease (the bridge, the
# simulator, the recorder) stay compatible: an offered lease only has to be <= the requested one.
LIVELINESS_LEASE_S = 0.25
COMMAND_STREAM = derived(COMMAND, liveliness=LivelinessPolicy.AUTOMATIC,
                         liveliness_lease_duration=Duration(seconds=LIVELINESS_LEASE_S))
# The reader side: only a reader that requests a finite lease gets liveliness-changed events.
LIVELINESS_WATCH = derived(COMMAND_STREAM, depth=1)
LATCHED = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1,
                     reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.TRANSIENT_LOCAL)
CLOCK = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10,
                   reliability=ReliabilityPolicy.RELIABLE)
