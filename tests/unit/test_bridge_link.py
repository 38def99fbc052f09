"""The AR.Drone link protocol core (ardrone_bridge.link.core.LinkCore) on a fake steady clock;
the sockets of ardrone_bridge.link.io and the video worker's pipe."""
from __future__ import annotations

import ast
import math
import select
import socket
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from ardrone_bridge.at_commands import (REF_EMERGENCY_BIT, Comwdg, Config, Ctrl, Pcmd, Ref,
                                        parse_at_datagram)
from ardrone_bridge.link.core import (NAVDATA_TRIGGER, SECURITY_REASONS, LinkConfig,
                                      LinkConfigError, LinkCore, flight_phase, next_tick)
from ardrone_bridge.link.io import ArdroneLink
from ardrone_bridge.link.video_worker import (encode_message, read_message, start_video_worker,
                                              stop_video_worker)
from ardrone_bridge.navdata import (ControlState, DemoOption, DroneState, NavdataPacket,
                                    encode_navdata)

DRONE = '127.0.0.2'
SOURCE = (DRONE, 5554)
TICK = 0.03
BOOTSTRAP = bytes.fromhex('887766551' '00c804f0100000000000000ffff0800a6020000')


def make_core(**kwargs) -> LinkCore:
    kwargs.setdefault('configs', (('pic:ultrasound_freq', '7'),))
    return LinkCore(LinkConfig(DRONE, video=False, **kwargs))


def packet(seq: int, **state) -> bytes:
    state.setdefault('navdata_demo', True)
    return encode_navdata(NavdataPacket(DroneState(**state), seq, 1, (DemoOption(),)))


def commands(out) -> list:
    return [f.command for d in out.datagrams for f in parse_at_datagram(d).frames]


def seqs(out) -> list[int]:
    return [f.seq for d in out.datagrams for f in parse_at_datagram(d).frames]


def handshake(core: LinkCore, t: float = 0.0) -> float:
    """Run bootstrap + every CONFIG/ACK exchange; returns the time reached."""
    core.tick(t)
    core.on_navdata(BOOTSTRAP, SOURCE, t)
    seq = 2
    ack = False
    for _ in range(100):
        t += TICK
        sent = commands(core.tick(t))
        if any(isinstance(c, Config) for c in sent):
            ack = True
        elif any(isinstance(c, Ctrl) for c in sent):
            ack = False
        core.on_navdata(packet(seq, command_ack=ack), SOURCE, t)
        seq += 1
        if core.configured:
            return t
    raise AssertionError('handshake did not finish')


def test_first_tick_triggers_navdata_and_sends_hover_without_ref_before_the_state_is_known():
    core = make_core()
    out = core.tick(0.0)
    assert out.send_trigger
    assert commands(out) == [Pcmd.hover()]
    assert seqs(out) == [1]
    assert NAVDATA_TRIGGER == b'\x01\x00\x00\x00'


def test_trigger_is_repeated_while_navdata_is_silent():
    core = make_core(retrigger_s=0.3)
    triggers = [t for t in np.arange(0, 1.0, TICK) if core.tick(float(t)).send_trigger]
    assert len(triggers) == 4  # 0, 0.3, 0.6, 0.9 (to the tick)
    assert np.diff(triggers) == pytest.approx([0.3] * 3, abs=TICK)


def test_handshake_sends_navdata_demo_first_one_config_at_a_time_and_acks_with_ctrl_5():
    core = make_core()
    core.tick(0.0)
    assert not any(isinstance(c, Config) for c in commands(core.tick(0.03))), (
        'no CONFIG before navdata (no ACK feedback)')
    core.on_navdata(BOOTSTRAP, SOURCE, 0.04)
    sent = commands(core.tick(0.06))
    assert Config('general:navdata_demo', 'TRUE') in sent
    # waiting for the ACK: nothing more
    assert not any(isinstance(c, (Config, Ctrl)) for c in commands(core.tick(0.09)))
    core.on_navdata(packet(2, command_ack=True), SOURCE, 0.1)
    assert Ctrl(5, 0) in commands(core.tick(0.12))
    assert Ctrl(5, 0) in commands(core.tick(0.15)), 'CTRL 5 repeats until bit 6 clears'
    core.on_navdata(packet(3, command_ack=False), SOURCE, 0.16)
    assert Config('pic:ultrasound_freq', '7') in commands(core.tick(0.18))
    core.on_navdata(packet(4, command_ack=True), SOURCE, 0.19)
    core.tick(0.21)
    core.on_navdata(packet(5, command_ack=False), SOURCE, 0.22)
    assert core.configured
    assert core.counters.get('link.configs_acked') == 2


def test_unacknowledged_config_is_sent_again_after_the_ack_timeout():
    core = make_core(config_ack_timeout_s=0.5)
    core.tick(0.0)
    core.on_navdata(BOOTSTRAP, SOURCE, 0.0)
    sent_at = [t for t in np.arange(0.03, 1.2, TICK)
               if any(isinstance(c, Config) for c in commands(core.tick(float(t))))]
    assert len(sent_at) == 3 and sent_at[1] - sent_at[0] == pytest.approx(0.5, abs=TICK)
    assert core.counters.get('link.config_retries') == 2


def test_stale_ack_is_cleared_before_the_first_config():
    core = make_core()
    core.tick(0.0)
    core.on_navdata(packet(1, command_ack=True), SOURCE, 0.0)
    sent = commands(core.tick(0.03))
    assert Ctrl(5, 0) in sent and not any(isinstance(c, Config) for c in sent)


def test_navdata_from_a_foreign_address_or_port_is_dropped_and_counted():
    core = make_core()
    for source in (('127.0.0.3', 5554), (DRONE, 5555), ('127.0.0.1', 5554)):
        assert core.on_navdata(packet(1, emergency=True), source, 0.0) is None
    assert core.counters.get('link.foreign_navdata') == 3
    assert core.drone_state is None and core.session_started_at is None


