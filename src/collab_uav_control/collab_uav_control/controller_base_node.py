"""What both controller nodes share: the command output, the hover fallback and the diagnostics."""
from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import TwistStamped
from std_msgs.msg import String
from rclpy.clock import Clock, ClockType
from rclpy.event_handler import SubscriptionEventCallbacks
from rclpy.node import Node
from rclpy.time import Time

from collab_uav_common.errors import ConfigError
from collab_uav_common.params import param
from collab_uav_common.ros import conversions, qos
from collab_uav_control.controllers import HOVER, clamp_command
from collab_uav_control.input_guard import InputGuard


@dataclass(frozen=True)
class ControllerConfig:
    """Parameters both controller nodes share (the subclasses add their own)."""

    control_period_s: float = param(0.065, 'control period (paper: 0.065 s)', unit='s',
                                    low=0.005, high=1.0, read_only=True)
    # 0.4 s: hover must be on the wire <= 0.5 s after the state stops (reliability case 18), and
    # the check runs every WATCHDOG_PERIOD_S, so 0.4 + 0.02 + delivery stays inside the bound.
    input_timeout_s: float = param(0.4, 'state older than this (steady clock) gives hover',
                                   unit='s', low=0.01, high=10.0)
    mocap_velocity_tau_s: float = param(0.1, 'low-pass on motion-capture velocities', unit='s',
                                        low=0.0, high=5.0)
    model_file: str = param('', 'identified model YAML (empty: the packaged one)',
                            read_only=True)
    lqr_file: str = param('', 'LQR weights YAML (empty: the packaged one)', read_only=True)
    diagnostics_period_s: float = param(1.0, 'diagnostics period', unit='s', low=0.05,
                                        high=60.0)
    # Reliability case 16. 0 (the library default) requests none, so a third-party publisher
    # (a motion-capture driver) that offers no deadline still matches; the packaged params
    # files ask for one, because every publisher of the project's graph offers
    # qos.OFFERED_DEADLINE_S.
    input_deadline_s: float = param(0.0, 'DDS deadline requested on the state inputs; a miss '
                                    'marks the input stale at once (0: none; every publisher '
                                    'must then offer a deadline <= it)', unit='s', low=0.0,
                                    high=10.0, read_only=True)

    def __post_init__(self) -> None:
        if 0.0 < self.input_deadline_s < qos.OFFERED_DEADLINE_S:
            raise ConfigError(f'{self.input_deadline_s} s is below the {qos.OFFERED_DEADLINE_S} '
                              f's deadline the publishers offer: no publisher would match',
                              key='input_deadline_s')


# The watchdog checks staleness this often (steady clock), finer than the control period, so the
# hover follows the input timeout within 20 ms instead of within one 65 ms period.
WATCHDOG_PERIOD_S = 0.02
# Rejected (non-finite) samples reach /diagnostics within this long (steady), at most this often.
REJECTION_REPORT_S = 0.05


