"""Safety supervisor node: the formation's inputs → :class:`SafetySupervisor` → one action.

Runs in its own process, without a namespace. Decides on a STEADY-clock timer
(``decision_period_s``) so it keeps working when ``/clock`` stops (case 18); every age is measured on the steady clock (a
header stamp's age at receipt, on the ROS clock, plus the steady time since receipt).

Subscribes:

- ``/front/flight_state``, ``/rear/flight_state`` (std_msgs/String, latched);
- ``/front/battery``, ``/rear/battery`` (sensor_msgs/BatteryState; ``percentage`` is a fraction
  0–1, NaN = unknown; older than ``battery_timeout_s`` = unknown);
- ``/diagnostics`` (diagnostic_msgs/DiagnosticArray). Status names are matched by prefix:

  * every entry of ``required_nodes`` (e.g. ``/rear/rear_controller`` matches the controller's
    ``/rear/rear_controller: control``): any status is a heartbeat of that node;
  * ``estimator_diagnostic`` (``/rear/relative_estimator``): DEGRADED when the level is not OK,
    or the message contains ``DEGRADED``, or the value ``degraded`` is ``True``;
  * ``front_bridge_diagnostic`` / ``rear_bridge_diagnostic`` (``ardrone_bridge /front``): link
    ``lost`` when ``connected`` is ``False`` or the level is ERROR or STALE, ``degraded`` when
    ``link_quality`` < ``link_degraded_quality``, else ``ok``; state bits from the values
    ``state.emergency``, ``state.cutout``, ``state.angles_out_of_range``, ``state.motors_fault``
    (``True``/``1``) when the bridge reports them; its SECURITY alarm from ``security_alarm``
    (``True``), with ``security_reason`` and ``security_bits`` for the log;

- poses: ``pose_source: mocap``: ``/mocap/front/pose`` and ``/mocap/rear/pose`` (PoseStamped,
  ``map``): positions, tilt, separation and the partner streams ``front_pose``/``rear_pose``;
  ``pose_source: onboard``: ``/front/odom`` and ``/rear/odom`` (Odometry) for positions and tilt,
  ``/rear/relative_pose`` (PoseWithCovarianceStamped, rear body-yaw frame) for the separation
  (its norm); partner streams ``front_odom`` and ``rear_relative_pose``;
- ``/front/cmd_vel``, ``/rear/cmd_vel`` (TwistStamped): commanded tilt, for the tilt error;
- every topic of ``liveliness_topics`` again, through a second subscription that requests a DDS
  liveliness lease (``qos.LIVELINESS_WATCH``): when every writer of a stream that had one loses
  its lease (the controller's process died), the liveliness check acts at once (case 17). The
  topic's type comes from its last name: ``cmd_vel`` (TwistStamped), ``relative_pose`` /
  ``target_pose`` (PoseWithCovarianceStamped), ``odom`` (Odometry);
- ``/safety/reset`` (std_msgs/Empty): clears a latched land once both drones are on the ground;
- ``/formation/takeoff`` and ``/formation/land`` (std_msgs/Empty): the operator's formation
  take-off and landing (:class:`~collab_uav_control.safety.FormationFlight`). A take-off
  goes to both drones only when both report ``landed`` and the action is not ``land_both``; both
  must then report ``hovering``/``flying`` within ``takeoff_timeout_s`` or both land.

Publishes:

- ``/safety/action`` (std_msgs/String, latched): ``none``, ``hold`` or ``land_both``, at start and
  at every change;
- ``/front/takeoff`` and ``/rear/takeoff`` (std_msgs/Empty), back to back in the same callback,
  on a formation take-off;
- ``/front/land`` and ``/rear/land`` (std_msgs/Empty), back to back in the same callback on a
  formation landing (or an aborted take-off), and on the
  transition to ``land_both`` and again every ``land_repeat_period_s`` while it lasts (landing
  twice is harmless; a lost land is not);
- ``/safety/status`` and ``/diagnostics`` (diagnostic_msgs/DiagnosticArray, one status named
  ``safety_supervisor``): level OK (none), WARN (hold) or ERROR (land_both, or a stale partner,
  an emergency or a lost link); message = the action and its reasons; one value per check. Sent
  every ``status_period_s`` and at once on every change of the active conditions.
"""
from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PoseStamped, PoseWithCovarianceStamped, TwistStamped
from nav_msgs.msg import Odometry
from rclpy.clock import Clock, ClockType
from rclpy.event_handler import SubscriptionEventCallbacks
from rclpy.node import Node
from sensor_msgs.msg import BatteryState
from std_msgs.msg import Empty, String

