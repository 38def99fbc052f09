"""Camera pipeline and relative estimator nodes in-process (issue 4).

Frames are rendered by the simulator's camera renderer; time is the messages' sim time. The
loss / re-acquisition scenario calls the node's callbacks in time order (what the executor does,
without DDS in the way) and reads the diagnostics it publishes over DDS.
"""
from __future__ import annotations

import math

import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PoseWithCovarianceStamped, TwistStamped, TwistWithCovarianceStamped
from rclpy.executors import SingleThreadedExecutor
from rclpy.parameter import Parameter
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import Image
from std_msgs.msg import Float64

from collab_uav_common.ros.conversions import seconds_to_stamp, stamp_to_seconds
from collab_uav_estimation import estimation_messages as em
from support.ros import spin_until

TS = 0.065
FLOW_DT = 1.0 / 60.0
FRAME_DT = 1.0 / 30.0


def image_msg(t, image):
    msg = Image()
    msg.header.stamp = seconds_to_stamp(t)
    msg.height, msg.width = image.shape[:2]
    msg.encoding = 'bgr8'
    msg.step = image.shape[1] * 3
    msg.data = np.ascontiguousarray(image).tobytes()
    return msg


def velocity_msg(t, vx, vy):
    msg = TwistStamped()
    msg.header.stamp = seconds_to_stamp(t)
    msg.twist.linear.x, msg.twist.linear.y = float(vx), float(vy)
    return msg


def fix_msg(t, x, y, sigma=0.02):
    return em.target_pose_msg(t, 'rear/base_link', np.array([x, y, 0.0]), 0.0,
                              np.diag([sigma ** 2, sigma ** 2, sigma ** 2, 0.01]))


class Recorder:
    def __init__(self, context, executor):
        from rclpy.node import Node
        self.node = Node('test_recorder', context=context)
        self.msgs: dict[str, list] = {}
        for topic, kind in (('/rear/target_pose', PoseWithCovarianceStamped),
                            ('/rear/relative_pose', PoseWithCovarianceStamped),
                            ('/rear/relative_velocity', TwistWithCovarianceStamped),
                            ('/rear/yaw_reference', Float64), ('/diagnostics', DiagnosticArray)):
            self.msgs[topic] = []
            self.node.create_subscription(kind, topic, self.msgs[topic].append, 50)
        self.pubs: dict[str, object] = {}
        executor.add_node(self.node)

    def pub(self, topic, kind):
        if topic not in self.pubs:
            self.pubs[topic] = self.node.create_publisher(kind, topic, 10)
        return self.pubs[topic]

    def statuses(self, name_part):
        return [(stamp_to_seconds(d.header.stamp), s) for d in self.msgs['/diagnostics']
                for s in d.status if name_part in s.name]


@pytest.fixture
def graph(ros_context):
    created = []
    executor = SingleThreadedExecutor(context=ros_context)
    recorder = Recorder(ros_context, executor)

    def make(cls, **params):
        node = cls(context=ros_context, namespace='rear', parameter_overrides=[
            Parameter('use_sim_time', value=True)] + [Parameter(k, value=v)
                                                      for k, v in params.items()])
        executor.add_node(node)
        created.append(node)
        return node

    yield make, recorder, executor
    executor.shutdown()
    for node in created:
        node.destroy_node()
    recorder.node.destroy_node()


@pytest.fixture(scope='module')
def renderer():
    from collab_uav_sim.camera_render import CameraRenderer
    return CameraRenderer.from_config(rng=np.random.default_rng(5))


def render_at(renderer, distance, lateral=0.0, seed=0):
    p_r, p_f = np.array([-1.25, 0.0, 1.0]), np.array([distance - 1.25, lateral, 1.0])
    return renderer.render_from_poses(p_r, np.eye(3), p_f, np.eye(3),
                                      rng=np.random.default_rng(seed)).image


