"""Safety supervisor node in-process: inputs published over DDS, /safety/action and land out.

Ages use a fake steady clock that the test advances (the node's decision timer itself runs on the
real steady clock, so it keeps deciding when /clock stops).
"""
from __future__ import annotations

import time

import pytest
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PoseStamped
from rclpy.executors import SingleThreadedExecutor
from rclpy.parameter import Parameter
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import BatteryState
from std_msgs.msg import Empty, String

from collab_uav_common.ros import conversions, qos
from collab_uav_common.ros.conversions import seconds_to_stamp
from support.clocks import FakeSteadyClock
from support.ros import spin_until

REQUIRED = ['/front/front_autopilot', '/rear/rear_controller']


class Harness:
    """Test-side node: publishes the supervisor's inputs, records its outputs."""

    def __init__(self, context):
        from rclpy.node import Node
        self.node = Node('safety_harness', context=context)
        self.actions: list[str] = []
        self.lands: dict[str, list[float]] = {'front': [], 'rear': []}
        self.status: list[DiagnosticArray] = []
        self.node.create_subscription(String, '/safety/action',
                                      lambda m: self.actions.append(m.data), qos.LATCHED)
        for v in ('front', 'rear'):
            self.node.create_subscription(Empty, f'/{v}/land',
                                          lambda _m, v=v: self.lands[v].append(time.monotonic()),
                                          qos.COMMAND)
        self.node.create_subscription(DiagnosticArray, '/safety/status', self.status.append,
                                      qos.STATE)
        self.pubs: dict[str, object] = {}
        self.stamp_s: float | None = None  # pose stamps: None = the wall clock now (no sim time)

    def pub(self, topic, msg_type, profile=qos.STATE):
        if topic not in self.pubs:
            self.pubs[topic] = self.node.create_publisher(msg_type, topic, profile)
        return self.pubs[topic]

    def flight_state(self, vehicle, state):
        self.pub(f'/{vehicle}/flight_state', String, qos.LATCHED).publish(String(data=state))

    def battery(self, vehicle, fraction):
        self.pub(f'/{vehicle}/battery', BatteryState, qos.SENSOR_OUT).publish(
            BatteryState(percentage=float(fraction)))

    def pose(self, vehicle, stamp_s, position):
        msg = PoseStamped()
        if stamp_s is None:
            stamp_s = self.stamp_s
        msg.header.stamp = (seconds_to_stamp(stamp_s) if stamp_s is not None
                            else self.node.get_clock().now().to_msg())
        msg.header.frame_id = 'map'
        msg.pose.position.x, msg.pose.position.y, msg.pose.position.z = position
        msg.pose.orientation.w = 1.0
        self.pub(f'/mocap/{vehicle}/pose', PoseStamped, qos.SENSOR_OUT).publish(msg)

    def diagnostics(self, statuses):
        self.pub('/diagnostics', DiagnosticArray).publish(
            conversions.diagnostic_array(seconds_to_stamp(0.0), statuses))

    def heartbeats(self, estimator_level=conversions.OK, estimator_message='tracking the target'):
        statuses = [(f'{n}: control', conversions.OK, 'controlling', {}) for n in REQUIRED]
        statuses.append(('/rear/relative_estimator: relative estimate', estimator_level,
                         estimator_message, {'degraded': estimator_level != conversions.OK}))
        self.diagnostics(statuses)

    def clock(self, t_s):
        self.pub('/clock', Clock, qos.CLOCK).publish(Clock(clock=seconds_to_stamp(t_s)))

    def healthy(self, stamp_s=None):
        for v in ('front', 'rear'):
            self.flight_state(v, 'flying')
            self.battery(v, 0.8)
        self.pose('front', stamp_s, (1.75, 0.0, 1.0))
        self.pose('rear', stamp_s, (-1.75, 0.0, 1.0))
        self.heartbeats()


def make(ros_context, *overrides):
    from collab_uav_control.safety_supervisor_node import SafetySupervisorNode
    steady = FakeSteadyClock()
    node = SafetySupervisorNode(context=ros_context, steady_clock=steady,
                                parameter_overrides=[Parameter('required_nodes', value=REQUIRED),
                                                     *overrides])
    harness = Harness(ros_context)
    executor = SingleThreadedExecutor(context=ros_context)
    executor.add_node(node)
    executor.add_node(harness.node)
    return node, harness, executor, steady


