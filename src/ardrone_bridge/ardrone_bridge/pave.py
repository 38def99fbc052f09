"""PaVE ("Parrot Video Encapsulation") framing of the AR.Drone 2.0 video stream.

The live video (TCP 5555) is a byte stream of ``PaVE header + payload``
repeated; each payload is one H.264 access unit in Annex-B form. Header
(little-endian, SDK ``video_encapsulation.h`` version 2; reference §5):

==== ========= ==============================================================
off  type      field
==== ========= ==============================================================
0    char[4]   signature ``PaVE``
4    uint8     version (2)
5    uint8     video_codec (4 = H.264)
6    uint16    header_size: 64, 68 on newer firmware; always skip this many
8    uint32    payload_size
12   uint16    encoded_stream_width, 14 encoded_stream_height (640 × 368)
16   uint16    display_width, 18 display_height (640 × 360)
20   uint32    frame_number
24   uint32    timestamp [ms]
28   uint8     total_chunks, 29 chunk_index, 30 frame_type (1 IDR, 2 I, 3 P),
               31 control (bit0 advertisement, bit1 last frame)
32   uint32    stream_byte_position_lw, 36 stream_byte_position_uw
40   uint16    stream_id
42   uint8     total_slices, 43 slice_index, 44 header1_size (SPS),
               45 header2_size (PPS)
46   uint8[2]  reserved
48   uint32    advertised_size
52   ...       reserved up to header_size (12 bytes, or 16 in 68-byte headers)
==== ========= ==============================================================

:func:`parse_pave_header` and :func:`encode_pave_header` are exact inverses
(the reserved bytes are kept). :class:`PaveStreamParser` is fed arbitrary TCP
chunks, resynchronises on the ``PaVE`` signature when the connection starts
mid-frame (or after a damaged header), drops frames until the first IDR, and
never raises: damage is counted in its :class:`~ardrone_bridge.errors.DecodeCounters`.
After any loss of bytes (resync) it waits for the next IDR again, because P
frames referencing a lost frame decode into smeared images that the marker
detector downstream could misread.
"""

from __future__ import annotations

import struct
from dataclasses import dataclass, field

from .errors import DecodeCounters, PaveError

__all__ = [
    "PAVE_SIGNATURE",
    "PAVE_HEADER_SIZE",
    "PAVE_HEADER_SIZE_68",
    "MAX_HEADER_SIZE",
    "DEFAULT_MAX_PAYLOAD",
    "CODEC_H264",
    "FRAME_TYPE_UNKNOWN",
    "FRAME_TYPE_IDR",
    "FRAME_TYPE_I",
    "FRAME_TYPE_P",
    "FRAME_TYPE_HEADERS",
    "CONTROL_ADVERTISEMENT",
    "CONTROL_LAST_FRAME",
    "PaveHeader",
    "PaveFrame",
    "parse_pave_header",
    "encode_pave_header",
    "build_pave_frame",
    "PaveStreamParser",
]

PAVE_SIGNATURE = b"PaVE"
PAVE_HEADER_SIZE = 64
PAVE_HEADER_SIZE_68 = 68
#: larger declared header sizes are treated as damage (resync).
MAX_HEADER_SIZE = 256
#: A 720p IDR is well under 200 KB; 2 MiB bounds memory on a corrupt size.
DEFAULT_MAX_PAYLOAD = 2 * 1024 * 1024

CODEC_H264 = 4
FRAME_TYPE_UNKNOWN = 0
FRAME_TYPE_IDR = 1
FRAME_TYPE_I = 2
FRAME_TYPE_P = 3
FRAME_TYPE_HEADERS = 4
CONTROL_ADVERTISEMENT = 1
CONTROL_LAST_FRAME = 2

_FIXED = struct.Struct("<4sBBHIHHHHIIBBBBIIHBBBB2sI")
assert _FIXED.size == 52