# --- camera pipeline ------------------------------------------------------------------------
def test_rendered_frame_gives_a_target_pose_with_its_quality(graph, renderer):
    from collab_uav_estimation.target_pose_node import TargetPoseNode
    make, rec, ex = graph
    node = make(TargetPoseNode)
    pub = rec.pub('/rear/front_camera/image_raw', Image)
    assert spin_until(ex, lambda: pub.get_subscription_count() >= 1
                      and node.pose_pub.get_subscription_count() >= 1)
    for i in range(3):
        pub.publish(image_msg(1.0 + i * FRAME_DT, render_at(renderer, 2.5, 0.1, seed=i)))
    assert spin_until(ex, lambda: len(rec.msgs['/rear/target_pose']) == 3)
    fix = rec.msgs['/rear/target_pose'][0]
    assert fix.header.frame_id == 'rear/base_link'
    assert stamp_to_seconds(fix.header.stamp) == 1.0  # the image time, not the arrival time
    xy, _, cov_xy, yaw_var = em.target_pose_arrays(fix)
    assert abs(xy[0] - 2.5) < 0.03 and abs(xy[1] - 0.1) < 0.03
    assert np.all(np.linalg.eigvalsh(cov_xy) > 0) and cov_xy[0, 0] < 0.1 ** 2
    assert 0 < yaw_var < 1.0
    values = node.diagnostic_values()
    assert values['markers_used'] == 6 and float(values['reprojection_rms_px']) < 2.0
    assert 'flip_ratio' in values and float(values['frame_time_median_ms']) > 0.0
    assert values['dropped_frames'] == 0


def test_frame_without_the_target_is_not_published_but_counted(graph, renderer):
    from collab_uav_estimation.target_pose_node import TargetPoseNode
    make, rec, ex = graph
    node = make(TargetPoseNode)
    pub = rec.pub('/rear/front_camera/image_raw', Image)
    assert spin_until(ex, lambda: pub.get_subscription_count() >= 1)
    empty = np.full((360, 640, 3), 90, dtype=np.uint8)
    pub.publish(image_msg(2.0, empty))
    pub.publish(image_msg(2.0 + 3 * FRAME_DT, render_at(renderer, 2.5)))  # two frames lost
    assert spin_until(ex, lambda: node.frames == 2 and len(rec.msgs['/rear/target_pose']) == 1)
    assert stamp_to_seconds(rec.msgs['/rear/target_pose'][0].header.stamp) == pytest.approx(
        2.0 + 3 * FRAME_DT)
    values = node.diagnostic_values()
    assert values['rejected'] == 1 and values['dropped_frames'] == 2


# --- relative estimator ---------------------------------------------------------------------
def test_lockstep_outputs_one_state_per_period_and_repeat_on_a_resent_clock(graph):
    from collab_uav_estimation.relative_estimator_node import RelativeEstimatorNode
    make, rec, ex = graph
    node = make(RelativeEstimatorNode, publish_prior=True, prior_position_m=[2.5, 0.0, 0.0])
    clock = rec.pub('/clock', Clock)
    assert spin_until(ex, lambda: clock.get_subscription_count() >= 1
                      and node.pose_pub.get_subscription_count() >= 1)
    clock.publish(Clock(clock=seconds_to_stamp(0.0)))
    assert spin_until(ex, lambda: len(rec.msgs['/rear/relative_pose']) == 1
                      and len(rec.msgs['/rear/yaw_reference']) == 1)
    prior = rec.msgs['/rear/relative_pose'][0]
    assert prior.pose.pose.position.x == 2.5
    assert np.asarray(prior.pose.covariance)[0] >= 1e4  # a prior, honestly unknown
    # Flow and fixes of the first period, then its /clock.
    for k in range(1, 4):
        node._on_velocity(velocity_msg(k * FLOW_DT, 0.0, 0.0))
    node._on_fix(fix_msg(0.0, 2.4, 0.2))
    node._on_fix(fix_msg(FRAME_DT, 2.4, 0.2))
    clock.publish(Clock(clock=seconds_to_stamp(TS)))
    assert spin_until(ex, lambda: len(rec.msgs['/rear/relative_pose']) == 2)
    clock.publish(Clock(clock=seconds_to_stamp(TS)))  # re-sent period
    assert spin_until(ex, lambda: len(rec.msgs['/rear/relative_pose']) == 3)
    a, b = rec.msgs['/rear/relative_pose'][1:3]
    assert a.header.stamp == b.header.stamp and stamp_to_seconds(a.header.stamp) == TS
    assert a.pose.pose.position.x == b.pose.pose.position.x
    assert a.pose.pose.position.x == pytest.approx(2.4, abs=0.02)
    assert np.asarray(a.pose.covariance)[0] < 0.05 ** 2
    assert spin_until(ex, lambda: len(rec.msgs['/rear/yaw_reference']) == 3
                      and len(rec.msgs['/rear/relative_velocity']) == 3)
    assert rec.msgs['/rear/yaw_reference'][-1].data == pytest.approx(
        math.atan2(a.pose.pose.position.y, a.pose.pose.position.x))  # eq 29
    vel = rec.msgs['/rear/relative_velocity'][-1]
    assert stamp_to_seconds(vel.header.stamp) == TS
    assert node.repeats == 1


