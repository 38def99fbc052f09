"""The mission runner's progress follower: how `collab-uav mission` knows the flight is over."""
from __future__ import annotations

import time

from collab_uav_tools.commands.mission import Progress
from support.ros import Spinner
from support.ros import spin_until as _spin_until


def spin_until(progress, predicate, timeout_s):
    return _spin_until(Spinner(progress.spin), predicate, timeout_s, step_s=0.05)


def test_a_run_that_ended_before_clock_was_heard_is_over_by_the_latched_status(
        ros_context, domain_id, monkeypatch):
    """A 3 s lockstep run can end before the runner's /clock subscription matches (seen in a
    suite run: the runner then waited forever); the simulator's latched /sim/status still
    reaches it."""
    from std_msgs.msg import String

    from collab_uav_common.ros import qos
    monkeypatch.setenv('ROS_DOMAIN_ID', str(domain_id))
    import rclpy
    sim = rclpy.create_node('fake_simulator', context=ros_context)
    status = sim.create_publisher(String, '/sim/status', qos.LATCHED)
    status.publish(String(data='running'))
    progress = Progress(3.0, quiet=True)
    try:
        # running: not over, however long we listen
        assert not spin_until(progress, progress.done, 1.0)
        status.publish(String(data='complete'))
        assert spin_until(progress, progress.done, 10.0)
        assert progress.started_wall is None  # no /clock was ever heard
        assert progress.sim_time == 3.0
    finally:
        progress.close()
        sim.destroy_node()


def test_stall_time_counts_from_the_last_clock_that_moved(ros_context, domain_id, monkeypatch):
    from rosgraph_msgs.msg import Clock

    from collab_uav_common.ros import qos
    from collab_uav_common.ros.conversions import seconds_to_stamp
    monkeypatch.setenv('ROS_DOMAIN_ID', str(domain_id))
    import rclpy
    node = rclpy.create_node('fake_clock', context=ros_context)
    pub = node.create_publisher(Clock, '/clock', qos.CLOCK)
    progress = Progress(10.0, quiet=True)
    try:
        assert spin_until(progress, lambda: pub.get_subscription_count() > 0, 10.0)
        pub.publish(Clock(clock=seconds_to_stamp(1.0)))
        assert spin_until(progress, lambda: progress.sim_time == 1.0, 5.0)
        time.sleep(0.3)
        pub.publish(Clock(clock=seconds_to_stamp(1.0)))  # a re-sent period: no progress
        assert spin_until(progress, lambda: False, 0.2) is False
        assert progress.stalled_s() >= 0.5
        pub.publish(Clock(clock=seconds_to_stamp(1.065)))
        assert spin_until(progress, lambda: progress.stalled_s() < 0.2, 5.0)
        assert not progress.done()
    finally:
        progress.close()
        node.destroy_node()