from collab_uav_common.errors import ConfigError
from collab_uav_common.geometry import rpy_from_quaternion
from collab_uav_common.params import param
from collab_uav_common.ros import conversions, qos
from collab_uav_common.ros.entry import run_node
from collab_uav_common.ros.parameters import declare_config
from collab_uav_control.safety import (EMERGENCY_BITS, LAND_BOTH, NONE, VEHICLES, DroneInputs,
                                       FormationFlight, SafetyConfig, SafetyInputs,
                                       SafetySupervisor, takeoff_blocker)


@dataclass(frozen=True)
class SafetySupervisorNodeConfig(SafetyConfig):
    """The state machine's thresholds plus the node's inputs and outputs."""

    pose_source: str = param('mocap', 'poses for separation, geofence and tilt: mocap or onboard',
                             choices=('mocap', 'onboard'), read_only=True)
    decision_period_s: float = param(0.02, 'steady-clock decision period', unit='s', low=0.001,
                                     high=1.0, read_only=True)
    status_period_s: float = param(0.5, '/safety/status period', unit='s', low=0.01, high=60.0)
    estimator_diagnostic: str = param('/rear/relative_estimator', 'status-name prefix of the '
                                      'relative estimator', read_only=True)
    front_bridge_diagnostic: str = param('ardrone_bridge /front', 'status-name prefix of the '
                                         'front bridge', read_only=True)
    rear_bridge_diagnostic: str = param('ardrone_bridge /rear', 'status-name prefix of the rear '
                                        'bridge', read_only=True)
    link_degraded_quality: float = param(0.5, 'bridge link_quality below this is degraded',
                                         low=0.0, high=1.0)
    battery_timeout_s: float = param(5.0, 'battery older than this is unknown', unit='s',
                                     low=0.1, high=600.0)
    euler_angle_max_rad: float = param(0.20943952, 'tilt of a full cmd_vel (control:'
                                       'euler_angle_max), for the tilt error', unit='rad',
                                       low=0.01, high=1.0)
    land_repeat_period_s: float = param(0.5, 're-send land while land_both lasts', unit='s',
                                        low=0.05, high=10.0)

    def __post_init__(self) -> None:
        super().__post_init__()
        for key in ('estimator_diagnostic', 'front_bridge_diagnostic', 'rear_bridge_diagnostic'):
            if not getattr(self, key):
                raise ConfigError('an empty name would match every node', key=key)
        for topic in self.liveliness_topics:
            if topic.rsplit('/', 1)[-1] not in WATCHED_TYPES:
                raise ConfigError(f'{topic!r}: a watched stream must end in one of '
                                  f'{sorted(WATCHED_TYPES)}', key='liveliness_topics')


#: Message type of a watched stream, by the last name of its topic.
WATCHED_TYPES = {'cmd_vel': TwistStamped, 'relative_pose': PoseWithCovarianceStamped,
                 'target_pose': PoseWithCovarianceStamped, 'odom': Odometry}


class _Stamped:
    """A sample's age on the steady clock: its stamp's age at receipt plus the time since."""

    def __init__(self) -> None:
        self.value: object = None
        self._age_at_rx = 0.0
        self._rx_s: float | None = None

    def set(self, value: object, rx_steady_s: float, age_at_rx_s: float = 0.0) -> None:
        self.value = value
        self._rx_s = rx_steady_s
        self._age_at_rx = age_at_rx_s

    def age(self, now_steady_s: float) -> float | None:
        if self._rx_s is None:
            return None
        return self._age_at_rx + (now_steady_s - self._rx_s)


def _truthy(text: str) -> bool:
    return text.strip().lower() in ('true', '1', 'yes')


def _tilt(roll_rad: float, pitch_rad: float) -> float:
    """Angle between the body z axis and the world z axis [rad] (Z-Y-X Euler angles)."""
    c = math.cos(roll_rad) * math.cos(pitch_rad)
    return math.acos(max(-1.0, min(1.0, c)))


