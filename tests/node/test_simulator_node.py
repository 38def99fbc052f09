"""The simulator node in-process: its lockstep wiring, start-up, camera lockstep, status and hold.

The protocol's rules are tested on a fake clock in tests/unit/test_lockstep.py; these tests fly
the node with fake controllers (and a fake camera pipeline) to check what needs the node: the
publications, the graph queries before the start, the stamps on the wire, /sim/status.
"""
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
        assert sim.lockstep.command_timeouts == {'front': 0, 'rear': 0}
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
    # timeouts long enough that the answering front never misses one on a loaded machine
    sim = make(ros_context, duration_s=0.26, command_timeout_s=1.0, resend_period_s=0.1,
               startup_timeout_s=1.0)
    fake = FakeControllers(ros_context, answer=('front',))
    ex = SingleThreadedExecutor(context=ros_context)
    ex.add_node(sim)
    ex.add_node(fake.node)
    try:
        assert spin(ex, lambda: sim.done)
        assert sim.step_count == 4
        ls = sim.lockstep
        assert ls.command_timeouts['rear'] == 2  # at the start, then its stream is lost
        assert ls.absent == {'rear'}
        assert ls.command_timeouts['front'] == 0
        assert ls.resends > 0  # it re-sent the period while waiting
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
        assert spin(ex, lambda: sim.lockstep.started)  # period 0 and its IMU sample are out
        fake.node.create_subscription(Imu, '/rear/imu', on_imu, qos.SENSOR_IN)  # late
        assert spin(ex, lambda: sim.done, 10.0)
        assert sim.lockstep.command_timeouts == {'front': 0, 'rear': 0}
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
        assert not spin(ex, lambda: sim.lockstep.started, 1.5)  # observer missing
        observer = Node('observer', context=ros_context)
        for name in ('front', 'rear'):
            observer.create_subscription(PoseStamped, f'/mocap/{name}/pose', lambda m: None, 10)
        ex.add_node(observer)
        assert spin(ex, lambda: sim.done, 10.0)
        assert sim.lockstep.command_timeouts == {'front': 0, 'rear': 0}
    finally:
        ex.shutdown()
        sim.destroy_node()
        fake.node.destroy_node()
        if observer is not None:
            observer.destroy_node()


class FakeCamera:
    """A camera pipeline that returns each frame's header on /rear/camera_frames_done some
    ``delay_s`` of wall time after the frame came (processing), except frames stamped inside
    ``silent`` (a hung pipeline). It logs, in the order it saw them, its acknowledgements and
    the /clock messages, so a test can tell whether the simulator advanced before them."""

    def __init__(self, context, delay_s=0.03, silent=(float('inf'), float('inf'))):
        from rclpy.node import Node
        from sensor_msgs.msg import Image
        from std_msgs.msg import Header

        from collab_uav_common.ros import qos
        self.node = Node('fake_camera', context=context)
        self.delay_s, self.silent = delay_s, silent
        self.pending: list[tuple[float, object]] = []
        self.frames: list[float] = []
        self.acked: list[float] = []
        self.log: list[tuple[str, float]] = []
        self.pub = self.node.create_publisher(Header, '/rear/camera_frames_done', qos.STATE)
        self.node.create_subscription(Image, '/rear/front_camera/image_raw', self._on_image,
                                      qos.STATE)
        self.node.create_subscription(Clock, '/clock', lambda m: self.log.append(
            ('clock', m.clock.sec + m.clock.nanosec * 1e-9)), 100)
        self.node.create_timer(0.005, self._answer)

    def _on_image(self, msg):
        self.frames.append(msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9)
        self.pending.append((time.monotonic(), msg.header))

    def _answer(self):
        now = time.monotonic()
        while self.pending and self.pending[0][0] + self.delay_s <= now:
            _, header = self.pending.pop(0)
            t = header.stamp.sec + header.stamp.nanosec * 1e-9
            if not self.silent[0] <= t < self.silent[1]:
                self.acked.append(t)
                self.log.append(('ack', t))
                self.pub.publish(header)

    def ahead(self, since=0.0):
        """The /clock times (from ``since`` on) that came before the acknowledgement of a
        frame exposed a period or more earlier (outside the silence): the lockstep ran ahead."""
        acked, early = set(), []
        for kind, t in self.log:
            if kind == 'ack':
                acked.add(round(t, 6))
            elif t >= since:
                due = [f for f in self.frames if f <= t - 0.065 + 1e-9 and f >= since - 0.065
                       and not self.silent[0] <= f < self.silent[1]]
                if any(round(f, 6) not in acked for f in due):
                    early.append(t)
        return early


