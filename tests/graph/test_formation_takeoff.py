"""Formation take-off and landing (issue 18): ``collab-uav emulate`` + ``collab-uav fly`` +
``collab-uav teleop`` (keys through a pseudo-terminal). ``t`` takes BOTH emulated drones off and
``l`` lands both, as the emulator itself reports their flight states (its /diagnostics)."""
from __future__ import annotations

import os
import pty
import signal
import subprocess
import sys
import threading
import time

import pytest
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from std_msgs.msg import Empty, String

from collab_uav_common.ros import qos

pytestmark = pytest.mark.graph

CLI = str(os.path.join(os.path.dirname(sys.executable), 'collab-uav'))
VEHICLES = ('front', 'rear')
#: the firmware's airborne states: hovering (all-zero command) or flying (a controller's command)
AIRBORNE = ('hovering', 'flying')


def env_for(domain_id: int) -> dict[str, str]:
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain_id), ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST',
               PYTHONUNBUFFERED='1')
    env.pop('ROS_LOCALHOST_ONLY', None)
    return env


def wait_for(condition, timeout_s: float) -> bool:
    end = time.monotonic() + timeout_s
    while not condition():
        if time.monotonic() > end:
            return False
        time.sleep(0.05)
    return True


def emulated_states(msg: DiagnosticArray) -> dict[str, str] | None:
    """The emulator's own flight state of each drone, from its diagnostics."""
    for status in msg.status:
        if status.name == 'ardrone_emulator':
            values = {kv.key: kv.value for kv in status.values}
            return {v: values.get(f'{v}.flight_state') for v in VEHICLES}
    return None


def collapse(states: list[str]) -> list[str]:
    """Consecutive repeats removed: the sequence of distinct states."""
    return [s for i, s in enumerate(states) if i == 0 or s != states[i - 1]]


def stop(proc: subprocess.Popen) -> None:
    if proc.poll() is None:
        os.killpg(proc.pid, signal.SIGINT)
        try:
            proc.wait(timeout=30)
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait(timeout=5)


@pytest.mark.xfail(strict=True, reason=(
    'under emulate + fly the front drone does not finish its take-off: it climbs in taking_off for '
    'the 8 s bound while the rear, linked to it by the load, is already flying, and the supervisor '
    'lands both (seen on a quiet machine; over the wire the same take-off succeeds): open, '
    'docs/safety.md'))
