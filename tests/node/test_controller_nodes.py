"""Controller nodes in-process: a reference in gives the expected command out; stale or NaN gives hover.

Sim time is stepped by the test (it publishes /clock); staleness uses a fake steady clock that the
test advances, as the nodes' watchdogs run on a steady clock in real flights.
"""
from __future__ import annotations

import math
import time

import numpy as np
import pytest
from geometry_msgs.msg import (PoseStamped, PoseWithCovarianceStamped, TwistStamped,
                               TwistWithCovarianceStamped)
from rclpy.executors import SingleThreadedExecutor
from rclpy.parameter import Parameter
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import Imu

from collab_uav_common.geometry import quaternion_from_rpy
from collab_uav_common.ros import qos
from collab_uav_common.ros.conversions import seconds_to_stamp
from collab_uav_control.controller_base_node import REJECTION_REPORT_S
from collab_uav_control.controllers import (FrontAutopilot, RearController, RelativeState,
                                            VehicleState)
from collab_uav_control.gains import vehicle_gains
from support.clocks import FakeSteadyClock
from support.ros import spin_until


class Harness:
    """Test-side node: publishes /clock and inputs, records cmd_vel."""

    def __init__(self, context, namespace):
        from rclpy.node import Node
        self.node = Node('test_harness', context=context)
        self.clock_pub = self.node.create_publisher(Clock, '/clock', 10)
        self.commands: list[TwistStamped] = []
        self.node.create_subscription(TwistStamped, f'/{namespace}/cmd_vel',
                                      self.commands.append, 10)
        self.pubs: dict[str, object] = {}

    def pub(self, topic, msg_type):
        if topic not in self.pubs:
            self.pubs[topic] = self.node.create_publisher(msg_type, topic, 10)
        return self.pubs[topic]

    def set_time(self, t):
        self.clock_pub.publish(Clock(clock=seconds_to_stamp(t)))


def pose_msg(t, position, rpy=(0.0, 0.0, 0.0), frame='map'):
    msg = PoseStamped()
    msg.header.stamp = seconds_to_stamp(t)
    msg.header.frame_id = frame
    msg.pose.position.x, msg.pose.position.y, msg.pose.position.z = (float(v) for v in position)
    q = quaternion_from_rpy(*rpy)
    o = msg.pose.orientation
    o.x, o.y, o.z, o.w = (float(v) for v in q)
    return msg


def command_of(msg: TwistStamped) -> np.ndarray:
    t = msg.twist
    return np.array([t.linear.x, t.linear.y, t.linear.z, t.angular.z])


@pytest.fixture
def front(ros_context):
    from collab_uav_control.front_autopilot_node import FrontAutopilotNode
    steady = FakeSteadyClock()
    node = FrontAutopilotNode(context=ros_context, namespace='front', steady_clock=steady,
                              parameter_overrides=[Parameter('use_sim_time', value=True),
                                                   Parameter('input_timeout_s', value=0.5)])
    harness = Harness(ros_context, 'front')
    executor = SingleThreadedExecutor(context=ros_context)
    executor.add_node(node)
    executor.add_node(harness.node)
    yield node, harness, executor, steady
    executor.shutdown()
    node.destroy_node()
    harness.node.destroy_node()


def test_front_reference_gives_the_lqr_command(front):
    node, h, ex, steady = front
    h.set_time(1.0)
    h.pub('/front/reference', PoseStamped).publish(pose_msg(1.0, (1.0, 0.5, 1.5)))
    spin_until(ex, lambda: node.references.has_any())
    h.pub('/mocap/front/pose', PoseStamped).publish(pose_msg(1.0, (0.0, 0.0, 1.0)))
    assert spin_until(ex, lambda: node.commands_published > node.hover_commands)
    assert spin_until(ex, lambda: any(np.any(command_of(m) != 0) for m in h.commands))
    got = next(command_of(m) for m in h.commands if np.any(command_of(m) != 0))
    expected_core = FrontAutopilot(vehicle_gains('front', 1.0), 0.065)
    expected = expected_core.step(np.array([1.0, 0.5, 1.5, 0.0]),
                                  VehicleState(np.array([0.0, 0.0, 1.0]), np.zeros(3),
                                               np.zeros(3), np.zeros(3)))
    np.testing.assert_allclose(got, expected, atol=1e-9)
    # Reference ahead, to the left and above: tilt forward, tilt left, climb (REP 103 signs).
    assert got[0] > 0 and got[1] > 0 and got[2] > 0
    lqr_msgs = [m for m in h.commands if np.any(command_of(m) != 0)]
    assert lqr_msgs[0].header.stamp.sec == 1  # stamped with the measurement time