def fly_with_camera(ros_context, camera, **params):
    """Fly 1.3 s with the camera; return the simulator node (destroyed)."""
    sim = make(ros_context, duration_s=1.3, camera_enabled=True, hold_at_end=False, **params)
    fake = FakeControllers(ros_context)
    ex = SingleThreadedExecutor(context=ros_context)
    for node in (sim, fake.node, camera.node):
        ex.add_node(node)
    try:
        assert spin(ex, lambda: sim.done, 30.0)
        return sim
    finally:
        ex.shutdown()
        sim.destroy_node()
        fake.node.destroy_node()
        camera.node.destroy_node()


def test_camera_lockstep_advances_only_once_the_frames_before_are_acknowledged(ros_context):
    camera = FakeCamera(ros_context, delay_s=0.2)  # slower than a period of the graph
    sim = fly_with_camera(ros_context, camera, camera_ack_topic='/rear/camera_frames_done')
    assert sim.step_count == 20 and sim.lockstep.camera_ack_timeouts == 0
    assert len(camera.acked) >= 38  # 30 Hz frames over 1.3 s, each answered
    assert sum(kind == 'clock' for kind, _ in camera.log) >= 20
    assert camera.ahead() == []
    # the negative control: without the acknowledgement topic the simulator runs ahead of a
    # pipeline that needs 1 s per frame (longer than a period takes even on a loaded machine)
    camera = FakeCamera(ros_context, delay_s=1.0)
    fly_with_camera(ros_context, camera)
    assert camera.ahead()


def test_a_silent_camera_pipeline_is_waited_for_once_then_rejoins(ros_context):
    # frames exposed in [0.5 s, 0.8 s) are never answered (a hung pipeline)
    camera = FakeCamera(ros_context, delay_s=0.0, silent=(0.5, 0.8))
    sim = fly_with_camera(ros_context, camera, camera_ack_topic='/rear/camera_frames_done',
                          camera_ack_timeout_s=1.0)
    assert sim.step_count == 20
    ls = sim.lockstep
    assert ls.camera_ack_timeouts == 1 and not ls.camera_absent  # back in lockstep
    assert not [t for t in camera.ahead() if t < 0.5]  # waited for before the silence
    assert camera.ahead(since=0.8 + 0.2) == []  # and again after it
    assert max(camera.frames) > 1.2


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


class StatusWatcher:
    """Collects /sim/status (latched) and /clock."""

    def __init__(self, context):
        from rclpy.node import Node
        from std_msgs.msg import String

        from collab_uav_common.ros import qos
        self.node = Node('status_watcher', context=context)
        self.statuses: list[str] = []
        self.clock: list[float] = []
        self.node.create_subscription(String, '/sim/status',
                                      lambda m: self.statuses.append(m.data), qos.LATCHED)
        self.node.create_subscription(Clock, '/clock', lambda m: self.clock.append(
            m.clock.sec + m.clock.nanosec * 1e-9), 100)


def test_realtime_status_says_running_while_it_runs_then_complete(ros_context):
    sim = make(ros_context, mode='realtime', duration_s=3.0)
    watcher = StatusWatcher(ros_context)
    ex = SingleThreadedExecutor(context=ros_context)
    ex.add_node(sim)
    ex.add_node(watcher.node)
    try:
        assert spin(ex, lambda: 'running' in watcher.statuses, 10.0), watcher.statuses
        assert not sim.done and sim.step_count < 46
        assert spin(ex, lambda: watcher.statuses[-1:] == ['complete'], 20.0)
        assert watcher.statuses.index('running') < watcher.statuses.index('complete')
    finally:
        ex.shutdown()
        sim.destroy_node()
        watcher.node.destroy_node()


