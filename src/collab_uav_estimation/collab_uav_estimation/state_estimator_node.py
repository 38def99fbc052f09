"""Per-UAV state estimator node (paper §2, §6, §7.4): vehicle interface → ``odom``.

One per namespace (``front``, ``rear``). Feeds ``imu``, ``velocity`` (optical flow, body-yaw frame,
NaN when invalid), ``sonar_height`` and the vehicle's own ``cmd_vel`` into
:class:`~collab_uav_estimation.state_filters.VehicleStateEstimator` and publishes ``odom``
(nav_msgs/Odometry: pose in ``map``, twist in ``<ns>/base_link``, the filters' covariances)
once per control period, plus ``/diagnostics`` with the core's counters.

When an estimate is computed (parameter ``trigger``):

* ``clock`` (simulation): on ``/clock``. The simulator publishes period k's sensor samples, then
  ``/clock`` = t_k, and re-sends ``/clock`` = t_k while it waits for the commands of period k. A
  ``/clock`` that starts a new period (≥ half a period after the last output) runs the filters at
  t_k and publishes odom stamped t_k; a repeated t_k re-publishes that same message (the controller
  answers a repeated stamp with the same command), so in lockstep each period gets exactly one
  estimate, computed from the samples of (t_{k−1}, t_k]. A subscription rather than a sim-time
  timer: a timer fires when the clock *passes* a multiple of the period, which in lockstep is
  reached only after the controllers answered — one period late — and a resend would not fire it
  again. The /clock subscription is created last, so when samples and /clock are ready together
  the executor serves the samples first.
* ``timer`` (real flights): a wall/ROS-time timer at the control period, stamped now.

Before the first IMU sample the filters have no attitude; with ``publish_prior`` the node then
publishes the prior (``initial_position_m``, at rest, level, with the prior's variances: 1e4 rad²
on the unknown attitude) so a lockstep run can start at t = 0.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PoseStamped, TwistStamped
from nav_msgs.msg import Odometry
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from sensor_msgs.msg import Imu, Range

from collab_uav_common.errors import ConfigError
from collab_uav_common.params import param
from collab_uav_common.ros import conversions, qos
from collab_uav_common.ros.entry import run_node
from collab_uav_common.ros.parameters import declare_config
from collab_uav_estimation import estimation_messages as em
from collab_uav_estimation.filter_config import load_estimation_config
from collab_uav_estimation.state_filters import VehicleStateEstimator, load_axis_models


@dataclass(frozen=True)
class StateEstimatorConfig:
    """Parameters of the state estimator node (config/state_estimator.yaml)."""

    trigger: str = param('clock', 'when to publish odom: clock (/clock period boundaries, '
                         'simulation) or timer (control-period timer, real flights)',
                         choices=('clock', 'timer'), read_only=True)
    control_period_s: float = param(0.065, 'odometry period (paper: 0.065 s); must match the '
                                    'filters\' state.control_period', unit='s', low=0.005,
                                    high=1.0, read_only=True)
    initial_position_m: list[float] = param([0.0, 0.0, 0.0], 'start position in map (the '
                                            'dead-reckoning origin)', unit='m', low=-1e4,
                                            high=1e4, read_only=True)
    publish_prior: bool = param(True, 'publish the prior (initial position, at rest) until the '
                                'first IMU sample', read_only=True)
    mocap_topic: str = param('', 'optional absolute position (PoseStamped in map) fused into '
                             'the position; empty: dead reckoning only', read_only=True)
    estimation_file: str = param('', 'estimation YAML (empty: the packaged one)',
                                 read_only=True)
    model_file: str = param('', 'identified model YAML (empty: the packaged one)',
                            read_only=True)
    diagnostics_period_s: float = param(1.0, 'diagnostics period (steady clock)', unit='s',
                                        low=0.05, high=60.0)

    def __post_init__(self) -> None:
        if len(self.initial_position_m) != 3:
            raise ConfigError('needs 3 values (x, y, z)', key='initial_position_m')


class StateEstimatorNode(Node):
    """Thin adapter: vehicle interface messages → :class:`VehicleStateEstimator` → odom."""

    def __init__(self, **kwargs):
        super().__init__('state_estimator', **kwargs)
        self.config = c = declare_config(self, StateEstimatorConfig)
        est = load_estimation_config(c.estimation_file or None)
        if abs(est.state.control_period - c.control_period_s) > 1e-9:
            raise ConfigError(f'differs from the filters\' state.control_period '
                              f'{est.state.control_period} s', key='control_period_s')
        self.state_config = est.state
        self.core = VehicleStateEstimator(load_axis_models(c.model_file or None), est.state,
                                          est.vertical, c.initial_position_m)
        self.child_frame = self.get_namespace().strip('/') + '/base_link'
        if self.child_frame == '/base_link' or self.child_frame.startswith('/'):
            self.child_frame = 'base_link'
        self.odom_pub = self.create_publisher(Odometry, 'odom', qos.STATE_OUT)
        self.diag_pub = self.create_publisher(DiagnosticArray, '/diagnostics', qos.STATE)
        self.published = 0
        self.repeats = 0
        self.skipped = 0
        self.priors = 0
        self.samples = {'imu': 0, 'velocity': 0, 'sonar': 0, 'command': 0, 'mocap': 0}
        self.last_counters: dict[str, int] = {}
        self._last_t: float | None = None
        self._last_msg: Odometry | None = None
        self.create_subscription(Imu, 'imu', self._on_imu, qos.SENSOR_IN)
        self.create_subscription(TwistStamped, 'velocity', self._on_velocity, qos.SENSOR_IN)
        self.create_subscription(Range, 'sonar_height', self._on_sonar, qos.SENSOR_IN)
        self.create_subscription(TwistStamped, 'cmd_vel', self._on_command, qos.COMMAND)
        if c.mocap_topic:
            self.create_subscription(PoseStamped, c.mocap_topic, self._on_mocap, qos.SENSOR_IN)
        self._steady = Clock(clock_type=ClockType.STEADY_TIME)
        if c.trigger == 'clock':
            # Last: when samples and /clock are ready together, the samples are served first.
            self.create_subscription(em.ClockMsg, '/clock', self._on_clock, qos.CLOCK)
        else:
            self.create_timer(c.control_period_s, self._on_timer)
        self.create_timer(c.diagnostics_period_s, self.publish_diagnostics, clock=self._steady)
        self.get_logger().info(f'state estimator: trigger {c.trigger}, period '
                               f'{c.control_period_s} s, start {c.initial_position_m}')

    # --- inputs -------------------------------------------------------------------------------
    def _on_imu(self, msg: Imu) -> None:
        self.samples['imu'] += 1
        omega, accel, q = em.imu_arrays(msg)
        self.core.add_imu(em.header_seconds(msg), omega, accel, orientation_xyzw=q)

    def _on_velocity(self, msg: TwistStamped) -> None:
        self.samples['velocity'] += 1
        self.core.add_velocity(em.header_seconds(msg), *em.twist_linear_xy(msg))

    def _on_sonar(self, msg: Range) -> None:
        self.samples['sonar'] += 1
        self.core.add_sonar(em.header_seconds(msg), float(msg.range))

    def _on_command(self, msg: TwistStamped) -> None:
        self.samples['command'] += 1
        u = conversions.twist_command(msg)
        self.core.add_command(u[0], u[1], u[2])

    def _on_mocap(self, msg: PoseStamped) -> None:
        self.samples['mocap'] += 1
        p = conversions.pose_position(msg)
        self.core.add_position(em.header_seconds(msg), p[0], p[1])

    # --- output -------------------------------------------------------------------------------
    def _on_clock(self, msg) -> None:
        self.on_period(conversions.stamp_to_seconds(msg.clock))

    def _on_timer(self) -> None:
        self.on_period(self.get_clock().now().nanoseconds * 1e-9)

    def on_period(self, t: float) -> None:
        """Publish the estimate for time ``t`` [s] once per control period (lockstep rule)."""
        last = self._last_t
        if last is not None and abs(t - last) < 1e-9:
            if self._last_msg is not None:  # a re-sent period: the same answer
                self.odom_pub.publish(self._last_msg)
                self.repeats += 1
            return
        if last is not None and t > last and t - last < 0.5 * self.config.control_period_s:
            self.skipped += 1
            return
        self._last_t = t
        estimate = self.core.step(t)
        if estimate is None:
            if not self.config.publish_prior:
                return
            msg = self._prior(t)
            self.priors += 1
        else:
            self.last_counters = dict(estimate.counters)
            msg = em.odometry_msg(t, self.child_frame, estimate.position,
                                  estimate.orientation_xyzw, estimate.linear_velocity,
                                  estimate.angular_velocity, estimate.pose_covariance,
                                  estimate.twist_covariance)
        self._last_msg = msg
        self.odom_pub.publish(msg)
        self.published += 1

    def _prior(self, t: float) -> Odometry:
        s = self.state_config
        unknown = em.UNKNOWN_VARIANCE
        pose_cov = np.diag([s.initial_position_std ** 2] * 2 + [unknown] * 4)
        twist_cov = np.diag([1.0] * 3 + [unknown] * 3)
        return em.odometry_msg(t, self.child_frame, np.asarray(self.config.initial_position_m),
                               np.array([0.0, 0.0, 0.0, 1.0]), np.zeros(3), np.zeros(3),
                               pose_cov, twist_cov)

    def publish_diagnostics(self) -> None:
        values: dict[str, object] = {'published': self.published, 'repeats': self.repeats,
                                     'skipped': self.skipped, 'priors': self.priors,
                                     **{f'{k}_samples': n for k, n in self.samples.items()},
                                     'last_time_s': ('never' if self._last_t is None
                                                     else f'{self._last_t:.3f}')}
        values.update(self.last_counters)
        if self._last_msg is not None and self.published > self.priors:
            cov = np.asarray(self._last_msg.pose.covariance).reshape(6, 6)
            values['position_std_m'] = f'{math.sqrt(max(cov[0, 0], cov[1, 1])):.3f}'
        level, message = conversions.OK, 'estimating'
        if self.published == self.priors:
            level, message = conversions.WARN, 'no IMU yet: publishing the prior'
        elif self.last_counters.get('time_jumps', 0):
            message = 'estimating (time jumps seen: filters were reset)'
        name = f'{self.get_fully_qualified_name()}: state estimate'
        self.diag_pub.publish(conversions.diagnostic_array(
            self.get_clock().now().to_msg(), [(name, level, message, values)]))


def main(args: list[str] | None = None) -> int:
    return run_node(StateEstimatorNode, args)


if __name__ == '__main__':
    raise SystemExit(main())