def test_front_stale_state_gives_hover_then_resumes(front):
    node, h, ex, steady = front
    h.set_time(1.0)
    h.pub('/front/reference', PoseStamped).publish(pose_msg(1.0, (1.0, 0.0, 1.0)))
    h.pub('/mocap/front/pose', PoseStamped).publish(pose_msg(1.0, (0.0, 0.0, 1.0)))
    assert spin_until(ex, lambda: len(h.commands) > 0 and command_of(h.commands[-1])[0] > 0)
    steady.t += 1.0  # no state for 1 s of steady time
    n = len(h.commands)
    assert spin_until(ex, lambda: len(h.commands) > n and
                      np.all(command_of(h.commands[-1]) == 0.0))
    assert node.hover_commands >= 1
    assert 'stale: state' in node.hover_reasons()
    h.set_time(2.0)
    h.pub('/mocap/front/pose', PoseStamped).publish(pose_msg(2.0, (0.0, 0.0, 1.0)))
    assert spin_until(ex, lambda: command_of(h.commands[-1])[0] > 0)


def test_front_nan_state_is_rejected_and_never_reaches_the_wire(front):
    from diagnostic_msgs.msg import DiagnosticArray
    node, h, ex, steady = front
    flags = []
    h.node.create_subscription(DiagnosticArray, '/diagnostics', lambda m: flags.extend(
        kv.value for st in m.status for kv in st.values if kv.key == 'rejected_state'), 10)
    h.set_time(1.0)
    h.pub('/front/reference', PoseStamped).publish(pose_msg(1.0, (1.0, 0.0, 1.0)))
    spin_until(ex, lambda: node.references.has_any())
    # the worst case for the report: the watchdog's 'stale: state' transition has just published
    # /diagnostics when the NaN arrives
    spin_until(ex, lambda: False, timeout_s=0.1)
    h.pub('/mocap/front/pose', PoseStamped).publish(pose_msg(1.0, (math.nan, 0.0, 1.0)))
    assert spin_until(ex, lambda: node.guard.rejected['state'] == 1)
    # its period is answered at once with hover, stamped with the sample's time (case 8), and
    # nothing is computed from the NaN
    assert spin_until(ex, lambda: len(h.commands) >= 1)
    spin_until(ex, lambda: False, timeout_s=0.2)
    assert node.commands_published == node.hover_commands >= 1  # then the watchdog's hovers
    # the health flag: the rejection is in /diagnostics within REJECTION_REPORT_S of steady time,
    # not at the next 1 s period. The fake steady clock stands still unless the test moves it, and
    # a diagnostics message published just before the rejection (the watchdog's 'stale: state'
    # transition) holds the report back for that long: move it on past that.
    steady.t += 2 * REJECTION_REPORT_S  # twice: 1000.05 - 1000.0 rounds below 0.05
    assert spin_until(ex, lambda: '1' in flags, timeout_s=0.5)
    assert h.commands[0].header.stamp.sec == 1 and h.commands[0].header.stamp.nanosec == 0
    for msg in h.commands:
        c = command_of(msg)
        assert np.all(np.isfinite(c)) and np.all(c == 0.0)


def test_front_without_reference_sends_no_lqr_command(front):
    node, h, ex, steady = front
    h.set_time(1.0)
    h.pub('/mocap/front/pose', PoseStamped).publish(pose_msg(1.0, (0.0, 0.0, 1.0)))
    spin_until(ex, lambda: False, timeout_s=0.3)
    assert all(np.all(command_of(m) == 0.0) for m in h.commands)
    assert 'no reference yet' in node.hover_reasons()
    # not vacuous: with a reference, the same harness receives the LQR's (non-zero) command
    h.pub('/front/reference', PoseStamped).publish(pose_msg(1.0, (1.0, 0.0, 1.0)))
    assert spin_until(ex, lambda: node.references.has_any())
    h.set_time(1.065)
    h.pub('/mocap/front/pose', PoseStamped).publish(pose_msg(1.065, (0.0, 0.0, 1.0)))
    assert spin_until(ex, lambda: any(np.any(command_of(m) != 0.0) for m in h.commands))


