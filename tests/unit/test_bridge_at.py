"""AT command codec: golden strings from the protocol reference, batching,
injection refusal, the drone-side parser and its sequence rules."""

from __future__ import annotations

import struct

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from ardrone_bridge.at_commands import (
    MAX_DATAGRAM_BYTES,
    AtEncoder,
    AtFrame,
    AtSequenceFilter,
    Calib,
    Comwdg,
    Config,
    ConfigIds,
    Ctrl,
    Ftrim,
    Pcmd,
    PcmdMag,
    Ref,
    UnknownAt,
    config_value_text,
    encode_command,
    float_to_int_bits,
    int_bits_to_float,
    parse_at_command,
    parse_at_datagram,
)
from ardrone_bridge.errors import AtCommandError, BridgeProtocolError, ConfigValueError

# Reference §2.1 test vectors (float -> int32 bit pattern).
FLOAT_VECTORS = [
    (0.0, 0),
    (-0.8, -1085485875),
    (0.1, 1036831949),
    (-0.1, -1110651699),
    (0.2, 1045220557),
    (-0.2, -1102263091),
    (0.5, 1056964608),
    (-0.5, -1090519040),
    (1.0, 1065353216),
    (-1.0, -1082130432),
    (0.25, 1048576000),
    (5.0, 1084227584),
    (-0.0, -2147483648),
]


@pytest.mark.parametrize(("value", "bits"), FLOAT_VECTORS)
def test_float_arguments_are_their_int32_bit_pattern(value, bits):
    assert float_to_int_bits(value) == bits
    assert int_bits_to_float(bits) == struct.unpack("<f", struct.pack("<f", value))[0]


def test_non_finite_float_is_refused():
    with pytest.raises(AtCommandError) as info:
        float_to_int_bits(float("nan"))
    assert info.value.reason == "non_finite"


def test_ref_standard_values():
    assert Ref.land().input == 290717696
    assert Ref.takeoff().input == 290718208
    assert Ref.emergency().input == 290717952
    # pyardrone asserts this exact command for take-off.
    assert encode_command(Ref.takeoff(), 26) == b"AT*REF=26,290718208\r"
    assert Ref.takeoff().takeoff_requested and not Ref.takeoff().emergency_requested
    assert Ref.emergency().emergency_requested


def test_pcmd_golden_datagrams_from_reference():
    assert encode_command(Pcmd(1, 0.0, 0.0, 0.1, 0.0), 201) == b"AT*PCMD=201,1,0,0,1036831949,0\r"
    roll_left = encode_command(Pcmd(1, -0.1, 0.0, 0.0, 0.0), 202)
    assert roll_left == b"AT*PCMD=202,1,-1110651699,0,0,0\r"
    assert encode_command(Pcmd.hover(), 3) == b"AT*PCMD=3,0,0,0,0,0\r"


def test_other_commands_golden():
    assert encode_command(PcmdMag(1, 0.5, -0.5, 0, 0, 0.25, 0), 9) == (
        b"AT*PCMD_MAG=9,1,1056964608,-1090519040,0,0,1048576000,0\r"
    )
    assert encode_command(Ftrim(), 3) == b"AT*FTRIM=3\r"
    assert encode_command(Calib(0), 4) == b"AT*CALIB=4,0\r"
    assert encode_command(Ctrl(5), 5) == b"AT*CTRL=5,5,0\r"
    assert encode_command(Ctrl(4, 0), 6) == b"AT*CTRL=6,4,0\r"
    assert encode_command(Comwdg(), 7) == b"AT*COMWDG=7\r"
    assert encode_command(Config("general:navdata_demo", "TRUE"), 8) == (
        b'AT*CONFIG=8,"general:navdata_demo","TRUE"\r'
    )
    assert encode_command(Config("leds:leds_anim", "9,1073741824,3"), 10) == (
        b'AT*CONFIG=10,"leds:leds_anim","9,1073741824,3"\r'
    )
    assert encode_command(ConfigIds("0a1b2c3d", "00000000", "ffffffff"), 11) == (
        b'AT*CONFIG_IDS=11,"0a1b2c3d","00000000","ffffffff"\r'
    )


def test_config_value_text_forms():
    assert config_value_text(True) == "TRUE"
    assert config_value_text(False) == "FALSE"
    assert config_value_text(65537) == "65537"
    assert config_value_text(0.25) == "0.25"
    with pytest.raises(ConfigValueError):
        config_value_text(float("inf"))