@dataclass(frozen=True)
class PaveHeader:
    """A PaVE header; field meaning in the module docstring.

    ``reserved_tail`` holds the bytes from offset 52 to ``header_size`` (its
    length defines ``header_size``: 12 → 64-byte header, 16 → 68-byte header).
    """

    payload_size: int = 0
    frame_number: int = 0
    timestamp_ms: int = 0
    frame_type: int = FRAME_TYPE_P
    version: int = 2
    video_codec: int = CODEC_H264
    encoded_stream_width: int = 640
    encoded_stream_height: int = 368
    display_width: int = 640
    display_height: int = 360
    total_chunks: int = 1
    chunk_index: int = 0
    control: int = 0
    stream_byte_position_lw: int = 0
    stream_byte_position_uw: int = 0
    stream_id: int = 1
    total_slices: int = 1
    slice_index: int = 0
    header1_size: int = 0
    header2_size: int = 0
    reserved1: bytes = b"\x00\x00"
    advertised_size: int = 0
    reserved_tail: bytes = bytes(12)

    @property
    def header_size(self) -> int:
        """Total header length [bytes]."""
        return 52 + len(self.reserved_tail)

    @property
    def is_idr(self) -> bool:
        return self.frame_type == FRAME_TYPE_IDR

    @property
    def is_advertisement(self) -> bool:
        """Control bit 0: no payload here (the frame comes on another socket)."""
        return bool(self.control & CONTROL_ADVERTISEMENT)


@dataclass(frozen=True)
class PaveFrame:
    """One complete PaVE unit: header and its payload (an H.264 access unit)."""

    header: PaveHeader
    payload: bytes


def parse_pave_header(
    data: bytes | bytearray | memoryview, max_payload: int = DEFAULT_MAX_PAYLOAD
) -> PaveHeader:
    """Parse the PaVE header at the start of ``data``.

    Args:
        data: at least ``header_size`` bytes starting with ``PaVE``.
        max_payload: larger announced payloads are refused [bytes].
    Raises:
        PaveError: ``not_bytes``, ``truncated``, ``bad_signature``,
            ``bad_header_size``, ``payload_too_large``; nothing else
            (``malformed`` wraps an internal error of the parser: a bug, never
            the answer to an input).
    """
    if not isinstance(data, (bytes, bytearray, memoryview)):
        raise PaveError("not_bytes", f"expected bytes, got {type(data).__name__}")
    try:
        return _parse_header(bytes(data[:MAX_HEADER_SIZE]), max_payload)
    except PaveError:
        raise
    except (struct.error, ValueError, TypeError, IndexError) as exc:
        raise PaveError("malformed", f"{type(exc).__name__}: {exc}") from exc


def _parse_header(data: bytes, max_payload: int) -> PaveHeader:
    if len(data) < 8:
        raise PaveError("truncated", f"{len(data)} bytes < 8")
    if data[:4] != PAVE_SIGNATURE:
        raise PaveError("bad_signature", f"signature {data[:4]!r} != b'PaVE'")
    header_size = struct.unpack_from("<H", data, 6)[0]
    if not PAVE_HEADER_SIZE <= header_size <= MAX_HEADER_SIZE:
        raise PaveError("bad_header_size", f"header_size {header_size} outside [64, 256]")
    if len(data) < header_size:
        raise PaveError("truncated", f"{len(data)} bytes < header_size {header_size}")
    v = _FIXED.unpack_from(data, 0)
    payload_size = v[4]
    if payload_size > max_payload:
        raise PaveError(
            "payload_too_large", f"payload_size {payload_size} > limit {max_payload}"
        )
    return PaveHeader(
        payload_size=payload_size,
        frame_number=v[9],
        timestamp_ms=v[10],
        frame_type=v[13],
        version=v[1],
        video_codec=v[2],
        encoded_stream_width=v[5],
        encoded_stream_height=v[6],
        display_width=v[7],
        display_height=v[8],
        total_chunks=v[11],
        chunk_index=v[12],
        control=v[14],
        stream_byte_position_lw=v[15],
        stream_byte_position_uw=v[16],
        stream_id=v[17],
        total_slices=v[18],
        slice_index=v[19],
        header1_size=v[20],
        header2_size=v[21],
        reserved1=v[22],
        advertised_size=v[23],
        reserved_tail=data[52:header_size],
    )


