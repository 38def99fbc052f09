"""Rosbag-driven tests: the small mission bags of tests/data/ are replayed into the controller
nodes (front_autopilot, rear_controller in motion-capture mode), which must command what they
commanded when the bag was recorded; and the report of a bag re-recorded from the replay must
equal the one computed at recording time.

How the replay is driven, and why: in-process, on a private context, the test reads the bag with
bag_reader and publishes it in header-stamp order, one control period at a time (``/clock`` = t_k,
then the motion-capture poses of t_k), waiting for both controllers' commands of t_k before the
next period. This is the lockstep of the simulator, so the result does not depend on DDS timing or
machine load; ``collab-uav replay`` paces on the wall clock and would make the comparison depend
on scheduling. Watchdogs run on a fake steady clock that does not advance, so no hover command
(a wall-clock artefact) can slip in. A period whose command does not come back within a second is
re-sent, as the simulator does (the nodes answer a repeated sample with the same command).

Tolerance: the commands must agree to 1e-6 (fractions of full tilt / climb rate). The inputs are
the same float64 values, but the bags were written on another CPU, whose LAPACK rounds the gain
design differently (the gains agree to 1e-6, tests/unit/test_lqr_design.py); a change of
behaviour (gains, filters, state construction) moves a command by more than 1e-3
(test_a_changed_controller_would_be_caught), which is what these tests are for. After such a
deliberate change, regenerate the bags (tests/data/README.md). The report is compared the same
way: its numbers to a unit of metrics.json's sixth decimal, its structure exactly.
"""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from geometry_msgs.msg import TwistStamped
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from rclpy.serialization import deserialize_message
from rosgraph_msgs.msg import Clock
from std_msgs.msg import String

from collab_uav_common.ros.conversions import seconds_to_stamp
from collab_uav_tools.bag_reader import bag_info, iter_raw, read_bag
from collab_uav_sim.scenario import load_scenario
from collab_uav_tools.common import message_class
from support.clocks import FrozenSteadyClock
from support.compare import assert_numbers_close
from support.ros import spin_until

DATA = Path(__file__).resolve().parents[1] / 'data'
BAGS = sorted(p.name for p in DATA.iterdir() if (p / 'bag' / 'metadata.yaml').is_file())
COMMAND_ATOL = 1e-6
METRICS_ABS = 1.5e-6  # metrics.json rounds to 6 decimals: one unit, plus the rounding

REFERENCE_TOPICS = ('/front/reference', '/rear/relative_reference')
REPORT_TOPICS = ('/sim/front/pose', '/sim/relative_pose')
# What each controller reads, by state source, in the order one period is published: first the
# samples of the period's window (t_{k-1}, t_k] (the IMU runs at its own rate), then the state
# samples stamped t_k in the order their producers publish them (the relative estimator sends
# the velocity before the pose, and the rear controller acts on the pose).
WINDOW_INPUTS = {('rear', 'camera'): ('/rear/imu',)}
STATE_INPUTS = {('front', 'mocap'): ('/mocap/front/pose',), ('front', 'odom'): ('/front/odom',),
                ('rear', 'mocap'): ('/mocap/front/pose', '/mocap/rear/pose'),
                ('rear', 'camera'): ('/rear/relative_velocity', '/rear/relative_pose')}
RELIABLE = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE)
LATCHED = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.TRANSIENT_LOCAL)


# Camera mode: the rear controller pairs relative_pose, relative_velocity and the rear IMU by
# stamp (camera_sync 'exact', as collab-uav mission runs lockstep camera scenarios), so its commands
# replay exactly whatever order the executor runs the callbacks in. (This test found the race
# when the controller combined the newest samples by arrival.)


def stamp_s(msg) -> float:
    return msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9


def command_array(msg) -> np.ndarray:
    t = msg.twist
    return np.array([t.linear.x, t.linear.y, t.linear.z, t.angular.z])


def raw_messages(bag: Path, topics) -> dict[str, list]:
    """topic → rclpy messages in bag order, decoded from the stored CDR bytes."""
    info = bag_info(bag)
    classes = {t: message_class(info.topics[t].msgtype) for t in topics}
    out: dict[str, list] = {t: [] for t in topics}
    for raw in iter_raw(bag, topics):
        out[raw.topic].append(deserialize_message(raw.data, classes[raw.topic]))
    return out


