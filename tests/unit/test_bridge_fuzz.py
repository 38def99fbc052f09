"""Fuzz: over 100 000 generated and mutated inputs to the navdata decoder, the
AT parser and the PaVE parsers; only the codecs' typed errors may escape.

Deterministic (fixed seed), no timing assertion (speed: bench_codecs.run()).
"""

from __future__ import annotations

import struct

import numpy as np
import pytest

from ardrone_bridge import navdata as nd
from ardrone_bridge.at_commands import (
    AtEncoder,
    Calib,
    Comwdg,
    Config,
    ConfigIds,
    Ctrl,
    Ftrim,
    Pcmd,
    PcmdMag,
    Ref,
    parse_at_datagram,
)
from ardrone_bridge.errors import AtCommandError, NavdataError, PaveError
from ardrone_bridge.pave import (
    FRAME_TYPE_IDR,
    FRAME_TYPE_P,
    PaveStreamParser,
    build_pave_frame,
    parse_pave_header,
)

NAVDATA_REASONS = {
    "truncated", "bad_magic", "bad_option_size", "option_overrun", "missing_checksum",
    "bad_checksum_option", "trailing_data", "bad_checksum", "too_many_options",
}
AT_DATAGRAM_REASONS = {"too_long"}
AT_COMMAND_REASONS = {
    "bad_syntax", "non_ascii", "bad_sequence", "bad_argument", "wrong_arity", "out_of_range",
    "unterminated",
}
PAVE_REASONS = {"truncated", "bad_signature", "bad_header_size", "payload_too_large"}


def _navdata_seeds(rng: np.random.Generator) -> list[bytes]:
    seeds = [bytes.fromhex("88776655100c804f0100000000000000ffff0800a6020000")]
    demo = nd.DemoOption(ctrl_state=0x30000, vbat_flying_percentage=80, theta=1.0, altitude=900)
    seeds.append(nd.encode_navdata(nd.NavdataPacket(
        nd.DroneState.from_word(0x0F800494), 1000, 1, (demo, nd.VisionDetectOption()))))
    full = tuple(cls() for cls in nd.OPTION_CLASSES if cls is not nd.Zimmu3000Option)
    seeds.append(nd.encode_navdata(nd.NavdataPacket(nd.DroneState(), 7, 0, full)))
    seeds.append(nd.encode_navdata(nd.NavdataPacket(
        options=(nd.RawOption(99, bytes(rng.integers(0, 256, 30, dtype=np.uint8))),
                 nd.MagnetoOption(), nd.PressureRawOption()))))
    return seeds


def _mutate(data: bytes, rng: np.random.Generator) -> bytes:
    b = bytearray(data)
    kind = int(rng.integers(0, 6))
    if kind == 0 and b:  # flip a few bytes
        for _ in range(int(rng.integers(1, 9))):
            b[int(rng.integers(0, len(b)))] = int(rng.integers(0, 256))
    elif kind == 1:  # truncate
        del b[int(rng.integers(0, len(b) + 1)) :]
    elif kind == 2:  # insert random bytes
        pos = int(rng.integers(0, len(b) + 1))
        b[pos:pos] = bytes(rng.integers(0, 256, int(rng.integers(1, 12)), dtype=np.uint8))
    elif kind == 3 and len(b) > 20:  # overwrite a uint16 (often a size field)
        pos = int(rng.integers(16, len(b) - 2))
        value = rng.choice([0, 1, 3, 4, 8, 0xFFFF, rng.integers(0, 65536)])
        struct.pack_into("<H", b, pos, int(value))
    elif kind == 4:  # delete a slice
        a = int(rng.integers(0, len(b) + 1))
        del b[a : a + int(rng.integers(1, 40))]
    else:  # duplicate a slice
        a = int(rng.integers(0, len(b) + 1))
        b[a:a] = b[a : a + int(rng.integers(1, 60))]
    return bytes(b)


def _fix_navdata_checksum(data: bytes) -> bytes:
    """Recompute the checksum so mutations reach the option walker."""
    if len(data) >= 24 and data[-8:-4] == b"\xff\xff\x08\x00":
        return data[:-4] + struct.pack("<I", sum(data[:-8]) & 0xFFFFFFFF)
    return data


def _at_seeds() -> list[bytes]:
    enc = AtEncoder()
    commands = [
        Ref.takeoff(), Pcmd(1, 0.1, -0.2, 0.3, -0.4), PcmdMag(5, 0, 0, 0, 0, 0.5, 0.1), Ftrim(),
        Calib(0), Config("leds:leds_anim", "9,1073741824,3"), ConfigIds(), Ctrl(5), Comwdg(),
    ]
    return enc.encode_batch(commands) + [b"AT*REF=1,0\rAT*PCMD=2,0,0,0,0,0\r"]


