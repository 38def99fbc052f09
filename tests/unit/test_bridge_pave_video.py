"""PaVE framing (golden headers from the reference offsets, resync, IDR
gating) and H.264 encode/decode with PyAV in the drone's stream format."""

from __future__ import annotations

import struct

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from ardrone_bridge.errors import PaveError, VideoError
from ardrone_bridge.pave import (
    FRAME_TYPE_IDR,
    FRAME_TYPE_P,
    PaveHeader,
    PaveStreamParser,
    build_pave_frame,
    encode_pave_header,
    parse_pave_header,
)
from ardrone_bridge.video import (
    ArdroneVideoDecoder,
    H264Decoder,
    H264Encoder,
    PaveVideoEncoder,
    split_annexb,
)


def _golden_header(header_size=64, payload_size=1000, frame_type=1, frame_number=77,
                   timestamp=123456, control=0) -> bytes:
    """Header written field by field at the offsets of reference §5."""
    b = bytearray(header_size)
    b[0:4] = b"PaVE"
    struct.pack_into("<B", b, 4, 2)  # version
    struct.pack_into("<B", b, 5, 4)  # codec H.264
    struct.pack_into("<H", b, 6, header_size)
    struct.pack_into("<I", b, 8, payload_size)
    struct.pack_into("<HHHH", b, 12, 640, 368, 640, 360)
    struct.pack_into("<I", b, 20, frame_number)
    struct.pack_into("<I", b, 24, timestamp)
    struct.pack_into("<BBBB", b, 28, 1, 0, frame_type, control)
    struct.pack_into("<II", b, 32, 555555, 0)  # stream byte position lw/uw
    struct.pack_into("<H", b, 40, 5)  # stream_id
    struct.pack_into("<BBBB", b, 42, 1, 0, 14, 10)  # slices, SPS/PPS sizes
    struct.pack_into("<I", b, 48, payload_size)  # advertised_size
    if header_size == 68:
        struct.pack_into("<Ifff", b, 52, 2, 0.1, -0.2, 0.3)  # undocumented tail
    return bytes(b)


@pytest.mark.parametrize("header_size", [64, 68])
def test_golden_header_fields_at_reference_offsets(header_size):
    data = _golden_header(header_size)
    h = parse_pave_header(data + b"\x00\x00\x00\x01")
    assert h.header_size == header_size
    assert (h.version, h.video_codec, h.payload_size) == (2, 4, 1000)
    assert (h.encoded_stream_width, h.encoded_stream_height) == (640, 368)
    assert (h.display_width, h.display_height) == (640, 360)
    assert (h.frame_number, h.timestamp_ms) == (77, 123456)
    assert (h.total_chunks, h.chunk_index, h.frame_type, h.control) == (1, 0, 1, 0)
    assert h.is_idr and not h.is_advertisement
    assert (h.stream_byte_position_lw, h.stream_byte_position_uw, h.stream_id) == (555555, 0, 5)
    assert (h.total_slices, h.slice_index, h.header1_size, h.header2_size) == (1, 0, 14, 10)
    assert h.advertised_size == 1000
    assert encode_pave_header(h) == data


@pytest.mark.parametrize(
    ("data", "reason"),
    [
        (b"PaV", "truncated"),
        (b"PaVX" + bytes(60), "bad_signature"),
        (_golden_header()[:40], "truncated"),
        (_golden_header()[:6] + struct.pack("<H", 20) + _golden_header()[8:], "bad_header_size"),
        (_golden_header(payload_size=0xFFFFFFFF), "payload_too_large"),
        ("PaVE", "not_bytes"),
    ],
)
def test_bad_headers_give_typed_reasons(data, reason):
    with pytest.raises(PaveError) as info:
        parse_pave_header(data)
    assert info.value.reason == reason


@settings(max_examples=200, deadline=None)
@given(
    st.integers(0, 2**32 - 1), st.integers(0, 2**32 - 1), st.integers(0, 4),
    st.integers(0, 255), st.binary(min_size=12, max_size=40), st.integers(0, 2**20),
)
def test_header_parse_inverts_encode(frame_number, ts, ftype, control, tail, size):
    h = PaveHeader(payload_size=size, frame_number=frame_number, timestamp_ms=ts,
                   frame_type=ftype, control=control, reserved_tail=tail)
    assert parse_pave_header(encode_pave_header(h)) == h


def _frame(i, payload=None, header_size=64):
    if payload is None:
        payload = bytes([0, 0, 0, 1, 0x61]) + bytes([i % 256]) * (50 + i)
    ftype = FRAME_TYPE_IDR if i % 15 == 0 else FRAME_TYPE_P
    return build_pave_frame(payload, frame_number=i, timestamp_ms=33 * i, frame_type=ftype,
                            header_size=header_size)


def test_stream_parser_handles_arbitrary_chunking_and_both_header_sizes():
    stream = b"".join(_frame(i, header_size=64 if i % 2 else 68) for i in range(30))
    rng = np.random.default_rng(5)
    parser = PaveStreamParser()
    frames = []
    pos = 0
    while pos < len(stream):
        n = int(rng.integers(1, 200))
        frames += parser.feed(stream[pos : pos + n])
        pos += n
    assert [f.header.frame_number for f in frames] == list(range(30))
    assert frames[3].payload == bytes([0, 0, 0, 1, 0x61]) + bytes([3]) * 53
    assert [f.header.timestamp_ms for f in frames][:3] == [0, 33, 66]
    assert parser.counters.get("pave.resync_bytes") == 0


