"""The AR.Drone link state machine (ardrone_bridge.link.LinkCore) on a fake steady clock."""
from __future__ import annotations

import socket

import numpy as np
import pytest

from ardrone_bridge.at_commands import (REF_EMERGENCY_BIT, Comwdg, Config, Ctrl, Pcmd, Ref,
                                        parse_at_datagram)
from ardrone_bridge.link import (NAVDATA_TRIGGER, ArdroneLink, LinkConfig, LinkConfigError,
                                 LinkCore)
from ardrone_bridge.navdata import DemoOption, DroneState, NavdataPacket, encode_navdata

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