def test_sequence_counter_starts_at_one_and_counts_commands_not_datagrams():
    encoder = AtEncoder()
    tick1 = encoder.encode_batch([Ref.land(), Pcmd.hover()])
    tick2 = encoder.encode_batch([Ref.land(), Pcmd.hover()])
    assert len(tick1) == len(tick2) == 1  # one datagram per tick
    seqs = [f.seq for d in tick1 + tick2 for f in parse_at_datagram(d).frames]
    assert seqs == [1, 2, 3, 4]  # argus asserts this for two ticks
    assert tick1[0] == b"AT*REF=1,290717696\rAT*PCMD=2,0,0,0,0,0\r"
    encoder.reset()
    assert encoder.encode(Comwdg()) == b"AT*COMWDG=1\r"


@pytest.mark.parametrize(
    "value",
    ['TRUE"', "TRUE\r", "TRUE\n", 'TRUE"\rAT*REF=1,290718208\r', "caf\u00e9", "a\x00b", "tab\t"],
)
def test_config_value_with_quote_cr_lf_or_control_char_is_refused(value):
    encoder = AtEncoder()
    with pytest.raises(ConfigValueError) as info:
        encoder.encode(Config("general:navdata_demo", value))
    assert isinstance(info.value, BridgeProtocolError)
    assert info.value.reason == "forbidden_character"
    # A refused command consumes no sequence number.
    assert encoder.next_seq == 1


def test_refused_command_in_a_batch_encodes_nothing():
    encoder = AtEncoder()
    with pytest.raises(ConfigValueError):
        encoder.encode_batch([Ref.land(), Config("a:b", 'x"'), Pcmd.hover()])
    assert encoder.next_seq == 1


@pytest.mark.parametrize("key", ["navdata_demo", "General:x", 'a:b"', "a:b,c", ""])
def test_malformed_config_key_is_refused(key):
    with pytest.raises(ConfigValueError):
        encode_command(Config(key, "1"), 1)


def test_config_ids_must_be_8_hex_digits():
    with pytest.raises(ConfigValueError) as info:
        encode_command(ConfigIds("1234567", "00000000", "00000000"), 1)
    assert info.value.reason == "bad_id"


@pytest.mark.parametrize("bad", [1.5, -1.01, float("nan"), float("inf")])
def test_pcmd_values_outside_unit_range_or_non_finite_are_refused(bad):
    with pytest.raises(AtCommandError):
        encode_command(Pcmd(1, bad, 0, 0, 0), 1)


def test_batching_never_exceeds_1024_bytes_and_never_splits_a_command():
    encoder = AtEncoder()
    commands = [Config(f"custom:key_{i}", "x" * (i % 90)) for i in range(200)]
    datagrams = encoder.encode_batch(commands)
    assert len(datagrams) > 1
    assert all(len(d) <= MAX_DATAGRAM_BYTES for d in datagrams)
    assert all(d.endswith(b"\r") for d in datagrams)
    parsed = [f for d in datagrams for f in parse_at_datagram(d).frames]
    assert [f.seq for f in parsed] == list(range(1, 201))
    assert [f.command for f in parsed] == commands
    # Greedy: a datagram is closed only when the next command would not fit.
    for first, nxt in zip(datagrams, datagrams[1:]):
        next_len = len(nxt.split(b"\r")[0]) + 1
        assert len(first) + next_len > MAX_DATAGRAM_BYTES


def test_single_command_longer_than_a_datagram_is_refused():
    with pytest.raises(AtCommandError) as info:
        encode_command(Config("custom:k", "x" * 1100), 1)
    assert info.value.reason == "too_long"


def test_parser_accepts_cr_lf_and_crlf_and_skips_malformed_commands():
    data = (
        b"AT*REF=1,290718208\r"
        b"AT*PCMD=2,1,-1085485875,0,0,0\n"
        b"AT*GARBAGE\r\n"
        b"AT*CONFIG=3,\"leds:leds_anim\",\"9,1073741824,3\"\r\n"
        b"AT*CTRL=4,5\r"  # wrong arity
        b"AT*LED=5,1,1073741824,3\r"
    )
    result = parse_at_datagram(data)
    assert [f.seq for f in result.frames] == [1, 2, 3, 5]
    assert result.frames[0].command == Ref(290718208)
    pcmd = result.frames[1].command
    assert isinstance(pcmd, Pcmd) and pcmd.flag == 1
    assert pcmd.roll == pytest.approx(-0.8, abs=1e-7)
    assert result.frames[2].command == Config("leds:leds_anim", "9,1073741824,3")
    assert result.frames[3].command == UnknownAt("LED", ("1", "1073741824", "3"))
    assert sorted(e.reason for e in result.errors) == ["bad_syntax", "wrong_arity"]