def test_t_takes_both_drones_off_and_l_lands_both(ros_context, domain_id, tmp_path):
    # addresses of this test only (another bridge test may hold 127.0.0.2/3)
    front_ip, rear_ip = f'127.0.{100 + domain_id}.2', f'127.0.{100 + domain_id}.3'
    node = Node('formation_listener', context=ros_context)
    seen: dict[str, list[str]] = {v: [] for v in VEHICLES}
    bridge_state: dict[str, str | None] = {v: None for v in VEHICLES}
    takeoffs: dict[str, int] = {v: 0 for v in VEHICLES}

    def on_diagnostics(msg):
        states = emulated_states(msg)
        if states:
            for v in VEHICLES:
                if states[v]:
                    seen[v].append(states[v])
    node.create_subscription(DiagnosticArray, '/diagnostics', on_diagnostics, qos.STATE)
    safety: list[str] = []  # the supervisor's status message: action and active conditions

    def on_safety(msg):
        safety.extend(s.message for s in msg.status if s.name == 'safety_supervisor')
    node.create_subscription(DiagnosticArray, '/safety/status', on_safety, qos.STATE)
    for v in VEHICLES:
        node.create_subscription(String, f'/{v}/flight_state',
                                 lambda m, v=v: bridge_state.__setitem__(v, m.data), qos.LATCHED)
        node.create_subscription(Empty, f'/{v}/takeoff',
                                 lambda _m, v=v: takeoffs.__setitem__(v, takeoffs[v] + 1),
                                 qos.COMMAND)
    executor = SingleThreadedExecutor(context=ros_context)
    executor.add_node(node)
    spinner = threading.Thread(target=executor.spin, daemon=True)
    spinner.start()
    env = env_for(domain_id)
    common = dict(env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                  start_new_session=True)
    procs = [subprocess.Popen([CLI, 'emulate', '--ip', front_ip, '--ip', rear_ip, '--no-camera',
                               '--out', str(tmp_path / 'emulate')], **common),
             subprocess.Popen([CLI, 'fly', '--front-ip', front_ip, '--rear-ip', rear_ip,
                               '--out', str(tmp_path / 'fly')], **common)]
    master, slave = pty.openpty()
    teleop = subprocess.Popen([CLI, 'teleop', '--initial', '1.75', '0', '1'], stdin=slave,
                              stdout=slave, stderr=slave, env=env, start_new_session=True)
    procs.append(teleop)
    text = []
    reader = threading.Thread(target=lambda: _read(master, text), daemon=True)
    reader.start()
    logs = tmp_path / 'fly' / 'logs'
    try:
        # both bridges report the drones on the ground, the supervisor and teleop are matched
        assert wait_for(lambda: all(s == 'landed' for s in bridge_state.values()), 120), \
            (bridge_state, _tail(logs))
        assert wait_for(lambda: all(seen[v] for v in VEHICLES), 30), seen
        assert wait_for(lambda: node.count_subscribers('/formation/takeoff') >= 1
                        and node.count_publishers('/formation/takeoff') >= 1
                        and 'arrows' in ''.join(text), 60), ''.join(text)
        # The supervisor refuses a take-off until it has heard every input healthy (the
        # controllers' first heartbeats come after their gain design): press t as a pilot
        # would, again after each refusal, until it is taken.
        deadline = time.monotonic() + 120
        while not any(takeoffs.values()) and time.monotonic() < deadline:
            refusals = ''.join(text).count('refused')
            os.write(master, b't')
            wait_for(lambda: any(takeoffs.values()) or ''.join(text).count('refused')
                     > refusals, 10)
            if not any(takeoffs.values()):
                time.sleep(1.0)
        assert any(takeoffs.values()), (''.join(text), safety[-3:], _tail(logs))
        assert wait_for(lambda: all(any(s in AIRBORNE for s in seen[v]) for v in VEHICLES), 40), \
            ({v: collapse(seen[v]) for v in VEHICLES}, bridge_state, _tail(logs))
        assert takeoffs == {'front': 1, 'rear': 1}, 'one formation take-off, one per drone'
        os.write(master, b'l')
        landed_at = {v: len(seen[v]) for v in VEHICLES}
        assert wait_for(lambda: all('landed' in seen[v][landed_at[v]:] for v in VEHICLES), 40), \
            ({v: collapse(seen[v]) for v in VEHICLES}, bridge_state, _tail(logs))
        for v in VEHICLES:
            states = collapse(seen[v])
            up = next(i for i, s in enumerate(states) if s in AIRBORNE)
            assert states[0] == 'landed' and 'landed' in states[up:], (v, states)
            assert 'emergency' not in states, (v, states)
        assert 'safety supervisor: formation airborne' in ''.join(text), ''.join(text)
        os.write(master, b'q')
        assert teleop.wait(timeout=15) == 0
    finally:
        for proc in reversed(procs):
            stop(proc)
        executor.shutdown()
        spinner.join(timeout=5)
        node.destroy_node()
        os.close(slave)
        os.close(master)


def _read(fd: int, text: list[str]) -> None:
    import select
    while True:
        try:
            ready, _, _ = select.select([fd], [], [], 0.1)
            if ready:
                data = os.read(fd, 1024)
                if not data:
                    return
                text.append(data.decode(errors='replace'))
        except OSError:
            return


def _tail(logs) -> str:
    try:
        return '\n'.join(f'--- {p.name}\n' + p.read_text()[-1500:] for p in logs.glob('*.log'))
    except OSError:
        return ''
