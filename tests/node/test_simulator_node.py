"""The simulator node's lockstep protocol, in-process: it advances only on both commands."""
from __future__ import annotations

import time

import numpy as np
import pytest
from geometry_msgs.msg import PoseStamped, TwistStamped
from rclpy.executors import SingleThreadedExecutor
from rclpy.parameter import Parameter
from rosgraph_msgs.msg import Clock


class FakeControllers:
    """Answers each period's motion capture with a cmd_vel of the same stamp (or not)."""

    def __init__(self, context, answer=('front', 'rear')):
        from rclpy.node import Node
        self.node = Node('fake_controllers', context=context)
        self.answer = set(answer)
        self.clock: list[float] = []
        self.mocap_stamps: dict[str, list[float]] = {'front': [], 'rear': []}
        self.pubs = {n: self.node.create_publisher(TwistStamped, f'/{n}/cmd_vel', 10)
                     for n in ('front', 'rear')}
        self.command = np.array([0.2, 0.0, 0.0, 0.0])
        for name in ('front', 'rear'):
            self.node.create_subscription(PoseStamped, f'/mocap/{name}/pose',
                                          lambda m, n=name: self._on_mocap(n, m), 10)
        self.node.create_subscription(Clock, '/clock',
                                      lambda m: self.clock.append(m.clock.sec +
                                                                  m.clock.nanosec * 1e-9), 10)

    def _on_mocap(self, name, msg):
        t = msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9
        self.mocap_stamps[name].append(t)
        if name in self.answer:
            cmd = TwistStamped()
            cmd.header.stamp = msg.header.stamp
            cmd.twist.linear.x = float(self.command[0]) if name == 'front' else 0.0
            self.pubs[name].publish(cmd)


def make(context, **params):
    from collab_uav_sim.simulator_node import SimulatorNode
    overrides = [Parameter('scenario', value='step_x')]
    overrides += [Parameter(k, value=v) for k, v in params.items()]
    return SimulatorNode(context=context, parameter_overrides=overrides)


def spin(executor, predicate, timeout_s=10.0):
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        executor.spin_once(timeout_sec=0.01)
        if predicate():
            return True
    return False


def test_lockstep_advances_one_period_per_pair_of_commands(ros_context):
    sim = make(ros_context, duration_s=1.3)
    fake = FakeControllers(ros_context)
    ex = SingleThreadedExecutor(context=ros_context)
    ex.add_node(sim)
    ex.add_node(fake.node)
    try:
        assert spin(ex, lambda: sim.done)
        assert sim.step_count == 20  # 1.3 s / 0.065 s
        assert sim.command_timeouts == {'front': 0, 'rear': 0}
        steps = np.diff(sorted(set(round(t, 9) for t in fake.clock)))
        np.testing.assert_allclose(steps, 0.065, atol=1e-9)
        # The front UAV got its 0.2 forward command and moved forward; the rear, commanded to
        # hover, is dragged along through the load, but less.
        truth = sim.sim.truth()
        assert truth.uav_velocity[0, 0] > 0.05
        assert 0.0 < truth.uav_velocity[1, 0] < truth.uav_velocity[0, 0]
    finally:
        ex.shutdown()
        sim.destroy_node()
        fake.node.destroy_node()


def test_a_controller_that_never_commands_is_waited_for_each_period_and_reported(ros_context):
    sim = make(ros_context, duration_s=0.26, command_timeout_s=0.1, resend_period_s=0.03,
               startup_timeout_s=0.3)
    fake = FakeControllers(ros_context, answer=('front',))
    ex = SingleThreadedExecutor(context=ros_context)
    ex.add_node(sim)
    ex.add_node(fake.node)
    try:
        assert spin(ex, lambda: sim.done)
        assert sim.step_count == 4
        assert sim.command_timeouts['rear'] == 2  # at the start, then its stream is lost
        assert sim.absent == {'rear'}
        assert sim.command_timeouts['front'] == 0
        assert sim.resends > 0  # it re-sent the period while waiting
    finally:
        ex.shutdown()
        sim.destroy_node()
        fake.node.destroy_node()


