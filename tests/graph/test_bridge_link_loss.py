"""Reliability case #19: WiFi or navdata loss to a flying drone, bridge against the emulated drone.

The emulated drone runs in this process (:mod:`collab_uav_emulator.drone`); the bridge is the real
``ardrone_bridge`` executable on a private DDS domain. The test plays the controller (fresh
``cmd_vel`` at 20 Hz, so the bridge's own 2 s command watchdog never lands: only the navdata side
is cut) and cuts the link with the emulator's hooks: :meth:`EmulatedDrone.pause_navdata` (no
navdata for 0.3 s, 2 s and 10 s; a 0.3 s WiFi outage in both directions) and
:meth:`EmulatedDrone.slow_navdata` (a NetworkManager scan: 200 Hz → 5 Hz for 5 s).

What the bridge must do, read from its ``/diagnostics`` (receive time on this process's steady
clock, the emulator's clock) and the emulator's logs (AT commands with kernel receive stamps, sent
navdata, received triggers):

* within 0.3 s of the gap start (+ one diagnostics publication): ``link_state`` interrupted,
  level ERROR — with a diagnostics period of 5 s, only the publish-at-once on a link-state change
  can meet it;
* during every gap: AT keep-alive (no gap ≥ 250 ms, the drone's own PCMD watchdog), navdata
  triggers to 5554 every 0.3 s, a fresh session (sequence 1, the CONFIG handshake again) after
  2 s of silence; COMWDG ≤ 100 ms after a navdata packet shows the watchdog bit 30;
* 0 REF take-off-bit flips from the take-off to the end: no surprise land or take-off on a
  reconnect; the 5 Hz scan gives ``degraded`` (WARN), no land REF and no session restart.

The supervisor's side of the case (rear holds, front limits speed) is its own unit test:
tests/unit/test_safety_state_machine.py::test_case19_* and the parsing of these diagnostics,
tests/node/test_safety_supervisor_node.py. Loopback addresses 127.0.0.61/62 only.
"""
from __future__ import annotations

import math
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest

from ardrone_bridge.at_commands import Comwdg, Config, Ref
from collab_uav_emulator.drone import EmulatedDrone, EmulatorDroneConfig, LinkFault
from collab_uav_emulator.errors import EmulatorError
from collab_uav_emulator.runner import EmulatorRunner
from collab_uav_emulator.wire import EmulatorWire
from collab_uav_emulator.rig import (bridge_env as env_for, one_uav_sim,
                                          stop_process as stop, wait_for)

pytestmark = pytest.mark.graph

BIN = Path(sys.executable).parent
GAP_IP, GAP_NS = '127.0.0.61', '/loss_test_rear'
SCAN_IP, SCAN_NS = '127.0.0.62', '/loss_scan_rear'
#: case #19: the link is flagged 300 ms after navdata stops ...
FLAG_BOUND_S = 0.300
#: ... + one diagnostics publication (DDS on loopback, the executors of two processes)
PUBLICATION_MARGIN_S = 0.050
#: the drone hovers by itself (LOST_COM) after 250 ms without PCMD: the keep-alive must beat it
KEEPALIVE_BOUND_S = 0.250
#: case #2: COMWDG within 100 ms of the navdata that shows bit 30
COMWDG_BOUND_S = 0.100
COM_WATCHDOG_BIT = 1 << 30


