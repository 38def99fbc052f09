"""The drone side of the AR.Drone protocol (collab_uav_emulator.drone.EmulatedDrone), fake time."""
from __future__ import annotations

import math

import numpy as np
import pytest

from ardrone_bridge import frames
from ardrone_bridge.at_commands import (AtEncoder, Comwdg, Config, Ctrl, Pcmd, Ref,
                                        encode_command)
from ardrone_bridge.navdata import (AltitudeOption, ControlState, DemoOption, PhysMeasuresOption,
                                    VisionDetectOption, decode_navdata)
from collab_uav_emulator.drone import HOVERING_LOST_COM, EmulatedDrone, EmulatorDroneConfig
from collab_uav_emulator.errors import EmulatorError
from collab_uav_emulator.faults import FaultConfig, FaultInjector
from collab_uav_emulator.runner import EmulatorRunner

CLIENT = ('127.0.0.1', 40000)


def drone(**kwargs) -> EmulatedDrone:
    return EmulatedDrone(EmulatorDroneConfig('rear', **kwargs))


def send(d: EmulatedDrone, encoder: AtEncoder, now: float, *commands) -> None:
    d.receive_at(b''.join(encoder.encode_batch(list(commands))), now)


def connected(now: float = 0.0, demo: bool = True) -> tuple[EmulatedDrone, AtEncoder]:
    d = drone()
    enc = AtEncoder()
    d.receive_trigger(b'\x01\x00\x00\x00', CLIENT, now)
    send(d, enc, now, Config('general:navdata_demo', 'TRUE' if demo else 'FALSE'))
    send(d, enc, now, Ctrl(5, 0))
    return d, enc


def test_sequence_rules_greater_than_last_one_resets_and_silence_resets():
    d = drone()
    d.receive_at(encode_command(Pcmd(1, 0.1), 5), 0.0)
    d.receive_at(encode_command(Pcmd(1, 0.2), 4), 0.01)   # older: ignored
    assert d.pcmd.roll == pytest.approx(0.1)
    d.receive_at(encode_command(Pcmd(1, 0.3), 1), 0.02)   # 1 resets
    assert d.pcmd.roll == pytest.approx(0.3)
    d.receive_at(encode_command(Pcmd(1, 0.4), 1), 0.03)   # equal, not 1... (1 again resets)
    d.receive_at(encode_command(Pcmd(1, 0.5), 0), 0.04)   # 0 < 1: ignored
    assert d.pcmd.roll == pytest.approx(0.4)
    d.receive_at(encode_command(Pcmd(1, 0.6), 0), 2.5)    # after > 2 s of silence: accepted
    assert d.pcmd.roll == pytest.approx(0.6)
    assert d.counts['at_ignored'] == 2


def test_malformed_commands_are_ignored_and_the_others_of_the_datagram_run():
    d = drone()
    d.receive_at(b'AT*PCMD=1,1,bad\rAT*REF=2,290718208\rAT*PCMD=3,1,1036831949,0,0,0\r', 0.0)
    assert d.counts['at_malformed'] == 1
    assert d.pcmd.roll == pytest.approx(0.1)
    assert d.control(0.01, 'landed').actions == ['takeoff']


def test_navdata_goes_to_the_trigger_source_bootstrap_then_demo_with_ack_handshake():
    d = drone()
    assert d.navdata_due(0.0) == [], 'nothing before a trigger'
    d.receive_trigger(b'\x01\x00\x00\x00', CLIENT, 0.0)
    assert d.client == CLIENT
    (_, data), = d.navdata_due(0.0)
    assert len(data) == 24, 'bootstrap: header and checksum only'
    p = decode_navdata(data)
    assert p.state.navdata_bootstrap and not p.options
    enc = AtEncoder()
    send(d, enc, 0.01, Config('general:navdata_demo', 'TRUE'))
    assert d.command_ack
    (_, data), = d.navdata_due(0.1)
    assert len(data) == 500, 'demo + vision_detect (SDK default options)'
    p = decode_navdata(data)
    assert p.state.navdata_demo and not p.state.navdata_bootstrap and p.state.command_ack
    assert isinstance(p.options[0], DemoOption) and isinstance(p.options[1], VisionDetectOption)
    send(d, enc, 0.11, Ctrl(5, 0))
    assert not d.command_ack