def test_bad_checksum_and_out_of_order_navdata_are_dropped_and_counted():
    core = make_core()
    good = packet(10)
    bad = bytearray(good)
    bad[20] ^= 0x01
    assert core.on_navdata(bytes(bad), SOURCE, 0.0) is None
    assert core.counters.get('navdata.bad_checksum') == 1
    assert core.on_navdata(good, SOURCE, 0.0) is not None
    # a replayed "landed" packet does not regress the state
    assert core.on_navdata(packet(10), SOURCE, 0.01) is None
    assert core.on_navdata(packet(9), SOURCE, 0.02) is None
    assert core.counters.get('link.navdata_out_of_order') == 2


def test_com_watchdog_bit_gets_a_comwdg_and_allows_one_lower_sequence():
    core = make_core()
    core.tick(0.0)
    core.on_navdata(packet(100, com_watchdog=True), SOURCE, 0.0)
    sent = commands(core.tick(0.03))
    assert isinstance(sent[0], Comwdg)
    assert not any(isinstance(c, Comwdg) for c in commands(core.tick(0.06)))
    assert core.on_navdata(packet(1), SOURCE, 0.07) is not None, 'the drone reset its counter'
    assert core.on_navdata(packet(1), SOURCE, 0.08) is None, 'only once'


def test_no_comwdg_in_bootstrap():
    core = make_core()
    core.tick(0.0)
    core.on_navdata(BOOTSTRAP, SOURCE, 0.0)  # bits 11 and 30 set
    assert not any(isinstance(c, Comwdg) for c in commands(core.tick(0.03)))


def ticks_until(core, t0, t1, step=TICK):
    out = []
    t = t0
    while t <= t1 + 1e-9:
        out.append((t, commands(core.tick(t))))
        t += step
    return out


def test_hover_within_250_ms_plus_a_tick_and_land_at_two_seconds_without_commands():
    core = make_core()
    t = handshake(core)
    core.takeoff(t)
    forward = Pcmd(1, 0.0, -0.5, 0.0, 0.0)
    core.set_command(forward, t)
    last = t
    sent = ticks_until(core, t + TICK, t + 2.2)
    pcmds = [(tt, c) for tt, cs in sent for c in cs if isinstance(c, Pcmd)]
    first_hover = next(tt for tt, c in pcmds if c.is_hover)
    assert 0.25 <= first_hover - last <= 0.25 + TICK + 1e-9
    assert all(c == forward for tt, c in pcmds if tt < first_hover)
    assert all(c.is_hover for tt, c in pcmds if tt >= first_hover), 'no motion after the timeout'
    refs = [(tt, c) for tt, cs in sent for c in cs if isinstance(c, Ref)]
    first_land = next(tt for tt, c in refs if not c.takeoff_requested)
    assert 2.0 <= first_land - last <= 2.0 + TICK + 1e-9
    assert all(r.takeoff_requested for tt, r in refs if tt < first_land)
    assert core.events['hover_timeout'] >= 1 and core.events['land_timeout'] == 1


def test_a_fresh_command_ends_the_hover_and_restarts_both_timers():
    core = make_core()
    t = handshake(core)
    core.takeoff(t)
    core.set_command(Pcmd(1, 0.1, 0.0, 0.0, 0.0), t)
    ticks_until(core, t, t + 1.5)
    t += 1.5
    core.set_command(Pcmd(1, 0.2, 0.0, 0.0, 0.0), t)
    sent = ticks_until(core, t + TICK, t + 1.0)
    refs = [c for _, cs in sent for c in cs if isinstance(c, Ref)]
    assert all(r.takeoff_requested for r in refs)
    assert [c for _, cs in sent[:3] for c in cs if isinstance(c, Pcmd)][0].roll == pytest.approx(0.2)


def test_invalid_commands_hover_and_do_not_keep_the_drone_flying():
    core = make_core()
    t = handshake(core)
    core.takeoff(t)
    core.set_command(Pcmd(1, 0.3, 0.0, 0.0, 0.0), t)
    for k in range(80):  # 2.4 s of invalid (non-finite) commands
        core.set_command(None, t + k * TICK)
        core.tick(t + k * TICK)
    assert core.commanded_fly is False
    assert core.counters.get('link.invalid_command') == 80


def test_the_bridge_adopts_the_drones_flight_state_when_it_connects():
    core = make_core()
    core.tick(0.0)
    core.on_navdata(packet(1, fly=True), SOURCE, 0.0)
    refs = [c for c in commands(core.tick(0.03)) if isinstance(c, Ref)]
    assert refs and refs[0].takeoff_requested, 'never land a flying drone because we connected'


def test_two_seconds_without_navdata_start_a_fresh_session_and_keep_the_fly_bit():
    core = make_core()
    t = handshake(core)
    core.takeoff(t)
    for k in range(1, 100):  # commands keep coming, navdata stops
        core.set_command(Pcmd(1, 0.1, 0.0, 0.0, 0.0), t + k * TICK)
        out = core.tick(t + k * TICK)
        if core.session == 2:
            break
    assert 2.0 < k * TICK <= 2.0 + TICK
    assert core.session == 2 and core.events['session_lost'] == 1
    assert seqs(out)[0] == 1, 'sequence numbers restart at 1'
    assert out.send_trigger
    assert [c for c in commands(out) if isinstance(c, Ref)][0].takeoff_requested
    assert not core.configured
    assert core.on_navdata(packet(1), SOURCE, t + 3.0) is not None, 'new session: seq from 1'


def test_reset_is_refused_in_flight_and_pulses_bit_8_once_on_the_ground():
    core = make_core()
    core.tick(0.0)
    core.on_navdata(packet(1, fly=True), SOURCE, 0.0)
    assert core.reset(0.01) is False
    assert all(not c.input & REF_EMERGENCY_BIT
               for c in commands(core.tick(0.03)) if isinstance(c, Ref))
    core.land(0.05)
    core.on_navdata(packet(2, fly=False), SOURCE, 0.06)
    assert core.reset(0.07)
    first = [c for c in commands(core.tick(0.09)) if isinstance(c, Ref)][0]
    second = [c for c in commands(core.tick(0.12)) if isinstance(c, Ref)][0]
    assert first.emergency_requested and not second.emergency_requested