def encode_pave_header(header: PaveHeader) -> bytes:
    """Serialise ``header`` (``header_size`` bytes).

    Raises:
        PaveError: ``bad_field`` if a value does not fit its wire type or the
            header would be shorter than 64 / longer than 256 bytes.
    """
    if not PAVE_HEADER_SIZE <= header.header_size <= MAX_HEADER_SIZE:
        raise PaveError("bad_field", f"header_size {header.header_size} outside [64, 256]")
    if len(header.reserved1) != 2:
        raise PaveError("bad_field", "reserved1 must be 2 bytes")
    try:
        fixed = _FIXED.pack(
            PAVE_SIGNATURE,
            header.version,
            header.video_codec,
            header.header_size,
            header.payload_size,
            header.encoded_stream_width,
            header.encoded_stream_height,
            header.display_width,
            header.display_height,
            header.frame_number,
            header.timestamp_ms,
            header.total_chunks,
            header.chunk_index,
            header.frame_type,
            header.control,
            header.stream_byte_position_lw,
            header.stream_byte_position_uw,
            header.stream_id,
            header.total_slices,
            header.slice_index,
            header.header1_size,
            header.header2_size,
            bytes(header.reserved1),
            header.advertised_size,
        )
    except (struct.error, OverflowError, TypeError) as exc:
        raise PaveError("bad_field", f"{exc}") from exc
    return fixed + bytes(header.reserved_tail)


def _annexb_nal_sizes(payload: bytes) -> tuple[int, int]:
    """Sizes (start code included) of a leading SPS (type 7) and PPS (type 8)."""
    starts = []
    i = payload.find(b"\x00\x00\x01")
    while i >= 0:
        start = i - 1 if i > 0 and payload[i - 1] == 0 else i
        starts.append((start, i + 3))
        i = payload.find(b"\x00\x00\x01", i + 3)
    sizes = {}
    for k, (start, body) in enumerate(starts[:3]):
        if body >= len(payload):
            break
        end = starts[k + 1][0] if k + 1 < len(starts) else len(payload)
        sizes.setdefault(payload[body] & 0x1F, end - start)
    sps, pps = sizes.get(7, 0), sizes.get(8, 0)
    return (sps if sps < 256 else 0), (pps if pps < 256 else 0)


def build_pave_frame(
    payload: bytes,
    *,
    frame_number: int,
    timestamp_ms: int,
    frame_type: int,
    stream_byte_position: int = 0,
    width: int = 640,
    height: int = 360,
    header_size: int = PAVE_HEADER_SIZE,
    stream_id: int = 1,
) -> bytes:
    """Header + payload as the drone streams them (emulator side).

    Args:
        payload: one H.264 Annex-B access unit.
        frame_number: running frame index.
        timestamp_ms: capture time [ms] (uint32, wraps).
        frame_type: :data:`FRAME_TYPE_IDR` or :data:`FRAME_TYPE_P` (...).
        stream_byte_position: sum of the previous payload sizes [bytes].
        width, height: display size [px]; the coded size is rounded up to a
            multiple of 16 (640 × 360 → 640 × 368).
        header_size: 64 or 68.
        stream_id: 1 (H.264 360p).
    Raises:
        PaveError: ``bad_field`` for values that do not fit.
    """
    if header_size < PAVE_HEADER_SIZE:
        raise PaveError("bad_field", f"header_size {header_size} < 64")
    sps, pps = _annexb_nal_sizes(payload) if frame_type == FRAME_TYPE_IDR else (0, 0)
    header = PaveHeader(
        payload_size=len(payload),
        frame_number=frame_number & 0xFFFFFFFF,
        timestamp_ms=timestamp_ms & 0xFFFFFFFF,
        frame_type=frame_type,
        encoded_stream_width=(width + 15) // 16 * 16,
        encoded_stream_height=(height + 15) // 16 * 16,
        display_width=width,
        display_height=height,
        stream_byte_position_lw=stream_byte_position & 0xFFFFFFFF,
        stream_byte_position_uw=(stream_byte_position >> 32) & 0xFFFFFFFF,
        stream_id=stream_id,
        header1_size=sps,
        header2_size=pps,
        advertised_size=len(payload),
        reserved_tail=bytes(header_size - 52),
    )
    return encode_pave_header(header) + bytes(payload)