def test_demo_rate_is_15_hz_and_full_mode_200_hz_with_every_option():
    d, enc = connected()
    sent = [t for t in np.arange(0.0, 1.0, 0.001) if d.navdata_due(float(t))]
    assert len(sent) == pytest.approx(15, abs=1)
    d, enc = connected(demo=False)
    sent = [(t, d.navdata_due(float(t))) for t in np.arange(0.0, 0.5, 0.001)]
    packets = [p for _, p in sent if p]
    assert len(packets) == pytest.approx(100, abs=2)
    full = decode_navdata(packets[-1][0][1])
    assert [o.TAG for o in full.options] == list(range(28)), 'every option, in tag order'
    assert not full.raw_options


def test_navdata_sequence_increases_by_one_and_checksum_verifies():
    d, _ = connected()
    seq = [decode_navdata(p[0][1]).sequence for p in
           (d.navdata_due(float(t)) for t in np.arange(0, 1, 0.01)) if p]
    assert np.all(np.diff(seq) == 1)


def test_navdata_options_mask_selects_the_demo_options():
    d, enc = connected()
    mask = (1 << 0) | (1 << 3) | (1 << 10)
    send(d, enc, 0.01, Config('general:navdata_options', str(mask)))
    (_, data), = d.navdata_due(0.1)
    assert [o.TAG for o in decode_navdata(data).options] == [0, 3, 10]


def test_com_watchdog_bit_after_50_ms_of_silence_cleared_by_comwdg():
    d, enc = connected()
    assert d.state_word().com_watchdog, 'set until the client sends COMWDG'
    send(d, enc, 1.0, Comwdg())
    d.control(1.04, 'landed')
    assert not d.state_word().com_watchdog
    d.control(1.06, 'landed')
    assert d.state_word().com_watchdog
    send(d, enc, 1.07, Comwdg())
    assert not d.state_word().com_watchdog


def test_ref_take_off_and_land_act_on_the_level_changes():
    d, enc = connected()
    send(d, enc, 0.1, Ref.land())
    assert d.control(0.1, 'landed').actions == []
    send(d, enc, 0.13, Ref.takeoff())
    assert d.control(0.13, 'landed').actions == ['takeoff']
    send(d, enc, 0.16, Ref.takeoff())
    assert d.control(0.16, 'taking_off').actions == [], 'a level, not a new request'
    send(d, enc, 0.19, Ref.land())
    assert d.control(0.19, 'hovering').actions == ['land']


def test_emergency_edge_resets_on_the_ground_and_lands_with_the_flag_in_flight():
    d, enc = connected()
    d.control(0.0, 'landed')
    send(d, enc, 0.1, Ref.emergency())
    send(d, enc, 0.13, Ref.emergency())   # held: one edge only
    assert d.control(0.13, 'landed').actions == ['reset']
    send(d, enc, 0.16, Ref.land())
    d.control(0.16, 'hovering')
    send(d, enc, 0.19, Ref.emergency())
    assert d.control(0.19, 'hovering').actions == ['land']
    assert d.state_word().emergency


def flying_drone() -> tuple[EmulatedDrone, AtEncoder]:
    d, enc = connected()
    d.control(0.0, 'hovering')
    return d, enc


def test_pcmd_is_scaled_to_the_simulators_limits():
    d, enc = flying_drone()
    send(d, enc, 0.1, Pcmd(1, roll=0.0, pitch=-0.5, gaz=0.25, yaw=-0.5))
    command = d.control(0.11, 'hovering').command
    # pitch -0.5 (nose down, forward) → linear.x +0.5; yaw -0.5 (CCW) → angular.z +0.5
    np.testing.assert_allclose(command, [0.5, 0.0, 0.25, 0.5], atol=1e-6)
    # the bridge configures twice the tilt: the same fraction means twice the sim's fraction
    send(d, enc, 0.12, Config('control:euler_angle_max', repr(2 * 0.20943952)))
    send(d, enc, 0.13, Pcmd(1, roll=0.25))
    np.testing.assert_allclose(d.control(0.14, 'hovering').command, [0, -0.5, 0, 0], atol=1e-6)