class Controller:
    """In-process ROS node: streams cmd_vel (hover fractions, 20 Hz) like a controller, sends
    take-off, and stores every diagnostics status of our bridge with its steady receive time."""

    def __init__(self, context, ns: str):
        import rclpy
        from diagnostic_msgs.msg import DiagnosticArray
        from geometry_msgs.msg import TwistStamped
        from rclpy.executors import SingleThreadedExecutor
        from std_msgs.msg import Empty

        from collab_uav_common.ros import qos
        self.name = f'ardrone_bridge {ns}'
        self.node = rclpy.create_node('link_loss_test', context=context)
        self.lock = threading.Lock()
        self.diags: list[tuple[float, int, str, dict[str, str]]] = []
        self.node.create_subscription(DiagnosticArray, '/diagnostics', self._on_diag, qos.STATE)
        self.cmd_pub = self.node.create_publisher(TwistStamped, f'{ns}/cmd_vel', qos.COMMAND)
        self.takeoff_pub = self.node.create_publisher(Empty, f'{ns}/takeoff', qos.COMMAND)
        self.Twist, self.Empty = TwistStamped, Empty
        self.executor = SingleThreadedExecutor(context=context)
        self.executor.add_node(self.node)
        self._stop = threading.Event()
        self.streaming = threading.Event()
        self.threads = [threading.Thread(target=self._spin, daemon=True),
                        threading.Thread(target=self._stream, daemon=True)]
        for thread in self.threads:
            thread.start()

    def _spin(self):
        while not self._stop.is_set():
            self.executor.spin_once(timeout_sec=0.005)

    def _stream(self):
        while not self._stop.is_set():
            if self.streaming.is_set():
                self.cmd_pub.publish(self.Twist())
            self._stop.wait(0.05)

    def _on_diag(self, array):
        now = time.monotonic()  # first thing: the receive time
        for status in array.status:
            if status.name == self.name:
                level = status.level[0] if isinstance(status.level, bytes) else int(status.level)
                with self.lock:
                    self.diags.append((now, level, status.message,
                                       {kv.key: kv.value for kv in status.values}))

    def statuses(self, after: float = -math.inf, before: float = math.inf):
        with self.lock:
            return [d for d in self.diags if after < d[0] <= before]

    def latest(self) -> dict[str, str]:
        with self.lock:
            return dict(self.diags[-1][3]) if self.diags else {}

    def takeoff(self):
        self.takeoff_pub.publish(self.Empty())

    def close(self):
        self._stop.set()
        for thread in self.threads:
            thread.join(timeout=2)
        self.node.destroy_node()


@pytest.fixture
def flight(ros_context, domain_id, tmp_path):
    """A factory: the emulated rear drone on ``ip`` and a bridge flying it (taken off, hovering,
    link ok). Yields ``start(ip, ns, *params) -> (sim, drone, runner, controller)``."""
    started: list = []

    def start(ip: str, ns: str, *params: str):
        sim = one_uav_sim()
        drone = EmulatedDrone(EmulatorDroneConfig('rear', ip=ip))
        runner = EmulatorRunner(sim, [drone], EmulatorWire([drone]))
        runner.start()
        started.append(runner.stop)
        controller = Controller(ros_context, ns)
        started.append(controller.close)
        log = open(tmp_path / f'bridge{len(started)}.log', 'w')
        args = [str(BIN / 'ardrone_bridge'), '--ros-args', '-r', f'__ns:={ns}',
                '-p', f'drone_ip:={ip}', '-p', f'run_dir:={tmp_path}', '-p', 'video:=false']
        for p in params:
            args += ['-p', p]
        proc = subprocess.Popen(args, env=env_for(domain_id), stdout=log,
                                stderr=subprocess.STDOUT)
        started.append(log.close)
        started.append(lambda: stop(proc))

        wait_for(lambda: drone.navdata_demo is not None and 'control:control_yaw' in
                 drone.settings and not drone.command_ack, 20, 'the configuration handshake')
        controller.streaming.set()

        def airborne():  # re-sent until it flies: the first may go out before DDS matched
            controller.takeoff()
            time.sleep(0.2)
            return sim.flight_state('rear').value in ('hovering', 'flying')
        wait_for(airborne, 15, 'the take-off')
        wait_for(lambda: controller.latest().get('link_state') == 'ok', 5, 'link_state ok')
        time.sleep(0.5)
        return sim, drone, runner, controller, proc

    yield start
    for action in reversed(started):
        action()
    for log in tmp_path.glob('bridge*.log'):
        assert 'Traceback' not in log.read_text(), log


def at_times(drone, runner, start: float, end: float) -> np.ndarray:
    """Receive times of the AT datagrams the drone got in [start, end] (kernel stamps)."""
    with runner.lock:
        return np.array(sorted({r.t for r in drone.record if start <= r.t <= end}))


def max_gap(times, start: float, end: float) -> float:
    """The longest silence in [start, end] with packets at ``times``."""
    edges = np.concatenate([[start], np.asarray(times, dtype=float), [end]])
    return float(np.diff(np.sort(edges)).max())


def ref_flips_after(drone, runner, t: float) -> list[tuple[float, bool]]:
    """(time, new take-off bit) of every change of the REF take-off bit after ``t``."""
    with runner.lock:
        refs = [(r.t, r.command.takeoff_requested) for r in drone.record
                if r.t >= t and isinstance(r.command, Ref)]
    return [(tb, b) for (_, a), (tb, b) in zip(refs, refs[1:]) if a != b]


