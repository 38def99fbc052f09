"""State estimator node in-process: vehicle interface in, one odom per lockstep period out.

The test plays the simulator: it publishes a period's samples, waits until the node has taken
them (its sample counters), then publishes /clock = t_k, as the simulator orders them.
"""
from __future__ import annotations

import math

import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import TwistStamped
from nav_msgs.msg import Odometry
from rclpy.executors import SingleThreadedExecutor
from rclpy.parameter import Parameter
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import Imu, Range

from collab_uav_common.geometry import quaternion_from_rpy
from collab_uav_common.ros.conversions import seconds_to_stamp, stamp_to_seconds
from support.ros import spin_until

TS = 0.065


def imu_msg(t, rpy=(0.0, 0.0, 0.0)):
    msg = Imu()
    msg.header.stamp = seconds_to_stamp(t)
    q = quaternion_from_rpy(*rpy)
    msg.orientation.x, msg.orientation.y, msg.orientation.z, msg.orientation.w = (
        float(v) for v in q)
    msg.linear_acceleration.z = 9.80665  # hover: specific force balances gravity
    return msg


def velocity_msg(t, vx, vy):
    msg = TwistStamped()
    msg.header.stamp = seconds_to_stamp(t)
    msg.twist.linear.x, msg.twist.linear.y = float(vx), float(vy)
    return msg


def range_msg(t, r):
    msg = Range()
    msg.header.stamp = seconds_to_stamp(t)
    msg.range = float(r)
    return msg


class Sim:
    """Test-side node: publishes samples and /clock, records odom and diagnostics."""

    def __init__(self, context, node, executor):
        from rclpy.node import Node
        self.est = node
        self.ex = executor
        self.node = Node('fake_sim', context=context)
        self.clock = self.node.create_publisher(Clock, '/clock', 10)
        self.imu = self.node.create_publisher(Imu, '/front/imu', 10)
        self.vel = self.node.create_publisher(TwistStamped, '/front/velocity', 10)
        self.sonar = self.node.create_publisher(Range, '/front/sonar_height', 10)
        self.odom: list[Odometry] = []
        self.diag: list[DiagnosticArray] = []
        self.node.create_subscription(Odometry, '/front/odom', self.odom.append, 10)
        self.node.create_subscription(DiagnosticArray, '/diagnostics', self.diag.append, 10)
        executor.add_node(self.node)
        # discovery: every connection matched before the first message
        assert spin_until(executor, lambda: all(
            p.get_subscription_count() >= 1 for p in (self.clock, self.imu, self.vel,
                                                      self.sonar, self.est.odom_pub,
                                                      self.est.diag_pub)))

    def tick(self, t):
        n = len(self.odom)
        self.clock.publish(Clock(clock=seconds_to_stamp(t)))
        assert spin_until(self.ex, lambda: len(self.odom) > n), f'no odom for t={t}'
        return self.odom[-1]

    def period(self, k, vx=0.0, vy=0.0, height=1.0):
        """Samples of (t_{k-1}, t_k] (60 Hz flow, 15 Hz IMU, 25 Hz sonar), then /clock t_k."""
        t0, t1 = (k - 1) * TS, k * TS
        counts = dict(self.est.samples)
        sent = {'imu': 0, 'velocity': 0, 'sonar': 0}
        for rate, pub, key, make in ((60.0, self.vel, 'velocity', lambda t: velocity_msg(
                t, vx, vy)), (15.0, self.imu, 'imu', imu_msg),
                (25.0, self.sonar, 'sonar', lambda t: range_msg(t, height))):
            for i in range(math.floor(t0 * rate) + 1, math.floor(t1 * rate + 1e-9) + 1):
                pub.publish(make(i / rate))
                sent[key] += 1
        assert spin_until(self.ex, lambda: all(
            self.est.samples[k] - counts[k] >= n for k, n in sent.items()))
        return self.tick(t1)


@pytest.fixture
def sim(ros_context):
    from collab_uav_estimation.state_estimator_node import StateEstimatorNode
    node = StateEstimatorNode(context=ros_context, namespace='front', parameter_overrides=[
        Parameter('use_sim_time', value=True),
        Parameter('initial_position_m', value=[1.25, 0.0, 1.0])])
    executor = SingleThreadedExecutor(context=ros_context)
    executor.add_node(node)
    harness = Sim(ros_context, node, executor)
    yield harness
    executor.shutdown()
    node.destroy_node()
    harness.node.destroy_node()