def test_hover_flag_and_stale_pcmd_give_zero_commands_and_lost_com_minor_state():
    d, enc = flying_drone()
    send(d, enc, 0.1, Pcmd(0, 0.5, 0.5, 0.5, 0.5))
    assert not d.control(0.11, 'hovering').command.any(), 'flag 0: hover'
    send(d, enc, 0.2, Pcmd(1, 0.5))
    assert d.control(0.44, 'flying').command.any()
    control = d.control(0.46, 'flying')
    assert not control.command.any(), '> 250 ms without PCMD: hover'
    assert d.control_state_word() == ControlState.HOVERING << 16 | HOVERING_LOST_COM


def test_two_seconds_of_silence_lose_the_link_land_and_stop_the_stream():
    d, enc = flying_drone()
    send(d, enc, 1.0, Pcmd(1, 0.1))
    assert d.control(2.99, 'flying').actions == []
    control = d.control(3.01, 'flying')
    assert control.actions == ['land']
    assert d.com_lost and d.client is None and d.navdata_due(3.02) == []
    d.receive_trigger(b'\x01', CLIENT, 3.5)
    assert not d.com_lost and d.navdata_due(3.5)
    assert d.control(3.6, 'landing').actions == [], 'lands once'


def test_navdata_values_use_the_drones_units_and_signs():
    d, enc = flying_drone()
    d.observe('imu', {'rpy': np.array([0.1, 0.05, 0.3]),
                      'angular_velocity': np.array([0.0, 0.0, 0.5]),
                      'linear_acceleration': np.array([0.0, 0.0, 9.80665])})
    d.observe('velocity', {'linear': np.array([0.5, 0.2, -0.1]), 'valid': True})
    d.observe('sonar_height', {'range': 1.234})
    d.observe('battery', {'percent': 87.0, 'voltage': 12.1})
    send(d, enc, 0.1, Config('general:navdata_options', str((1 << 0) | (1 << 3) | (1 << 10))))
    (_, data), = d.navdata_due(0.2)
    p = decode_navdata(data)
    demo = p.demo
    # FLU roll + (right side down) = phi +; FLU pitch + (nose down) = theta − (nose up +);
    # yaw + (CCW) = psi − (clockwise +)
    assert demo.phi == pytest.approx(math.degrees(0.1) * 1000, rel=1e-5)
    assert demo.theta == pytest.approx(-math.degrees(0.05) * 1000, rel=1e-5)
    assert demo.psi == pytest.approx(-math.degrees(0.3) * 1000, rel=1e-5)
    # velocity FLU (x fwd, y left, z up) → navdata (x fwd, y right, z down) in mm/s
    assert (demo.vx, demo.vy, demo.vz) == pytest.approx((500.0, -200.0, 100.0), rel=1e-5)
    assert demo.altitude == 1234 and demo.vbat_flying_percentage == 87
    phys = p.get(PhysMeasuresOption)
    assert phys.phys_accs[2] == pytest.approx(-1000.0, rel=1e-5), 'at rest z = -1000 mg'
    assert phys.phys_gyros[2] == pytest.approx(-math.degrees(0.5), rel=1e-5), 'CCW = r −'
    assert p.get(AltitudeOption).altitude_raw == 1234
    # and the bridge's conversion gives the simulated values back
    roll, pitch, yaw = frames.navdata_attitude_to_flu(demo.theta, demo.phi, demo.psi)
    assert (roll, pitch, yaw) == pytest.approx((0.1, 0.05, 0.3), abs=1e-6)


def test_landed_demo_altitude_reads_zero():
    d, _ = connected()
    d.observe('sonar_height', {'range': 0.2})
    d.control(0.0, 'landed')
    (_, data), = d.navdata_due(0.1)
    assert decode_navdata(data).demo.altitude == 0
    assert decode_navdata(data).demo.control_state == ControlState.LANDED


def test_fault_injection_is_seeded_and_has_the_configured_rates():
    data = bytes(range(200))
    a = FaultInjector(FaultConfig(loss=0.2, duplicate=0.1, corrupt=0.3, delay_s=0.05, seed=4))
    b = FaultInjector(FaultConfig(loss=0.2, duplicate=0.1, corrupt=0.3, delay_s=0.05, seed=4))
    out_a = [a.apply(data) for _ in range(5000)]
    assert out_a == [b.apply(data) for _ in range(5000)], 'same seed, same faults'
    lost = sum(1 for o in out_a if not o)
    assert lost / 5000 == pytest.approx(0.2, abs=0.02)
    sent = [o for o in out_a if o]
    assert sum(len(o) == 2 for o in sent) / len(sent) == pytest.approx(0.1, abs=0.02)
    corrupted = [o[0][1] for o in sent if o[0][1] != data]
    assert len(corrupted) / len(sent) == pytest.approx(0.3, abs=0.03)
    assert all(sum(bin(x ^ y).count('1') for x, y in zip(c, data)) == 1 for c in corrupted)
    assert all(delay == 0.05 for o in sent for delay, _ in o)