@pytest.fixture
def supervisor(ros_context):
    node, harness, executor, steady = make(ros_context)
    yield node, harness, executor, steady
    executor.shutdown()
    node.destroy_node()
    harness.node.destroy_node()


@pytest.fixture
def sim_time_supervisor(ros_context):
    node, harness, executor, steady = make(ros_context, Parameter('use_sim_time', value=True))
    yield node, harness, executor, steady
    executor.shutdown()
    node.destroy_node()
    harness.node.destroy_node()


def settle_healthy(node, h, ex):
    """Publish healthy inputs until the supervisor has seen all of them and says none."""
    def seen():
        i = node.inputs(node.steady_now())
        return (i.front.battery_percent is not None and i.rear.battery_percent is not None
                and i.front.flight_state == 'flying' and i.rear.flight_state == 'flying'
                and i.separation_m is not None and i.estimator_degraded is False
                and all(a is not None for a in i.heartbeat_ages_s.values()))
    deadline = time.monotonic() + 5.0
    while not seen() and time.monotonic() < deadline:
        h.healthy()
        spin_until(ex, seen, 0.2)
    assert seen()
    assert spin_until(ex, lambda: h.actions and h.actions[-1] == 'none')
    assert node.supervisor.action == 'none'


def test_latched_action_starts_as_none(supervisor):
    node, h, ex, steady = supervisor
    assert spin_until(ex, lambda: h.actions == ['none'])


def test_critical_battery_lands_both_drones_together(supervisor):
    node, h, ex, steady = supervisor
    settle_healthy(node, h, ex)
    h.battery('rear', 0.05)
    assert spin_until(ex, lambda: h.lands['front'] and h.lands['rear'])
    assert h.actions[-1] == 'land_both'
    assert abs(h.lands['front'][0] - h.lands['rear'][0]) < 0.5
    assert any('battery: rear 5 %' in r for r in node.supervisor.reasons)
    # land is re-sent while land_both lasts
    steady.t += 0.6
    assert spin_until(ex, lambda: len(h.lands['front']) >= 2 and len(h.lands['rear']) >= 2)
    assert spin_until(ex, lambda: any(s.status[0].level == bytes([conversions.ERROR])
                                      for s in h.status))


def test_front_emergency_holds_then_lands_within_half_a_second(supervisor):
    node, h, ex, steady = supervisor
    settle_healthy(node, h, ex)
    h.flight_state('front', 'emergency')
    assert spin_until(ex, lambda: h.actions[-1] == 'hold')
    start = steady.t
    while node.supervisor.action != 'land_both' and steady.t - start < 1.0:
        steady.t += 0.05
        spin_until(ex, lambda: False, 0.03)
    assert node.supervisor.action == 'land_both'
    assert steady.t - start <= 0.5
    assert spin_until(ex, lambda: h.lands['front'] and h.lands['rear'])


def test_estimator_degraded_and_bridge_link_are_parsed_from_diagnostics(supervisor):
    node, h, ex, steady = supervisor
    settle_healthy(node, h, ex)
    h.heartbeats(conversions.WARN, 'DEGRADED: coasting on optical flow for 0.20 s')
    assert spin_until(ex, lambda: h.actions[-1] == 'hold')
    assert 'estimator: DEGRADED' in node.supervisor.reasons
    h.heartbeats()
    assert spin_until(ex, lambda: node.inputs(steady.t).estimator_degraded is False)
    node.decide()  # a decision sees it healthy now ...
    steady.t += 0.6  # ... and again after longer than recovery_s
    assert spin_until(ex, lambda: h.actions[-1] == 'none')
    h.diagnostics([('ardrone_bridge /front', conversions.WARN, 'navdata degraded',
                    {'connected': True, 'link_quality': 0.3})])
    assert spin_until(ex, lambda: node.inputs(steady.t).front.link == 'degraded')
    h.diagnostics([('ardrone_bridge /rear', conversions.ERROR, 'no navdata from the drone',
                    {'connected': False, 'link_quality': 0.0, 'state.cutout': True})])
    assert spin_until(ex, lambda: node.inputs(steady.t).rear.link == 'lost')
    assert node.inputs(steady.t).rear.state_bits == frozenset({'cutout'})
    assert spin_until(ex, lambda: h.actions[-1] in ('hold', 'land_both'))


