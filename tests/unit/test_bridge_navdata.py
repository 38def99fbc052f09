"""Navdata codec: golden packets built by hand from the reference's byte
offsets (a wrong field offset fails here), error reasons, and the
decode(encode(x)) == x property."""

from __future__ import annotations

import struct

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from ardrone_bridge import navdata as nd
from ardrone_bridge.errors import BridgeProtocolError, NavdataError
from ardrone_bridge.navdata import (
    OPTION_CLASSES,
    ControlState,
    DemoOption,
    DroneState,
    DroneStateFlag,
    NavdataPacket,
    RawOption,
    decode_navdata,
    encode_navdata,
)

# Reference §3.1: observed AR.Drone bootstrap packet (checksum 678 verified).
BOOTSTRAP = bytes.fromhex("88776655 100c804f 01000000 00000000 ffff0800 a6020000")


def _with_checksum(body: bytes | bytearray) -> bytes:
    return bytes(body) + struct.pack("<HHI", 0xFFFF, 8, sum(body) & 0xFFFFFFFF)


def _hand_demo_packet() -> bytes:
    """500-byte standard 2.0 demo packet: header + demo(148) + vision_detect(328)
    + checksum(8), every field written at its absolute offset from the
    reference tables (§3.2, §3.5, §3.7), not through the codec's layouts."""
    b = bytearray(492)
    struct.pack_into("<IIII", b, 0, 0x55667788, 0x0F8004D0, 300711, 1)
    o = 16  # demo option
    struct.pack_into("<HH", b, o, 0, 148)
    struct.pack_into("<I", b, o + 4, 0x00040000)  # HOVERING, minor 0
    struct.pack_into("<I", b, o + 8, 87)  # battery %
    struct.pack_into("<f", b, o + 12, 1500.0)  # theta mdeg
    struct.pack_into("<f", b, o + 16, -2500.0)  # phi mdeg
    struct.pack_into("<f", b, o + 20, 90000.0)  # psi mdeg
    struct.pack_into("<i", b, o + 24, 1234)  # altitude mm
    struct.pack_into("<f", b, o + 28, 100.0)  # vx mm/s
    struct.pack_into("<f", b, o + 32, -50.0)  # vy
    struct.pack_into("<f", b, o + 36, 25.0)  # vz
    struct.pack_into("<I", b, o + 40, 4242)  # num_frames
    struct.pack_into("<f", b, o + 44 + 4 * 8, 7.0)  # detection_camera_rot[8]
    struct.pack_into("<f", b, o + 80 + 4 * 2, 8.0)  # detection_camera_trans[2]
    struct.pack_into("<I", b, o + 92, 3)  # detection_tag_index
    struct.pack_into("<I", b, o + 96, 13)  # detection_camera_type
    struct.pack_into("<f", b, o + 100, 9.0)  # drone_camera_rot[0]
    struct.pack_into("<f", b, o + 136 + 8, 10.0)  # drone_camera_trans[2]
    o = 16 + 148  # vision_detect option
    struct.pack_into("<HH", b, o, 16, 328)
    struct.pack_into("<I", b, o + 4, 2)  # nb_detected
    struct.pack_into("<I", b, o + 8 + 4 * 1, 0x00010006)  # type[1] (source 1, tag 6)
    struct.pack_into("<I", b, o + 24 + 4 * 0, 500)  # xc[0]
    struct.pack_into("<I", b, o + 40 + 4 * 0, 250)  # yc[0]
    struct.pack_into("<I", b, o + 56 + 4 * 3, 111)  # width[3]
    struct.pack_into("<I", b, o + 72 + 4 * 2, 222)  # height[2]
    struct.pack_into("<I", b, o + 88 + 4 * 0, 150)  # dist[0] cm
    struct.pack_into("<f", b, o + 104 + 4 * 1, 45.5)  # orientation_angle[1]
    struct.pack_into("<f", b, o + 120 + 36 * 1 + 4 * 4, 0.5)  # rotation[1][4]
    struct.pack_into("<f", b, o + 264 + 12 * 3 + 4 * 2, -3.0)  # translation[3][2]
    struct.pack_into("<I", b, o + 312 + 4 * 3, 2)  # camera_source[3]
    assert o + 328 == 492
    return _with_checksum(b)