def test_corrupted_navdata_fails_the_bridges_checksum():
    d = EmulatedDrone(EmulatorDroneConfig('rear', navdata_faults=FaultConfig(corrupt=1.0,
                                                                             seed=1)))
    d.receive_trigger(b'\x01', CLIENT, 0.0)
    from ardrone_bridge.errors import NavdataError
    (_, data), = d.navdata_due(0.0)
    with pytest.raises(NavdataError):
        decode_navdata(data)


def test_bad_fault_settings_are_refused():
    with pytest.raises(EmulatorError):
        FaultConfig(loss=1.5)
    with pytest.raises(EmulatorError):
        FaultConfig(delay_s=-1.0)


def test_runner_flies_the_simulation_with_the_drones_commands():
    from collab_uav_sim.sim_setup import build_simulation
    sim, _ = build_simulation(None, '', 0)
    front, rear = (EmulatedDrone(EmulatorDroneConfig(n, ip=f'127.0.0.{k}'))
                   for k, n in ((2, 'front'), (3, 'rear')))
    runner = EmulatorRunner(sim, [front, rear])
    enc = {d: AtEncoder() for d in (front, rear)}
    t = 0.0
    for k in range(120):  # both take off and climb: the load is lifted by the two
        t = k * 0.065
        for d in (front, rear):
            send(d, enc[d], t, Ref.takeoff(), Pcmd(1, gaz=0.5) if k > 60 else Pcmd.hover())
        runner.step_once(t)
    truth = sim.truth()
    assert sim.flight_state('front').value == 'flying' and sim.flight_state('rear').value == (
        'flying')
    assert truth.uav_position[:, 2].min() > 1.0
    assert truth.load_position[2] > 0.4
    with pytest.raises(EmulatorError):
        EmulatorRunner(sim, [EmulatedDrone(EmulatorDroneConfig('middle'))])


def test_video_port_streams_pave_h264_baseline_starting_at_an_idr_every_15_frames():
    import socket
    import time

    from ardrone_bridge.pave import FRAME_TYPE_IDR, PaveStreamParser
    from collab_uav_sim.camera_render import CameraRenderer
    from collab_uav_emulator.wire import EmulatorPorts, EmulatorWire
    from collab_uav_sim.sim_setup import build_simulation
    sim, _ = build_simulation(None, '', 0)
    rear = EmulatedDrone(EmulatorDroneConfig('rear', ip='127.0.0.28'))
    wire = EmulatorWire([rear], EmulatorPorts())
    runner = EmulatorRunner(sim, [rear], wire,
                            camera=('rear', CameraRenderer.from_config(), 30.0, 0))
    runner.start()
    client = socket.create_connection(('127.0.0.28', 5555), timeout=5.0)
    parser = PaveStreamParser(wait_for_idr=False)
    frames = []
    try:
        deadline = time.monotonic() + 10.0
        while len(frames) < 32 and time.monotonic() < deadline:
            frames += parser.feed(client.recv(65536))
    finally:
        client.close()
        runner.stop()
    assert len(frames) >= 32
    assert frames[0].header.frame_type == FRAME_TYPE_IDR, 'a new client starts at an IDR'
    idr = [i for i, f in enumerate(frames) if f.header.frame_type == FRAME_TYPE_IDR]
    assert np.all(np.diff(idr) == 15)
    first = frames[0].payload
    assert first.startswith(b'\x00\x00\x00\x01\x67\x42'), 'SPS, Baseline profile (66)'
    assert b'\x00\x00\x00\x01\x68' in first, 'PPS in the IDR access unit'
    assert (frames[0].header.display_width, frames[0].header.display_height) == (640, 360)
    stamps = [f.header.timestamp_ms for f in frames]
    assert np.all(np.diff(stamps) > 0)