def test_bridge_security_alarm_is_parsed_and_lands_both(supervisor):
    node, h, ex, steady = supervisor
    settle_healthy(node, h, ex)
    h.diagnostics([('ardrone_bridge /rear', conversions.ERROR, 'SECURITY: uncommanded land',
                    {'connected': True, 'link_quality': 1.0, 'security_alarm': True,
                     'security_reason': 'uncommanded land', 'security_bits': '0x00040000'})])
    assert spin_until(ex, lambda: node.inputs(steady.t).rear.security_alarm is not None)
    assert '0x00040000' in node.inputs(steady.t).rear.security_alarm
    assert spin_until(ex, lambda: h.actions[-1] in ('hold', 'land_both'))
    steady.t += 0.4
    assert spin_until(ex, lambda: h.lands['front'] and h.lands['rear'])


def test_stale_required_node_holds_then_lands(supervisor):
    node, h, ex, steady = supervisor
    settle_healthy(node, h, ex)
    steady.t += 2.6  # no heartbeat for longer than heartbeat_timeout_s; poses stale too
    assert spin_until(ex, lambda: h.actions[-1] == 'hold')
    assert any('liveliness' in r for r in node.supervisor.reasons)
    steady.t += 2.0
    assert spin_until(ex, lambda: h.actions[-1] == 'land_both')


def test_a_command_stream_that_loses_its_writer_holds_at_once(supervisor):
    """Case 17 by DDS liveliness: the rear command writer goes away while every heartbeat is
    fresh; the supervisor's watch subscription reports it and the formation holds."""
    from geometry_msgs.msg import TwistStamped
    from rclpy.node import Node
    node, h, ex, steady = supervisor
    controller = Node('fake_rear_controller', context=node.context)
    ex.add_node(controller)
    writer = controller.create_publisher(TwistStamped, '/rear/cmd_vel', qos.COMMAND_STREAM)
    # (a reader counts a writer alive from its first message or liveliness assertion)
    assert spin_until(ex, lambda: writer.publish(TwistStamped()) or
                      node.writers_alive['/rear/cmd_vel'] == 1)
    settle_healthy(node, h, ex)
    assert node.writers_lost() == frozenset()
    controller.destroy_publisher(writer)
    assert spin_until(ex, lambda: node.writers_lost() == frozenset({'/rear/cmd_vel'}))
    steady.t += 2 * node.config.lease_confirm_s  # it stays lost long enough to count
    assert spin_until(ex, lambda: h.actions[-1] == 'hold')
    assert node.writers_lost() == frozenset({'/rear/cmd_vel'})
    assert any('/rear/cmd_vel' in r and 'lease' in r for r in node.supervisor.reasons)
    # a new writer (the node restarted) is alive again
    writer = controller.create_publisher(TwistStamped, '/rear/cmd_vel', qos.COMMAND_STREAM)
    assert spin_until(ex, lambda: writer.publish(TwistStamped()) or
                      node.writers_lost() == frozenset())
    ex.remove_node(controller)
    controller.destroy_node()


def test_a_watched_topic_of_unknown_type_is_a_config_error(ros_context):
    from collab_uav_common.errors import ConfigError
    with pytest.raises(ConfigError, match='liveliness_topics'):
        make(ros_context, Parameter('liveliness_topics', value=['/rear/status']))