def scenario_of(bag: Path) -> dict:
    return json.loads(raw_messages(bag, ['/sim/scenario'])['/sim/scenario'][-1].data)


class Replay:
    """The two controller nodes, a harness that publishes the bag, and what the nodes command."""

    def __init__(self, context, bag: Path, record_to: Path | None = None):
        from collab_uav_control.front_autopilot_node import FrontAutopilotNode
        from collab_uav_control.rear_controller_node import RearControllerNode

        self.bag = bag
        info = scenario_of(bag)
        scenario = load_scenario(info['name'])
        self.modes = {'front': info['front_state'], 'rear': info['relative_state']}
        self.window_topics = tuple(t for v in self.modes.items() for t in WINDOW_INPUTS.get(v, ()))
        self.state_topics = tuple(dict.fromkeys(t for v in self.modes.items()
                                                for t in STATE_INPUTS[v]))
        self.input_topics = (*self.window_topics, *self.state_topics)
        sim_time = Parameter('use_sim_time', value=True)
        self.front = FrontAutopilotNode(
            context=context, namespace='front', steady_clock=FrozenSteadyClock(),
            parameter_overrides=[sim_time, Parameter('state_source', value=self.modes['front']),
                                 Parameter('reference_filter_tau_s',
                                           value=list(scenario.front_reference_filter_tau_s)),
                                 Parameter('yaw_gain', value=scenario.front_yaw_gain)])
        self.rear = RearControllerNode(
            context=context, namespace='rear', steady_clock=FrozenSteadyClock(),
            parameter_overrides=[sim_time, Parameter('state_source', value=self.modes['rear']),
                                 Parameter('reference_filter_tau_s',
                                           value=list(scenario.rear_reference_filter_tau_s)),
                                 Parameter('relative_reference_m',
                                           value=list(scenario.relative_reference_m)),
                                 Parameter('yaw_gain', value=scenario.rear_yaw_gain),
                                 *([Parameter('camera_sync', value='exact')]
                                   if self.modes['rear'] == 'camera' else [])])
        self.harness = Node('bag_replay_harness', context=context)
        self.executor = SingleThreadedExecutor(context=context)
        for node in (self.front, self.rear, self.harness):
            self.executor.add_node(node)
        self.clock_pub = self.harness.create_publisher(Clock, '/clock', RELIABLE)
        topics = bag_info(bag).topics
        self.pubs = {t: self.harness.create_publisher(message_class(topics[t].msgtype), t,
                                                      RELIABLE)
                     for t in (*self.input_topics, *REFERENCE_TOPICS, *REPORT_TOPICS)}
        self.scenario_pub = self.harness.create_publisher(String, '/sim/scenario', LATCHED)
        self.commands: dict[str, dict[float, np.ndarray]] = {'front': {}, 'rear': {}}
        for name in self.commands:
            self.harness.create_subscription(
                TwistStamped, f'/{name}/cmd_vel',
                lambda m, n=name: self.commands[n].setdefault(round(stamp_s(m), 6),
                                                              command_array(m)), RELIABLE)
        self.recorder = None
        self.recorder_node = None
        if record_to is not None:
            from collab_uav_tools.recorder import BagRecorder
            self.recorder_node = Node('bag_replay_recorder', context=context,
                                      parameter_overrides=[sim_time])
            self.executor.add_node(self.recorder_node)
            self.recorded_topics = ['/clock', '/sim/scenario', *self.input_topics,
                                    *REFERENCE_TOPICS, *REPORT_TOPICS, '/front/cmd_vel',
                                    '/rear/cmd_vel']
            self.recorder = BagRecorder(self.recorder_node, record_to,
                                        topics=self.recorded_topics, discovery_period_s=0.1)

    def wait_for_graph(self) -> None:
        readers = {t: 1 if self.recorder else 0 for t in self.pubs}
        for vehicle, mode in self.modes.items():
            for t in (*WINDOW_INPUTS.get((vehicle, mode), ()), *STATE_INPUTS[(vehicle, mode)]):
                readers[t] += 1
        for t in REFERENCE_TOPICS:
            readers[t] += 1

        def matched() -> bool:
            ok = (all(self.pubs[t].get_subscription_count() >= n for t, n in readers.items())
                  and self.harness.count_publishers('/front/cmd_vel') >= 1
                  and self.harness.count_publishers('/rear/cmd_vel') >= 1)
            if self.recorder is not None:
                self.recorder.discover()
                ok = ok and set(self.recorded_topics) <= set(self.recorder.topics)
            return ok
        # Matched on the writers' side: a reliable sample published now reaches every reader.
        assert spin_until(self.executor, matched, 30.0), 'the replay graph did not connect'

    def _publish_references(self, msgs: dict[str, list]) -> None:
        # All of them first: they take effect at their header stamps (ReferenceSchedule), as the
        # simulator's one-period-early publication intends.
        for topic in REFERENCE_TOPICS:
            for m in msgs[topic]:
                self.pubs[topic].publish(m)
        # A reference stamped zero takes effect at once, a later one waits in the schedule; the
        # messages of one topic arrive in order, so these counts mean every one has arrived.
        expect = {topic: (sum(stamp_s(m) > 0 for m in msgs[topic]),
                          next((m.pose.position for m in reversed(msgs[topic])
                                if stamp_s(m) <= 0), None)) for topic in REFERENCE_TOPICS}

        def arrived(schedule, topic) -> bool:
            pending, last_at_once = expect[topic]
            if len(schedule._times) != pending:
                return False
            return last_at_once is None or (schedule.current is not None and np.allclose(
                schedule.current[:3], [last_at_once.x, last_at_once.y, last_at_once.z]))
        assert spin_until(self.executor, lambda: (
            arrived(self.front.references, '/front/reference')
            and arrived(self.rear.references, '/rear/relative_reference')), 10.0), \
            'references not received'

    def run(self, until_s: float | None = None) -> dict[float, tuple]:
        """Replay the bag; returns {stamp: (front command or None, rear command or None)}."""
        msgs = raw_messages(self.bag, ['/sim/scenario', *self.input_topics, *REFERENCE_TOPICS,
                                       *REPORT_TOPICS])
        expected = {v: set(recorded_commands(self.bag, f'/{v}/cmd_vel')) for v in self.commands}
        self.wait_for_graph()
        self.scenario_pub.publish(msgs['/sim/scenario'][-1])
        self._publish_references(msgs)
        published = sum(len(msgs[topic]) for topic in REFERENCE_TOPICS)
        by_stamp: dict[float, dict[str, object]] = {}
        for topic in (*self.state_topics, *REPORT_TOPICS):
            for m in msgs[topic]:  # the first of each stamp: later ones are lockstep re-sends
                by_stamp.setdefault(round(stamp_s(m), 6), {}).setdefault(topic, m)
        windows = {t: sorted(msgs[t], key=stamp_s) for t in self.window_topics}
        previous = -np.inf
        for t in sorted(by_stamp):
            if until_s is not None and t > until_s:
                break
            period = by_stamp[t]
            batch = [(topic, m) for topic in self.window_topics for m in windows[topic]
                     if previous < stamp_s(m) <= t + 1e-9]
            batch += [(topic, period[topic]) for topic in (*self.state_topics, *REPORT_TOPICS)
                      if topic in period]
            previous = t + 1e-9
            # Wait for the commands the bag has for this period (a controller that lacked an
            # input, e.g. no IMU sample yet, did not command then and must not now either).
            want = [v for v in self.commands if t in expected[v]]
            for attempt in range(5):
                self.clock_pub.publish(Clock(clock=seconds_to_stamp(t)))
                for topic, m in batch:
                    # a re-send repeats the state samples only (as the simulator does)
                    if attempt == 0 or topic not in self.window_topics:
                        self.pubs[topic].publish(m)
                        published += attempt == 0
                if spin_until(self.executor, lambda: all(t in self.commands[v] for v in want),
                              1.0 if want else 0.02):
                    break
            else:
                raise AssertionError(f'no command for the period of t = {t} s')
        if self.recorder is not None:  # let the recorder take the last messages
            spin_until(self.executor, lambda: sum(
                c for k, c in self.recorder.counts.items()
                if k in (*self.input_topics, *REFERENCE_TOPICS, *REPORT_TOPICS)) >= published,
                10.0)
        return {t: (self.commands['front'].get(t), self.commands['rear'].get(t))
                for t in set(self.commands['front']) | set(self.commands['rear'])}

    def close(self) -> None:
        if self.recorder is not None:
            self.recorder.close()
        self.executor.shutdown()
        for node in (self.front, self.rear, self.harness, self.recorder_node):
            if node is not None:
                node.destroy_node()