def test_bootstrap_packet_from_reference_decodes_and_reencodes_byte_for_byte():
    packet = decode_navdata(BOOTSTRAP)
    assert packet.sequence == 1 and packet.vision_flag == 0 and packet.options == ()
    s = packet.state
    assert s.to_word() == 0x4F800C10
    flags = packet.state.flags
    set_bits = {name for name in DroneStateFlag.__members__ if flags & DroneStateFlag[name]}
    assert set_bits == {
        "ALTITUDE", "NAVDATA_DEMO", "NAVDATA_BOOTSTRAP", "PIC_VERSION", "ATCODEC_THREAD_ON",
        "NAVDATA_THREAD_ON", "VIDEO_THREAD_ON", "ACQ_THREAD_ON", "COM_WATCHDOG",
    }
    assert s.navdata_bootstrap and s.navdata_demo and s.com_watchdog and not s.fly
    assert encode_navdata(packet) == BOOTSTRAP


def test_each_state_bit_has_its_name():
    names = [
        "fly", "video", "vision", "control", "altitude", "user_feedback_start", "command_ack",
        "camera", "travelling", "usb", "navdata_demo", "navdata_bootstrap", "motors_problem",
        "com_lost", "software_fault", "vbat_low", "user_emergency_landing", "timer_elapsed",
        "magneto_needs_calib", "angles_out_of_range", "too_much_wind", "ultrasound_deaf",
        "cutout", "pic_version_ok", "atcodec_thread_on", "navdata_thread_on",
        "video_thread_on", "acq_thread_on", "ctrl_watchdog", "adc_watchdog", "com_watchdog",
        "emergency",
    ]
    for bit, name in enumerate(names):
        state = DroneState.from_word(1 << bit)
        assert [n for n in names if getattr(state, n)] == [name]
        assert state.to_word() == 1 << bit
    assert DroneStateFlag.EMERGENCY == 1 << 31 and DroneStateFlag.COMMAND == 1 << 6
    # Observed 2.0 demo word with ACK still set: bits 4, 6, 7, 10, 23-27.
    s = DroneState.from_word(0x0F8004D0)
    assert s.altitude and s.command_ack and s.camera and s.navdata_demo and s.acq_thread_on
    assert not s.fly and not s.emergency


def test_hand_built_demo_packet_decodes_every_field_at_its_offset():
    data = _hand_demo_packet()
    assert len(data) == 500  # reference: standard 2.0 demo packet size
    packet = decode_navdata(data)
    assert packet.sequence == 300711 and packet.vision_defined
    assert packet.state.navdata_demo and packet.state.command_ack
    demo = packet.demo
    assert demo is not None
    assert demo.control_state == ControlState.HOVERING and demo.control_minor == 0
    assert demo.vbat_flying_percentage == 87
    assert (demo.theta, demo.phi, demo.psi) == (1500.0, -2500.0, 90000.0)
    assert demo.altitude == 1234
    assert (demo.vx, demo.vy, demo.vz) == (100.0, -50.0, 25.0)
    assert demo.num_frames == 4242
    assert demo.detection_camera_rot[8] == 7.0 and demo.detection_camera_trans[2] == 8.0
    assert demo.detection_tag_index == 3 and demo.detection_camera_type == 13
    assert demo.drone_camera_rot[0] == 9.0 and demo.drone_camera_trans[2] == 10.0
    vd = packet.get(nd.VisionDetectOption)
    assert vd is not None
    assert vd.nb_detected == 2
    assert vd.type[1] == 0x00010006
    assert vd.xc[0] == 500 and vd.yc[0] == 250 and vd.width[3] == 111 and vd.height[2] == 222
    assert vd.dist[0] == 150 and vd.orientation_angle[1] == 45.5
    assert vd.rotation[1][4] == 0.5 and vd.translation[3][2] == -3.0
    assert vd.camera_source == (0, 0, 0, 2)
    assert encode_navdata(packet) == data


def test_time_option_tsecdec_fixture():
    body = struct.pack("<IIII", 0x55667788, 0, 7, 0) + struct.pack("<HHI", 1, 8, 0x2D4EF0B5)
    t = decode_navdata(_with_checksum(body)).get(nd.TimeOption)
    assert t is not None and t.seconds == 362 and t.microseconds == 979125