def test_stream_starting_mid_frame_resyncs_and_waits_for_the_first_idr():
    stream = b"".join(_frame(i) for i in range(5, 35))  # frames 5..34, IDR at 15 and 30
    start = len(_frame(5)) // 2  # connect in the middle of frame 5
    parser = PaveStreamParser()
    frames = parser.feed(stream[start:])
    assert frames[0].header.frame_number == 15 and frames[0].header.is_idr
    assert [f.header.frame_number for f in frames] == list(range(15, 35))
    assert parser.counters.get("pave.dropped_before_idr") == 9  # frames 6..14
    assert parser.counters.get("pave.resync_bytes") == len(_frame(5)) - start


def test_damaged_header_resyncs_on_next_signature_and_waits_for_idr_again():
    frames_bytes = [_frame(i) for i in range(0, 20)]
    bad = bytearray(frames_bytes[3])
    struct.pack_into("<I", bad, 8, 0x7FFFFFFF)  # announces a huge payload
    frames_bytes[3] = bytes(bad)
    parser = PaveStreamParser()
    out = parser.feed(b"".join(frames_bytes))
    numbers = [f.header.frame_number for f in out]
    assert numbers == [0, 1, 2, 15, 16, 17, 18, 19]
    assert parser.counters.get("pave.payload_too_large") == 1
    assert parser.counters.get("pave.resync_bytes") > 0


def test_advertisement_frames_carry_no_payload_and_are_skipped():
    adv = bytearray(_golden_header(payload_size=5000, control=1))
    stream = _frame(0) + bytes(adv) + _frame(1)
    parser = PaveStreamParser()
    assert [f.header.frame_number for f in parser.feed(stream)] == [0, 1]
    assert parser.counters.get("pave.advertisement") == 1


def test_parser_never_raises_on_non_bytes():
    parser = PaveStreamParser()
    assert parser.feed("PaVE") == []  # type: ignore[arg-type]
    assert parser.counters.get("pave.not_bytes") == 1


def _test_image(i: int) -> np.ndarray:
    img = np.zeros((360, 640, 3), np.uint8)
    img[:, :, 1] = 60
    x = (i * 12) % 560
    img[100:200, x : x + 80] = (0, 0, 255)  # red block moving right
    return img


@pytest.fixture(scope="module")
def encoded_stream():
    enc = PaveVideoEncoder(header_size=64)
    frames = []
    for i in range(31):
        frames += enc.encode(_test_image(i), timestamp_ms=1000 + 33 * i)
    return frames


def test_encoder_produces_the_drone_stream_format(encoded_stream):
    assert len(encoded_stream) == 31
    headers = [parse_pave_header(f) for f in encoded_stream]
    assert [h.frame_type for h in headers] == [
        FRAME_TYPE_IDR if i % 15 == 0 else FRAME_TYPE_P for i in range(31)
    ]
    assert [h.frame_number for h in headers] == list(range(31))
    assert headers[0].display_height == 360 and headers[0].encoded_stream_height == 368
    for f, h in zip(encoded_stream, headers):
        payload = f[h.header_size :]
        assert len(payload) == h.payload_size == h.advertised_size
        nal_types = [n[n.index(b"\x00\x00\x01") + 3] & 0x1F for n in split_annexb(payload)]
        if h.is_idr:
            assert payload.startswith(b"\x00\x00\x00\x01\x67\x42")  # SPS, Baseline (66)
            assert nal_types == [7, 8, 5]  # SPS, PPS, IDR slice; no SEI
            sps, pps = split_annexb(payload)[:2]
            assert (h.header1_size, h.header2_size) == (len(sps), len(pps))
        else:
            assert nal_types == [1]
    positions = [h.stream_byte_position_lw for h in headers]
    assert positions[1] == headers[0].payload_size


def test_decoder_reproduces_images_with_pave_timestamps(encoded_stream):
    dec = ArdroneVideoDecoder()
    out = []
    stream = b"".join(encoded_stream)
    for k in range(0, len(stream), 1400):  # TCP-sized chunks
        out += dec.feed(stream[k : k + 1400])
    assert [f.frame_number for f in out] == list(range(31))
    assert [f.timestamp_ms for f in out] == [1000 + 33 * i for i in range(31)]
    img = out[20].image
    assert img.shape == (360, 640, 3) and img.dtype == np.uint8
    err = np.abs(img.astype(int) - _test_image(20).astype(int)).mean()
    assert err < 6.0
    # The red block is where it was drawn (BGR: red channel high, blue low).
    x = 20 * 12 % 560
    assert img[150, x + 40, 2] > 200 and img[150, x + 40, 0] < 60
    assert dec.counters.get("video.ok") == 31


def test_decoder_started_mid_stream_waits_for_idr(encoded_stream):
    dec = ArdroneVideoDecoder()
    stream = b"".join(encoded_stream[3:])
    out = dec.feed(stream[100:])
    assert [f.frame_number for f in out] == list(range(15, 31))


def test_h264_decoder_raises_typed_error_on_garbage():
    dec = H264Decoder()
    with pytest.raises(VideoError) as info:
        for _ in range(3):
            dec.decode(b"\x00\x00\x00\x01\x65" + b"\xff\x13" * 50)
    assert info.value.reason == "decode_failed"


def test_stream_decoder_counts_undecodable_frames_without_raising():
    dec = ArdroneVideoDecoder()
    junk = build_pave_frame(b"\x00\x00\x00\x01\x65" + b"\xff" * 64, frame_number=0,
                            timestamp_ms=0, frame_type=FRAME_TYPE_IDR)
    assert dec.feed(junk * 3) == []
    snapshot = dec.counters.snapshot()
    assert snapshot.get("video.decode_failed", 0) + snapshot.get("video.no_picture", 0) == 3


def test_encoder_refuses_wrong_image_shape():
    enc = H264Encoder()
    with pytest.raises(VideoError) as info:
        enc.encode(np.zeros((100, 100, 3), np.uint8))
    assert info.value.reason == "bad_image"