class ControllerNode(Node):
    """Base of the front autopilot and rear controller nodes.

    Subclasses compute a command when their state input arrives (event-driven: no waiting for a
    timer tick) and call :meth:`publish_command`. A steady-clock watchdog publishes hover at the
    control period while any state input is stale or invalid (once it has commanded at all), so
    ``/clock`` stopping or a dead estimator cannot leave an old command on the wire.
    """

    def setup_control(self, state_inputs: list[str], *, control_period_s: float,
                      input_timeout_s: float, diagnostics_period_s: float,
                      steady_clock: Callable[[], float] | None = None) -> None:
        """Create the command output, the input guard and the watchdog timers.

        Called by subclasses after they have read their parameters. ``steady_clock`` (seconds)
        replaces the monotonic clock in tests.
        """
        self._steady = Clock(clock_type=ClockType.STEADY_TIME)
        clock_fn = steady_clock or (lambda: self._steady.now().nanoseconds * 1e-9)
        self.guard = InputGuard(state_inputs, input_timeout_s, clock=clock_fn)
        self.control_period_s = control_period_s
        self.cmd_pub = self.create_publisher(TwistStamped, 'cmd_vel', qos.COMMAND_STREAM)
        self.diag_pub = self.create_publisher(DiagnosticArray, '/diagnostics', qos.STATE)
        self.commands_published = 0
        self.hover_commands = 0
        self.last_command = HOVER.copy()
        self._last_command_stamp_s: float | None = None
        self._last_command_msg: TwistStamped | None = None
        self._was_hovering_for: tuple[str, ...] = ()
        # The safety supervisor's coordinated action for the formation (none, hold, land_both).
        self.safety_action = 'none'
        self.qos_incompatible: dict[str, int] = {}
        self.deadline_missed: dict[str, int] = {}
        self.subscribe(String, '/safety/action', self._on_safety_action, qos.LATCHED)
        self._clock_fn = clock_fn
        self._last_hover_s: float | None = None
        # Rejected samples not yet in a published /diagnostics (the health flag of case 8):
        # reported within REJECTION_REPORT_S, not only at the next diagnostics period.
        self._unreported_rejections = 0
        self._last_diagnostics_s = -float('inf')
        self.create_timer(min(WATCHDOG_PERIOD_S, control_period_s), self._watchdog,
                          clock=self._steady)
        self.create_timer(diagnostics_period_s, self.publish_diagnostics, clock=self._steady)

    def subscribe(self, msg_type, topic: str, callback, qos_profile, guard_input: str = ''):
        """create_subscription with an incompatible-QoS handler: a publisher whose QoS cannot
        reach us (e.g. best effort to our reliable command input) is silent without one; here it
        is an ERROR in /diagnostics at once (reliability case 16).

        ``guard_input``: the state input this topic feeds. With ``input_deadline_s`` > 0 the
        subscription requests that DDS deadline, and a missed deadline marks the input stale at
        once (hover), without waiting for the steady-clock watchdog's next check.
        """
        deadline_s = getattr(self.config, 'input_deadline_s', 0.0) if guard_input else 0.0
        if deadline_s > 0.0:
            qos_profile = qos.requesting_deadline(qos_profile, deadline_s)
        def incompatible(event, topic=topic) -> None:
            self.qos_incompatible[topic] = self.qos_incompatible.get(topic, 0) + 1
            self.get_logger().error(f'incompatible QoS on {topic}: a publisher cannot reach this '
                                    f'subscription (policy {event.last_policy_kind})',
                                    throttle_duration_sec=5.0)
            self.publish_diagnostics()
        def missed(_event, topic=topic, name=guard_input) -> None:
            # Fires ``deadline_s`` after the last sample (DDS timer, wall clock): silent
            # without a callback, which is why every watched input registers this one.
            self.deadline_missed[topic] = self.deadline_missed.get(topic, 0) + 1
            self.guard.mark_stale(name)
            self._watchdog()

        return self.create_subscription(
            msg_type, topic, callback, qos_profile,
            event_callbacks=SubscriptionEventCallbacks(
                incompatible_qos=incompatible,
                deadline=missed if deadline_s > 0.0 else None))

    def _on_safety_action(self, msg: String) -> None:
        action = msg.data.strip()
        if action not in ('none', 'hold', 'land_both'):
            self.get_logger().warning(f'unknown safety action {action!r} ignored',
                                      throttle_duration_sec=5.0)
            return
        if action != self.safety_action:
            self.get_logger().warning(f'safety action: {action}')
        self.safety_action = action

    # --- output -------------------------------------------------------------------------------
    def publish_command(self, command: np.ndarray, stamp: Time | None = None) -> None:
        """Publish a clamped cmd_vel stamped with the measurement time (or now)."""
        msg = TwistStamped()
        msg.header.stamp = (stamp or self.get_clock().now()).to_msg()
        msg.header.frame_id = self.get_namespace().strip('/') + '/base_link'
        conversions.fill_twist_command(msg, clamp_command(command))
        self.cmd_pub.publish(msg)
        self._last_command_msg = msg
        self.commands_published += 1
        self.last_command = clamp_command(command)

    def due(self, stamp_s: float) -> str:
        """What a state sample stamped ``stamp_s`` should do: 'new', 'repeat' or 'skip'.

        'new': compute a command (at most one per control period, by measurement time; a time
        jump backwards, from a reset or a looped bag, restarts the schedule). 'repeat': the same
        sample again (a lockstep simulator re-sends a period's state when it did not get our
        command, e.g. during discovery): re-send the command computed for it. 'skip': too soon.
        """
        last = self._last_command_stamp_s
        if last is not None and abs(stamp_s - last) < 1e-9:
            return 'repeat'
        if last is None or stamp_s < last or stamp_s - last >= 0.5 * self.control_period_s:
            self._last_command_stamp_s = stamp_s
            return 'new'
        return 'skip'

    def reject(self, name: str, stamp_msg) -> None:
        """A non-finite or malformed sample of input ``name`` stamped ``stamp_msg``: count it and
        answer its period with hover at once (reliability case 8), stamped with the sample's time,
        instead of leaving the period unanswered until the watchdog (in lockstep the simulator
        would wait for it)."""
        self.guard.mark_rejected(name)
        self._unreported_rejections += 1
        stamp = Time.from_msg(stamp_msg)
        verdict = self.due(stamp.nanoseconds * 1e-9)
        if verdict == 'repeat':
            self.repeat_last_command()
        elif verdict == 'new':
            self.hover_commands += 1
            self.publish_command(HOVER, stamp)
            core = getattr(self, 'core', None)
            if core is not None:
                core.note_applied(HOVER)

    def repeat_last_command(self) -> None:
        """Re-send the last command message unchanged (same stamp, same values)."""
        if self._last_command_msg is not None:
            self.cmd_pub.publish(self._last_command_msg)

    def hover_reasons(self) -> tuple[str, ...]:
        """Why the controller cannot act now (stale state inputs, missing reference); () if it can."""
        return tuple(f'stale: {n}' for n in self.guard.stale_inputs())

    def _watchdog(self) -> None:
        if (self._unreported_rejections
                and self._clock_fn() - self._last_diagnostics_s >= REJECTION_REPORT_S):
            self.publish_diagnostics()
        reasons = self.hover_reasons()
        # Hover replaces a command that was on the wire; before the first command there is
        # nothing to replace (and a lockstep simulator must only see commands computed from its
        # state), so the watchdog starts once the controller has commanded.
        # While stale, hover goes out at once and then once per control period (the rate the
        # drone link expects), not at the watchdog's own rate.
        now = self._clock_fn()
        due = (not self._was_hovering_for or self._last_hover_s is None
               or now - self._last_hover_s >= self.control_period_s - 1e-6)
        if reasons and self.commands_published > 0 and due:
            self.hover_commands += 1
            self._last_hover_s = now
            self.publish_command(HOVER)
            core = getattr(self, 'core', None)
            if core is not None:  # the model's rate states need the command actually applied
                core.note_applied(HOVER)
        if reasons != self._was_hovering_for:
            if reasons:
                self.get_logger().warning('cannot control, hover: ' + ', '.join(reasons))
            else:
                self.get_logger().info('inputs fresh: controlling')
            self._was_hovering_for = reasons
            self.publish_diagnostics()

    # --- diagnostics --------------------------------------------------------------------------
    def diagnostic_values(self) -> dict[str, object]:
        values: dict[str, object] = {
            'commands_published': self.commands_published,
            'hover_commands': self.hover_commands,
            'last_command': ' '.join(f'{c:+.3f}' for c in self.last_command),
            'safety_action': self.safety_action,
        }
        for name, count in self.guard.rejected.items():
            values[f'rejected_{name}'] = count
        for topic, count in self.qos_incompatible.items():
            values[f'qos_incompatible {topic}'] = count
        for topic, count in self.deadline_missed.items():
            values[f'deadline_missed {topic}'] = count
        for name in self.guard.rejected:
            age = self.guard.age_s(name)
            values[f'age_{name}_s'] = 'never' if age is None else f'{age:.3f}'
        return values

    def publish_diagnostics(self) -> None:
        self._unreported_rejections = 0
        self._last_diagnostics_s = self._clock_fn()
        reasons = self.hover_reasons()
        level = conversions.WARN if reasons else conversions.OK
        message = 'hover: ' + ', '.join(reasons) if reasons else 'controlling'
        if self.qos_incompatible:
            level = conversions.ERROR
            message = ('incompatible QoS on ' + ', '.join(sorted(self.qos_incompatible)) + '; '
                       + message)
        name = f'{self.get_fully_qualified_name()}: control'
        self.diag_pub.publish(conversions.diagnostic_array(
            self.get_clock().now().to_msg(), [(name, level, message, self.diagnostic_values())]))