def test_odd_sized_options_are_read_packed_without_alignment():
    """pressure_raw (18), magneto (75), video_stream (65) are odd sizes; the
    option after each must still be found at offset + size."""
    body = bytearray(struct.pack("<IIII", 0x55667788, 0, 1, 0))
    p = bytearray(18)
    struct.pack_into("<HH", p, 0, 21, 18)
    struct.pack_into("<i", p, 4, 123456)  # up
    struct.pack_into("<h", p, 8, -7)  # ut
    struct.pack_into("<i", p, 10, 435)  # temperature 0.1 degC
    struct.pack_into("<i", p, 14, 101586)  # pressure Pa
    m = bytearray(75)
    struct.pack_into("<HH", m, 0, 22, 75)
    struct.pack_into("<hhh", m, 4, -1, 2, -3)
    struct.pack_into("<f", m, 10 + 12 + 4, 42.0)  # magneto_rectified[1]
    struct.pack_into("<f", m, 46 + 8, 123.5)  # heading_fusion_unwrapped
    struct.pack_into("<B", m, 58, 1)  # calibration_ok (1 byte)
    struct.pack_into("<I", m, 59, 0xDEADBEEF)  # magneto_state, unaligned
    struct.pack_into("<f", m, 71, 0.25)  # error_var
    v = bytearray(65)
    struct.pack_into("<HH", v, 0, 19, 65)
    struct.pack_into("<B", v, 4, 20)  # quant
    struct.pack_into("<I", v, 5, 3500)  # frame_size
    struct.pack_into("<I", v, 61, 9)  # fifo_queue_level (last field)
    w = struct.pack("<HHI", 26, 8, 0x3F000000)
    packet = decode_navdata(_with_checksum(body + p + m + v + w))
    pr = packet.get(nd.PressureRawOption)
    assert (pr.up, pr.ut, pr.temperature, pr.pressure) == (123456, -7, 435, 101586)
    mg = packet.get(nd.MagnetoOption)
    assert (mg.mx, mg.my, mg.mz) == (-1, 2, -3)
    assert mg.magneto_rectified[1] == 42.0 and mg.heading_fusion_unwrapped == 123.5
    assert mg.calibration_ok == 1 and mg.magneto_state == 0xDEADBEEF
    assert mg.error_var == 0.25
    vs = packet.get(nd.VideoStreamOption)
    assert vs.quant == 20 and vs.frame_size == 3500 and vs.fifo_queue_level == 9
    assert packet.get(nd.WifiOption).link_quality == 0x3F000000


def test_phys_measures_and_kalman_pressure_offsets():
    ph = bytearray(46)
    struct.pack_into("<HH", ph, 0, 3, 46)
    struct.pack_into("<f", ph, 4, 45.0)  # accs_temp
    struct.pack_into("<H", ph, 8, 77)  # gyro_temp
    struct.pack_into("<fff", ph, 10, 10.0, -20.0, -942.5)  # phys_accs mg
    struct.pack_into("<fff", ph, 22, 1.0, 2.0, 3.0)  # phys_gyros deg/s
    struct.pack_into("<III", ph, 34, 1, 2, 3)
    kp = bytearray(72)
    struct.pack_into("<HH", kp, 0, 24, 72)
    struct.pack_into("<f", kp, 4 + 4 * 9, 9.5)  # cov_vitesse (10th float)
    struct.pack_into("<I", kp, 44, 1)  # effet_sol: 4-byte bool_t
    struct.pack_into("<f", kp, 48, -2.5)  # somme_inno
    struct.pack_into("<I", kp, 68, 1)  # flag_multisinus_debut (last)
    body = struct.pack("<IIII", 0x55667788, 0, 1, 0) + ph + kp
    packet = decode_navdata(_with_checksum(body))
    p = packet.get(nd.PhysMeasuresOption)
    assert p.accs_temp == 45.0 and p.gyro_temp == 77
    assert p.phys_accs == (10.0, -20.0, -942.5) and p.phys_gyros == (1.0, 2.0, 3.0)
    assert (p.alim3V3, p.vrefEpson, p.vrefIDG) == (1, 2, 3)
    k = packet.get(nd.KalmanPressureOption)
    assert k.cov_vitesse == 9.5 and k.effet_sol == 1 and k.somme_inno == -2.5
    assert k.flag_multisinus_debut == 1