def test_clock_stall_does_not_stop_the_supervisor(sim_time_supervisor):
    node, h, ex, steady = sim_time_supervisor
    ros_timer_calls = []
    node.create_timer(0.01, lambda: ros_timer_calls.append(1))  # a ROS-time (sim) timer
    h.clock(5.0)
    h.stamp_s = 5.0
    assert spin_until(ex, lambda: node.get_clock().now().nanoseconds > 0)
    settle_healthy(node, h, ex)
    for v in ('front', 'rear'):
        h.pose(v, 5.0, (1.75 if v == 'front' else -1.75, 0.0, 1.0))
    spin_until(ex, lambda: False, 0.2)
    calls_before = len(ros_timer_calls)
    decisions = node.supervisor.transitions
    # /clock stops for good; steady time goes on: the stale poses must give a hold
    steady.t += 1.2
    assert spin_until(ex, lambda: h.actions[-1] == 'hold')
    assert any('partner: front_pose' in r for r in node.supervisor.reasons)
    assert node.supervisor.transitions > decisions
    assert len(ros_timer_calls) == calls_before  # a sim-time timer would not have fired


def test_future_stamped_partner_pose_is_unknown(sim_time_supervisor):
    node, h, ex, steady = sim_time_supervisor
    h.clock(5.0)
    h.stamp_s = 5.0
    assert spin_until(ex, lambda: node.get_clock().now().nanoseconds > 0)
    settle_healthy(node, h, ex)
    h.pose('front', 5.0, (1.75, 0.0, 1.0))
    h.pose('rear', 5.0, (-1.75, 0.0, 1.0))
    spin_until(ex, lambda: False, 0.1)
    assert node.supervisor.action == 'none'
    h.pose('front', 5.2, (1.75, 0.0, 1.0))  # 200 ms in the future
    assert spin_until(ex, lambda: h.actions[-1] == 'hold')
    assert any('future' in r for r in node.supervisor.reasons)


def test_a_stream_of_nan_poses_is_not_fresh_and_holds_as_a_stale_partner(supervisor):
    node, h, ex, steady = supervisor
    settle_healthy(node, h, ex)
    import math
    for _ in range(5):
        h.pose('front', None, (math.nan, 0.0, 1.0))
        spin_until(ex, lambda: False, 0.02)
    assert spin_until(ex, lambda: node.rejected_poses >= 5)
    h.pose('rear', None, (-1.75, 0.0, 1.0))
    steady.t += node.config.partner_timeout_s + 0.1  # NaN keeps coming, nothing valid
    h.pose('front', None, (math.nan, 0.0, 1.0))
    assert spin_until(ex, lambda: h.actions[-1] == 'hold')
    assert any('partner: front_pose' in r for r in node.supervisor.reasons)


def test_separation_below_d_min_from_mocap_poses(supervisor):
    node, h, ex, steady = supervisor
    settle_healthy(node, h, ex)
    h.pose('front', None, (0.5, 0.0, 1.0))
    h.pose('rear', None, (-0.5, 0.0, 1.0))
    assert spin_until(ex, lambda: h.actions[-1] == 'hold')
    assert any('below d_min' in r for r in node.supervisor.reasons)


def test_unknown_parameter_is_a_config_error(ros_context):
    from collab_uav_common.errors import ConfigError
    from collab_uav_control.safety_supervisor_node import SafetySupervisorNode
    with pytest.raises(ConfigError, match='bogus'):
        SafetySupervisorNode(context=ros_context,
                             parameter_overrides=[Parameter('bogus', value=1.0)])


def test_backwards_clock_jump_does_not_wedge_the_supervisor(sim_time_supervisor):
    """A simulator reset sends /clock back; fresh samples stamped in the new time are fresh."""
    node, h, ex, steady = sim_time_supervisor
    h.clock(50.0)
    h.stamp_s = 50.0
    assert spin_until(ex, lambda: abs(node.get_clock().now().nanoseconds * 1e-9 - 50.0) < 1e-6)
    settle_healthy(node, h, ex)
    h.clock(1.0)  # reset
    h.stamp_s = 1.0
    assert spin_until(ex, lambda: abs(node.get_clock().now().nanoseconds * 1e-9 - 1.0) < 1e-6)
    for v in ('front', 'rear'):
        h.pose(v, None, (1.75 if v == 'front' else -1.75, 0.0, 1.0))
    spin_until(ex, lambda: False, 0.2)
    steady.t += 0.5
    spin_until(ex, lambda: False, 0.1)
    assert node.supervisor.action == 'none', node.supervisor.reasons
    ages = node.inputs(steady.t).partner_ages_s
    assert all(0.0 <= a < 1.0 for a in ages.values()), ages