def gap_episode(drone, runner, controller, gap_s: float, drop_at: bool = False,
                recover_s: float = 5.0) -> dict:
    """Cut the link for ``gap_s``, wait for link_state ok again, return what happened."""
    with runner.lock:
        t0 = time.monotonic()
        fault = drone.pause_navdata(t0, gap_s, drop_at=drop_at)
        last_navdata = drone.navdata_log[-1][0]
        link_losses = drone.counts['link_losses']
    time.sleep(gap_s)
    wait_for(lambda: any(v.get('link_state') == 'ok'
                         for _, _, _, v in controller.statuses(fault.end)), recover_s,
             f'link_state ok after the {gap_s} s gap')
    time.sleep(1.1)  # the link quality's 1 s window clean again before the next gap
    statuses = controller.statuses(t0)
    first_bad = next(d for d in statuses if d[3].get('link_state') != 'ok')
    with runner.lock:
        triggers = [t for t in drone.trigger_log if t0 <= t <= fault.end]
        first_after = next(t for t, _ in drone.navdata_log if t >= fault.end)
    return {'t0': t0, 'fault': fault, 'last_navdata': last_navdata, 'statuses': statuses,
            'first_bad': first_bad, 'flag_latency': first_bad[0] - t0,
            'flag_after_last_navdata': first_bad[0] - last_navdata, 'triggers': triggers,
            'first_navdata_after': first_after,
            'new_link_losses': drone.counts['link_losses'] - link_losses}