class SafetySupervisorNode(Node):
    """Thin adapter around :class:`SafetySupervisor`."""

    def __init__(self, **kwargs):
        steady_clock: Callable[[], float] | None = kwargs.pop('steady_clock', None)
        super().__init__('safety_supervisor', **kwargs)
        self.config = declare_config(self, SafetySupervisorNodeConfig)
        c = self.config
        self._steady = Clock(clock_type=ClockType.STEADY_TIME)
        self.steady_now: Callable[[], float] = (
            steady_clock or (lambda: self._steady.now().nanoseconds * 1e-9))
        self.supervisor = SafetySupervisor(c)
        self.formation = FormationFlight(c.takeoff_timeout_s)
        self.takeoff_messages = 0
        self.formation_note = ''  # the last formation decision, for the operator (teleop)
        self.decision = None
        self.land_messages = 0
        self.rejected_poses = 0
        self._last_land_s: float | None = None
        self._last_status_s: float | None = None

        self._flight_state = {v: None for v in VEHICLES}
        self._battery = {v: _Stamped() for v in VEHICLES}
        self._link = {v: _Stamped() for v in VEHICLES}
        self._bits = {v: frozenset() for v in VEHICLES}
        self._security: dict[str, str | None] = {v: None for v in VEHICLES}
        self._pose = {v: _Stamped() for v in VEHICLES}  # (position, roll, pitch)
        self._cmd = {v: _Stamped() for v in VEHICLES}
        self._relative = _Stamped()
        self._estimator = _Stamped()
        self._estimator_ever_ok = False
        self._heartbeats = {n: _Stamped() for n in c.required_nodes}
        # Per watched stream: writers alive now, and whether one ever was (a stream nobody has
        # written yet is the heartbeat's and the startup grace's business, not a crash).
        self.writers_alive = {t: 0 for t in c.liveliness_topics}
        self._writer_seen = {t: False for t in c.liveliness_topics}

        self.action_pub = self.create_publisher(String, '/safety/action', qos.LATCHED)
        self.status_pub = self.create_publisher(DiagnosticArray, '/safety/status', qos.STATE)
        self.diag_pub = self.create_publisher(DiagnosticArray, '/diagnostics', qos.STATE)
        self.land_pubs = {v: self.create_publisher(Empty, f'/{v}/land', qos.COMMAND)
                          for v in VEHICLES}
        self.takeoff_pubs = {v: self.create_publisher(Empty, f'/{v}/takeoff', qos.COMMAND)
                             for v in VEHICLES}
        self.create_subscription(Empty, '/formation/takeoff', self._on_formation_takeoff,
                                 qos.COMMAND)
        self.create_subscription(Empty, '/formation/land', self._on_formation_land, qos.COMMAND)

        for v in VEHICLES:
            self.create_subscription(String, f'/{v}/flight_state',
                                     lambda m, v=v: self._on_flight_state(v, m), qos.LATCHED)
            self.create_subscription(BatteryState, f'/{v}/battery',
                                     lambda m, v=v: self._on_battery(v, m), qos.SENSOR_IN)
            self.create_subscription(TwistStamped, f'/{v}/cmd_vel',
                                     lambda m, v=v: self._cmd[v].set(
                                         conversions.twist_command(m), self.steady_now()),
                                     qos.COMMAND)
        for topic in c.liveliness_topics:
            self.create_subscription(
                WATCHED_TYPES[topic.rsplit('/', 1)[-1]], topic, lambda _m: None,
                qos.LIVELINESS_WATCH, event_callbacks=SubscriptionEventCallbacks(
                    liveliness=lambda info, t=topic: self._on_liveliness(t, info)))
        self.create_subscription(DiagnosticArray, '/diagnostics', self._on_diagnostics, qos.STATE)
        if c.pose_source == 'mocap':
            self.partner_streams = ('front_pose', 'rear_pose')
            for v in VEHICLES:
                self.create_subscription(PoseStamped, f'/mocap/{v}/pose',
                                         lambda m, v=v: self._on_pose(v, m.header.stamp,
                                                                      m.pose), qos.SENSOR_IN)
        else:
            self.partner_streams = ('front_odom', 'rear_relative_pose')
            for v in VEHICLES:
                self.create_subscription(Odometry, f'/{v}/odom',
                                         lambda m, v=v: self._on_pose(v, m.header.stamp,
                                                                      m.pose.pose), qos.STATE)
            self.create_subscription(PoseWithCovarianceStamped, '/rear/relative_pose',
                                     self._on_relative, qos.STATE)
        self.create_subscription(Empty, '/safety/reset', self._on_reset, qos.COMMAND)
        self.action_pub.publish(String(data=NONE))
        self.create_timer(c.decision_period_s, self.decide, clock=self._steady)
        self.get_logger().info(f'safety supervisor: poses from {c.pose_source}; required nodes '
                               f'{", ".join(c.required_nodes) or "(none)"}')

    # ------------------------------------------------------------------ inputs
    def _stamp_age(self, stamp) -> float:
        """Age [s] of a header stamp on the ROS clock now (0 when the clock has not started)."""
        now = self.get_clock().now().nanoseconds * 1e-9
        if now <= 0.0:
            return 0.0
        return now - conversions.stamp_to_seconds(stamp)

    def _on_liveliness(self, topic: str, info) -> None:
        alive = int(info.alive_count)
        was = self.writers_alive.get(topic, 0)
        self.writers_alive[topic] = alive
        if alive > 0:
            self._writer_seen[topic] = True
        if alive == 0 and was > 0:
            self.get_logger().error(f'liveliness lost: every writer of {topic} is gone')
        elif alive > 0 and was == 0 and self._writer_seen[topic]:
            self.get_logger().info(f'liveliness: {topic} has {alive} live writer(s)')
        self.decide()  # act now, not at the next decision tick

    def writers_lost(self) -> frozenset[str]:
        """Watched streams that had a live writer and now have none."""
        return frozenset(t for t, n in self.writers_alive.items()
                         if n == 0 and self._writer_seen[t])

    def _on_flight_state(self, vehicle: str, msg: String) -> None:
        self._flight_state[vehicle] = msg.data

    def _on_formation_takeoff(self, _msg: Empty) -> None:
        now = self.steady_now()
        unheard = [n for n, h in self._heartbeats.items() if h.age(now) is None]
        unheard += [f'/mocap/{v}/pose' if self.config.pose_source == 'mocap' else f'/{v}/odom'
                    for v in VEHICLES if self._pose[v].age(now) is None]
        blocked = takeoff_blocker(self.supervisor.action, self.supervisor.reasons, unheard)
        self._formation_command(now, self.formation.takeoff(now, self._flight_state, blocked))

    def _on_formation_land(self, _msg: Empty) -> None:
        now = self.steady_now()
        self._formation_command(now, self.formation.land(now, self._flight_state))

    def _formation_command(self, now: float, command) -> None:
        if command.reason:
            self.formation_note = command.reason
        if command.action == 'takeoff':
            for v in VEHICLES:  # both in one callback
                self.takeoff_pubs[v].publish(Empty())
            self.takeoff_messages += 1
            self.get_logger().info(f'{command.reason}: take-off sent to both drones')
        elif command.action == 'land':
            self._send_land(now)
            self.get_logger().warning(f'{command.reason}: land sent to both drones')
        elif command.reason:
            self.get_logger().info(command.reason)
        if command.reason:
            self.publish_status(now)  # the operator sees the answer at once

    def _on_battery(self, vehicle: str, msg: BatteryState) -> None:
        pct = float(msg.percentage) * 100.0
        self._battery[vehicle].set(pct if math.isfinite(pct) else None, self.steady_now())

    def _on_pose(self, vehicle: str, stamp, pose) -> None:
        p = pose.position
        q = pose.orientation
        quat = np.array([q.x, q.y, q.z, q.w], dtype=float)
        if np.all(np.isfinite(quat)) and float(quat @ quat) > 1e-12:
            roll, pitch, _ = rpy_from_quaternion(quat)
        else:
            roll = pitch = math.nan
        position = (float(p.x), float(p.y), float(p.z))
        if not all(math.isfinite(v) for v in position):
            # Not a fresh pose: a stream of NaN must look stale (partner check), not quietly
            # switch off the geofence and separation checks that skip non-finite positions.
            self.rejected_poses += 1
            return
        self._pose[vehicle].set((position, roll, pitch), self.steady_now(), self._stamp_age(stamp))

    def _on_relative(self, msg: PoseWithCovarianceStamped) -> None:
        p = msg.pose.pose.position
        self._relative.set(math.sqrt(p.x ** 2 + p.y ** 2 + p.z ** 2), self.steady_now(),
                           self._stamp_age(msg.header.stamp))

    def _on_diagnostics(self, msg: DiagnosticArray) -> None:
        now = self.steady_now()
        c = self.config
        for status in msg.status:
            name = status.name
            level = status.level[0] if isinstance(status.level, bytes) else int(status.level)
            values = {kv.key: kv.value for kv in status.values}
            for required, beat in self._heartbeats.items():
                if name.startswith(required):
                    beat.set(True, now)
            if name.startswith(c.estimator_diagnostic):
                degraded = (level != conversions.OK or 'DEGRADED' in status.message
                            or _truthy(values.get('degraded', 'false')))
                self._estimator.set(degraded, now)
                self._estimator_ever_ok = self._estimator_ever_ok or not degraded
            for vehicle, prefix in (('front', c.front_bridge_diagnostic),
                                    ('rear', c.rear_bridge_diagnostic)):
                if name.startswith(prefix):
                    self._link[vehicle].set(self._link_state(level, values), now)
                    self._bits[vehicle] = frozenset(
                        b for b in EMERGENCY_BITS if _truthy(values.get(f'state.{b}', 'false')))
                    # The bridge latches its alarm until an operator reset on the ground.
                    if _truthy(values.get('security_alarm', 'false')):
                        reason = values.get('security_reason', '') or 'uncommanded state change'
                        bits = values.get('security_bits', '')
                        self._security[vehicle] = reason + (f' (bits {bits})' if bits else '')
                    else:
                        self._security[vehicle] = None

    def _link_state(self, level: int, values: dict[str, str]) -> str:
        if (level in (conversions.ERROR, conversions.STALE)
                or values.get('connected', 'True').strip().lower() == 'false'):
            return 'lost'
        try:
            quality = float(values.get('link_quality', '1.0'))
        except ValueError:
            quality = math.nan
        if not quality >= self.config.link_degraded_quality:  # NaN counts as degraded
            return 'degraded'
        return 'ok'

    def _on_reset(self, _msg: Empty) -> None:
        if self.supervisor.reset(self.inputs(self.steady_now())):
            self.get_logger().info('reset: land latch cleared')
            self.decide()
        else:
            self.get_logger().warning('reset refused: a drone may be airborne')

    # ------------------------------------------------------------------ decision
    def inputs(self, now: float) -> SafetyInputs:
        """The supervisor's inputs from the latest messages, aged at ``now`` [s, steady]."""
        c = self.config
        drones = {}
        for v in VEHICLES:
            battery = self._battery[v]
            battery_age = battery.age(now)
            pct = battery.value if battery_age is not None and \
                battery_age <= c.battery_timeout_s else None
            link_age = self._link[v].age(now)
            if link_age is None:
                link = 'unknown'  # no bridge (simulation): the liveliness check covers a bridge
            elif link_age > c.heartbeat_timeout_s:
                link = 'lost'  # the bridge stopped reporting
            else:
                link = str(self._link[v].value)
            pose_age = self._pose[v].age(now)
            position = tilt = tilt_error = None
            if pose_age is not None:
                position, roll, pitch = self._pose[v].value  # type: ignore[misc]
                if math.isfinite(roll) and math.isfinite(pitch):
                    tilt = _tilt(roll, pitch)
                    cmd_age = self._cmd[v].age(now)
                    if cmd_age is not None and cmd_age <= c.partner_timeout_s and \
                            pose_age <= c.partner_timeout_s:
                        cmd = self._cmd[v].value
                        # cmd_vel x = forward tilt = +pitch (FLU), y = left tilt = −roll.
                        pitch_c = float(cmd[0]) * c.euler_angle_max_rad  # type: ignore[index]
                        roll_c = -float(cmd[1]) * c.euler_angle_max_rad  # type: ignore[index]
                        tilt_error = math.hypot(roll - roll_c, pitch - pitch_c)
            drones[v] = DroneInputs(flight_state=self._flight_state[v], battery_percent=pct,
                                    state_bits=self._bits[v], link=link, position_m=position,
                                    position_age_s=pose_age, tilt_rad=tilt,
                                    tilt_error_rad=tilt_error,
                                    security_alarm=self._security[v])
        if c.pose_source == 'mocap':
            partner = {'front_pose': self._pose['front'].age(now),
                       'rear_pose': self._pose['rear'].age(now)}
            separation = separation_age = None
            if partner['front_pose'] is not None and partner['rear_pose'] is not None:
                pf = np.array(drones['front'].position_m)
                pr = np.array(drones['rear'].position_m)
                separation = float(np.linalg.norm(pf - pr))
                separation_age = max(partner['front_pose'], partner['rear_pose'])
        else:
            partner = {'front_odom': self._pose['front'].age(now),
                       'rear_relative_pose': self._relative.age(now)}
            separation = self._relative.value  # type: ignore[assignment]
            separation_age = partner['rear_relative_pose']
        estimator_degraded = self._estimator.value  # type: ignore[assignment]
        return SafetyInputs(front=drones['front'], rear=drones['rear'],
                            estimator_degraded=estimator_degraded,
                            estimator_age_s=self._estimator.age(now),
                            estimator_ever_ok=self._estimator_ever_ok,
                            partner_ages_s=partner,
                            heartbeat_ages_s={n: b.age(now) for n, b in self._heartbeats.items()},
                            writers_lost=self.writers_lost(),
                            separation_m=separation, separation_age_s=separation_age)

    def decide(self) -> None:
        """One decision (the steady timer's callback): update, log, publish."""
        now = self.steady_now()
        self._formation_command(now, self.formation.update(now, self._flight_state))
        previous = self.supervisor.action
        decision = self.supervisor.update(now, self.inputs(now))
        self.decision = decision
        for event in decision.events:
            # (one call site per severity: rclpy refuses a severity change at one call site)
            if '->' in event and decision.action != NONE:
                self.get_logger().warning(f'safety action {event}')
            elif '->' in event:
                self.get_logger().info(f'safety action {event}')
            else:
                self.get_logger().info(f'safety {event}')
        if decision.action != previous:
            self.action_pub.publish(String(data=decision.action))
        if decision.action == LAND_BOTH:
            if (previous != LAND_BOTH or self._last_land_s is None
                    or now - self._last_land_s >= self.config.land_repeat_period_s):
                self._send_land(now)
        else:
            self._last_land_s = None
        if (decision.events or self._last_status_s is None
                or now - self._last_status_s >= self.config.status_period_s):
            self.publish_status(now)

    def _send_land(self, now: float) -> None:
        # Both in the same callback: microseconds apart (case 11b/21: within 0.5 s / 1 s).
        for v in VEHICLES:
            self.land_pubs[v].publish(Empty())
        self.land_messages += 1
        self._last_land_s = now

    def publish_status(self, now: float | None = None) -> None:
        now = self.steady_now() if now is None else now
        self._last_status_s = now
        sup = self.supervisor
        status = sup.status()
        urgent = any(status[k] not in ('ok', 'disabled') for k in ('partner', 'emergency', 'security'))
        urgent = urgent or any('lost' in r for r in sup.reasons if r.startswith('link'))
        if sup.action == LAND_BOTH or urgent:
            level = conversions.ERROR
        elif sup.action != NONE:
            level = conversions.WARN
        else:
            level = conversions.OK
        message = sup.action + (': ' + '; '.join(sup.reasons) if sup.reasons else '')
        values = dict(status)
        values['land_messages'] = self.land_messages
        values['takeoff_messages'] = self.takeoff_messages
        values['formation'] = self.formation.phase
        values['formation_note'] = self.formation_note
        values['rejected_poses'] = self.rejected_poses
        array = conversions.diagnostic_array(self.get_clock().now().to_msg(),
                                             [('safety_supervisor', level, message, values)])
        self.status_pub.publish(array)
        self.diag_pub.publish(array)


def main(args: list[str] | None = None) -> int:
    return run_node(SafetySupervisorNode, args)


if __name__ == '__main__':
    raise SystemExit(main())