def test_emergency_bit_is_never_sent_while_flying_under_random_use():
    rng = np.random.default_rng(5)
    core = make_core()
    t = handshake(core)
    seq = 1000
    fly = False
    for _ in range(3000):
        t += TICK
        action = rng.integers(6)
        if action == 0:
            core.takeoff(t)
        elif action == 1:
            core.land(t)
        elif action == 2:
            core.reset(t)
        elif action == 3:
            core.set_command(Pcmd(1, float(rng.uniform(-1, 1)), 0.0, 0.0, 0.0), t)
        elif action == 4:
            fly = bool(rng.integers(2))
            seq += 1
            core.on_navdata(packet(seq, fly=fly), SOURCE, t)
        for c in commands(core.tick(t)):
            if isinstance(c, Ref) and c.emergency_requested:
                assert not c.takeoff_requested and not fly


def test_sequence_numbers_increase_by_one_per_command():
    core = make_core()
    t = handshake(core)
    numbers = []
    for k in range(50):
        numbers += seqs(core.tick(t + k * TICK))
    assert np.all(np.diff(numbers) == 1)


def test_link_quality_is_the_fraction_of_expected_navdata():
    core = make_core()
    for k in range(15):
        core.on_navdata(packet(k + 1), SOURCE, k / 15.0)
    assert core.link_quality(14 / 15.0) == pytest.approx(1.0)
    assert core.link_quality(1.8) < 0.5


@pytest.mark.parametrize('address', ['192.168.1.1', '10.0.0.5', '8.8.8.8'])
def test_non_loopback_drone_address_is_refused_without_opt_in(address):
    with pytest.raises(LinkConfigError, match='allow_non_loopback'):
        LinkConfig(address)
    assert LinkConfig(address, allow_non_loopback=True).bind_address == '0.0.0.0'


@pytest.mark.parametrize('setting', [{'tick_nice': 3}, {'tick_s': 0.3}, {'hover_timeout_s': 0.0},
                                     {'navdata_port': 0}, {'land_timeout_s': 0.1}])
def test_bad_link_settings_are_refused(setting):
    with pytest.raises(LinkConfigError):
        LinkConfig(DRONE, **setting)


@pytest.mark.parametrize('address', ['localhost', '127.0.0.256', '', '224.0.0.1', '0.0.0.0'])
def test_malformed_drone_address_is_refused(address):
    with pytest.raises(LinkConfigError):
        LinkConfig(address)


def test_config_values_that_could_inject_a_command_are_refused_before_sending():
    from ardrone_bridge.errors import ConfigValueError
    with pytest.raises(ConfigValueError):
        LinkConfig(DRONE, configs=(('pic:ultrasound_freq', '7"\rAT*REF=1,290717952\r'),))


#: What the protocol core must not touch: sockets, threads, processes, clocks.
IO_MODULES = {'socket', 'select', 'selectors', 'ssl', 'threading', 'multiprocessing',
              'subprocess', 'asyncio', 'os', 'sys', 'signal', 'time', 'datetime'}


def test_the_link_core_imports_no_sockets_threads_processes_or_clocks():
    import ardrone_bridge.link.core as core_module
    tree = ast.parse(Path(core_module.__file__).read_text(encoding='utf-8'))
    imported = {alias.name.split('.')[0] for node in ast.walk(tree)
                if isinstance(node, ast.Import) for alias in node.names}
    imported |= {node.module.split('.')[0] for node in ast.walk(tree)
                 if isinstance(node, ast.ImportFrom) and node.level == 0 and node.module}
    assert 'math' in imported, 'the import scan found nothing'
    assert not imported & IO_MODULES


def test_importing_the_link_core_loads_no_socket_process_or_video_module():
    script = ('import sys, ardrone_bridge.link.core\n'
              'print(sorted(m for m in sys.modules if m.split(".")[0] in {"socket", "select", '
              '"selectors", "subprocess", "multiprocessing", "asyncio", "av"} or m in '
              '{"ardrone_bridge.link.io", "ardrone_bridge.link.video_worker", '
              '"ardrone_bridge.video"}))')
    result = subprocess.run([sys.executable, '-c', script], capture_output=True, text=True,
                            timeout=120)
    assert result.returncode == 0, result.stderr
    assert result.stdout.strip() == '[]'


def test_tick_schedule_does_not_drift_with_late_wake_ups():
    rng = np.random.default_rng(2)
    due = 0.0
    for _ in range(1000):
        now = due + float(rng.uniform(0.0, 0.02)) + 0.001  # woke up late, 1 ms to send
        previous = due
        due, delay = next_tick(due, now, TICK)
        assert due == pytest.approx(previous + TICK) and delay == pytest.approx(due - now)
    assert due == pytest.approx(1000 * TICK), 'the schedule is absolute: no drift'


def test_tick_schedule_catches_up_a_short_delay_and_resynchronises_after_a_stall():
    due, delay = next_tick(3.0, 3.0 + 1.5 * TICK, TICK)  # the next tick is half a tick late
    assert due == pytest.approx(3.0 + TICK) and delay == pytest.approx(-0.5 * TICK)
    due, delay = next_tick(3.0, 3.5, TICK)  # stalled 0.5 s: no burst of 16 catch-up ticks
    assert due == pytest.approx(3.5 + TICK) and delay == pytest.approx(TICK)


class ShortReads:
    """A pipe that hands out at most ``size`` bytes per read."""

    def __init__(self, data: bytes, size: int = 3) -> None:
        self.data, self.size = data, size

    def read(self, n: int) -> bytes:
        chunk, self.data = self.data[:min(n, self.size)], self.data[min(n, self.size):]
        return chunk