def test_navdata_gaps_flag_the_link_at_once_keep_handshaking_and_never_flip_the_fly_bit(flight):
    sim, drone, runner, controller, proc = flight(GAP_IP, GAP_NS, 'ultrasound_freq:=7',
                                                  'diagnostics_period_s:=5.0')
    with runner.lock:
        t_takeoff = next(r.t for r in drone.record
                         if isinstance(r.command, Ref) and r.command.takeoff_requested)
        lost_com_hovers = drone.counts['hover_lost_com']
    episodes = {gap: gap_episode(drone, runner, controller, gap) for gap in (0.3, 2.0, 10.0)}
    wifi = gap_episode(drone, runner, controller, 0.3, drop_at=True)
    measured = {f'{g} s': f'{e["flag_latency"] * 1000:.0f} ms after the gap start '
                f'({e["flag_after_last_navdata"] * 1000:.0f} ms after the last navdata)'
                for g, e in episodes.items()}
    measured['wifi 0.3 s'] = f'{wifi["flag_latency"] * 1000:.0f} ms'

    for gap, e in [*episodes.items(), ('wifi', wifi)]:
        t0, end = e['t0'], e['fault'].end
        print(f'gap {gap}: link_state after the gap start [s]:',
              [(round(d[0] - t0, 3), d[3]['link_state']) for d in e['statuses']][:12])
        # ERROR before 300 ms (+ one publication), as an interruption of a kept session
        when, level, message, values = e['first_bad']
        assert values['link_state'] == 'interrupted' and level == 2, (gap, message, values)
        assert values['connected'] == 'True' and message.startswith('navdata interrupted')
        assert e['flag_latency'] <= FLAG_BOUND_S + PUBLICATION_MARGIN_S, (gap, measured)
        # ERROR (interrupted or lost) throughout the gap: never "ok" while no navdata comes
        during = [d for d in e['statuses'] if when <= d[0] <= end]
        assert all(d[1] == 2 and d[3]['link_state'] in ('interrupted', 'lost')
                   for d in during), (gap, [(d[2], d[3]['link_state']) for d in during])
        # the drone never took the link for lost (AT kept coming; a 0.3 s outage is short)
        assert e['new_link_losses'] == 0, gap
        if gap == 'wifi':
            with runner.lock:
                lost = [t for t in drone.at_lost_log if t0 <= t <= end]
            assert max_gap(lost, t0, end) < KEEPALIVE_BOUND_S, ('WiFi outage: the bridge kept '
                                                               'sending', max_gap(lost, t0, end))
        else:
            times = at_times(drone, runner, t0, end)
            assert max_gap(times, t0, end) < KEEPALIVE_BOUND_S, (gap, 'AT keep-alive',
                                                                 max_gap(times, t0, end))
    # every 0.3 s a navdata trigger to 5554 while no navdata comes (reference §3.1)
    for gap in (2.0, 10.0):
        e = episodes[gap]
        triggers = e['triggers']
        expected = math.floor((e['fault'].end - e['last_navdata']) / 0.33) - 1
        assert len(triggers) >= expected, (gap, len(triggers), expected)
        # retrigger_s on the 30 ms tick; + case #2's 100 ms for a late tick on a loaded machine
        assert np.diff(triggers).max() <= 0.3 + 0.03 + 0.1, (gap, np.diff(triggers).max())
    # 10 s: the session was lost at 2 s (connected False, ERROR) and a fresh one ran the
    # handshake again: AT sequence 1, general:navdata_demo first, ACK cleared
    e = episodes[10.0]
    lost = [d for d in e['statuses'] if d[3]['link_state'] == 'lost']
    assert lost and all(d[3]['connected'] == 'False' and d[1] == 2 for d in lost)
    assert lost[0][0] - e['last_navdata'] == pytest.approx(2.0, abs=0.15), lost[0][0] - e[
        'last_navdata']
    with runner.lock:
        restarts = [r.t for r in drone.record if e['t0'] <= r.t and r.seq == 1]
        configs = [r.command.key for r in drone.record
                   if r.t >= e['fault'].end and isinstance(r.command, Config)]
    assert restarts and restarts[0] - e['last_navdata'] == pytest.approx(2.0, abs=0.1), (
        restarts[:1], e['last_navdata'])
    assert configs[0] == 'general:navdata_demo' and 'control:control_yaw' in configs
    assert int(controller.latest()['session']) >= 2
    # WiFi outage: the drone set bit 30 (no AT for 50 ms); the bridge answers with COMWDG
    with runner.lock:
        shown = next(r for r in drone.state_log if r.t >= wifi['fault'].end)
        comwdg = [r.t for r in drone.record if r.t >= shown.t and isinstance(r.command, Comwdg)]
    assert shown.state_word & COM_WATCHDOG_BIT, 'the outage did not set the watchdog bit'
    assert comwdg and comwdg[0] - shown.t <= COMWDG_BOUND_S, comwdg[:1]
    measured['COMWDG'] = f'{(comwdg[0] - shown.t) * 1000:.0f} ms after navdata with bit 30'
    # no surprise land or take-off: 0 REF flips from the take-off to now, still flying
    assert ref_flips_after(drone, runner, t_takeoff) == []
    assert sim.flight_state('rear').value in ('hovering', 'flying')
    values = controller.latest()
    assert int(values.get('event.land_timeout', 0)) == 0
    assert values['commanded_fly'] == 'True' and values['security_alarm'] == 'False'
    # navdata-only gaps never starved the drone of PCMD (only the WiFi outage did, once)
    assert drone.counts['hover_lost_com'] - lost_com_hovers <= 1
    assert proc.poll() is None
    print('case #19 link flagged ERROR:', measured)