@pytest.fixture
def rear_factory(ros_context):
    created = []

    def make(source):
        from collab_uav_control.rear_controller_node import RearControllerNode
        steady = FakeSteadyClock()
        node = RearControllerNode(context=ros_context, namespace='rear', steady_clock=steady,
                                  parameter_overrides=[Parameter('use_sim_time', value=True),
                                                       Parameter('state_source', value=source)])
        harness = Harness(ros_context, 'rear')
        executor = SingleThreadedExecutor(context=ros_context)
        executor.add_node(node)
        executor.add_node(harness.node)
        created.append((executor, node, harness))
        return node, harness, executor, steady

    yield make
    for executor, node, harness in created:
        executor.shutdown()
        node.destroy_node()
        harness.node.destroy_node()


def test_rear_mocap_mode_holds_the_relative_reference(rear_factory):
    node, h, ex, steady = rear_factory('mocap')
    h.set_time(2.0)
    # The front UAV is 4.0 m ahead and 0.2 m to the left: 0.5 m too far for the 3.5 m reference.
    h.pub('/mocap/front/pose', PoseStamped).publish(pose_msg(2.0, (4.0, 0.2, 1.0)))
    h.pub('/mocap/rear/pose', PoseStamped).publish(pose_msg(2.0, (0.0, 0.0, 1.0)))
    assert spin_until(ex, lambda: any(np.any(command_of(m) != 0) for m in h.commands))
    got = next(command_of(m) for m in h.commands if np.any(command_of(m) != 0))
    core = RearController(vehicle_gains('rear', 1.0), 0.065)
    expected = core.step(np.array([3.5, 0.0, 0.0]),
                         RelativeState(np.array([4.0, 0.2, 0.0]), np.zeros(3), np.zeros(2),
                                       np.zeros(2), math.atan2(0.2, 4.0)))
    np.testing.assert_allclose(got, expected, atol=1e-9)
    # Follow the front UAV: tilt forward, tilt left, yaw left towards it.
    assert got[0] > 0 and got[1] > 0 and got[3] > 0


def test_rear_mocap_waits_for_both_poses_of_one_instant(rear_factory):
    node, h, ex, steady = rear_factory('mocap')
    h.set_time(2.0)
    h.pub('/mocap/front/pose', PoseStamped).publish(pose_msg(2.0, (4.0, 0.0, 1.0)))
    h.pub('/mocap/rear/pose', PoseStamped).publish(pose_msg(1.935, (0.0, 0.0, 1.0)))
    spin_until(ex, lambda: False, timeout_s=0.3)
    assert all(np.all(command_of(m) == 0.0) for m in h.commands)
    # not vacuous: the rear pose of the same instant completes the pair, and a command comes
    h.pub('/mocap/rear/pose', PoseStamped).publish(pose_msg(2.0, (0.0, 0.0, 1.0)))
    assert spin_until(ex, lambda: any(np.any(command_of(m) != 0.0) for m in h.commands))


def test_rear_camera_mode_uses_the_observer_outputs(rear_factory):
    node, h, ex, steady = rear_factory('camera')
    h.set_time(3.0)
    imu = Imu()
    imu.header.stamp = seconds_to_stamp(3.0)
    imu.orientation.w = 1.0
    h.pub('/rear/imu', Imu).publish(imu)
    vel = TwistWithCovarianceStamped()
    vel.header.stamp = seconds_to_stamp(3.0)
    h.pub('/rear/relative_velocity', TwistWithCovarianceStamped).publish(vel)
    spin_until(ex, lambda: node._imu is not None and len(node._velocities) > 0)
    rel = PoseWithCovarianceStamped()
    rel.header.stamp = seconds_to_stamp(3.0)
    rel.pose.pose.position.x = 2.0  # closer than the 3.5 m reference: back off
    rel.pose.pose.orientation.w = 1.0
    h.pub('/rear/relative_pose', PoseWithCovarianceStamped).publish(rel)
    assert spin_until(ex, lambda: len(h.commands) > 0 and command_of(h.commands[-1])[0] != 0)
    assert command_of(h.commands[-1])[0] < 0


def test_unknown_parameter_stops_the_node_naming_the_key(ros_context):
    from collab_uav_common.errors import ConfigError
    from collab_uav_control.front_autopilot_node import FrontAutopilotNode
    with pytest.raises(ConfigError, match="'yaw_gian'"):
        FrontAutopilotNode(context=ros_context, namespace='front',
                           parameter_overrides=[Parameter('yaw_gian', value=1.0)])