def test_video_worker_messages_survive_short_reads_and_a_cut_stream_ends_them():
    image = np.arange(360 * 640 * 3, dtype=np.uint8).reshape(360, 640, 3)
    status = ('status', ({'link.video_connections': 1}, True))
    stream = ShortReads(encode_message(('frame', (image,))) + encode_message(status), size=1000)
    kind, (received,) = read_message(stream)
    assert kind == 'frame'
    np.testing.assert_array_equal(received, image)
    assert read_message(stream) == status
    assert read_message(stream) is None, 'end of the stream'
    assert read_message(ShortReads(encode_message(status)[:-1])) is None, 'worker died mid-way'
    assert read_message(ShortReads(encode_message(status)[:2])) is None, 'cut in the length'


def test_video_worker_process_connects_reports_and_stops_when_its_stdin_closes():
    server = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
    server.bind(('127.0.0.28', 0))
    server.listen(1)
    server.settimeout(30.0)
    worker = start_video_worker('127.0.0.28', server.getsockname()[1], '127.0.0.1', 1.0)
    conn = None
    try:
        conn, peer = server.accept()
        assert peer[0] == '127.0.0.1'
        ready, _, _ = select.select([worker.stdout], [], [], 30.0)
        assert ready, 'no status from the worker'
        kind, (counters, connected) = read_message(worker.stdout)
        assert kind == 'status' and connected and counters['link.video_connections'] == 1
        worker.stdin.close()  # the stop signal
        conn.settimeout(30.0)
        assert conn.recv(1) == b'', 'the worker closes the stream when its stdin closes'
        assert worker.wait(timeout=30.0) == 0
    finally:
        stop_video_worker(worker)
        if conn is not None:
            conn.close()
        server.close()


def test_link_sockets_bind_loopback_and_the_trigger_comes_from_the_navdata_socket():
    drone_nav = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    drone_at = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    drone_nav.bind(('127.0.0.27', 0))
    drone_at.bind(('127.0.0.27', 0))
    drone_nav.settimeout(2.0)
    drone_at.settimeout(2.0)
    config = LinkConfig('127.0.0.27', navdata_port=drone_nav.getsockname()[1],
                        at_port=drone_at.getsockname()[1], video=False)
    link = ArdroneLink(config)
    try:
        local = link.local_addresses()
        assert local['at'][0] == '127.0.0.1' and local['navdata'][0] == '127.0.0.1'
        link.start()
        data, source = drone_nav.recvfrom(100)
        assert data == NAVDATA_TRIGGER and source == local['navdata']
        datagram, source = drone_at.recvfrom(2000)
        assert source == local['at']
        assert parse_at_datagram(datagram).frames[0].seq == 1
    finally:
        link.stop()
        drone_nav.close()
        drone_at.close()


def test_slow_navdata_like_a_wifi_scan_neither_lands_nor_restarts_the_session():
    """Reliability case #19: navdata drops to 5 Hz for 5 s while commands keep coming."""
    core = make_core()
    t = handshake(core)
    core.takeoff(t)
    seq = 1000
    for k in range(int(5.0 / TICK)):
        now = t + k * TICK
        core.set_command(Pcmd(1, 0.1, 0.0, 0.0, 0.0), now)
        if k % 7 == 0:  # every 0.21 s
            seq += 1
            core.on_navdata(packet(seq, fly=True), SOURCE, now)
        refs = [c for c in commands(core.tick(now)) if isinstance(c, Ref)]
        assert refs[0].takeoff_requested
    assert core.session == 1 and core.events['land_timeout'] == 0
    assert core.link_quality(t + 5.0) < 0.5, 'the degradation shows in the link quality'


# ====================================================================== uncommanded state (#23)
# A drone that did something the bridge did not send it: the SECURITY alarm of LinkCore.

#: state bits of a healthy AR.Drone 2.0 in demo mode (threads on, camera, PIC OK: 0x0F8004D0-like)
HEALTHY = dict(navdata_demo=True, camera=True, altitude=True, pic_version_ok=True,
               atcodec_thread_on=True, navdata_thread_on=True, video_thread_on=True,
               acq_thread_on=True)
AIRBORNE_MAJORS = (ControlState.TRANS_TAKEOFF, ControlState.FLYING, ControlState.HOVERING,
                   ControlState.TRANS_GOTOFIX, ControlState.TRANS_LOOPING,
                   ControlState.TRANS_LANDING)


def nav(seq: int, major: ControlState = ControlState.LANDED, minor: int = 0, **bits) -> bytes:
    """A demo packet of a healthy drone in ``major`` (FLY follows the state unless given)."""
    state = dict(HEALTHY)
    state['fly'] = major in AIRBORNE_MAJORS
    state.update(bits)
    return encode_navdata(NavdataPacket(DroneState(**state), seq, 1,
                                        (DemoOption(ctrl_state=int(major) << 16 | minor),)))


class Flight:
    """LinkCore after the handshake, driven like the real link: a tick every 30 ms and a navdata
    packet every 66 ms (15 Hz) showing what the test says the drone does."""

    def __init__(self, **config) -> None:
        self.core = make_core(**config)
        self.t = handshake(self.core)
        self.seq = 100
        self.next_nav = self.t
        self.major = ControlState.LANDED
        self.bits: dict[str, bool] = {}
        self.commanding = False

    def show(self, major: ControlState, **bits) -> None:
        self.major, self.bits = major, bits

    def packet(self) -> NavdataPacket | None:
        """Send one navdata packet of the current state now."""
        self.seq += 1
        return self.core.on_navdata(nav(self.seq, self.major, **self.bits), SOURCE, self.t)

    def run(self, seconds: float, navdata: bool = True) -> None:
        end = self.t + seconds
        while self.t < end - 1e-9:
            self.t += TICK
            if self.commanding:
                self.core.set_command(Pcmd.hover(), self.t)
            self.core.tick(self.t)
            if navdata and self.t >= self.next_nav:
                self.next_nav = self.t + 1 / 15
                self.packet()

    def takeoff(self) -> None:
        self.commanding = True
        self.core.takeoff(self.t)
        self.run(0.2)
        self.show(ControlState.TRANS_TAKEOFF)
        self.run(1.0)
        self.show(ControlState.HOVERING)
        self.run(0.5)

    @property
    def alarm(self):
        return self.core.security_alarm