@dataclass
class PaveStreamParser:
    """Incremental PaVE parser for a TCP byte stream.

    Feed it whatever ``recv`` returned; it returns the complete frames. Never
    raises on stream content; between calls it holds at most
    ``max(max_payload, MAX_HEADER_SIZE)`` bytes (one frame's payload or header). Counted (``counters``): ``pave.ok``,
    ``pave.resync_bytes`` (bytes skipped looking for ``PaVE``), ``pave.<reason>``
    for damaged headers, ``pave.dropped_before_idr``, ``pave.advertisement``.

    Args:
        max_payload: larger announced payloads are treated as damage [bytes].
        wait_for_idr: drop frames until the first IDR (a decoder cannot start
            on a P frame), and again after every resynchronisation.
    """

    max_payload: int = DEFAULT_MAX_PAYLOAD
    wait_for_idr: bool = True
    counters: DecodeCounters = field(default_factory=DecodeCounters)
    _buffer: bytearray = field(default_factory=bytearray, repr=False)
    _pending: PaveHeader | None = field(default=None, repr=False)
    _seen_idr: bool = field(default=False, repr=False)

    @property
    def synchronised(self) -> bool:
        """True once an IDR frame has been delivered."""
        return self._seen_idr

    def reset(self) -> None:
        """Forget buffered bytes (new TCP connection): resync and wait for an IDR."""
        self._buffer.clear()
        self._pending = None
        self._seen_idr = False

    def feed(self, chunk: bytes | bytearray | memoryview) -> list[PaveFrame]:
        """Append ``chunk`` and return every frame completed by it, in order."""
        if not isinstance(chunk, (bytes, bytearray, memoryview)):
            self.counters.increment("pave.not_bytes")
            return []
        self._buffer += chunk
        frames: list[PaveFrame] = []
        buf = self._buffer
        while True:
            if self._pending is None:
                if not self._sync(buf):
                    break
                if len(buf) < 8:
                    break
                declared = struct.unpack_from("<H", buf, 6)[0]
                if PAVE_HEADER_SIZE <= declared <= MAX_HEADER_SIZE and len(buf) < declared:
                    break  # wait for the rest of the header
                try:
                    header = parse_pave_header(buf, self.max_payload)
                except PaveError as error:
                    self.counters.record(error)
                    self._seen_idr = False  # a frame was lost: P frames would smear
                    del buf[:1]  # false or damaged signature: look for the next one
                    continue
                del buf[: header.header_size]
                self._pending = header
            header = self._pending
            size = 0 if header.is_advertisement else header.payload_size
            if len(buf) < size:
                break
            payload = bytes(buf[:size])
            del buf[:size]
            self._pending = None
            if header.is_advertisement:
                self.counters.increment("pave.advertisement")
                continue
            if self.wait_for_idr and not self._seen_idr:
                if not header.is_idr:
                    self.counters.increment("pave.dropped_before_idr")
                    continue
            if header.is_idr:
                self._seen_idr = True
            self.counters.increment("pave.ok")
            frames.append(PaveFrame(header, payload))
        return frames

    def _sync(self, buf: bytearray) -> bool:
        """Drop bytes before the next ``PaVE``; keep a possible partial
        signature at the end. True if the buffer now starts with ``PaVE``."""
        index = buf.find(PAVE_SIGNATURE)
        if index == 0:
            return True
        if index > 0:
            self.counters.increment("pave.resync_bytes", index)
            self._seen_idr = False  # bytes lost: wait for a clean IDR again
            del buf[:index]
            return True
        keep = 0
        for k in (3, 2, 1):
            if len(buf) >= k and buf[-k:] == PAVE_SIGNATURE[:k]:
                keep = k
                break
        skipped = len(buf) - keep
        if skipped:
            self.counters.increment("pave.resync_bytes", skipped)
            self._seen_idr = False
            del buf[:skipped]
        return False