def test_a_lost_command_stream_flies_the_bridge_watchdog_then_rejoins_the_lockstep(ros_context):
    """The rear controller stops answering at 0.3 s (a crash) and comes back at 0.9 s: one
    timeout, then the lockstep goes on without it; its last command flies 0.25 s, then hover
    (what the bridge's command watchdog sends, case 1/17); its first command back rejoins."""
    sim = make(ros_context, duration_s=1.3, command_timeout_s=0.2, resend_period_s=0.05)
    fake = FakeControllers(ros_context)
    rear_cmd = np.array([0.0, 0.3, 0.0, 0.0])
    original = fake._on_mocap

    def on_mocap(name, msg):
        t = msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9
        if name == 'rear' and 0.3 <= t < 0.9:
            return  # crashed
        if name == 'rear':
            cmd = TwistStamped()
            cmd.header.stamp = msg.header.stamp
            cmd.twist.linear.y = float(rear_cmd[1])
            fake.pubs['rear'].publish(cmd)
            return
        original(name, msg)
    fake._on_mocap = on_mocap
    applied = []
    advance = sim._advance

    def spy(commands):
        applied.append((round(sim.sim.time, 6), commands['rear'].copy(), set(sim.absent)))
        advance(commands)
    sim._advance = spy
    ex = SingleThreadedExecutor(context=ros_context)
    ex.add_node(sim)
    ex.add_node(fake.node)
    try:
        assert spin(ex, lambda: sim.done, 30.0)
        assert sim.command_timeouts['rear'] == 1
        assert sim.absent == set()  # back in lockstep
        by_time = {t: (c, a) for t, c, a in applied}
        last_fresh = max(t for t in by_time if t < 0.3)
        for t, (command, absent) in by_time.items():
            if t < 0.3 or t >= 0.9 + 0.065:
                np.testing.assert_allclose(command, rear_cmd, err_msg=str(t))
            elif 'rear' in absent and t - last_fresh < 0.25 - 1e-9:
                np.testing.assert_allclose(command, rear_cmd, err_msg=str(t))
            elif 'rear' in absent:
                assert not np.any(command), (t, command)  # hover
        assert any('rear' in a and not np.any(c) for _, c, a in applied), 'it hovered'
    finally:
        ex.shutdown()
        sim.destroy_node()
        fake.node.destroy_node()


def test_period_0_imu_is_re_sent_to_a_subscriber_that_matched_late(ros_context):
    """A camera-mode rear controller pairs its IMU by stamp, so it cannot answer period 0
    without the t = 0 IMU sample; an IMU subscription that matches after the first publish must
    still get it from the period's re-send, not wait out startup_timeout_s."""
    from sensor_msgs.msg import Imu

    from collab_uav_common.ros import qos
    sim = make(ros_context, duration_s=0.26, resend_period_s=0.1, startup_timeout_s=20.0)
    fake = FakeControllers(ros_context, answer=('front',))
    ex = SingleThreadedExecutor(context=ros_context)
    ex.add_node(sim)
    ex.add_node(fake.node)

    def on_imu(msg):
        cmd = TwistStamped()
        cmd.header.stamp = msg.header.stamp
        fake.pubs['rear'].publish(cmd)
    try:
        assert spin(ex, lambda: sim._started)  # period 0 and its IMU sample are out
        fake.node.create_subscription(Imu, '/rear/imu', on_imu, qos.SENSOR_IN)  # late
        assert spin(ex, lambda: sim.done, 10.0)
        assert sim.command_timeouts == {'front': 0, 'rear': 0}
        assert sim.step_count == 4
    finally:
        ex.shutdown()
        sim.destroy_node()
        fake.node.destroy_node()


def test_the_first_period_waits_for_the_named_observers_of_motion_capture(ros_context):
    from rclpy.node import Node
    sim = make(ros_context, duration_s=0.26, wait_for_nodes=['observer'])
    fake = FakeControllers(ros_context)
    ex = SingleThreadedExecutor(context=ros_context)
    ex.add_node(sim)
    ex.add_node(fake.node)
    observer = None
    try:
        assert not spin(ex, lambda: sim._started, 1.5)  # controllers ready, observer missing
        observer = Node('observer', context=ros_context)
        for name in ('front', 'rear'):
            observer.create_subscription(PoseStamped, f'/mocap/{name}/pose', lambda m: None, 10)
        ex.add_node(observer)
        assert spin(ex, lambda: sim.done, 10.0)
        assert sim.command_timeouts == {'front': 0, 'rear': 0}
    finally:
        ex.shutdown()
        sim.destroy_node()
        fake.node.destroy_node()
        if observer is not None:
            observer.destroy_node()