def test_flight_phase_reads_ctrl_state_and_keeps_a_landing_through_bootstrap():
    assert flight_phase(DroneState(fly=True), ControlState.TRANS_LANDING, 'up') == ('landing',
                                                                                    True)
    assert flight_phase(DroneState(fly=True), ControlState.HOVERING, None) == ('up', True)
    assert flight_phase(DroneState(), ControlState.TRANS_TAKEOFF, 'ground') == ('up', True)
    assert flight_phase(DroneState(), ControlState.LANDED, 'landing') == ('ground', True)
    assert flight_phase(DroneState(fly=True), None, 'landing') == ('landing', False)
    assert flight_phase(DroneState(fly=True), None, 'ground') == ('up', False)


def test_normal_takeoff_hover_land_and_watchdog_land_never_alarm():
    f = Flight()
    f.run(1.0)
    f.takeoff()
    f.run(2.0)
    f.core.land(f.t)
    f.run(0.15)
    f.show(ControlState.TRANS_LANDING)
    f.run(2.5)
    f.show(ControlState.LANDED)
    f.run(1.0)
    f.takeoff()  # and now the controller dies: hover at 250 ms, land at 2 s
    f.commanding = False
    f.run(2.1)
    assert f.core.events['land_timeout'] == 1
    f.show(ControlState.TRANS_LANDING)
    f.run(2.0)
    f.show(ControlState.LANDED)
    f.run(1.0)
    assert f.alarm is None and f.core.security_alarms == 0
    assert f.core.status(f.t)['security_alarm'] is False


def test_a_land_then_takeoff_while_the_drone_finishes_landing_is_not_an_alarm():
    f = Flight()
    f.takeoff()
    f.core.land(f.t)
    f.run(0.3)
    f.core.takeoff(f.t)  # changed his mind: the drone lands anyway (a level edge while landing)
    f.run(0.3)
    f.show(ControlState.TRANS_LANDING)
    f.run(3.0)
    f.show(ControlState.LANDED)
    f.run(0.5)
    assert f.alarm is None


def test_uncommanded_takeoff_fires_on_the_first_offending_packet_and_carries_the_bits():
    f = Flight()
    f.run(2.0)  # landed, the bridge sends "land" every tick
    f.show(ControlState.TRANS_TAKEOFF)
    assert f.alarm is None
    f.packet()  # the first navdata that shows it
    alarm = f.alarm
    assert alarm is not None and alarm.reason == 'uncommanded_takeoff'
    assert alarm.sequence == f.seq and alarm.time == f.t
    assert alarm.bits == ('FLY',) and alarm.state_word & 1
    assert alarm.ctrl_state == ControlState.TRANS_TAKEOFF << 16
    assert alarm.commanded.startswith('land (REF bit 9 clear')
    assert alarm.observed.startswith('ground -> up (ctrl_state TRANS_TAKEOFF/0, FLY=1)')
    status = f.core.status(f.t)
    assert status['security_alarm'] is True
    assert status['security_reason'] == 'uncommanded_takeoff'
    assert status['security_bits'] == 'FLY'
    assert status['security_state_word'] == f'0x{alarm.state_word:08X}'
    assert status['security_ctrl_state'] == 'TRANS_TAKEOFF/0'
    assert status['security_time_s'] == round(f.t, 3)
    assert status['security_sequence'] == f.seq
    assert status['security_alarms'] == 1 and status['security.uncommanded_takeoff'] == 1
    assert 'uncommanded_takeoff: state 0x' in alarm.summary and 'FLY' in alarm.summary
    assert set(SECURITY_REASONS) >= {alarm.reason}


def test_uncommanded_takeoff_is_seen_from_the_fly_bit_alone_in_bootstrap():
    f = Flight()
    f.run(1.0)
    f.seq += 1
    bootstrap = encode_navdata(NavdataPacket(DroneState(fly=True, navdata_bootstrap=True),
                                             f.seq, 0, ()))
    f.core.on_navdata(bootstrap, SOURCE, f.t)
    assert f.alarm is not None and f.alarm.reason == 'uncommanded_takeoff'
    assert f.alarm.ctrl_state is None and f.core.status(f.t)['security_ctrl_state'] == ''


def test_uncommanded_landing_alarms_with_the_bits():
    f = Flight()
    f.takeoff()
    f.run(1.0)
    f.show(ControlState.TRANS_LANDING)
    f.packet()
    assert f.alarm is not None and f.alarm.reason == 'uncommanded_landing'
    assert f.alarm.sequence == f.seq
    assert f.alarm.commanded.startswith('fly (REF bit 9 set')
    assert 'up -> landing (ctrl_state TRANS_LANDING/0' in f.alarm.observed


@pytest.mark.parametrize('reason', [{'vbat_low': True}, {'com_lost': True},
                                    {'software_fault': True},
                                    {'emergency': True, 'cutout': True},
                                    {'emergency': True, 'angles_out_of_range': True},
                                    {'motors_problem': True}])
def test_the_drones_own_landing_is_not_an_alarm(reason):
    f = Flight()
    f.takeoff()
    f.show(ControlState.HOVERING, **{k: v for k, v in reason.items() if k == 'vbat_low'})
    f.run(0.5)
    f.show(ControlState.TRANS_LANDING, **reason)
    f.run(1.0)
    assert f.alarm is None, f.alarm
    assert f.core.events['drone_own_landing'] == 1