def _pave_seeds() -> list[bytes]:
    frames = []
    for i in range(6):
        payload = b"\x00\x00\x00\x01\x67\x42\x80\x1e" + bytes(range(i, i + 20)) if i % 3 == 0 \
            else b"\x00\x00\x00\x01\x61" + bytes(30 + i)
        frames.append(build_pave_frame(
            payload, frame_number=i, timestamp_ms=33 * i,
            frame_type=FRAME_TYPE_IDR if i % 3 == 0 else FRAME_TYPE_P,
            header_size=64 if i % 2 else 68))
    return frames


def test_fuzz_no_untyped_exception_escapes():
    rng = np.random.default_rng(20260514)
    nav_seeds = _navdata_seeds(rng)
    at_seeds = _at_seeds()
    pave_seeds = _pave_seeds()
    pave_stream = b"".join(pave_seeds)
    counts = {"navdata": 0, "at": 0, "pave_header": 0, "pave_stream": 0}
    seen: dict[str, set[str]] = {"navdata": set(), "at": set(), "pave": set()}

    # --- navdata: 60 000 inputs (mutated seeds, half with a fixed checksum, and random bytes)
    for i in range(60_000):
        if i % 10 == 9:
            n = int(rng.integers(0, 300))
            data = bytes(rng.integers(0, 256, n, dtype=np.uint8))
            if i % 20 == 19:
                data = b"\x88\x77\x66\x55" + data
        else:
            data = nav_seeds[i % len(nav_seeds)]
            for _ in range(int(rng.integers(1, 4))):
                data = _mutate(data, rng)
            if i % 2:
                data = _fix_navdata_checksum(data)
        try:
            packet = nd.decode_navdata(data)
            assert isinstance(packet, nd.NavdataPacket)
        except NavdataError as error:
            assert error.reason in NAVDATA_REASONS, error
            seen["navdata"].add(error.reason)
        counts["navdata"] += 1

    # --- AT datagrams: 30 000 inputs
    for i in range(30_000):
        if i % 10 == 9:
            alphabet = np.frombuffer(b'AT*REFPCMD=,"-0123456789\r\n', dtype=np.uint8)
            data = bytes(rng.choice(alphabet, int(rng.integers(0, 200))))
        else:
            data = at_seeds[i % len(at_seeds)]
            for _ in range(int(rng.integers(1, 4))):
                data = _mutate(data, rng)
        try:
            result = parse_at_datagram(data)
        except AtCommandError as error:
            assert error.reason in AT_DATAGRAM_REASONS, error
        else:
            for error in result.errors:
                assert isinstance(error, AtCommandError), error
                assert error.reason in AT_COMMAND_REASONS, error
                seen["at"].add(error.reason)
        counts["at"] += 1

    # --- PaVE headers: 8 000 inputs
    for i in range(8_000):
        data = _mutate(pave_seeds[i % len(pave_seeds)], rng)
        try:
            parse_pave_header(data)
        except PaveError as error:
            assert error.reason in PAVE_REASONS, error
            seen["pave"].add(error.reason)
        counts["pave_header"] += 1

    # --- PaVE streams: 2 500 mutated streams fed in random chunks (never raises)
    for _ in range(2_500):
        data = pave_stream
        for _ in range(int(rng.integers(1, 6))):
            data = _mutate(data, rng)
        parser = PaveStreamParser(max_payload=4096)
        pos = 0
        while pos < len(data):
            n = int(rng.integers(1, 400))
            for frame in parser.feed(data[pos : pos + n]):
                assert len(frame.payload) == frame.header.payload_size
            pos += n
        counts["pave_stream"] += 1

    assert sum(counts.values()) >= 100_000
    # The generator reaches the deep error paths, not only the magic check.
    assert {"bad_checksum", "bad_option_size", "option_overrun", "truncated", "bad_magic",
            "missing_checksum"} <= seen["navdata"]
    assert {"bad_argument", "wrong_arity", "bad_syntax"} <= seen["at"]
    assert {"bad_signature", "bad_header_size"} <= seen["pave"]


@pytest.mark.parametrize("size", [0, 1, 3, 4, 7, 8, 23, 24, 25])
def test_tiny_and_boundary_navdata_sizes(size):
    data = bytes.fromhex("88776655100c804f0100000000000000ffff0800a6020000")
    data = (data * 2)[:size]
    try:
        nd.decode_navdata(data)
    except NavdataError as error:
        assert error.reason in NAVDATA_REASONS


def test_benchmark_reports_median_and_max_per_input_class():
    from bench.codecs import run

    result = run(repeat=1)
    assert {"navdata_demo_500B", "navdata_mutated", "at_tick", "pave_header",
            "pave_stream_chunk_1460B", "h264_decode_640x360"} <= set(result)
    for summary in result.values():
        assert summary["n"] >= 1
        assert 0.0 <= summary["median_ms"] <= summary["max_ms"]
