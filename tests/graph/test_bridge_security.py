"""Reliability case #23: a third party makes the drone do what the bridge did not command.

The emulated drone (in this process, :mod:`collab_uav_emulator.drone`) takes a command the bridge
did not send (:meth:`EmulatedDrone.inject_third_party`, a SkyJack-style ``AT*REF=1,...``); the
real ``ardrone_bridge`` executable must publish ``/diagnostics`` level ERROR, message
``SECURITY: ...``, ``security_alarm`` True, within 200 ms of the first navdata packet that shows
the transition. The emulator logs the send time of every state change of its navdata
(:attr:`EmulatedDrone.state_log`, steady clock); the collector stamps each diagnostics message with
the same clock on receipt (one machine, ``time.monotonic``). Loopback addresses 127.0.0.x only.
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

from ardrone_bridge.at_commands import Pcmd
from ardrone_bridge.link import LinkConfig, LinkCore
from ardrone_bridge.navdata import ControlState
from collab_uav_emulator.drone import EmulatedDrone, EmulatorDroneConfig
from collab_uav_emulator.errors import EmulatorError
from collab_uav_emulator.runner import EmulatorRunner
from collab_uav_emulator.wire import EmulatorWire
from collab_uav_emulator.rig import (bridge_env as env_for, one_uav_sim,
                                          stop_process as stop, wait_for)

pytestmark = pytest.mark.graph

BIN = Path(sys.executable).parent
DRONE_IP = '127.0.0.34'
NS = '/sec_test_rear'  # a namespace of our own (another session may share the DDS domain)
STATUS = f'ardrone_bridge {NS}'
#: reliability case #23: first offending navdata → SECURITY diagnostics
ALARM_BOUND_S = 0.200


class Collector:
    """In-process ROS node: the bridge's inputs, and every diagnostics message of our bridge
    with its steady-clock receive time."""

    def __init__(self, context):
        import rclpy
        from diagnostic_msgs.msg import DiagnosticArray
        from geometry_msgs.msg import TwistStamped
        from rclpy.executors import SingleThreadedExecutor
        from std_msgs.msg import Empty

        from collab_uav_common.ros import qos
        self.node = rclpy.create_node('security_test', context=context)
        self.lock = threading.Lock()
        self.diags: list[tuple[float, object]] = []  # (receive time, DiagnosticStatus)
        self.diag_sub = self.node.create_subscription(DiagnosticArray, '/diagnostics',
                                                      self._on_diag, qos.STATE)
        self.cmd_pub = self.node.create_publisher(TwistStamped, f'{NS}/cmd_vel', qos.COMMAND)
        self.action_pubs = {a: self.node.create_publisher(Empty, f'{NS}/{a}', qos.COMMAND)
                            for a in ('takeoff', 'land', 'security_reset')}
        self.Twist, self.Empty = TwistStamped, Empty
        self.executor = SingleThreadedExecutor(context=context)
        self.executor.add_node(self.node)
        self._stop = threading.Event()
        self.thread = threading.Thread(target=self._spin, daemon=True)
        self.thread.start()

    def _spin(self):
        while not self._stop.is_set():
            self.executor.spin_once(timeout_sec=0.005)

    def _on_diag(self, array):
        now = time.monotonic()  # first thing: the receive time
        for status in array.status:
            if status.name == STATUS:
                with self.lock:
                    self.diags.append((now, status))

    def statuses(self, after: float = -math.inf) -> list[tuple[float, object, dict[str, str]]]:
        with self.lock:
            return [(t, s, {kv.key: kv.value for kv in s.values}) for t, s in self.diags
                    if t > after]

    def first_alarm(self, after: float):
        for t, status, values in self.statuses(after):
            if values.get('security_alarm') == 'True':
                return t, status, values
        return None

    def hover(self):
        self.cmd_pub.publish(self.Twist())

    def action(self, name):
        # Sent once, as an operator does: first wait until the bridge subscribes (DDS matching
        # can finish after the bridge's drone handshake; an unmatched publish is lost).
        pub = self.action_pubs[name]
        wait_for(lambda: pub.get_subscription_count() > 0, 10.0, f'the bridge to subscribe {name}')
        pub.publish(self.Empty())

    def close(self):
        self._stop.set()
        self.thread.join(timeout=2)
        self.node.destroy_node()


def first_state_change(drone: EmulatedDrone, lock, after: float, condition):
    """The first navdata packet sent after ``after`` whose (state word, ctrl_state) satisfies
    ``condition`` (from the emulator's log of state changes)."""
    with lock:
        log = list(drone.state_log)
    return next((r for r in log if r.t >= after and condition(r.state_word, r.ctrl_state)), None)


def major(ctrl_state):
    return None if ctrl_state is None else ctrl_state >> 16


@pytest.fixture
def emulated_rear():
    sim = one_uav_sim()
    drone = EmulatedDrone(EmulatorDroneConfig('rear', ip=DRONE_IP))
    wire = EmulatorWire([drone])
    runner = EmulatorRunner(sim, [drone], wire)
    runner.start()
    try:
        yield sim, drone, runner
    finally:
        runner.stop()


def test_uncommanded_landing_takeoff_and_config_raise_security_diagnostics_within_200_ms(
        emulated_rear, ros_context, domain_id, tmp_path):
    sim, drone, runner = emulated_rear
    collector = Collector(ros_context)
    log_path = tmp_path / 'bridge.log'
    log = open(log_path, 'w')
    # A long diagnostics period: only the bridge's publish-at-once can meet 200 ms.
    proc = subprocess.Popen(
        [str(BIN / 'ardrone_bridge'), '--ros-args', '-r', f'__ns:={NS}',
         '-p', f'drone_ip:={DRONE_IP}', '-p', 'ultrasound_freq:=7', '-p', f'run_dir:={tmp_path}',
         '-p', 'video:=false', '-p', 'diagnostics_period_s:=5.0'],
        env=env_for(domain_id), stdout=log, stderr=subprocess.STDOUT)
    measured: dict[str, float] = {}

    def check_alarm(kind: str, t_inject: float, offending, reason: str, bits: str) -> None:
        wait_for(lambda: collector.first_alarm(t_inject) is not None, 3.0,
                 f'the SECURITY diagnostics after the injected {kind}')
        first = first_state_change(drone, runner.lock, t_inject, offending)
        assert first is not None, f'the emulator never showed the {kind}'
        t_rx, status, values = collector.first_alarm(t_inject)
        latency = t_rx - first.t
        measured[kind] = latency
        assert status.level == b'\x02' and status.message.startswith('SECURITY:'), status
        assert values['security_reason'] == reason and values['security_bits'] == bits
        assert values['security_sequence'] == str(first.sequence), (
            'the alarm must come from the first navdata that shows the transition')
        assert values['security_state_word'] == f'0x{first.state_word:08X}'
        assert 0.0 < latency <= ALARM_BOUND_S, f'{kind}: {latency * 1000:.1f} ms'

    def wait_landed(what: str) -> None:
        """Landed in the simulator and in the last navdata sent, which the bridge then has."""
        def landed():
            with runner.lock:
                last = drone.state_log[-1] if drone.state_log else None
            return sim.flight_state('rear').value == 'landed' and last is not None and not (
                last.state_word & 1)
        wait_for(landed, 8, what)
        time.sleep(0.2)

    def reset_alarm() -> None:
        t = time.monotonic()
        collector.action('security_reset')
        wait_for(lambda: any(v.get('security_alarm') == 'False'
                             for _, _, v in collector.statuses(t)), 3.0, 'the alarm reset')

    try:
        wait_for(lambda: drone.navdata_demo is True and 'control:control_yaw' in drone.settings
                 and not drone.command_ack, 20, 'the configuration handshake')
        # --- normal take-off and hover: no alarm ----------------------------------------------
        t_start = time.monotonic()
        collector.action('takeoff')

        def hovering():
            collector.hover()
            return sim.flight_state('rear').value in ('hovering', 'flying')
        wait_for(hovering, 10, 'the take-off')
        for _ in range(10):
            collector.hover()
            time.sleep(0.05)
        assert drone.injections == []
        assert collector.first_alarm(t_start) is None, 'a commanded take-off raised an alarm'
        # the alarm is published once, at once: our subscription must already hear the bridge
        wait_for(lambda: collector.diag_sub.get_publisher_count() > 0, 10,
                 "the bridge's /diagnostics")

        # --- 1. a third party lands it while the bridge commands "fly" -------------------------
        with runner.lock:
            t_land = time.monotonic()
            drone.inject_third_party('land', t_land)
        wait_for(lambda: (collector.hover() or True) and collector.first_alarm(t_land), 3.0,
                 'the alarm')
        check_alarm('landing', t_land,
                    lambda w, c: major(c) == ControlState.TRANS_LANDING,
                    'uncommanded_landing', 'FLY')
        # the operator lands (the bridge stops sending "fly") and resets on the ground
        collector.action('land')
        wait_landed('the landing')
        reset_alarm()

        # --- 2. a hijacker takes it off while the bridge sends "land" --------------------------
        with runner.lock:
            t_takeoff = time.monotonic()
            drone.inject_third_party('takeoff', t_takeoff, hold_s=1.0)
        check_alarm('takeoff', t_takeoff, lambda w, c: bool(w & 1), 'uncommanded_takeoff', 'FLY')
        # after the hold, the bridge's own "land" brings it back
        wait_landed('the landing back')
        reset_alarm()

        # --- 3. a foreign CONFIG (network:owner_mac, as the public spoof scripts send) ---------
        with runner.lock:
            t_config = time.monotonic()
            drone.inject_third_party('config', t_config)
        check_alarm('config', t_config, lambda w, c: bool(w & (1 << 6)), 'foreign_config',
                    'COMMAND')
        values = collector.statuses()[-1][2]
        for key in ('state.emergency', 'state.cutout', 'state.angles_out_of_range',
                    'state.motors_fault', 'state.vbat_low'):
            assert values[key] == 'False', key
        assert int(values['security_alarms']) >= 3
        assert proc.poll() is None
    finally:
        stop(proc)
        collector.close()
        log.close()
    text = log_path.read_text()
    print('SECURITY diagnostics after the first offending navdata:',
          {k: f'{v * 1000:.1f} ms' for k, v in measured.items()})
    assert 'Traceback' not in text
    errors = [line for line in text.splitlines() if 'SECURITY:' in line]
    assert len(errors) == 3 and all('ERROR' in line for line in errors), errors
    assert 'uncommanded_landing: state 0x' in errors[0] and 'bits FLY' in errors[0]


def test_emulated_emergency_injection_is_caught_and_the_drones_own_crash_is_not():
    """Emulator and link in one process on a fake clock (no sockets, no ROS): a third party's
    emergency in flight carries USER_EL and alarms; the simulator's own crash (tilt) shows
    angles-out-of-range and does not."""
    def run(inject_emergency: bool):
        # without the injection: a crash tilt of 0.1 rad, and full pitch once it hovers
        sim = one_uav_sim(emergency_tilt=None if inject_emergency else 0.1)
        drone = EmulatedDrone(EmulatorDroneConfig('rear', ip=DRONE_IP))
        core = LinkCore(LinkConfig(DRONE_IP, video=False))
        source = (DRONE_IP, 5554)
        period = sim.config.physics.control_period
        t = next_sim = 0.0
        next_tick = 0.0
        injected = None
        took_off = False
        while t < 12.0:
            t = round(t + 0.005, 6)
            if t >= next_tick:
                next_tick = t + 0.03
                if core.configured and not took_off:
                    took_off = True
                    core.takeoff(t)
                core.set_command(Pcmd.hover(), t)
                out = core.tick(t)
                if out.send_trigger:
                    drone.receive_trigger(b'\x01\x00\x00\x00', ('127.0.0.1', 40000), t)
                for datagram in out.datagrams:
                    drone.receive_at(datagram, t)
            if t >= next_sim:
                next_sim += period
                control = drone.control(t, sim.flight_state('rear').value)
                for action in control.actions:
                    getattr(sim, action)('rear')
                command = control.command
                if not inject_emergency and sim.flight_state('rear').value in ('hovering',
                                                                               'flying'):
                    command = np.array([1.0, 0.0, 0.0, 0.0])  # a wild tilt: the UAV crashes
                for sample in sim.step({'rear': command}).samples:
                    if sample.sensor != 'mocap':
                        drone.observe(sample.sensor, sample.data)
            if inject_emergency and injected is None and \
                    sim.flight_state('rear').value == 'hovering':
                injected = t
                drone.inject_third_party('emergency', t)
            for _, data in drone.navdata_due(t):
                core.on_navdata(data, source, t)
            if core.security_alarm is not None:
                break
        return core, drone, sim

    core, drone, sim = run(inject_emergency=True)
    alarm = core.security_alarm
    assert alarm is not None and alarm.reason == 'uncommanded_emergency'
    assert alarm.bits == ('EMERGENCY', 'USER_EL')
    assert core.status(alarm.time)['state.emergency'] is True
    assert drone.injections[0].datagram == b'AT*REF=1,290717952\r'

    core, drone, sim = run(inject_emergency=False)
    assert sim.flight_state('rear').value == 'emergency', 'the crash did not happen'
    assert core.security_alarm is None, core.security_alarm
    assert core.events['drone_own_emergency'] == 1
    status = core.status(12.0)
    assert status['state.emergency'] is True and status['state.angles_out_of_range'] is True


def test_the_third_party_hook_refuses_unknown_kinds_and_bad_holds():
    drone = EmulatedDrone(EmulatorDroneConfig('rear', ip=DRONE_IP))
    with pytest.raises(EmulatorError, match='not one of'):
        drone.inject_third_party('flip', 0.0)
    with pytest.raises(EmulatorError, match='hold_s'):
        drone.inject_third_party('takeoff', 0.0, hold_s=-1.0)
    drone.inject_third_party('config', 0.0)
    assert drone.command_ack and drone.settings['network:owner_mac'] == '00:00:00:00:00:00'


def test_emulator_node_third_party_schedule_parses_and_refuses_bad_entries():
    from collab_uav_common.errors import ConfigError
    from collab_uav_emulator.emulator_node import EmulatorConfig

    config = EmulatorConfig(drone_ips=['127.0.0.2', '127.0.0.3'],
                            third_party=['rear:takeoff@4.0/1.5', 'front:config@1'])
    assert config.third_party_schedule() == [(1.0, 'front', 'config', 0.0),
                                             (4.0, 'rear', 'takeoff', 1.5)]
    for bad in ('rear:flip@1', 'rear:takeoff', 'side:land@2', 'rear:land@-1', 'rear:land@1/99'):
        with pytest.raises(ConfigError):
            EmulatorConfig(third_party=[bad])


def test_emulator_node_schedule_injects_a_foreign_config_the_bridge_reports(domain_id, tmp_path):
    """The ``ardrone_emulator`` executable with ``third_party: ['rear:config@...']`` and a bridge:
    the scheduled CONFIG shows as the bridge's SECURITY alarm (the lead's graphs use this)."""
    import rclpy
    from diagnostic_msgs.msg import DiagnosticArray
    from rclpy.context import Context
    from rclpy.executors import SingleThreadedExecutor

    from collab_uav_common.ros import qos
    ip, ns = '127.0.0.35', '/sec_sched_rear'
    env = env_for(domain_id)
    logs = {name: open(tmp_path / f'{name}.log', 'w') for name in ('emulator', 'bridge')}
    emulator = subprocess.Popen(
        [str(BIN / 'ardrone_emulator'), '--ros-args', '-p', f"drone_ips:=['{ip}']",
         '-p', "vehicles:=['rear']", '-p', 'camera_enabled:=false',
         '-p', "third_party:=['rear:config@5.0']"],
        env=env, stdout=logs['emulator'], stderr=subprocess.STDOUT)
    bridge = subprocess.Popen(
        [str(BIN / 'ardrone_bridge'), '--ros-args', '-r', f'__ns:={ns}', '-p', f'drone_ip:={ip}',
         '-p', 'ultrasound_freq:=8', '-p', f'run_dir:={tmp_path}', '-p', 'video:=false'],
        env=env, stdout=logs['bridge'], stderr=subprocess.STDOUT)
    context = Context()
    rclpy.init(context=context, domain_id=domain_id)
    node = rclpy.create_node('security_schedule_probe', context=context)
    alarms = []
    node.create_subscription(
        DiagnosticArray, '/diagnostics',
        lambda m: alarms.extend(s for s in m.status if s.name == f'ardrone_bridge {ns}'
                                and s.message.startswith('SECURITY:')), qos.STATE)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    try:
        deadline = time.monotonic() + 20.0
        while time.monotonic() < deadline and not alarms:
            executor.spin_once(timeout_sec=0.05)
            assert emulator.poll() is None and bridge.poll() is None
    finally:
        stop(bridge)
        stop(emulator)
        node.destroy_node()
        rclpy.try_shutdown(context=context)
        for handle in logs.values():
            handle.close()
    assert alarms, 'no SECURITY diagnostics from the scheduled third party'
    values = {kv.key: kv.value for kv in alarms[0].values}
    assert values['security_reason'] == 'foreign_config' and values['security_bits'] == 'COMMAND'
    assert 'third party: config sent to rear' in (tmp_path / 'emulator.log').read_text()
    for name in logs:
        assert 'Traceback' not in (tmp_path / f'{name}.log').read_text(), name