def test_a_link_loss_landing_after_the_drone_stopped_hearing_the_bridge_is_not_an_alarm():
    """The AT stream is lost (navdata still flows, bit 30 stays set): the firmware lands after
    2 s. The bridge saw no packet with bit 30 clear for that long: the drone's own landing."""
    f = Flight()
    f.takeoff()
    f.show(ControlState.HOVERING, com_watchdog=True)
    f.run(2.0)
    f.show(ControlState.TRANS_LANDING, com_watchdog=True)
    f.run(0.5)
    assert f.alarm is None
    assert f.core.events['drone_own_landing'] == 1


def test_reconnect_after_a_navdata_loss_with_the_fly_bit_kept_is_not_an_alarm():
    f = Flight()
    f.takeoff()
    f.run(2.5, navdata=False)  # the WiFi goes: fresh session, the fly bit is kept
    assert f.core.session == 2 and f.core.commanded_fly
    f.show(ControlState.TRANS_LANDING, com_lost=False)  # the drone landed meanwhile
    f.seq = 0
    f.run(2.0)
    f.show(ControlState.LANDED)
    f.run(0.5)
    f.show(ControlState.TRANS_TAKEOFF)  # the kept take-off level takes it up again
    f.run(1.0)
    assert f.alarm is None, f.alarm


def test_emergency_set_by_a_ref_the_bridge_did_not_send_alarms_in_flight():
    f = Flight()
    f.takeoff()
    f.show(ControlState.DEFAULT, fly=False, emergency=True, user_emergency_landing=True)
    f.packet()
    assert f.alarm is not None and f.alarm.reason == 'uncommanded_emergency'
    assert f.alarm.bits == ('EMERGENCY', 'USER_EL')
    assert 'USER_EL' in f.alarm.observed and 'while up' in f.alarm.observed
    assert f.core.counters.get('security.uncommanded_emergency') == 1


def test_emergency_without_any_firmware_reason_alarms_and_with_one_does_not():
    f = Flight()
    f.takeoff()
    f.show(ControlState.DEFAULT, fly=False, emergency=True)
    f.packet()
    assert f.alarm is not None and f.alarm.reason == 'uncommanded_emergency'
    assert f.alarm.bits == ('EMERGENCY',)
    own = Flight()
    own.takeoff()
    own.show(ControlState.DEFAULT, fly=False, emergency=True, cutout=True)
    own.run(0.5)
    assert own.alarm is None and own.core.events['drone_own_emergency'] == 1


def test_the_bridges_own_reset_pulses_toggle_emergency_without_alarm_and_a_foreign_clear_alarms():
    f = Flight()
    f.run(0.5)
    assert f.core.reset(f.t)
    f.run(0.1)
    f.show(ControlState.DEFAULT, emergency=True, user_emergency_landing=True)
    f.run(1.5)
    assert f.core.reset(f.t)
    f.run(0.1)
    f.show(ControlState.LANDED)
    f.run(1.5)
    assert f.alarm is None
    f.show(ControlState.DEFAULT, emergency=True, user_emergency_landing=True)
    f.packet()
    assert f.alarm is not None and f.alarm.reason == 'uncommanded_emergency'
    assert f.core.clear_security_alarm(f.t)
    f.show(ControlState.LANDED)
    f.run(0.5)
    assert f.alarm is not None and f.alarm.reason == 'uncommanded_emergency_clear'


def test_a_config_ack_the_bridge_did_not_cause_is_a_foreign_config():
    f = Flight()
    assert f.core.security_alarms == 0, 'the handshake itself never alarms'
    f.run(2.0)
    f.show(ControlState.LANDED, command_ack=True)
    f.packet()
    assert f.alarm is not None and f.alarm.reason == 'foreign_config'
    assert f.alarm.bits == ('COMMAND',) and f.alarm.state_word & (1 << 6)
    assert f.alarm.commanded.startswith('no CONFIG outstanding')


def test_a_stale_ack_at_the_start_of_a_session_is_no_foreign_config():
    f = Flight()
    f.run(2.5, navdata=False)
    assert f.core.session == 2
    f.show(ControlState.LANDED, command_ack=True)
    f.seq = 0
    f.run(0.1)
    assert f.alarm is None


def test_a_flip_the_bridge_never_configured_is_an_alarm():
    f = Flight()
    f.takeoff()
    f.show(ControlState.TRANS_LOOPING)
    f.packet()
    assert f.alarm is not None and f.alarm.reason == 'flight_animation'
    assert f.alarm.ctrl_state == ControlState.TRANS_LOOPING << 16 and f.alarm.bits == ()


def test_the_alarm_is_latched_counted_and_cleared_only_on_the_ground():
    f = Flight()
    f.takeoff()
    f.show(ControlState.TRANS_LANDING)
    f.packet()
    first = f.alarm
    assert first.reason == 'uncommanded_landing'
    f.show(ControlState.FLYING)
    f.run(0.2)
    f.show(ControlState.TRANS_LOOPING)
    f.run(0.2)
    assert f.alarm is first, 'latched: the first alarm is kept'
    assert f.core.security_alarms >= 2, 'every detection is counted'
    assert not f.core.clear_security_alarm(f.t), 'refused in flight'
    assert f.core.events['security_reset_refused_in_flight'] == 1
    f.core.land(f.t)
    f.show(ControlState.TRANS_LANDING)
    f.run(2.0)
    assert not f.core.clear_security_alarm(f.t), 'still airborne (FLY set)'
    f.show(ControlState.LANDED)
    f.run(0.5)
    count = f.core.security_alarms
    assert f.core.clear_security_alarm(f.t)
    status = f.core.status(f.t)
    assert status['security_alarm'] is False and status['security_reason'] == ''
    assert status['security_bits'] == '' and status['security_time_s'] is None
    assert status['security_alarms'] == count


