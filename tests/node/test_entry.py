"""``run_node``'s ending: a teardown that hangs in the middleware cannot keep a node alive."""
from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap
import threading
import time

from collab_uav_common.ros.entry import (TEARDOWN_BUDGET_S, TEARDOWN_OVERRUN_STATUS,
                                         TeardownDeadline, describe_status)
from collab_uav_tools.bringup import SIGINT_GRACE_S, Graph


def test_a_teardown_past_its_limit_ends_the_process_with_the_status(capfd):
    ended = []
    release = threading.Event()
    with TeardownDeadline(0.2, 7, end=lambda status: (ended.append(status), release.set())):
        assert release.wait(5.0), 'the deadline never fired'  # a teardown stuck in C++
    assert ended == [7]
    err = capfd.readouterr().err
    assert 'teardown did not finish within 0.2 s' in err
    assert 'test_entry.py' in err, 'no stack of where the teardown was'


def test_a_teardown_within_its_limit_ends_nothing():
    ended = []
    deadline = TeardownDeadline(0.3, 0, end=ended.append)
    with deadline:
        time.sleep(0.05)
    time.sleep(0.5)
    assert ended == [] and not deadline.overran


NODE_WITH_HANGING_DESTROY = textwrap.dedent('''
    import sys, time
    from rclpy.node import Node
    from collab_uav_common.ros.entry import run_node

    class Stuck(Node):
        def __init__(self):
            super().__init__('teardown_stuck')
            self.create_timer(0.05, lambda: print('spinning', flush=True))

        def destroy_node(self):
            time.sleep(60)  # what rcl's node fini did in Fast DDS's participant deletion

    raise SystemExit(run_node(Stuck))
''')


def test_a_node_whose_destruction_hangs_ends_as_a_teardown_overrun_after_sigint(domain_id):
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain_id), ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST')
    proc = subprocess.Popen([sys.executable, '-c', NODE_WITH_HANGING_DESTROY], env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        assert proc.stdout.readline().strip() == 'spinning'
        proc.send_signal(signal.SIGINT)
        sent = time.monotonic()
        code = proc.wait(timeout=20)
        took = time.monotonic() - sent
    finally:
        proc.kill()
    err = proc.stderr.read()
    # not 0 (the teardown was not clean), not a crash: the overrun status, said in the log
    assert code == TEARDOWN_OVERRUN_STATUS, (describe_status(code), err)
    assert 'teardown overrun' in err and 'within 3.0 s' in err and 'destroy_node' in err, err
    assert took < 15, took  # not the 60 s of the hang (loose: this is no timing test)


NODE_WITH_GIL_HOLDING_DESTROY = NODE_WITH_HANGING_DESTROY.replace(
    'time.sleep(60)  # what rcl\'s node fini did in Fast DDS\'s participant deletion',
    # a C call that blocks for minutes without releasing the GIL (regex backtracking), as a
    # binding that does not release it would: the Python timer thread cannot run
    "import re; re.match(r'(a|aa)+$', 'a' * 200 + 'b')")


def test_a_destruction_that_holds_the_gil_is_ended_by_the_gil_free_backstop_as_an_overrun(
        domain_id):
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain_id), ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST')
    assert 're.match' in NODE_WITH_GIL_HOLDING_DESTROY
    proc = subprocess.Popen([sys.executable, '-c', NODE_WITH_GIL_HOLDING_DESTROY], env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        assert proc.stdout.readline().strip() == 'spinning'
        proc.send_signal(signal.SIGINT)
        code = proc.wait(timeout=20)
    finally:
        proc.kill()
    err = proc.stderr.read()
    assert code == TEARDOWN_OVERRUN_STATUS, (describe_status(code), err)
    assert 'Timeout' in err and 'destroy_node' in err, err  # faulthandler's stacks
    assert 'teardown overrun' not in err, 'the Python timer ran: the GIL was free'


def test_the_teardown_budget_fits_in_the_graph_sigint_grace():
    import inspect
    grace = inspect.signature(Graph.stop).parameters['grace_s'].default
    assert grace == SIGINT_GRACE_S and TEARDOWN_BUDGET_S < grace, (TEARDOWN_BUDGET_S, grace)


def test_exit_statuses_are_described_apart():
    assert describe_status(0) == 'clean'
    assert 'overrun' in describe_status(TEARDOWN_OVERRUN_STATUS)
    assert 'SIGKILL' in describe_status(-signal.SIGKILL) and 'error' in describe_status(1)