def test_wrong_type_stops_the_node_naming_the_key(ros_context):
    from collab_uav_common.errors import ConfigError
    from collab_uav_control.rear_controller_node import RearControllerNode
    with pytest.raises(ConfigError, match="'relative_reference_m'.*expected a list"):
        RearControllerNode(context=ros_context, namespace='rear',
                           parameter_overrides=[Parameter('relative_reference_m', value='far')])


def test_bad_params_file_exits_with_a_message_naming_file_and_key(tmp_path, domain_id):
    import os
    import subprocess
    import sys
    from pathlib import Path
    bad = tmp_path / 'bad_front.yaml'
    bad.write_text('/**/front_autopilot:\n  ros__parameters:\n    input_timeout_s: -1.0\n')
    exe = Path(sys.executable).parent / 'front_autopilot'
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain_id))
    result = subprocess.run([str(exe), '--ros-args', '-r', '__ns:=/front', '--params-file',
                             str(bad)], capture_output=True, text=True, timeout=60, env=env)
    assert result.returncode == 2
    assert str(bad) in result.stderr and "'input_timeout_s'" in result.stderr
    assert 'below the minimum' in result.stderr


def test_safety_hold_freezes_the_front_reference_and_land_hovers(front):
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
    from std_msgs.msg import String
    node, h, ex, steady = front
    latched = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL)
    action = h.node.create_publisher(String, '/safety/action', latched)
    h.set_time(1.0)
    h.pub('/front/reference', PoseStamped).publish(pose_msg(1.0, (1.0, 0.0, 1.0)))
    spin_until(ex, lambda: node.references.has_any())
    action.publish(String(data='hold'))
    assert spin_until(ex, lambda: node.safety_action == 'hold')
    h.pub('/mocap/front/pose', PoseStamped).publish(pose_msg(1.0, (0.0, 0.0, 1.0)))
    assert spin_until(ex, lambda: len(h.commands) > 0)
    # holding where it is: no pull towards the 1 m reference
    np.testing.assert_allclose(command_of(h.commands[-1])[:3], 0.0, atol=1e-9)
    action.publish(String(data='land_both'))
    assert spin_until(ex, lambda: node.safety_action == 'land_both')
    h.pub('/mocap/front/pose', PoseStamped).publish(pose_msg(1.065, (0.0, 0.0, 1.0)))
    assert spin_until(ex, lambda: len(h.commands) > 1)
    assert np.all(command_of(h.commands[-1]) == 0.0)
    action.publish(String(data='none'))
    assert spin_until(ex, lambda: node.safety_action == 'none')
    h.pub('/mocap/front/pose', PoseStamped).publish(pose_msg(1.13, (0.0, 0.0, 1.0)))
    assert spin_until(ex, lambda: command_of(h.commands[-1])[0] > 0)


def test_incompatible_qos_is_an_error_in_diagnostics_at_once(front):
    """Reliability case 16: a best-effort publisher cannot reach the reliable reference input;
    without an event handler that is silent, here it is an ERROR at once."""
    from diagnostic_msgs.msg import DiagnosticArray
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    node, h, ex, steady = front
    errors = []
    h.node.create_subscription(
        DiagnosticArray, '/diagnostics',
        lambda m: errors.extend(s for s in m.status if s.level == b'\x02'), 10)
    h.node.create_publisher(PoseStamped, '/front/reference',
                            QoSProfile(depth=10, reliability=ReliabilityPolicy.BEST_EFFORT))
    # published from the event callback itself, not at the next 1 s diagnostics period
    assert spin_until(ex, lambda: bool(errors), timeout_s=5.0)
    assert 'incompatible QoS on reference' in errors[0].message
    assert node.qos_incompatible == {'reference': 1}


@pytest.fixture
def front_with_deadline(ros_context):
    """A front autopilot that requests a 0.3 s DDS deadline on its motion-capture input (real
    steady clock: the deadline, not the watchdog, must be what fires first)."""
    from collab_uav_control.front_autopilot_node import FrontAutopilotNode
    node = FrontAutopilotNode(context=ros_context, namespace='front', parameter_overrides=[
        Parameter('use_sim_time', value=True), Parameter('input_timeout_s', value=5.0),
        Parameter('input_deadline_s', value=0.3)])
    harness = Harness(ros_context, 'front')
    executor = SingleThreadedExecutor(context=ros_context)
    executor.add_node(node)
    executor.add_node(harness.node)
    yield node, harness, executor
    executor.shutdown()
    node.destroy_node()
    harness.node.destroy_node()


