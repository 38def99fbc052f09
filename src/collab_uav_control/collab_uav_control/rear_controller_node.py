"""Rear UAV relative-position LQR node (paper section 5.2.2, eqs. 22–25 and 29).

The relative state comes from the on-board camera observer (``relative_pose``,
``relative_velocity`` and the rear ``imu``; parameter ``state_source: camera``) or from motion
capture (``/mocap/front/pose`` and ``/mocap/rear/pose``; ``state_source: mocap``). The desired
relative position comes on ``relative_reference`` (PoseStamped in ``rear/base_link``) and defaults to
``relative_reference_m`` until one arrives. Publishes ``cmd_vel`` once per relative-state sample.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from geometry_msgs.msg import PoseStamped, PoseWithCovarianceStamped, TwistWithCovarianceStamped
from rclpy.time import Time
from sensor_msgs.msg import Imu

from collab_uav_common.errors import ConfigError
from collab_uav_common.geometry import rpy_from_quaternion
from collab_uav_common.params import param
from collab_uav_common.ros import conversions, qos
from collab_uav_common.ros.entry import run_node
from collab_uav_common.ros.parameters import declare_config
from collab_uav_control.controller_base_node import ControllerConfig, ControllerNode
from collab_uav_control.controllers import (HOVER, PoseDifferentiator, RearController,
                                            RelativeState,
                                            relative_state_from_poses)
from collab_uav_control.gains import vehicle_gains
from collab_uav_control.reference_schedule import ReferenceSchedule


@dataclass(frozen=True)
class RearControllerConfig(ControllerConfig):
    """Parameters of the rear controller node (config/rear_controller.yaml)."""

    state_source: str = param('mocap', 'relative state input: camera (on-board observer) or '
                              'mocap', choices=('camera', 'mocap'), read_only=True)
    front_mocap_topic: str = param('/mocap/front/pose', 'motion-capture pose of the front UAV',
                                   read_only=True)
    rear_mocap_topic: str = param('/mocap/rear/pose', 'motion-capture pose of this UAV',
                                  read_only=True)
    relative_reference_m: list[float] = param(
        [3.5, 0.0, 0.0], 'desired position of the front UAV in the rear body-yaw frame until '
        'relative_reference gives one (paper: 3.5 m; 2.5 m with the camera)', unit='m',
        low=-20.0, high=20.0)
    reference_filter_tau_s: list[float] = param(
        [0.0, 0.0, 0.0], 'low-pass time constants on the relative reference x, y, z (0 = off)',
        unit='s', low=0.0, high=60.0)
    yaw_gain: float = param(1.0, 'K_psi of eq. (25)', unit='1/rad', low=0.0, high=20.0)
    camera_sync: str = param('latest', "camera mode: the rear IMU sample paired with a relative "
                             "estimate: 'exact' (same stamp; lockstep simulation) or 'latest' "
                             "(latest at or before it; real flights)", choices=('exact', 'latest'),
                             read_only=True)
    mocap_max_skew_s: float = param(0.001, 'largest stamp difference between the two '
                                    'motion-capture poses combined into one relative state',
                                    unit='s', low=0.0, high=1.0)

    def __post_init__(self) -> None:
        super().__post_init__()
        if len(self.relative_reference_m) != 3:
            raise ConfigError('needs 3 values (x, y, z)', key='relative_reference_m')
        if len(self.reference_filter_tau_s) != 3:
            raise ConfigError('needs 3 values (x, y, z)', key='reference_filter_tau_s')


class RearControllerNode(ControllerNode):
    """Thin adapter: messages → :class:`RearController` → cmd_vel."""

    def __init__(self, **kwargs):
        steady_clock = kwargs.pop('steady_clock', None)
        super().__init__('rear_controller', **kwargs)
        self.config = declare_config(self, RearControllerConfig)
        inputs = (['relative_pose', 'relative_velocity', 'imu']
                  if self.config.state_source == 'camera' else ['front_mocap', 'rear_mocap'])
        self.setup_control(inputs, control_period_s=self.config.control_period_s,
                           input_timeout_s=self.config.input_timeout_s,
                           diagnostics_period_s=self.config.diagnostics_period_s,
                           steady_clock=steady_clock)
        gains = vehicle_gains('rear', self.config.yaw_gain, self.config.model_file,
                              self.config.lqr_file)
        self.core = RearController(gains, self.config.control_period_s,
                                   tuple(self.config.reference_filter_tau_s))
        self.references = ReferenceSchedule(np.array(self.config.relative_reference_m))
        self.rejected_references = 0
        self.subscribe(PoseStamped, 'relative_reference', self._on_reference,
                                 qos.COMMAND)
        if self.config.state_source == 'camera':
            self._velocities: dict[int, np.ndarray] = {}
            self._imus: dict[int, tuple[np.ndarray, np.ndarray]] = {}
            self._poses: dict[int, tuple[np.ndarray, object]] = {}
            self._imu: tuple[np.ndarray, np.ndarray] | None = None
            self.subscribe(PoseWithCovarianceStamped, 'relative_pose',
                           self._on_relative_pose, qos.STATE, guard_input='relative_pose')
            self.subscribe(TwistWithCovarianceStamped, 'relative_velocity',
                           self._on_relative_velocity, qos.STATE,
                           guard_input='relative_velocity')
            self.subscribe(Imu, 'imu', self._on_imu, qos.SENSOR_IN, guard_input='imu')
        else:
            self._front = PoseDifferentiator(self.config.mocap_velocity_tau_s)
            self._rear = PoseDifferentiator(self.config.mocap_velocity_tau_s)
            self._front_sample: tuple[float, np.ndarray, np.ndarray] | None = None
            self._rear_sample: tuple[float, np.ndarray, np.ndarray] | None = None
            self.subscribe(PoseStamped, self.config.front_mocap_topic,
                           lambda m: self._on_mocap(m, 'front'), qos.SENSOR_IN,
                           guard_input='front_mocap')
            self.subscribe(PoseStamped, self.config.rear_mocap_topic,
                           lambda m: self._on_mocap(m, 'rear'), qos.SENSOR_IN,
                           guard_input='rear_mocap')
        self.get_logger().info(
            f'rear controller: relative state from {self.config.state_source}, gains '
            f'x={gains.x.round(4)} y={gains.y.round(4)} z={gains.z.round(4)} yaw={gains.yaw}')

    def _on_reference(self, msg: PoseStamped) -> None:
        reference = conversions.pose_position(msg)
        if not np.all(np.isfinite(reference)):
            self.rejected_references += 1
            self.get_logger().warning('non-finite relative reference rejected',
                                      throttle_duration_sec=1.0)
            return
        self.references.add(Time.from_msg(msg.header.stamp).nanoseconds * 1e-9, reference)

    # --- camera mode ---------------------------------------------------------------------------
    # The observer publishes relative_pose and relative_velocity with one stamp; they are paired by
    # it, so a command never mixes two periods' estimates whatever order DDS delivers them in.
    # The rear attitude comes from the IMU: with camera_sync 'exact' (lockstep simulation, one
    # navdata sample per period) the sample of the same stamp, else the latest at or before it.
    def _on_relative_velocity(self, msg: TwistWithCovarianceStamped) -> None:
        v = msg.twist.twist.linear
        velocity = np.array([v.x, v.y, v.z], dtype=float)
        if not np.all(np.isfinite(velocity)):
            self.reject('relative_velocity', msg.header.stamp)
            return
        self.guard.mark_fresh('relative_velocity')
        self._velocities[self._stamp_ns(msg)] = velocity
        self._trim(self._velocities)
        self._try_camera_commands()

    def _on_imu(self, msg: Imu) -> None:
        q = msg.orientation
        w = msg.angular_velocity
        try:
            roll, pitch, _ = rpy_from_quaternion([q.x, q.y, q.z, q.w])
        except ValueError:
            self.reject('imu', msg.header.stamp)
            return
        rates = np.array([w.x, w.y], dtype=float)
        attitude = np.array([roll, pitch])
        if not (np.all(np.isfinite(rates)) and np.all(np.isfinite(attitude))):
            self.reject('imu', msg.header.stamp)
            return
        self.guard.mark_fresh('imu')
        self._imus[self._stamp_ns(msg)] = (attitude, rates)
        self._trim(self._imus)
        self._imu = (attitude, rates)
        self._try_camera_commands()

    def _on_relative_pose(self, msg: PoseWithCovarianceStamped) -> None:
        p = msg.pose.pose.position
        position = np.array([p.x, p.y, p.z], dtype=float)
        if not np.all(np.isfinite(position)):
            self.reject('relative_pose', msg.header.stamp)
            return
        self.guard.mark_fresh('relative_pose')
        self._poses[self._stamp_ns(msg)] = (position, msg.header.stamp)
        self._trim(self._poses)
        self._try_camera_commands()

    @staticmethod
    def _stamp_ns(msg) -> int:
        return msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec

    @staticmethod
    def _trim(buffer: dict, keep: int = 50) -> None:
        while len(buffer) > keep:
            buffer.pop(min(buffer))

    def _imu_for(self, stamp_ns: int) -> tuple[np.ndarray, np.ndarray] | None:
        if stamp_ns in self._imus:
            return self._imus[stamp_ns]
        if self.config.camera_sync == 'exact':
            return None
        earlier = [t for t in self._imus if t <= stamp_ns]
        return self._imus[max(earlier)] if earlier else self._imu

    def _try_camera_commands(self) -> None:
        for stamp_ns in sorted(self._poses):
            velocity = self._velocities.get(stamp_ns)
            imu = self._imu_for(stamp_ns)
            if velocity is None or imu is None:
                continue
            position, stamp_msg = self._poses.pop(stamp_ns)
            for older in [t for t in self._poses if t < stamp_ns]:
                self._poses.pop(older)  # superseded: never act on an older estimate afterwards
            attitude, rates = imu
            # The front UAV's attitude is not measured on board: the relative attitude of the
            # model (front minus rear) is taken as minus the rear's own, the front's a
            # disturbance.
            state = RelativeState(position, velocity, -attitude, -rates,
                                  math.atan2(position[1], position[0]))
            self._act(state, Time.from_msg(stamp_msg))

    # --- motion-capture mode ---------------------------------------------------------------------
    def _on_mocap(self, msg: PoseStamped, which: str) -> None:
        position = conversions.pose_position(msg)
        rpy = np.array(conversions.pose_rpy(msg))
        name = f'{which}_mocap'
        if not (np.all(np.isfinite(position)) and np.all(np.isfinite(rpy))):
            self.reject(name, msg.header.stamp)
            return
        self.guard.mark_fresh(name)
        stamp = Time.from_msg(msg.header.stamp)
        t = stamp.nanoseconds * 1e-9
        differentiator = self._front if which == 'front' else self._rear
        differentiator.update(t, position, rpy)
        sample = (t, position, rpy)
        if which == 'front':
            self._front_sample = sample
        else:
            self._rear_sample = sample
        front, rear = self._front_sample, self._rear_sample
        if front is None or rear is None:
            return
        # Act once both poses of the same instant are in: deterministic in lockstep simulation,
        # and what a motion-capture system gives (one frame stamp for every body).
        if abs(front[0] - rear[0]) > self.config.mocap_max_skew_s:
            return
        state = relative_state_from_poses(front[1], front[2], self._front.velocity_mps,
                                          self._front.rates_radps, rear[1], rear[2],
                                          self._rear.velocity_mps, self._rear.rates_radps)
        self._act(state, Time(nanoseconds=int(round(max(front[0], rear[0]) * 1e9)),
                              clock_type=stamp.clock_type))

    def _act(self, state: RelativeState, stamp: Time) -> None:
        if not state.is_finite():
            self.get_logger().warning('non-finite relative state rejected',
                                      throttle_duration_sec=1.0)
            return
        t_s = stamp.nanoseconds * 1e-9
        reference = self.references.at(t_s)
        if reference is None:
            return
        action = self.due(t_s)
        if action == 'repeat':
            self.repeat_last_command()
        elif action == 'new':
            if self.safety_action == 'land_both':  # hover while the firmware lands
                self.core.note_applied(HOVER)
                self.publish_command(HOVER, stamp)
            else:  # on hold the rear keeps the relative position: the formation stops with it
                self.publish_command(self.core.step(reference, state), stamp)

    def diagnostic_values(self) -> dict[str, object]:
        values = super().diagnostic_values()
        values['rejected_references'] = self.rejected_references
        values['relative_reference'] = ' '.join(f'{v:.3f}' for v in self.references.current)
        return values


def main(args: list[str] | None = None) -> int:
    return run_node(RearControllerNode, args)


if __name__ == '__main__':
    raise SystemExit(main())