def cov(msg, which):
    return np.asarray(getattr(msg, which).covariance).reshape(6, 6)


def test_prior_before_the_first_imu_sample_so_period_zero_has_an_answer(sim):
    odom = sim.tick(0.0)
    assert stamp_to_seconds(odom.header.stamp) == 0.0
    assert odom.header.frame_id == 'map' and odom.child_frame_id == 'front/base_link'
    p = odom.pose.pose.position
    assert (p.x, p.y, p.z) == (1.25, 0.0, 1.0)
    c = cov(odom, 'pose')
    assert c[3, 3] >= 1e4 and c[5, 5] >= 1e4, 'an attitude never measured is reported unknown'
    assert sim.est.priors == 1


def test_one_odom_per_period_stamped_t_k_and_a_resent_clock_repeats_it(sim):
    sim.tick(0.0)
    first = sim.period(1)
    assert stamp_to_seconds(first.header.stamp) == pytest.approx(TS, abs=1e-9)
    again = sim.tick(TS)  # the simulator re-sends period 1 while it waits for commands
    assert again.header.stamp == first.header.stamp
    assert again.pose.pose.position.x == first.pose.pose.position.x
    assert sim.est.repeats == 1
    steps_before = sim.est.published
    sim.clock.publish(Clock(clock=seconds_to_stamp(TS + 0.01)))  # not a period boundary
    spin_until(sim.ex, lambda: False, timeout_s=0.1)
    assert sim.est.published == steps_before and sim.est.skipped == 1
    second = sim.period(2)
    assert stamp_to_seconds(second.header.stamp) == pytest.approx(2 * TS, abs=1e-9)


def test_hover_odometry_has_honest_covariances_that_grow_with_dead_reckoning(sim):
    sim.tick(0.0)
    msgs = [sim.period(k) for k in range(1, 40)]
    last = msgs[-1]
    p = last.pose.pose.position
    assert abs(p.x - 1.25) < 0.02 and abs(p.y) < 0.02
    assert p.z == pytest.approx(1.0, abs=0.03)  # height from the sonar
    assert last.twist.twist.linear.x == pytest.approx(0.0, abs=0.02)
    for m in (last,):
        for which in ('pose', 'twist'):
            c = cov(m, which)
            np.testing.assert_allclose(c, c.T)
            assert np.all(np.linalg.eigvalsh(c) > 0)
    # No absolute position: its variance only grows (the paper's drifting front odometry).
    var_x = [cov(m, 'pose')[0, 0] for m in msgs[5:]]
    assert all(b >= a for a, b in zip(var_x, var_x[1:])) and var_x[-1] > var_x[0]
    assert cov(last, 'twist')[0, 0] < 0.05 ** 2  # flow makes the velocity well known


def test_forward_flow_integrates_into_map_position(sim):
    sim.tick(0.0)
    for k in range(1, 31):
        last = sim.period(k, vx=0.5)
    moved = last.pose.pose.position.x - 1.25
    assert moved == pytest.approx(0.5 * 30 * TS, rel=0.15)
    assert last.twist.twist.linear.x == pytest.approx(0.5, abs=0.05)


def test_nan_flow_is_rejected_counted_and_reported(sim):
    sim.tick(0.0)
    for k in range(1, 4):  # the first IMU sample (15 Hz) comes in period 2
        sim.period(k)
    t = 4 * TS
    n = sim.est.samples['velocity']
    sim.vel.publish(velocity_msg(t - 0.001, math.nan, math.nan))
    assert spin_until(sim.ex, lambda: sim.est.samples['velocity'] > n)
    odom = sim.tick(t)
    assert all(math.isfinite(v) for v in (odom.pose.pose.position.x,
                                          odom.twist.twist.linear.x))
    assert sim.est.last_counters['velocity_rejected'] == 1, sim.est.last_counters
    sim.est.publish_diagnostics()
    assert spin_until(sim.ex, lambda: any(
        kv.key == 'velocity_rejected' and int(kv.value) >= 1
        for d in sim.diag for s in d.status for kv in s.values))


def test_time_going_backwards_resets_the_filters_and_is_counted(sim):
    sim.tick(0.0)
    for k in range(1, 5):
        sim.period(k)
    odom = sim.tick(0.0)  # a restarted simulation / looped bag: answered, not ignored
    assert stamp_to_seconds(odom.header.stamp) == 0.0
    assert sim.est.last_counters['time_jumps'] == 1
    assert math.isfinite(odom.pose.pose.position.x)