def recorded_commands(bag: Path, topic: str) -> dict[float, np.ndarray]:
    """The bag's commands by stamp (the first of each stamp: later ones are lockstep re-sends)."""
    out: dict[float, np.ndarray] = {}
    for _, m in read_bag(bag, [topic])[topic]:
        t = m.twist
        out.setdefault(round(m.header.stamp.sec + m.header.stamp.nanosec * 1e-9, 6),
                       np.array([t.linear.x, t.linear.y, t.linear.z, t.angular.z]))
    return out


@pytest.mark.parametrize('name', BAGS)
def test_controllers_fed_a_recorded_bag_command_what_they_commanded_then(ros_context, name):
    bag = DATA / name / 'bag'
    replay = Replay(ros_context, bag)
    try:
        got = replay.run()
    finally:
        replay.close()
    for vehicle, index in (('front', 0), ('rear', 1)):
        want = recorded_commands(bag, f'/{vehicle}/cmd_vel')
        common = sorted(t for t in set(want) & set(got) if got[t][index] is not None)
        # Every control period of the bag was commanded (the last may have gone unrecorded).
        assert len(common) >= len(want) - 1 and len(common) > 150, (vehicle, len(common))
        ours = np.array([got[t][index] for t in common])
        theirs = np.array([want[t] for t in common])
        # Not a vacuous comparison: the step made the controllers move.
        assert np.max(np.abs(theirs)) > 0.01
        np.testing.assert_allclose(ours, theirs, rtol=0, atol=COMMAND_ATOL,
                                   err_msg=f'{vehicle} commands differ from {name}')