def test_wifi_scan_like_slow_navdata_is_degraded_but_neither_lands_nor_restarts(flight):
    """NetworkManager scan: 200 Hz (full navdata) → 5 Hz for 5 s while the controller commands."""
    sim, drone, runner, controller, proc = flight(SCAN_IP, SCAN_NS, 'ultrasound_freq:=8',
                                                  'navdata_demo:=false',
                                                  'diagnostics_period_s:=1.0')
    assert drone.navdata_demo is False, 'the bridge asked for full navdata'
    with runner.lock:
        t_takeoff = next(r.t for r in drone.record
                         if isinstance(r.command, Ref) and r.command.takeoff_requested)
        t0 = time.monotonic()
        fault = drone.slow_navdata(t0, 5.0, 5.0)
    time.sleep(5.0)
    wait_for(lambda: any(v.get('link_state') == 'ok'
                         for _, _, _, v in controller.statuses(fault.end)), 3.0,
             'link_state ok after the scan')
    with runner.lock:
        sent = [t for t, _ in drone.navdata_log if t0 - 1.0 <= t < fault.end]
        record = [r for r in drone.record if r.t >= t_takeoff]
    before = [t for t in sent if t < t0]
    during = [t for t in sent if t >= t0]
    assert len(before) >= 150, 'not 200 Hz before the scan'
    assert 24 <= len(during) <= 25 and max_gap(during, t0, fault.end) <= 0.25, len(during)
    statuses = controller.statuses(t0, fault.end)
    states = [d[3]['link_state'] for d in statuses]
    assert 'degraded' in states, states
    degraded = next(d for d in statuses if d[3]['link_state'] == 'degraded')
    assert degraded[1] == 1 and float(degraded[3]['link_quality']) < 0.5
    assert all(d[3]['connected'] == 'True' for d in statuses), 'the session was dropped'
    # 200 ms between packets is under navdata_gap_s; a late packet on a loaded machine may
    # still flag an interruption, but never one the supervisor would land on (2 s of "lost")
    runs, since = [], None
    for when, _, _, values in [*statuses, (fault.end, 0, '', {'link_state': 'end'})]:
        if values['link_state'] == 'interrupted' and since is None:
            since = when
        elif values['link_state'] != 'interrupted' and since is not None:
            runs.append(when - since)
            since = None
    assert max(runs, default=0.0) < 0.5, runs
    # no land, no session restart: REF bit 9 always set, AT sequence never back to 1
    refs = [r.command.takeoff_requested for r in record if isinstance(r.command, Ref)]
    assert refs and all(refs)
    seqs = [r.seq for r in record]
    assert all(b > a for a, b in zip(seqs, seqs[1:])), 'the AT sequence restarted'
    values = controller.latest()
    assert values['session'] == '1' and int(values.get('event.session_lost', 0)) == 0
    assert int(values.get('event.land_timeout', 0)) == 0
    assert sim.flight_state('rear').value in ('hovering', 'flying')
    assert proc.poll() is None
    print(f'5 Hz scan: {len(during)} navdata packets in 5 s, {len(runs)} brief interruptions '
          f'{[round(r, 3) for r in runs]}; link_state after its start [s]:',
          [(round(d[0] - t0, 3), d[3]['link_state'], d[3]['link_quality']) for d in statuses])


# ---------------------------------------------------------------- the emulator's hook (pure)
def test_pause_and_slow_navdata_lose_packets_in_their_window_only():
    d = EmulatedDrone(EmulatorDroneConfig('rear', ip=GAP_IP, full_rate_hz=200.0))
    d.receive_trigger(b'\x01\x00\x00\x00', ('127.0.0.1', 40000), 0.0)
    d.navdata_demo = False  # full: 200 Hz

    def run(t_from, t_to):
        sent = []
        for k in range(int(round(t_from / 0.001)), int(round(t_to / 0.001))):
            t = k * 0.001
            if d.navdata_due(t):
                sent.append(t)
        return sent

    assert len(run(0.0, 1.0)) == 200
    pause = d.pause_navdata(1.0, 0.5)
    assert pause == LinkFault(1.0, 1.5, 0.0, False)
    assert run(1.0, 1.5) == [] and d.counts['navdata_lost_link_fault'] == 100
    seq_before = d.navdata_sequence
    after = run(1.5, 2.0)
    assert len(after) == 100 and after[0] == pytest.approx(1.5, abs=0.006)
    assert d.navdata_log[-100][1] == seq_before + 1, 'the lost packets were numbered too'
    d.slow_navdata(2.0, 1.0, 5.0)
    slow = run(2.0, 3.0)  # one packet every 0.2 s, the first one period into the window
    assert len(slow) == 4 and np.allclose(np.diff([1.995, *slow, 3.0]), 0.2, atol=0.006), slow
    assert len(run(3.0, 3.5)) == 100, 'back to 200 Hz after the window'
    # a WiFi outage loses AT datagrams and triggers too; outside it, they arrive
    d.pause_navdata(4.0, 0.3, drop_at=True)
    d.receive_at(b'AT*COMWDG=5\r', 4.1)
    d.receive_trigger(b'\x01\x00\x00\x00', ('127.0.0.1', 40000), 4.2)
    assert list(d.at_lost_log) == [4.1] and d.counts['triggers_lost_link_fault'] == 1
    assert d.record == [] and list(d.trigger_log) == [0.0]
    d.receive_at(b'AT*COMWDG=6\r', 4.4)
    assert [r.t for r in d.record] == [4.4]
    for bad in (0.0, -1.0, math.nan, 601.0):
        with pytest.raises(EmulatorError, match='duration_s'):
            d.pause_navdata(5.0, bad)
    for bad in (0.0, -5.0, math.inf):
        with pytest.raises(EmulatorError, match='rate_hz'):
            d.slow_navdata(5.0, 1.0, bad)