class FakeCamera:
    """A camera pipeline that returns each frame's header on /rear/camera_frames_done some
    ``delay_s`` of wall time after the frame came (processing), except frames stamped inside
    ``silent`` (a hung pipeline)."""

    def __init__(self, context, delay_s=0.03, silent=(float('inf'), float('inf'))):
        from rclpy.node import Node
        from sensor_msgs.msg import Image
        from std_msgs.msg import Header

        from collab_uav_common.ros import qos
        self.node = Node('fake_camera', context=context)
        self.delay_s, self.silent = delay_s, silent
        self.pending: list[tuple[float, object]] = []
        self.acked: list[float] = []
        self.pub = self.node.create_publisher(Header, '/rear/camera_frames_done', qos.STATE)
        self.node.create_subscription(Image, '/rear/front_camera/image_raw',
                                      lambda m: self.pending.append((time.monotonic(),
                                                                     m.header)), qos.STATE)
        self.node.create_timer(0.005, self._answer)

    def _answer(self):
        now = time.monotonic()
        while self.pending and self.pending[0][0] + self.delay_s <= now:
            _, header = self.pending.pop(0)
            t = header.stamp.sec + header.stamp.nanosec * 1e-9
            if not self.silent[0] <= t < self.silent[1]:
                self.acked.append(t)
                self.pub.publish(header)


def fly_with_camera(ros_context, camera, **params):
    """Fly 1.3 s with the camera; return, per period advance, (sim time, newest frame published,
    newest frame acknowledged, camera absent)."""
    sim = make(ros_context, duration_s=1.3, camera_enabled=True, **params)
    fake = FakeControllers(ros_context)
    advances = []
    advance = sim._advance

    def spy(commands):
        advances.append((round(sim.sim.time, 6), sim._frame_published_ns * 1e-9,
                         sim._frame_done_ns * 1e-9, sim.camera_absent))
        advance(commands)
    sim._advance = spy
    ex = SingleThreadedExecutor(context=ros_context)
    for node in (sim, fake.node, camera.node):
        ex.add_node(node)
    try:
        assert spin(ex, lambda: sim.done, 30.0)
        return sim, advances
    finally:
        ex.shutdown()
        sim.destroy_node()
        fake.node.destroy_node()
        camera.node.destroy_node()


def test_camera_lockstep_advances_only_once_the_frames_before_are_acknowledged(ros_context):
    camera = FakeCamera(ros_context, delay_s=0.03)
    sim, advances = fly_with_camera(ros_context, camera,
                                    camera_ack_topic='/rear/camera_frames_done')
    assert sim.step_count == 20 and sim.camera_ack_timeouts == 0
    assert len(camera.acked) >= 38  # 30 Hz frames over 1.3 s, each answered
    for t, published, done, absent in advances:
        assert published >= 0.0 and done >= published and not absent, (t, published, done)
    # the negative control: without the acknowledgement topic the simulator runs ahead of a
    # pipeline that needs 30 ms per frame
    camera = FakeCamera(ros_context, delay_s=0.03)
    _, advances = fly_with_camera(ros_context, camera)
    assert any(done < published for _, published, done, _ in advances)


def test_a_silent_camera_pipeline_is_waited_for_once_then_rejoins(ros_context):
    # frames exposed in [0.5 s, 0.8 s) are never answered (a hung pipeline)
    camera = FakeCamera(ros_context, delay_s=0.0, silent=(0.5, 0.8))
    sim, advances = fly_with_camera(ros_context, camera,
                                    camera_ack_topic='/rear/camera_frames_done',
                                    camera_ack_timeout_s=0.3)
    assert sim.step_count == 20
    assert sim.camera_ack_timeouts == 1 and not sim.camera_absent  # back in lockstep
    absent = [t for t, _, _, a in advances if a]
    assert absent and 0.5 <= min(absent) and max(absent) < 0.8 + 0.2, absent
    for t, published, done, a in advances:
        if t >= 0.8 + 0.2:
            assert done >= published and not a, (t, published, done)


def test_unknown_lockstep_vehicle_is_a_config_error(ros_context):
    from collab_uav_common.errors import ConfigError
    with pytest.raises(ConfigError, match="'lockstep_vehicles'"):
        make(ros_context, lockstep_vehicles=['front', 'middle'])


def test_unknown_scenario_is_a_config_error(ros_context):
    from collab_uav_common.errors import ConfigError
    from collab_uav_sim.simulator_node import SimulatorNode
    with pytest.raises(ConfigError, match='unknown scenario'):
        SimulatorNode(context=ros_context,
                      parameter_overrides=[Parameter('scenario', value='nope')])


def test_realtime_mode_paces_on_the_wall_clock(ros_context):
    sim = make(ros_context, mode='realtime', duration_s=0.65)
    ex = SingleThreadedExecutor(context=ros_context)
    ex.add_node(sim)
    try:
        start = time.monotonic()
        assert spin(ex, lambda: sim.done, timeout_s=10.0)
        wall = time.monotonic() - start
        assert sim.step_count == 10
        # ten periods of 65 ms on the wall clock, with no controller at all (it never waits)
        assert wall > 0.5
    finally:
        ex.shutdown()
        sim.destroy_node()
