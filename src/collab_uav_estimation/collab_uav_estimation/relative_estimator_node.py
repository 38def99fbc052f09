"""Relative estimator node of the rear UAV (paper §6.1, eqs 26–29): the relative observer.

In the ``rear`` namespace. Inputs: ``velocity`` (rear optical flow, body-yaw frame) and ``imu``
(rear gyro yaw rate, attitude, specific force) → :meth:`RelativeObserver.predict` at the flow rate;
``target_pose`` (camera fixes from ``target_pose_node``, stamped with the image time) →
:meth:`RelativeObserver.update_camera` at that time (the core buffers and re-propagates: latency
compensation); ``sonar_height`` and ``/front/sonar_height`` with the two IMUs → two vertical
filters → :meth:`RelativeObserver.update_heights` (relative height, "held by the altimeter").

Outputs, once per control period: ``relative_velocity`` (TwistWithCovarianceStamped), then
``relative_pose`` (PoseWithCovarianceStamped: x, y, z, yaw of the front UAV in the rear body-yaw
frame; the rear controller acts on it) and ``yaw_reference`` (std_msgs/Float64, eq 29). The
estimate is the observer's (at its last flow sample) extrapolated with the estimated relative
velocity to the output time. Triggers (parameter ``trigger``), as in the state estimator:
``clock`` (lockstep simulation: one output per ``/clock`` period boundary t_k, stamped t_k, the
same message again on a repeated t_k), ``timer`` (real flights: control-period timer) and ``fix``
(lowest latency: publish right after each fused camera fix, plus the timer while no fix comes).

``/diagnostics``: DEGRADED (level WARN) as soon as the observer coasts — checked at every flow
sample, so within ``degraded_timeout`` (0.1 s) plus one flow period of the last fix — with the
counters of accepted, gated (outlier), late and invalid fixes and re-acquisitions.

Before the first accepted fix there is no relative position. With ``publish_prior`` (lockstep
simulation, so period 0 has an answer) the node publishes ``prior_position_m`` with a 1e4 m²
variance; otherwise it publishes nothing and the controller's watchdog hovers.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PoseWithCovarianceStamped, TwistStamped, TwistWithCovarianceStamped
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from sensor_msgs.msg import Imu, Range
from std_msgs.msg import Float64

from collab_uav_common.errors import ConfigError
from collab_uav_common.geometry import rotation_from_quaternion, rpy_from_quaternion
from collab_uav_common.params import param
from collab_uav_common.ros import conversions, qos
from collab_uav_common.ros.entry import run_node
from collab_uav_common.ros.parameters import declare_config
from collab_uav_estimation import estimation_messages as em
from collab_uav_estimation.filter_config import load_estimation_config
from collab_uav_estimation.relative_observer import RelativeEstimate, RelativeObserver
from collab_uav_estimation.vertical_filter import VerticalFilter


@dataclass(frozen=True)
class RelativeEstimatorConfig:
    """Parameters of the relative estimator node (config/relative_estimator.yaml)."""

    trigger: str = param('clock', 'when to publish: clock (/clock period boundaries, '
                         'simulation), timer (control period) or fix (after each camera fix, '
                         'timer while none comes)', choices=('clock', 'timer', 'fix'),
                         read_only=True)
    control_period_s: float = param(0.065, 'output period (paper: 0.065 s)', unit='s',
                                    low=0.005, high=1.0, read_only=True)
    front_sonar_topic: str = param('/front/sonar_height', 'the front UAV\'s altimeter',
                                   read_only=True)
    front_imu_topic: str = param('/front/imu', 'the front UAV\'s IMU (tilt and vertical '
                                 'acceleration for its height filter)', read_only=True)
    publish_prior: bool = param(False, 'before the first fix, publish prior_position_m (with a '
                                'huge variance) instead of nothing', read_only=True)
    prior_position_m: list[float] = param([2.5, 0.0, 0.0], 'prior relative position until the '
                                          'first fix', unit='m', low=-20.0, high=20.0,
                                          read_only=True)
    estimation_file: str = param('', 'estimation YAML (empty: the packaged one)',
                                 read_only=True)
    diagnostics_period_s: float = param(1.0, 'diagnostics period (steady clock)', unit='s',
                                        low=0.05, high=60.0)

    def __post_init__(self) -> None:
        if len(self.prior_position_m) != 3:
            raise ConfigError('needs 3 values (x, y, z)', key='prior_position_m')


class _Vehicle:
    """Height of one UAV from its IMU and sonar (the vertical complementary filter)."""

    def __init__(self, filt: VerticalFilter) -> None:
        self.filter = filt
        self.roll_pitch = (0.0, 0.0)

    def imu(self, t: float, accel: np.ndarray, q: np.ndarray) -> None:
        try:
            rot = rotation_from_quaternion(q)
            roll, pitch, _ = rpy_from_quaternion(q)
        except ValueError:
            return
        self.roll_pitch = (roll, pitch)
        self.filter.predict(t, accel, rot)


class RelativeEstimatorNode(Node):
    """Thin adapter: rear sensors + camera fixes → :class:`RelativeObserver` → relative state."""

    def __init__(self, **kwargs):
        super().__init__('relative_estimator', **kwargs)
        self.config = c = declare_config(self, RelativeEstimatorConfig)
        est = load_estimation_config(c.estimation_file or None)
        self.core = RelativeObserver(est.relative_position, est.relative_yaw,
                                     est.relative_height)
        self.vehicles = {'front': _Vehicle(VerticalFilter(est.vertical)),
                         'rear': _Vehicle(VerticalFilter(est.vertical))}
        self.frame_id = self.get_namespace().strip('/') + '/base_link'
        self.vel_pub = self.create_publisher(TwistWithCovarianceStamped, 'relative_velocity',
                                             qos.STATE_OUT)
        self.pose_pub = self.create_publisher(PoseWithCovarianceStamped, 'relative_pose',
                                              qos.STATE_OUT)
        self.yaw_pub = self.create_publisher(Float64, 'yaw_reference', qos.STATE)
        self.diag_pub = self.create_publisher(DiagnosticArray, '/diagnostics', qos.STATE)
        self.yaw_rate = 0.0
        self.published = 0
        self.repeats = 0
        self.priors = 0
        self.fix_outcomes: dict[str, int] = {}
        self.degraded_changes = 0
        self._degraded: bool | None = None
        self._last_t: float | None = None
        self._last_out: tuple | None = None
        self._last_output_steady = -math.inf
        self.create_subscription(Imu, 'imu', self._on_rear_imu, qos.SENSOR_IN)
        self.create_subscription(Imu, c.front_imu_topic, self._on_front_imu, qos.SENSOR_IN)
        self.create_subscription(TwistStamped, 'velocity', self._on_velocity, qos.SENSOR_IN)
        self.create_subscription(Range, 'sonar_height',
                                 lambda m: self._on_sonar('rear', m), qos.SENSOR_IN)
        self.create_subscription(Range, c.front_sonar_topic,
                                 lambda m: self._on_sonar('front', m), qos.SENSOR_IN)
        self.create_subscription(PoseWithCovarianceStamped, 'target_pose', self._on_fix,
                                 qos.STATE)
        self._steady = Clock(clock_type=ClockType.STEADY_TIME)
        if c.trigger == 'clock':
            # Last: when samples and /clock are ready together, the samples are served first.
            self.create_subscription(em.ClockMsg, '/clock', self._on_clock, qos.CLOCK)
        else:
            self.create_timer(c.control_period_s, self._on_timer)
        self.create_timer(c.diagnostics_period_s, self.publish_diagnostics, clock=self._steady)
        self.get_logger().info(f'relative estimator: trigger {c.trigger}, period '
                               f'{c.control_period_s} s')

    # --- inputs -------------------------------------------------------------------------------
    def _on_rear_imu(self, msg: Imu) -> None:
        omega, accel, q = em.imu_arrays(msg)
        if math.isfinite(omega[2]):
            self.yaw_rate = float(omega[2])  # body z rate ≈ yaw rate (small tilt)
        self.vehicles['rear'].imu(em.header_seconds(msg), accel, q)

    def _on_front_imu(self, msg: Imu) -> None:
        _, accel, q = em.imu_arrays(msg)
        self.vehicles['front'].imu(em.header_seconds(msg), accel, q)

    def _on_velocity(self, msg: TwistStamped) -> None:
        vx, vy = em.twist_linear_xy(msg)
        self.core.predict(em.header_seconds(msg), np.array([vx, vy]), self.yaw_rate)
        self._check_degraded()

    def _on_sonar(self, which: str, msg: Range) -> None:
        t = em.header_seconds(msg)
        vehicle = self.vehicles[which]
        vehicle.filter.update_sonar(t, float(msg.range), *vehicle.roll_pitch)
        front, rear = self.vehicles['front'].filter, self.vehicles['rear'].filter
        if front.initialized and rear.initialized:
            f, r = front.estimate(), rear.estimate()
            self.core.update_heights(t, f.z, r.z, f.vz, r.vz)

    def _on_fix(self, msg: PoseWithCovarianceStamped) -> None:
        xy, yaw, cov_xy, yaw_var = em.target_pose_arrays(msg)
        outcome, _ = self.core.update_camera(em.header_seconds(msg), xy, yaw, cov_xy, yaw_var)
        self.fix_outcomes[outcome] = self.fix_outcomes.get(outcome, 0) + 1
        self._check_degraded()
        if self.config.trigger == 'fix' and self.core.position.initialized:
            self._publish(self.get_clock().now().nanoseconds * 1e-9)

    # --- output -------------------------------------------------------------------------------
    def _on_clock(self, msg) -> None:
        self.on_period(conversions.stamp_to_seconds(msg.clock))

    def _on_timer(self) -> None:
        now_steady = self._steady.now().nanoseconds * 1e-9
        if (self.config.trigger == 'fix'
                and now_steady - self._last_output_steady < self.config.control_period_s):
            return  # fixes are coming: they drive the output
        self._publish(self.get_clock().now().nanoseconds * 1e-9)

    def on_period(self, t: float) -> None:
        """Publish the estimate for time ``t`` [s] once per control period (lockstep rule)."""
        last = self._last_t
        if last is not None and abs(t - last) < 1e-9:
            if self._last_out is not None:
                self._send(*self._last_out)
                self.repeats += 1
            return
        if last is not None and t > last and t - last < 0.5 * self.config.control_period_s:
            return
        self._last_t = t
        self._publish(t)

    def _publish(self, t: float) -> None:
        out = self.messages_at(t)
        if out is None:
            return
        self._last_out = out
        self._send(*out)
        self.published += 1
        self._last_output_steady = self._steady.now().nanoseconds * 1e-9

    def _send(self, twist, pose, yaw_ref) -> None:
        # Velocity first: the rear controller acts on relative_pose with the velocity it has.
        self.vel_pub.publish(twist)
        self.pose_pub.publish(pose)
        self.yaw_pub.publish(yaw_ref)

    def messages_at(self, t: float):
        """(relative_velocity, relative_pose, yaw_reference) messages for time ``t`` [s], or
        None when there is nothing to publish (no fix yet and no prior)."""
        e: RelativeEstimate = self.core.estimate()
        unknown = em.UNKNOWN_VARIANCE
        if not self.core.position.initialized:
            if not self.config.publish_prior:
                return None
            self.priors += 1
            position = np.asarray(self.config.prior_position_m, dtype=float)
            pos_cov = np.diag([unknown] * 3)
            velocity, vel_cov = np.zeros(3), np.diag([unknown] * 3)
            yaw, yaw_var = 0.0, unknown
        else:
            dt = t - e.time if math.isfinite(e.time) else 0.0
            dt = min(max(dt, 0.0), 0.5)  # extrapolate to the output time, never far
            velocity = np.nan_to_num(e.velocity, nan=0.0)
            vel_cov = e.velocity_cov.copy()
            position = e.position.copy()
            position[:2] = position[:2] + dt * velocity[:2]
            pos_cov = e.position_cov.copy()
            pos_cov[:2, :2] = pos_cov[:2, :2] + dt * dt * vel_cov[:2, :2]
            if not math.isfinite(position[2]):
                position[2] = self.config.prior_position_m[2]
                pos_cov[2, 2] = unknown
            if not math.isfinite(e.velocity[2]):
                vel_cov[2, 2] = unknown
            yaw, yaw_var = e.yaw, e.yaw_var
        yaw_ref = Float64(data=float(math.atan2(position[1], position[0])))  # eq 29
        return (em.relative_twist_msg(t, self.frame_id, velocity, vel_cov),
                em.relative_pose_msg(t, self.frame_id, position, yaw, pos_cov, yaw_var),
                yaw_ref)

    # --- diagnostics --------------------------------------------------------------------------
    def _check_degraded(self) -> None:
        degraded = self.core.position.degraded
        if degraded != self._degraded:
            self._degraded = degraded
            self.degraded_changes += 1
            self.publish_diagnostics()

    def diagnostic_values(self) -> dict[str, object]:
        e = self.core.estimate()
        values: dict[str, object] = {'published': self.published, 'repeats': self.repeats,
                                     'priors': self.priors, 'degraded': e.degraded,
                                     'time_since_fix_s': f'{e.time_since_fix:.3f}',
                                     'estimate_time_s': f'{e.time:.3f}'}
        values.update(e.counters)
        if self.core.position.initialized:
            var = max(e.position_cov[0, 0], e.position_cov[1, 1])
            values['position_std_m'] = f'{math.sqrt(var):.4f}'
        return values

    def publish_diagnostics(self) -> None:
        e = self.core.estimate()
        if e.degraded:
            level = conversions.WARN
            message = ('DEGRADED: no camera fix yet' if not self.core.position.initialized else
                       f'DEGRADED: coasting on optical flow for {e.time_since_fix:.2f} s')
        else:
            level, message = conversions.OK, 'tracking the target'
        name = f'{self.get_fully_qualified_name()}: relative estimate'
        stamp = (conversions.seconds_to_stamp(e.time) if math.isfinite(e.time)
                 else self.get_clock().now().to_msg())
        self.diag_pub.publish(conversions.diagnostic_array(
            stamp, [(name, level, message, self.diagnostic_values())]))


def main(args: list[str] | None = None) -> int:
    return run_node(RelativeEstimatorNode, args)


if __name__ == '__main__':
    raise SystemExit(main())