def test_state_bits_of_the_last_accepted_navdata_are_in_the_status():
    core = make_core()
    status = core.status(0.0)
    keys = ('state.emergency', 'state.cutout', 'state.angles_out_of_range', 'state.motors_fault',
            'state.vbat_low')
    assert all(status[k] is None for k in keys), 'no navdata yet: unknown'
    core.on_navdata(nav(1, ControlState.DEFAULT, emergency=True, cutout=True,
                        angles_out_of_range=True, motors_problem=True, vbat_low=True),
                    SOURCE, 0.0)
    status = core.status(0.0)
    assert all(status[k] is True for k in keys)
    assert status['state.word'].startswith('0x') and int(status['state.word'], 16) >> 31 == 1
    core.on_navdata(nav(2, ControlState.LANDED), SOURCE, 0.1)
    assert all(core.status(0.1)[k] is False for k in keys)
    # a foreign packet changes nothing
    core.on_navdata(nav(3, ControlState.DEFAULT, emergency=True), ('127.0.0.9', 5554), 0.2)
    assert core.status(0.2)['state.emergency'] is False


class FakeFirmware:
    """The firmware's side of normal use, as far as the detector cares (seeded).

    Obeys the REF take-off *level* (it takes off whenever it hears 1 on the ground, lands
    whenever it hears 0 in the air) after a reaction delay of 20–300 ms; take-off and landing
    last 1–3 s; the ACK bit follows CONFIG / CTRL 5; bit 30 after 50 ms without AT, cleared by
    COMWDG; after 2 s without AT it sets COM_LOST, lands and stops streaming until a trigger (then
    COM_LOST clears or stays, at random). Low battery lands it; its own emergency (cut-out or
    angles) drops it; only the bridge's bit-8 pulse on the ground toggles emergency.
    """

    def __init__(self, rng: np.random.Generator) -> None:
        self.rng = rng
        self.phase, self.phase_until = 'ground', math.inf
        self.emergency = self.user_el = False
        self.cause: str | None = None
        self.vbat_low = False
        self.ack = False
        self.demo = False
        self.wdg = True
        self.com_lost = False
        self.streaming = False
        self.last_at: float | None = None
        self.loss_handled = False
        self.seq = 0
        self.next_nav = 0.0
        self.moving = False
        self.ref_emergency = False
        self.pending: dict[str, float] = {}
        self.at_lost_until = -math.inf
        self.nav_lost_until = -math.inf

    def hear(self, out, now: float) -> None:
        """The bridge's tick output reaches the drone (unless the AT path is down)."""
        if now < self.at_lost_until:
            return
        if out.send_trigger:
            if not self.streaming:
                self.next_nav = now
            self.streaming = True
            if self.rng.random() < 0.5:
                self.com_lost = False
        for c in commands(out):
            self.last_at = now
            self.loss_handled = False
            if isinstance(c, Ref):
                delay = float(self.rng.uniform(0.02, 0.3))
                if c.takeoff_requested and self.phase == 'ground':
                    self.pending.setdefault('takeoff', now + delay)
                elif not c.takeoff_requested and self.phase in ('takeoff', 'up'):
                    self.pending.setdefault('land', now + delay)
                if c.emergency_requested and not self.ref_emergency:
                    self.pending.setdefault('toggle', now + delay)
                self.ref_emergency = c.emergency_requested
            elif isinstance(c, Pcmd):
                self.moving = not c.is_hover
            elif isinstance(c, Config):
                if c.key == 'general:navdata_demo':
                    self.demo = True
                self.ack = True
            elif isinstance(c, Ctrl) and c.mode == 5:
                self.ack = False
            elif isinstance(c, Comwdg):
                self.wdg = False

    def _enter(self, phase: str, now: float) -> None:
        self.phase = phase
        self.phase_until = now + float(self.rng.uniform(1.0, 3.0)) if phase in (
            'takeoff', 'landing') else math.inf

    def step(self, now: float) -> None:
        for action, due in list(self.pending.items()):
            if now < due:
                continue
            del self.pending[action]
            if action == 'takeoff' and self.phase == 'ground' and not (
                    self.emergency or self.vbat_low):
                self._enter('takeoff', now)
            elif action == 'land' and self.phase in ('takeoff', 'up'):
                self._enter('landing', now)
            elif action == 'toggle' and self.phase == 'ground':
                self.emergency = not self.emergency
                self.user_el = self.emergency
                self.cause = None
        if now >= self.phase_until:
            self._enter('up' if self.phase == 'takeoff' else 'ground', now)
        silence = math.inf if self.last_at is None else now - self.last_at
        if silence > 0.05:
            self.wdg = True
        if self.last_at is not None and silence > 2.0 and not self.loss_handled:
            self.loss_handled = True
            self.com_lost, self.streaming = True, False
            if self.phase in ('takeoff', 'up'):
                self._enter('landing', now)

    def own_event(self, now: float) -> None:
        """Something the firmware does by itself."""
        r = self.rng.random()
        if r < 0.5:
            self.vbat_low = True
            if self.phase in ('takeoff', 'up'):
                self._enter('landing', now)
        elif self.phase != 'ground' and not self.emergency:
            self.emergency, self.user_el = True, False
            self.cause = str(self.rng.choice(['cutout', 'angles_out_of_range', 'motors_problem']))
            self._enter('ground', now)  # motors cut: it drops

    def navdata(self, now: float) -> bytes | None:
        if not self.streaming or now < self.next_nav:
            return None
        self.next_nav = now + float(self.rng.uniform(0.055, 0.08))
        self.seq += 1
        if now < self.nav_lost_until:
            return None
        major = {'ground': ControlState.DEFAULT if self.emergency else ControlState.LANDED,
                 'takeoff': ControlState.TRANS_TAKEOFF,
                 'up': ControlState.FLYING if self.moving else ControlState.HOVERING,
                 'landing': ControlState.TRANS_LANDING}[self.phase]
        bits = dict(HEALTHY, fly=self.phase != 'ground', command_ack=self.ack,
                    com_watchdog=self.wdg, com_lost=self.com_lost, vbat_low=self.vbat_low,
                    emergency=self.emergency, user_emergency_landing=self.user_el)
        if self.cause is not None and self.emergency:
            bits[self.cause] = True
        if not self.demo:
            bits.update(navdata_demo=False, navdata_bootstrap=True)
            return encode_navdata(NavdataPacket(DroneState(**bits), self.seq, 0, ()))
        return encode_navdata(NavdataPacket(DroneState(**bits), self.seq, 1,
                                            (DemoOption(ctrl_state=int(major) << 16),)))


