"""collab-uav teleop in a pseudo-terminal: a key press gives the expected /front/reference; the
terminal mode is restored on quit; no terminal gives a clear error."""
from __future__ import annotations

import os
import pty
import select
import subprocess
import sys
import termios
import threading
import time

import pytest
from geometry_msgs.msg import PoseStamped
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from std_msgs.msg import Empty

from collab_uav_common.ros import qos

pytestmark = pytest.mark.graph

TELEOP = [sys.executable, '-m', 'collab_uav_tools.commands.teleop']


def env_for(domain_id: int) -> dict[str, str]:
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain_id), ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST',
               PYTHONUNBUFFERED='1')
    env.pop('ROS_LOCALHOST_ONLY', None)
    return env


def wait_for(condition, timeout_s):
    end = time.monotonic() + timeout_s
    while not condition():
        if time.monotonic() > end:
            return False
        time.sleep(0.02)
    return True


class Output:
    """Collects what the teleop prints on the pseudo-terminal."""

    def __init__(self, fd):
        self.fd, self.text = fd, ''
        self.thread = threading.Thread(target=self._read, daemon=True)
        self.thread.start()

    def _read(self):
        while True:
            try:
                ready, _, _ = select.select([self.fd], [], [], 0.1)
                if ready:
                    data = os.read(self.fd, 1024)
                    if not data:
                        return
                    self.text += data.decode(errors='replace')
            except OSError:
                return


def test_key_presses_publish_references_and_quit_restores_the_terminal(ros_context, domain_id):
    node = Node('teleop_listener', context=ros_context)
    references: list[PoseStamped] = []
    takeoffs: list[Empty] = []
    node.create_subscription(PoseStamped, '/front/reference', references.append, qos.COMMAND)
    node.create_subscription(Empty, '/formation/takeoff', takeoffs.append, qos.COMMAND)
    executor = SingleThreadedExecutor(context=ros_context)
    executor.add_node(node)
    spinner = threading.Thread(target=executor.spin, daemon=True)
    spinner.start()
    master, slave = pty.openpty()
    before = termios.tcgetattr(slave)
    proc = subprocess.Popen([*TELEOP, '--step', '0.5', '--initial', '1.75', '0', '1'],
                            stdin=slave, stdout=slave, stderr=slave, env=env_for(domain_id),
                            start_new_session=True)
    out = Output(master)
    try:
        assert wait_for(lambda: 'arrows' in out.text, 30), out.text
        # Wait until the teleop's reference publisher has matched our subscription.
        assert wait_for(lambda: node.count_publishers('/front/reference') > 0, 15)
        time.sleep(0.5)
        os.write(master, b'\x1b[A')  # up arrow: 0.5 m forward (yaw 0: +x in map)
        assert wait_for(lambda: references, 10), out.text
        msg = references[-1]
        assert msg.header.frame_id == 'map'
        assert (msg.header.stamp.sec, msg.header.stamp.nanosec) == (0, 0)  # apply at once
        p = msg.pose.position
        assert (p.x, p.y, p.z) == pytest.approx((2.25, 0.0, 1.0))
        assert (msg.pose.orientation.z, msg.pose.orientation.w) == pytest.approx((0.0, 1.0))
        os.write(master, b'\x1b[5~')  # page up: climb 0.5 m
        assert wait_for(lambda: len(references) >= 2, 10)
        assert references[-1].pose.position.z == pytest.approx(1.5)
        os.write(master, b' ')  # hold: the same reference again
        assert wait_for(lambda: len(references) >= 3, 10)
        assert references[-1].pose.position.x == pytest.approx(2.25)
        assert references[-1].pose.position.z == pytest.approx(1.5)
        os.write(master, b't')
        assert wait_for(lambda: takeoffs, 10)
        os.write(master, b'q')
        assert proc.wait(timeout=15) == 0, out.text
        assert termios.tcgetattr(slave) == before, 'the terminal mode was not restored'
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait(timeout=5)
        executor.shutdown()
        spinner.join(timeout=5)
        node.destroy_node()
        os.close(slave)
        os.close(master)


def test_ctrl_c_restores_the_terminal(domain_id):
    master, slave = pty.openpty()
    before = termios.tcgetattr(slave)
    proc = subprocess.Popen([*TELEOP, '--initial', '0', '0', '1'], stdin=slave, stdout=slave,
                            stderr=slave, env=env_for(domain_id), start_new_session=True)
    out = Output(master)
    try:
        assert wait_for(lambda: 'arrows' in out.text, 30), out.text
        assert termios.tcgetattr(slave) != before  # cbreak mode is on while it runs
        proc.send_signal(2)  # SIGINT, what Ctrl-C sends
        assert proc.wait(timeout=15) == 0, out.text
        assert termios.tcgetattr(slave) == before
        assert 'Traceback' not in out.text
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait(timeout=5)
        os.close(slave)
        os.close(master)


def test_without_a_terminal_it_says_so_and_exits_2(domain_id):
    result = subprocess.run(TELEOP, stdin=subprocess.DEVNULL, capture_output=True, text=True,
                            env=env_for(domain_id), timeout=60)
    assert result.returncode == 2
    assert 'stdin is not a terminal' in result.stderr
    assert len(result.stderr.strip().splitlines()) == 1


def test_help_and_bad_step(domain_id):
    result = subprocess.run([*TELEOP, '--help'], capture_output=True, text=True,
                            env=env_for(domain_id), timeout=60)
    assert result.returncode == 0 and '--step' in result.stdout
    result = subprocess.run([*TELEOP, '--step', '-1'], capture_output=True, text=True,
                            env=env_for(domain_id), timeout=60)
    assert result.returncode == 2 and 'step' in result.stderr