@pytest.mark.parametrize('name', BAGS[:1])
def test_report_of_the_replay_equals_the_report_at_recording_time(ros_context, name, tmp_path):
    from collab_uav_tools.report import report_bag
    bag = DATA / name / 'bag'
    replay = Replay(ros_context, bag, record_to=tmp_path / 'replayed')
    try:
        replay.run()
    finally:
        replay.close()
    metrics = report_bag(tmp_path / 'replayed', tmp_path / 'report', plots=False)
    recorded = json.loads((DATA / name / 'metrics.json').read_text())
    assert_numbers_close(metrics, recorded, rel=1e-6, abs_=METRICS_ABS)
    # and the re-recorded bag carries the nodes' outputs, one command per period
    counts = {t: len(v) for t, v in read_bag(tmp_path / 'replayed',
                                            ['/front/cmd_vel', '/rear/cmd_vel']).items()}
    assert counts['/front/cmd_vel'] >= len(recorded_commands(bag, '/front/cmd_vel')) - 1


def test_a_changed_controller_would_be_caught(ros_context):
    """The comparison is sensitive: a front reference filter the bag was not flown with (tau_x =
    1 s) changes the front commands after the step."""
    from collab_uav_control.controllers import ReferenceFilter
    name = 'step_x_12s'
    bag = DATA / name / 'bag'
    replay = Replay(ros_context, bag)
    replay.front.core.reference_filter = ReferenceFilter([1.0, 0.0, 0.0, 0.0], 0.065)
    try:
        got = replay.run(until_s=7.0)
    finally:
        replay.close()
    want = recorded_commands(bag, '/front/cmd_vel')
    ours = {t: c[0] for t, c in got.items() if c[0] is not None}
    before = [t for t in set(want) & set(ours) if t < 5.0]
    after = [t for t in set(want) & set(ours) if 5.0 <= t <= 7.0]
    # identical before the step (the filter is at rest), clearly different after it
    assert max(np.max(np.abs(ours[t] - want[t])) for t in before) <= COMMAND_ATOL
    assert max(abs(ours[t][0] - want[t][0]) for t in after) > 1e-3