def test_parser_reports_unterminated_tail_and_rejects_long_datagrams():
    result = parse_at_datagram(b"AT*REF=1,0\rAT*REF=2,29071")
    assert [f.seq for f in result.frames] == [1]
    assert [e.reason for e in result.errors] == ["unterminated"]
    with pytest.raises(AtCommandError) as info:
        parse_at_datagram(b"AT*COMWDG=1\r" * 100)
    assert info.value.reason == "too_long"


@pytest.mark.parametrize(
    ("line", "reason"),
    [
        (b"AT*REF=-1,0", "bad_sequence"),
        (b"AT*REF=x,0", "bad_argument"),
        (b"AT*REF=1,99999999999", "out_of_range"),
        (b"AT*CONFIG=1,general:navdata_demo,TRUE", "bad_argument"),
        (b"AT*PCMD=1,1,0,0,0", "wrong_arity"),
        (b"AT*REF=1,\"0\"", "bad_argument"),
        (b"AT*REF=1,0,", "bad_argument"),
        (b"at*ref=1,0", "bad_syntax"),
        (b"AT*REF=1,\xff", "non_ascii"),
    ],
)
def test_parser_malformed_commands_give_typed_reasons(line, reason):
    with pytest.raises(AtCommandError) as info:
        parse_at_command(line)
    assert info.value.reason == reason


def test_sequence_filter_drone_rules():
    f = AtSequenceFilter(reset_after_s=2.0)
    assert f.accept(0, 0.0)  # first command (node starts at 0)
    assert f.accept(5, 0.01)
    assert not f.accept(5, 0.02)  # not greater
    assert not f.accept(3, 0.03)  # old
    assert f.accept(6, 0.04)
    assert f.accept(1, 0.05)  # reset
    assert f.accept(2, 0.06)
    assert not f.accept(2, 0.07)
    assert f.accept(2, 2.2)  # > 2 s silence: anything accepted
    assert f.last_seq == 2
    assert (f.accepted, f.rejected) == (6, 3)
    frames = [AtFrame(3, Comwdg()), AtFrame(2, Comwdg()), AtFrame(4, Comwdg())]
    assert [x.seq for x in f.filter(frames, 2.3)] == [3, 4]


_fraction = st.floats(-1.0, 1.0, width=32).map(lambda v: 0.0 if v == 0 else v)
_printable = st.characters(min_codepoint=0x20, max_codepoint=0x7E, blacklist_characters='"')
_text = st.text(alphabet=_printable, max_size=40)
_commands = st.one_of(
    st.builds(Ref, st.integers(0, 2**32 - 1)),
    st.builds(Pcmd, st.integers(0, 7), _fraction, _fraction, _fraction, _fraction),
    st.builds(PcmdMag, st.integers(0, 7), *[_fraction] * 6),
    st.just(Ftrim()),
    st.builds(Calib, st.integers(-(2**31), 2**31 - 1)),
    st.builds(Config, st.from_regex(r"[a-z0-9_]{1,10}:[a-z0-9_]{1,10}", fullmatch=True), _text),
    st.builds(
        ConfigIds, *[st.from_regex(r"[0-9a-f]{8}", fullmatch=True) for _ in range(3)]
    ),
    st.builds(Ctrl, st.integers(0, 6), st.integers(0, 5)),
    st.just(Comwdg()),
)


@settings(max_examples=300, deadline=None)
@given(st.lists(_commands, max_size=40), st.integers(1, 2**31 - 1000))
def test_parse_inverts_encode_for_every_command(commands, first):
    encoder = AtEncoder(first)
    datagrams = encoder.encode_batch(commands)
    assert all(len(d) <= MAX_DATAGRAM_BYTES for d in datagrams)
    frames = []
    for d in datagrams:
        result = parse_at_datagram(d)
        assert result.errors == ()
        frames.extend(result.frames)
    assert [f.command for f in frames] == commands
    assert [f.seq for f in frames] == list(range(first, first + len(commands)))


def test_one_counter_shared_by_threads_gives_unique_consecutive_numbers():
    import threading

    encoder = AtEncoder()
    out: list[bytes] = []
    lock = threading.Lock()

    def send():
        for _ in range(200):
            datagram = encoder.encode(Pcmd.hover())
            with lock:
                out.append(datagram)

    threads = [threading.Thread(target=send) for _ in range(4)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    seqs = sorted(parse_at_datagram(d).frames[0].seq for d in out)
    assert seqs == list(range(1, 801))