def test_lockstep_status_goes_waiting_running_complete(ros_context):
    sim = make(ros_context, duration_s=0.26, hold_at_end=False)
    fake = FakeControllers(ros_context)
    watcher = StatusWatcher(ros_context)
    ex = SingleThreadedExecutor(context=ros_context)
    for node in (sim, fake.node, watcher.node):
        ex.add_node(node)
    try:
        assert spin(ex, lambda: watcher.statuses[-1:] == ['complete'], 10.0)
        assert [s for s in watcher.statuses if s != 'waiting'] == ['running', 'complete']
    finally:
        ex.shutdown()
        sim.destroy_node()
        fake.node.destroy_node()
        watcher.node.destroy_node()


def fly_to_the_end(ros_context, **params):
    """Fly 0.26 s with both controllers; return (sim, watcher, fake, executor, clocks at end)."""
    sim = make(ros_context, duration_s=0.26, **params)
    fake = FakeControllers(ros_context)
    watcher = StatusWatcher(ros_context)
    ex = SingleThreadedExecutor(context=ros_context)
    for node in (sim, fake.node, watcher.node):
        ex.add_node(node)
    assert spin(ex, lambda: sim.done, 10.0)
    return sim, watcher, fake, ex


def test_at_the_end_it_holds_the_final_state_on_the_wall_clock(ros_context):
    sim, watcher, fake, ex = fly_to_the_end(ros_context)  # hold_at_end: on by default
    try:
        end = sim.sim.time
        n_clock, n_mocap = len(watcher.clock), len(fake.mocap_stamps['front'])
        start = time.monotonic()
        assert spin(ex, lambda: len(watcher.clock) >= n_clock + 6, 10.0)
        wall = time.monotonic() - start
        held = watcher.clock[n_clock + 1:]
        assert held and all(abs(t - end) < 1e-9 for t in held)  # frozen at the end time
        assert len(fake.mocap_stamps['front']) > n_mocap + 3
        assert all(abs(t - end) < 1e-9 for t in fake.mocap_stamps['front'][n_mocap + 1:])
        assert wall > 4 * 0.065 * 0.9  # paced by the control period, not flooded
        # the controllers answer the held state; nothing more is flown
        assert sim.step_count == 4 and sim.sim.time == end
        assert watcher.statuses[-1] == 'complete'
    finally:
        ex.shutdown()
        for node in (sim, fake.node, watcher.node):
            node.destroy_node()


def test_without_hold_at_end_it_goes_quiet(ros_context):
    sim, watcher, fake, ex = fly_to_the_end(ros_context, hold_at_end=False)
    try:
        n_clock = len(watcher.clock)
        spin(ex, lambda: False, 1.0)
        assert len(watcher.clock) <= n_clock + 1  # at most the final period, still in flight
        assert sim.held_publications == 0 and watcher.statuses[-1] == 'complete'
    finally:
        ex.shutdown()
        for node in (sim, fake.node, watcher.node):
            node.destroy_node()


@pytest.mark.parametrize('realtime', [False, True])
def test_collab_uav_mission_turns_the_hold_off(tmp_path, realtime):
    """A mission stops the graph at 'complete' and computes its metrics from the bag: the
    simulator it starts must end quiet."""
    import argparse

    from collab_uav_sim.scenario import load_scenario
    from collab_uav_tools.commands.mission import graph_specs
    args = argparse.Namespace(realtime=realtime, record_images=False)
    specs = {s.name: s for s in graph_specs(load_scenario('step_x'), tmp_path, args, 5.0, 1)}
    sim_args = list(specs['simulator'].ros_args)
    assert 'hold_at_end:=false' in sim_args
    assert sim_args[sim_args.index('hold_at_end:=false') - 1] == '-p'