def test_altitude_and_raw_measures_offsets():
    al = bytearray(56)
    struct.pack_into("<HH", al, 0, 10, 56)
    struct.pack_into("<i", al, 4, 243)  # altitude_vision mm
    struct.pack_into("<f", al, 8, -12.5)  # altitude_vz mm/s
    struct.pack_into("<i", al, 16, 251)  # altitude_raw mm
    struct.pack_into("<I", al, 52, 5)  # est_state
    rm = bytearray(52)
    struct.pack_into("<HH", rm, 0, 2, 52)
    struct.pack_into("<I", rm, 20, 12100)  # vbat_raw mV
    struct.pack_into("<i", rm, 46, 900)  # alt_temp_raw mm
    struct.pack_into("<h", rm, 50, -4)  # gradient
    body = struct.pack("<IIII", 0x55667788, 0, 1, 0) + rm + al
    packet = decode_navdata(_with_checksum(body))
    a = packet.get(nd.AltitudeOption)
    assert (a.altitude_vision, a.altitude_vz, a.altitude_raw, a.est_state) == (243, -12.5, 251, 5)
    r = packet.get(nd.RawMeasuresOption)
    assert r.vbat_raw == 12100 and r.alt_temp_raw == 900 and r.gradient == -4


@pytest.mark.parametrize(
    ("tag", "size"),
    [(0, 148), (1, 8), (2, 52), (3, 46), (4, 16), (5, 12), (6, 88), (7, 16), (8, 24), (9, 76),
     (10, 56), (11, 16), (12, 44), (13, 92), (14, 108), (15, 364), (16, 328), (17, 8), (18, 40),
     (19, 65), (20, 12), (21, 18), (22, 75), (23, 56), (24, 72), (25, 32), (26, 8), (27, 12),
     (27, 216)],
)
def test_option_sizes_match_the_sdk_table(tag, size):
    classes = [c for c in OPTION_CLASSES if c.TAG == tag and c.SIZE == size]
    assert len(classes) == 1
    assert len(classes[0]().encode()) == size


def test_unknown_tag_is_skipped_by_size_and_later_options_still_decode():
    body = struct.pack("<IIII", 0x55667788, 0, 1, 0)
    body += struct.pack("<HH", 200, 10) + b"ABCDEF"
    body += struct.pack("<HHi", 17, 8, -5)  # watchdog
    packet = decode_navdata(_with_checksum(body))
    assert packet.options[0] == RawOption(200, b"ABCDEF")
    assert packet.get(nd.WatchdogOption).watchdog == -5
    assert packet.raw_options == (RawOption(200, b"ABCDEF"),)


def test_known_tag_with_a_foreign_size_is_kept_raw():
    # AR.Drone 1.0 raw_measures is 40 bytes; GPS on fw 2.4.7 is 480 bytes.
    body = struct.pack("<IIII", 0x55667788, 0, 1, 0) + struct.pack("<HH", 2, 40) + bytes(36)
    body += struct.pack("<HH", 27, 480) + bytes(476)
    packet = decode_navdata(_with_checksum(body))
    assert packet.options == (RawOption(2, bytes(36)), RawOption(27, bytes(476)))
    assert encode_navdata(packet) == _with_checksum(body)


def _reason(data) -> str:
    with pytest.raises(NavdataError) as info:
        decode_navdata(data)
    assert isinstance(info.value, BridgeProtocolError) and isinstance(info.value, ValueError)
    return info.value.reason


def test_bad_inputs_give_typed_reasons():
    good = _hand_demo_packet()
    assert _reason(good[:23]) == "truncated"
    assert _reason(b"") == "truncated"
    assert _reason(b"\x89" + good[1:]) == "bad_magic"
    corrupted = bytearray(good)
    corrupted[20] += 1  # go-ardrone: +1 on byte 20 breaks the sum by one
    assert _reason(bytes(corrupted)) == "bad_checksum"
    header = struct.pack("<IIII", 0x55667788, 0, 1, 0)
    assert _reason(_with_checksum(header + struct.pack("<HH", 0, 0))) == "bad_option_size"
    assert _reason(_with_checksum(header + struct.pack("<HH", 3, 2))) == "bad_option_size"
    overrun = header + struct.pack("<HH", 0, 148) + bytes(20)
    assert _reason(_with_checksum(overrun)) == "option_overrun"
    assert _reason(header + struct.pack("<HHI", 1, 8, 0) + bytes(2)) == "missing_checksum"
    assert _reason(header + struct.pack("<HHI", 0xFFFF, 12, 0)) == "bad_checksum_option"
    assert _reason(BOOTSTRAP + b"\x00") == "trailing_data"
    assert _reason("not bytes") == "not_bytes"  # type: ignore[arg-type]
    # A checksum option header with only part of its value: truncated.
    assert _reason(BOOTSTRAP[:-2] + b"") in {"truncated", "missing_checksum"}


