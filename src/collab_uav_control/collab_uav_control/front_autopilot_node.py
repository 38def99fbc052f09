"""Front UAV LQR position autopilot node (paper section 5.2.1).

Subscribes ``reference`` (geometry_msgs/PoseStamped in ``map``) and its state: ``odom``
(nav_msgs/Odometry from the state estimator) or motion capture (``/mocap/front/pose``), by the
``state_source`` parameter. Publishes ``cmd_vel`` once per state sample (at most once per control
period), ``/diagnostics``, and hover whenever its state is stale or invalid.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from geometry_msgs.msg import PoseStamped
from nav_msgs.msg import Odometry
from rclpy.time import Time

from collab_uav_common.errors import ConfigError
from collab_uav_common.geometry import rotation_from_quaternion
from collab_uav_common.params import param
from collab_uav_common.ros import conversions, qos
from collab_uav_common.ros.entry import run_node
from collab_uav_common.ros.parameters import declare_config
from collab_uav_control.controller_base_node import ControllerConfig, ControllerNode
from collab_uav_control.controllers import (HOVER, FrontAutopilot, PoseDifferentiator,
                                            VehicleState)
from collab_uav_control.gains import vehicle_gains
from collab_uav_control.reference_schedule import ReferenceSchedule


@dataclass(frozen=True)
class FrontAutopilotConfig(ControllerConfig):
    """Parameters of the front autopilot node (config/front_autopilot.yaml)."""

    state_source: str = param('mocap', 'state input: odom (on-board estimator) or mocap',
                              choices=('odom', 'mocap'), read_only=True)
    mocap_topic: str = param('/mocap/front/pose', 'motion-capture pose of this UAV',
                             read_only=True)
    reference_filter_tau_s: list[float] = param(
        [0.0, 0.0, 0.0, 0.0], 'intermediary low-pass time constants for x, y, z, yaw '
        '(0 = off; paper section 7.3)', unit='s', low=0.0, high=60.0)
    yaw_gain: float = param(1.0, 'yaw proportional gain', unit='1/rad', low=0.0, high=20.0)

    def __post_init__(self) -> None:
        super().__post_init__()
        if len(self.reference_filter_tau_s) != 4:
            raise ConfigError('needs 4 values (x, y, z, yaw)', key='reference_filter_tau_s')


class FrontAutopilotNode(ControllerNode):
    """Thin adapter: messages → :class:`FrontAutopilot` → cmd_vel."""

    def __init__(self, **kwargs):
        steady_clock = kwargs.pop('steady_clock', None)
        super().__init__('front_autopilot', **kwargs)
        self.config = declare_config(self, FrontAutopilotConfig)
        self.setup_control(['state'], control_period_s=self.config.control_period_s,
                           input_timeout_s=self.config.input_timeout_s,
                           diagnostics_period_s=self.config.diagnostics_period_s,
                           steady_clock=steady_clock)
        gains = vehicle_gains('front', self.config.yaw_gain, self.config.model_file,
                              self.config.lqr_file)
        self.core = FrontAutopilot(gains, self.config.control_period_s,
                                   tuple(self.config.reference_filter_tau_s))
        self.references = ReferenceSchedule()
        self._hold_reference: np.ndarray | None = None
        self.rejected_references = 0
        self._differentiator = PoseDifferentiator(self.config.mocap_velocity_tau_s)
        self.subscribe(PoseStamped, 'reference', self._on_reference, qos.COMMAND)
        if self.config.state_source == 'odom':
            self.subscribe(Odometry, 'odom', self._on_odom, qos.STATE, guard_input='state')
        else:
            self.subscribe(PoseStamped, self.config.mocap_topic, self._on_mocap,
                           qos.SENSOR_IN, guard_input='state')
        self.get_logger().info(
            f'front autopilot: state from {self.config.state_source}, gains x={gains.x.round(4)} '
            f'y={gains.y.round(4)} z={gains.z.round(4)} yaw={gains.yaw}')

    def hover_reasons(self) -> tuple[str, ...]:
        reasons = super().hover_reasons()
        if not self.references.has_any():
            reasons = reasons + ('no reference yet',)
        return reasons

    def _on_reference(self, msg: PoseStamped) -> None:
        position = conversions.pose_position(msg)
        _, _, yaw = conversions.pose_rpy(msg)
        reference = np.array([*position, yaw])
        if not np.all(np.isfinite(reference)):
            self.rejected_references += 1
            self.get_logger().warning('non-finite reference rejected', throttle_duration_sec=1.0)
            return
        self.references.add(Time.from_msg(msg.header.stamp).nanoseconds * 1e-9, reference)

    def _on_odom(self, msg: Odometry) -> None:
        arrays = conversions.odometry_arrays(msg)
        # Odometry twist is in the child (body) frame: rotate the linear velocity into map.
        q = msg.pose.pose.orientation
        try:
            velocity_map = rotation_from_quaternion([q.x, q.y, q.z, q.w]) @ arrays['velocity']
        except ValueError:
            velocity_map = np.full(3, np.nan)
        state = VehicleState(arrays['position'], velocity_map, arrays['rpy'], arrays['rates'])
        self._act(state, Time.from_msg(msg.header.stamp))

    def _on_mocap(self, msg: PoseStamped) -> None:
        position = conversions.pose_position(msg)
        rpy = np.array(conversions.pose_rpy(msg))
        stamp = Time.from_msg(msg.header.stamp)
        if not (np.all(np.isfinite(position)) and np.all(np.isfinite(rpy))):
            self.reject('state', msg.header.stamp)
            return
        self._differentiator.update(stamp.nanoseconds * 1e-9, position, rpy)
        state = VehicleState(position, self._differentiator.velocity_mps, rpy,
                             self._differentiator.rates_radps)
        self._act(state, stamp)

    def _act(self, state: VehicleState, stamp: Time) -> None:
        if not state.is_finite():
            self.reject('state', stamp.to_msg())
            self.get_logger().warning('non-finite state rejected', throttle_duration_sec=1.0)
            return
        self.guard.mark_fresh('state')
        t_s = stamp.nanoseconds * 1e-9
        reference = self.references.at(t_s)
        if reference is None:
            return
        action = self.due(t_s)
        if action == 'repeat':
            self.repeat_last_command()
        elif action == 'new':
            self.publish_command(self._safe_command(reference, state), stamp)

    def _safe_command(self, reference: np.ndarray, state: VehicleState) -> np.ndarray:
        """The LQR command, under the safety supervisor's action.

        hold: keep the position and heading where the hold began (the formation stops);
        land_both: hover while the drones' firmware lands them.
        """
        if self.safety_action == 'land_both':
            self.core.note_applied(HOVER)
            return HOVER.copy()
        if self.safety_action == 'hold':
            if self._hold_reference is None:
                self._hold_reference = np.array([*state.position_m, state.rpy_rad[2]])
            reference = self._hold_reference
        else:
            self._hold_reference = None
        return self.core.step(reference, state)

    def diagnostic_values(self) -> dict[str, object]:
        values = super().diagnostic_values()
        values['rejected_references'] = self.rejected_references
        return values


def main(args: list[str] | None = None) -> int:
    return run_node(FrontAutopilotNode, args)


if __name__ == '__main__':
    raise SystemExit(main())