class RefLog:
    """When the bridge last sent a REF with the take-off bit, without it, and with the emergency
    bit (bit 8), read from its tick outputs [s]."""

    def __init__(self) -> None:
        self.takeoff = self.land = self.emergency = -math.inf

    def note(self, out, now: float) -> None:
        for c in out.commands:
            if isinstance(c, Ref):
                if c.takeoff_requested:
                    self.takeoff = now
                else:
                    self.land = now
                if c.emergency_requested:
                    self.emergency = now


def fly_randomly(core: LinkCore, firmware: FakeFirmware, rng: np.random.Generator,
                 seconds: float, t: float = 0.0, inject=None,
                 refs: RefLog | None = None) -> tuple[float, int | None]:
    """Random normal use on a 10 ms grid: operator actions, a controller that comes and goes,
    bridge stalls, one-way WiFi losses, the firmware's own landings and emergencies.
    ``inject(t) -> bool`` may make the firmware do something uncommanded (returns True once it
    did); the loop then stops at the first accepted packet after it. ``refs`` records the REFs
    the bridge sent. Returns the time reached and that packet's sequence number (None: no
    injection)."""
    tick_due = t
    stall_until = -math.inf
    streaming = False
    end = t + seconds
    injected = False
    while t < end:
        t = round(t + 0.01, 6)
        r = rng.random()
        if r < 0.0005:
            firmware.at_lost_until = t + float(rng.uniform(0.1, 3.0))
        elif r < 0.001:
            firmware.nav_lost_until = t + float(rng.uniform(0.1, 3.0))
        elif r < 0.0013:
            stall_until = t + float(rng.choice([rng.uniform(0.05, 0.5), rng.uniform(2.0, 2.6)]))
        elif r < 0.0014:
            firmware.own_event(t)
        elif r < 0.0034 and firmware.phase == 'ground':
            firmware.vbat_low = False  # battery swapped
        if t >= tick_due and t >= stall_until:
            tick_due = t + TICK
            a = rng.random()
            if a < 0.004:
                core.takeoff(t)
            elif a < 0.008:
                core.land(t)
            elif a < 0.011 and (firmware.emergency or a < 0.0085):
                core.reset(t)  # mostly to leave an emergency; sometimes to cut the motors
            elif a < 0.02:
                streaming = not streaming
            if streaming or a > 0.98:
                core.set_command(Pcmd(1, float(rng.uniform(-0.3, 0.3)), 0.0, 0.0, 0.0)
                                 if rng.random() < 0.5 else Pcmd.hover(), t)
            out = core.tick(t)
            if refs is not None:
                refs.note(out, t)
            firmware.hear(out, t)
        firmware.step(t)
        if inject is not None and not injected:
            injected = inject(t)
        data = firmware.navdata(t)
        if data is not None:
            accepted = core.on_navdata(data, SOURCE, t)
            if injected and accepted is not None:
                return t, accepted.sequence
    return t, None


@pytest.mark.parametrize('seed', [3, 5, 6])
def test_random_normal_use_never_raises_a_security_alarm(seed):
    """Negative control: 120 s of seeded random use of a firmware that only does what it is
    told or what the firmware does by itself gives no alarm."""
    rng = np.random.default_rng(seed)
    core = make_core()
    firmware = FakeFirmware(rng)
    fly_randomly(core, firmware, rng, 120.0)
    assert core.security_alarms == 0, core.last_security
    # the run did exercise the flows the detector must tolerate
    assert core.events['takeoff'] > 5 and core.events['land'] > 5
    assert core.events['drone_own_landing'] + core.events['land_timeout'] >= 1
    assert core.counters.get('link.navdata_ok') > 1000


@pytest.mark.parametrize('kind', ['takeoff', 'land', 'emergency', 'config'])
def test_a_third_party_in_the_same_random_use_is_caught_on_its_first_packet(kind):
    """Positive control: the same model, and once the drone is in a state where the bridge's
    command is settled, a third party's command; the alarm comes with the first packet."""
    rng = np.random.default_rng(11)
    core = make_core()
    firmware = FakeFirmware(rng)
    refs = RefLog()
    t, _ = fly_randomly(core, firmware, rng, 20.0, refs=refs)
    injected: list[float] = []

    def inject(now: float) -> bool:
        fw = firmware
        settled = now - max(refs.takeoff, refs.land, refs.emergency) < 0.05 and fw.streaming and \
            now >= fw.nav_lost_until and now >= fw.at_lost_until and fw.demo and not fw.pending
        if not settled or fw.emergency or fw.vbat_low or fw.com_lost or fw.wdg:
            return False
        last_takeoff = refs.takeoff
        last_land = refs.land
        if kind == 'takeoff' and fw.phase == 'ground' and now - last_takeoff > 1.5:
            fw._enter('takeoff', now)
        elif kind == 'land' and fw.phase == 'up' and now - last_land > 1.5:
            fw._enter('landing', now)
        elif kind == 'emergency' and fw.phase == 'up':
            fw.emergency = fw.user_el = True
            fw._enter('ground', now)
        elif kind == 'config' and core.configured and not fw.ack:
            fw.ack = True
        else:
            return False
        injected.append(now)
        return True

    assert core.security_alarms == 0
    _, first_seq = fly_randomly(core, firmware, rng, 60.0, t, inject=inject, refs=refs)
    assert injected and first_seq is not None, 'the injection never found its moment'
    alarm = core.security_alarm
    assert alarm is not None, 'no alarm on the first packet after the injection'
    assert alarm.sequence == first_seq
    assert alarm.reason == {'takeoff': 'uncommanded_takeoff', 'land': 'uncommanded_landing',
                            'emergency': 'uncommanded_emergency',
                            'config': 'foreign_config'}[kind]