def test_hostile_datagram_of_many_tiny_options_is_refused():
    body = struct.pack("<IIII", 0x55667788, 0, 1, 0) + struct.pack("<HH", 99, 4) * 16000
    assert _reason(_with_checksum(body)) == "too_many_options"
    ok = struct.pack("<IIII", 0x55667788, 0, 1, 0) + struct.pack("<HH", 99, 4) * nd.MAX_OPTIONS
    assert len(decode_navdata(_with_checksum(ok)).options) == nd.MAX_OPTIONS


def test_encoder_refuses_values_that_do_not_fit():
    with pytest.raises(NavdataError) as info:
        encode_navdata(NavdataPacket(options=(nd.PwmOption(motor1=300),)))
    assert info.value.reason == "bad_field"
    with pytest.raises(NavdataError):
        encode_navdata(NavdataPacket(options=(DemoOption(drone_camera_trans=(1.0,)),)))
    with pytest.raises(NavdataError):
        encode_navdata(NavdataPacket(sequence=-1))


# ----------------------------------------------------------------- property test

_INT_RANGES = {
    "B": (0, 255), "H": (0, 2**16 - 1), "h": (-(2**15), 2**15 - 1),
    "I": (0, 2**32 - 1), "i": (-(2**31), 2**31 - 1),
}


def _scalar(code: str):
    if code == "f":
        return st.floats(width=32, allow_nan=False)
    if code == "d":
        return st.floats(allow_nan=False)
    lo, hi = _INT_RANGES[code]
    return st.integers(lo, hi)


def _option_strategy(cls):
    kwargs = {}
    for name, (code, outer, inner) in cls.field_codes().items():
        if code == "s":
            kwargs[name] = st.binary(min_size=32, max_size=32)
        elif outer:
            kwargs[name] = st.tuples(*[st.tuples(*[_scalar(code)] * inner)] * outer)
        elif inner:
            kwargs[name] = st.tuples(*[_scalar(code)] * inner)
        else:
            kwargs[name] = _scalar(code)
    return st.builds(cls, **kwargs)


_any_option = st.one_of(
    *[_option_strategy(c) for c in OPTION_CLASSES],
    st.builds(RawOption, st.integers(28, 0xFFFE), st.binary(max_size=64)),
)
_packets = st.builds(
    NavdataPacket,
    st.integers(0, 2**32 - 1).map(DroneState.from_word),
    st.integers(0, 2**32 - 1),
    st.integers(0, 2**32 - 1),
    st.lists(_any_option, max_size=8).map(tuple),
)


@settings(max_examples=300, deadline=None)
@given(_packets)
def test_decode_inverts_encode(packet):
    data = encode_navdata(packet)
    assert decode_navdata(data) == packet
    assert encode_navdata(decode_navdata(data)) == data


@settings(max_examples=200, deadline=None)
@given(st.binary(max_size=600))
def test_arbitrary_bytes_only_raise_navdata_error(data):
    try:
        decode_navdata(b"\x88\x77\x66\x55" + data)
    except NavdataError as error:
        assert error.reason != "malformed"