def test_case16_a_missed_deadline_marks_the_state_stale_and_hovers(front_with_deadline):
    """Reliability case 16: the publisher stops; the registered deadline callback fires within
    deadline + 50 ms of its last sample and the controller hovers at once (its steady-clock
    watchdog, at 5 s here, would not have fired yet)."""
    node, h, ex = front_with_deadline
    mocap = h.node.create_publisher(PoseStamped, '/mocap/front/pose', qos.SENSOR_OUT)
    h.set_time(1.0)
    h.pub('/front/reference', PoseStamped).publish(pose_msg(1.0, (1.0, 0.0, 1.0)))
    assert spin_until(ex, lambda: node.references.has_any())
    last = None
    for k in range(10):  # a stream at 20 Hz, then silence
        h.set_time(1.0 + 0.05 * k)
        mocap.publish(pose_msg(1.0 + 0.05 * k, (0.0, 0.0, 1.0)))
        last = time.monotonic()
        spin_until(ex, lambda: False, timeout_s=0.05)
    assert node.commands_published > node.hover_commands, 'it was controlling'
    assert node.deadline_missed == {}
    fired = []
    assert spin_until(ex, lambda: bool(node.deadline_missed) and (
        fired.append(time.monotonic()) or True), timeout_s=2.0)
    assert fired[0] - last <= 0.3 + 0.05, fired[0] - last
    assert node.deadline_missed == {'/mocap/front/pose': 1}
    assert 'stale: state' in node.hover_reasons()
    assert np.all(command_of(h.commands[-1]) == 0.0) or spin_until(
        ex, lambda: np.all(command_of(h.commands[-1]) == 0.0), timeout_s=0.2)
    # a fresh sample ends it
    h.set_time(2.0)
    mocap.publish(pose_msg(2.0, (0.0, 0.0, 1.0)))
    assert spin_until(ex, lambda: node.hover_reasons() == ())


def test_case16_a_publisher_offering_no_deadline_is_an_incompatible_qos_error(
        front_with_deadline):
    """The trap of requested deadlines: a writer that offers none never matches; the controller
    says so at once instead of silently hearing nothing."""
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    node, h, ex = front_with_deadline
    h.node.create_publisher(PoseStamped, '/mocap/front/pose',
                            QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE))
    assert spin_until(ex, lambda: bool(node.qos_incompatible), timeout_s=5.0)
    assert '/mocap/front/pose' in node.qos_incompatible


def test_input_deadline_below_the_offered_one_is_a_config_error(ros_context):
    from collab_uav_common.errors import ConfigError
    from collab_uav_control.front_autopilot_node import FrontAutopilotNode
    with pytest.raises(ConfigError, match='input_deadline_s'):
        FrontAutopilotNode(context=ros_context, namespace='front', parameter_overrides=[
            Parameter('input_deadline_s', value=0.05)])


def test_case16_a_late_joining_controller_gets_no_old_setpoint(ros_context):
    """References are volatile (qos.COMMAND): a controller that starts after a reference was
    published never flies to it; only a reference sent while it runs counts."""
    from collab_uav_control.front_autopilot_node import FrontAutopilotNode
    harness = Harness(ros_context, 'front')
    ref_pub = harness.node.create_publisher(PoseStamped, '/front/reference', qos.COMMAND)
    ref_pub.publish(pose_msg(0.0, (3.0, 0.0, 1.0)))
    node = FrontAutopilotNode(context=ros_context, namespace='front',
                              parameter_overrides=[Parameter('use_sim_time', value=True)])
    executor = SingleThreadedExecutor(context=ros_context)
    executor.add_node(node)
    executor.add_node(harness.node)
    try:
        assert spin_until(executor, lambda: ref_pub.get_subscription_count() > 0)
        spin_until(executor, lambda: False, timeout_s=0.5)
        assert not node.references.has_any()
        ref_pub.publish(pose_msg(0.0, (1.0, 0.0, 1.0)))  # a live one arrives
        assert spin_until(executor, lambda: node.references.has_any())
    finally:
        executor.shutdown()
        node.destroy_node()
        harness.node.destroy_node()
