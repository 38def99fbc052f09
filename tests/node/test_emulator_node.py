"""The ``ardrone_emulator`` node in-process: when its simulation may start, what it re-sends.

One emulated drone on a loopback address of its own (127.0.0.4x, unused by the other tests); no
bridge: these tests look at the node's start condition and its reference re-sends only.
"""
from __future__ import annotations

import pytest
from geometry_msgs.msg import TwistStamped
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter

from collab_uav_common.ros import qos
from collab_uav_emulator.emulator_node import EmulatorNode
from support.ros import spin_until


def spin_for(executor, seconds, condition=lambda: False):
    return spin_until(executor, condition, seconds, step_s=0.02)


@pytest.fixture
def emulator(ros_context):
    made = []
    executor = SingleThreadedExecutor(context=ros_context)

    def make(ip, **params):
        node = EmulatorNode(context=ros_context, parameter_overrides=[
            Parameter('drone_ips', value=[ip]), Parameter('vehicles', value=['rear']),
            Parameter('camera_enabled', value=False)] + [
            Parameter(k, value=v) for k, v in params.items()])
        made.append(node)
        executor.add_node(node)
        return node

    yield make, executor
    for node in made:
        executor.remove_node(node)
        node.destroy_node()


def test_the_drones_stay_silent_until_the_controller_has_sent_a_command(emulator, ros_context):
    """A cmd_vel publisher alone does not start anything: a controller node creates it before it
    designs its gains (2 s on a loaded machine), and a simulation started then let the bridge's
    land watchdog land the rear drone before its controller's first command."""
    make, executor = emulator
    node = make('127.0.0.41', wait_for_controllers=['rear'])
    controller = Node('slow_controller', namespace='rear', context=ros_context)
    executor.add_node(controller)
    try:
        pub = controller.create_publisher(TwistStamped, 'cmd_vel', qos.COMMAND_STREAM)
        assert spin_for(executor, 5.0, lambda: node.count_publishers('/rear/cmd_vel') > 0)
        spin_for(executor, 1.0)  # several start checks (every 50 ms) with the publisher there
        assert not node.runner.wire.answer_triggers, 'the drone answered before any command'
        assert node.runner.t0 is None, 'the simulation started before any command'
        assert spin_for(executor, 5.0, lambda: (pub.publish(TwistStamped()) or
                                                node.runner.wire.answer_triggers))
    finally:
        executor.remove_node(controller)
        controller.destroy_node()


def test_late_joiners_get_the_reference_in_force_and_the_pending_ones_never_an_older_one(
        emulator):
    """step_x: the front reference at 0 s (stamped 0, "at once") and the step at 5 s."""
    make, executor = emulator
    node = make('127.0.0.42', scenario='step_x')
    sim_now = [0.0]
    node.runner.sim_now = lambda: sim_now[0]

    def front_resent(at_s):
        return [msg.pose.position.x for msg, pub in node.references_to_resend(at_s)
                if pub is node.reference_pub]

    node._publish_references()
    assert front_resent(0.0) == [1.75]
    sim_now[0] = 4.95  # the step goes out one control period ahead
    node._publish_references()
    assert front_resent(4.95) == [1.75, 2.75], 'before the step: the one in force, the pending'
    assert front_resent(6.0) == [2.75], 'after the step the first reference must not come back'
    relative = [msg.pose.position.x for msg, pub in node.references_to_resend(6.0)
                if pub is node.relative_reference_pub]
    assert relative == [3.5]