def test_target_loss_is_flagged_within_100_ms_and_rejoins_within_1_s(graph):
    """Rear UAV still, front 2.5 m ahead; the flow reads 0.2 m/s (a bias), fixes arrive 0.1 s
    after their image time; the target is lost for 2 s (the estimate drifts 0.4 m), then back."""
    from collab_uav_estimation.relative_estimator_node import RelativeEstimatorNode
    make, rec, ex = graph
    node = make(RelativeEstimatorNode)
    assert spin_until(ex, lambda: node.diag_pub.get_subscription_count() >= 1)
    rng = np.random.default_rng(3)
    latency, t_lost, t_back, t_end = 0.1, 3.0, 5.0, 6.5
    last_arrival, outlier_sent = None, False
    errors_after = []
    for i in range(1, int(t_end / FLOW_DT)):
        t = i * FLOW_DT
        bias = 0.2 if t > t_lost else 0.0  # flow bias appears with the loss: the estimate drifts
        node._on_velocity(velocity_msg(t, bias, 0.0))
        if i % 2 == 0:  # a frame arrives (30 Hz), taken `latency` earlier
            t_img = t - latency
            visible = not (t_lost <= t_img < t_back)
            if visible:
                x, y = 2.5 + rng.normal(0, 0.02), rng.normal(0, 0.02)
                if not outlier_sent and t > 2.0:
                    x, outlier_sent = x + 1.0, True  # one gross outlier while tracking
                    before = node.core.position.position.copy()
                    node._on_fix(fix_msg(t_img, x, y))
                    assert np.linalg.norm(node.core.position.position - before) < 0.02
                    continue
                node._on_fix(fix_msg(t_img, x, y))
                if t_img < t_lost:
                    last_arrival = t
        if abs(t - t_back) < 0.5 * FLOW_DT:  # before the first returning fix arrives
            drift = np.linalg.norm(node.core.position.position - [2.5, 0.0])
        if t > t_back + latency + 1.0:
            errors_after.append(np.linalg.norm(node.core.position.position - [2.5, 0.0]))
        ex.spin_once(timeout_sec=0.0)
    counters = node.core.estimate().counters
    assert counters['position_fixes_rejected_outlier'] >= 1
    assert drift > 0.2, 'the loss should have let the estimate drift'
    assert max(errors_after) < 0.1
    name = 'relative_estimator: relative estimate'
    expected = 4  # degraded at start, tracking, DEGRADED on loss, tracking again
    assert spin_until(ex, lambda: len(rec.statuses(name)) >= expected)
    changes = [(t, s.level[0], s.message) for t, s in rec.statuses(name)]
    warn_after_loss = [t for t, level, msg in changes if level == 1 and t > t_lost]
    assert warn_after_loss, changes
    loss_time = last_arrival + FRAME_DT  # the first frame that should have shown the target
    assert warn_after_loss[0] - loss_time <= 0.1 + 1e-9, changes
    ok_after_return = [t for t, level, _ in changes if level == 0 and t > warn_after_loss[0]]
    assert ok_after_return and ok_after_return[0] - (t_back + latency) <= 1.0, changes
    assert any('DEGRADED' in m for _, level, m in changes if level == 1)