# Field offsets inside each option (tag/size header at 0), computed by hand from
# the packed SDK layouts of reference §3.4-3.7: a value written at that offset
# must come out in that field.
GOLDEN_OFFSETS = [
    (nd.GyrosOffsetsOption, 12, "<f", 1.5, lambda o: o.offset_g[2]),
    (nd.EulerAnglesOption, 8, "<f", -3.25, lambda o: o.phi_a),
    (nd.ReferencesOption, 32, "<i", -77, lambda o: o.ref_psi),
    (nd.ReferencesOption, 36, "<f", 2.5, lambda o: o.vx_ref),
    (nd.ReferencesOption, 60, "<I", 9, lambda o: o.k_mode),
    (nd.ReferencesOption, 84, "<i", 1234, lambda o: o.ui_seq),
    (nd.TrimsOption, 12, "<f", 0.5, lambda o: o.euler_angles_trim_phi),
    (nd.RcReferencesOption, 20, "<i", -5, lambda o: o.rc_ref_ag),
    (nd.PwmOption, 7, "<B", 200, lambda o: o.motor4),
    (nd.PwmOption, 11, "<B", 201, lambda o: o.sat_motor4),
    (nd.PwmOption, 12, "<f", 0.75, lambda o: o.gaz_feed_forward),
    (nd.PwmOption, 28, "<i", -300, lambda o: o.u_pitch),
    (nd.PwmOption, 60, "<H", 4000, lambda o: o.current_motor1),
    (nd.PwmOption, 72, "<f", 8.5, lambda o: o.altitude_der),
    (nd.AltitudeOption, 32, "<f", 1.25, lambda o: o.obs_x[1]),
    (nd.AltitudeOption, 44, "<f", -1.0, lambda o: o.est_vb[0]),
    (nd.VisionRawOption, 12, "<f", 3.0, lambda o: o.vision_tz_raw),
    (nd.VisionOfOption, 24, "<f", 6.0, lambda o: o.of_dy[0]),
    (nd.VisionOption, 44, "<i", 1500, lambda o: o.altitude_capture),
    (nd.VisionOption, 52, "<f", 42.0, lambda o: o.body_v[0]),
    (nd.VisionOption, 88, "<f", -9.0, lambda o: o.gold_y),
    (nd.VisionPerfOption, 104, "<f", 7.0, lambda o: o.time_custom[19]),
    (nd.TrackersSendOption, 120, "<i", 1, lambda o: o.locked[29]),
    (nd.TrackersSendOption, 124 + 8 * 2 + 4, "<i", 321, lambda o: o.point[2][1]),
    (nd.WatchdogOption, 4, "<i", -1, lambda o: o.watchdog),
    (nd.AdcDataFrameOption, 39, "<B", 0xAB, lambda o: o.data_frame[31]),
    (nd.VideoStreamOption, 21, "<f", 0.5, lambda o: o.atcmd_var_ref_gap),
    (nd.VideoStreamOption, 37, "<i", -2, lambda o: o.data1),
    (nd.GamesOption, 8, "<I", 3, lambda o: o.finish_line_counter),
    (nd.WindSpeedOption, 8, "<f", 1.5, lambda o: o.wind_angle),
    (nd.WindSpeedOption, 52, "<f", 4.0, lambda o: o.magneto_debug3),
    (nd.HdvideoStreamOption, 28, "<I", 600, lambda o: o.usbkey_remaining_time),
    (nd.WifiOption, 4, "<I", 0x3E99999A, lambda o: o.link_quality),
    (nd.Zimmu3000Option, 8, "<f", 2.0, lambda o: o.vzfind),
    (nd.GpsOption, 4, "<d", 48.8566, lambda o: o.lat),
    (nd.GpsOption, 36, "<i", 1, lambda o: o.data_available),
    (nd.GpsOption, 80, "<I", 5, lambda o: o.gps_state),
    (nd.GpsOption, 124, "<d", 1.5, lambda o: o.vdop),
    (nd.GpsOption, 144, "<I", 77, lambda o: o.last_frame_timestamp),
    (nd.GpsOption, 168, "<I", 9, lambda o: o.nb_satellites),
    (nd.GpsOption, 172 + 2 * 11 + 1, "<B", 45, lambda o: o.channels[11][1]),
    (nd.GpsOption, 196, "<i", 1, lambda o: o.gps_plugged),
    (nd.GpsOption, 212, "<I", 0xCAFE, lambda o: o.firmware_status),
]


@pytest.mark.parametrize(("cls", "offset", "fmt", "value", "get"), GOLDEN_OFFSETS)
def test_golden_field_offsets(cls, offset, fmt, value, get):
    opt = bytearray(cls.SIZE)
    struct.pack_into("<HH", opt, 0, cls.TAG, cls.SIZE)
    struct.pack_into(fmt, opt, offset, value)
    body = struct.pack("<IIII", 0x55667788, 0, 1, 0) + opt
    decoded = decode_navdata(_with_checksum(body)).get(cls)
    assert get(decoded) == value


def test_decode_counters_count_per_reason():
    from ardrone_bridge.errors import DecodeCounters

    counters = DecodeCounters()
    assert counters.guard("navdata", decode_navdata, BOOTSTRAP) is not None
    assert counters.guard("navdata", decode_navdata, BOOTSTRAP[:10]) is None
    assert counters.guard("navdata", decode_navdata, b"\x00" * 24) is None
    assert counters.guard("navdata", decode_navdata, b"\x00" * 24) is None
    assert counters.snapshot() == {
        "navdata.bad_magic": 2, "navdata.ok": 1, "navdata.truncated": 1,
    }
    assert counters.total_errors() == 3
