"""H.264 decoding of the AR.Drone 2.0 live video, and the emulator's encoder.

Why PyAV and not OpenCV's FFmpeg: ``cv2.VideoCapture`` can only read from a
file name or URL and probes the container format itself; it cannot be fed raw
H.264 access units from memory, and its probing is unreliable on PaVE-wrapped
streams (reference §5: a synthetic stream was mis-detected and gave 0 frames).
PyAV's ``av.CodecContext.create('h264', 'r')`` takes exactly the Annex-B
payload of each PaVE frame, with no demuxer in between. For the emulator,
OpenCV's headless wheel has no H.264 encoder at all, while PyAV ships libx264.

* :class:`H264Decoder`: access unit in, BGR ``numpy`` images out
  (``uint8``, H × W × 3, display size from the SPS crop: 640 × 360).
* :class:`ArdroneVideoDecoder`: TCP chunks in, :class:`DecodedFrame` out
  (PaVE parsing + decoding; stamps from the PaVE header, since raw H.264
  carries no timing).
* :class:`H264Encoder` / :class:`PaveVideoEncoder`: the drone's stream
  format for the emulator: libx264 Baseline, no B frames, an IDR with SPS and
  PPS every 15 frames, one slice per frame, Annex-B, wrapped in PaVE.

Errors: :class:`~ardrone_bridge.errors.VideoError` from the one-shot calls;
the stream decoder never raises and counts per reason.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from fractions import Fraction

import av
import av.error
import numpy as np

from .errors import DecodeCounters, VideoError
from .pave import (
    DEFAULT_MAX_PAYLOAD,
    FRAME_TYPE_IDR,
    FRAME_TYPE_P,
    PaveFrame,
    PaveHeader,
    PaveStreamParser,
    build_pave_frame,
)

__all__ = [
    "H264Decoder",
    "DecodedFrame",
    "ArdroneVideoDecoder",
    "EncodedAccessUnit",
    "H264Encoder",
    "PaveVideoEncoder",
    "split_annexb",
]

#: NAL unit types (H.264 Table 7-1) used here.
NAL_SLICE = 1
NAL_IDR = 5
NAL_SEI = 6
NAL_SPS = 7
NAL_PPS = 8


def split_annexb(data: bytes) -> list[bytes]:
    """NAL units of an Annex-B byte string, each *with* its start code."""
    starts: list[int] = []
    i = data.find(b"\x00\x00\x01")
    while i >= 0:
        starts.append(i - 1 if i > 0 and data[i - 1] == 0 else i)
        i = data.find(b"\x00\x00\x01", i + 3)
    return [data[s : (starts[k + 1] if k + 1 < len(starts) else len(data))]
            for k, s in enumerate(starts)]


def _nal_type(nal: bytes) -> int:
    body = nal.index(b"\x00\x00\x01") + 3
    return nal[body] & 0x1F if body < len(nal) else -1


class H264Decoder:
    """Stateful H.264 decoder (one per video stream).

    Baseline streams decode with zero delay: one access unit in, one image out.
    """

    def __init__(self) -> None:
        self._ctx = av.CodecContext.create("h264", "r")

    def decode(self, access_unit: bytes) -> list[np.ndarray]:
        """Decode one Annex-B access unit.

        Returns:
            BGR images (``uint8``, H × W × 3) completed by this unit (normally
            one; none while the decoder lacks SPS/PPS).
        Raises:
            VideoError: ``decode_failed`` (FFmpeg refused the data).
        """
        try:
            frames = self._ctx.decode(av.Packet(bytes(access_unit)))
            return [frame.to_ndarray(format="bgr24") for frame in frames]
        except (av.error.FFmpegError, ValueError, TypeError, MemoryError) as exc:
            raise VideoError("decode_failed", str(exc)) from exc

    def reset(self) -> None:
        """Fresh decoder state (new connection)."""
        self._ctx = av.CodecContext.create("h264", "r")


@dataclass(frozen=True)
class DecodedFrame:
    """A decoded image with the PaVE metadata of its access unit.

    Attributes:
        image: BGR ``uint8`` array, H × W × 3 (640 × 360 on the drone).
        header: the PaVE header (``timestamp_ms`` drone clock [ms],
            ``frame_number``, ``frame_type``).
    """

    image: np.ndarray
    header: PaveHeader

    @property
    def timestamp_ms(self) -> int:
        return self.header.timestamp_ms

    @property
    def frame_number(self) -> int:
        return self.header.frame_number


@dataclass
class ArdroneVideoDecoder:
    """TCP 5555 byte stream → decoded images. Never raises on stream content.

    Counters: those of :class:`~ardrone_bridge.pave.PaveStreamParser` plus
    ``video.ok`` and ``video.decode_failed`` / ``video.no_picture``.
    """

    max_payload: int = DEFAULT_MAX_PAYLOAD
    counters: DecodeCounters = field(default_factory=DecodeCounters)

    def __post_init__(self) -> None:
        self._parser = PaveStreamParser(max_payload=self.max_payload, counters=self.counters)
        self._decoder = H264Decoder()

    def reset(self) -> None:
        """New TCP connection: drop buffered bytes, wait for an IDR, new decoder."""
        self._parser.reset()
        self._decoder.reset()

    def feed(self, chunk: bytes | bytearray | memoryview) -> list[DecodedFrame]:
        """Feed received bytes; return the images they completed, in order."""
        out: list[DecodedFrame] = []
        for frame in self._parser.feed(chunk):
            out.extend(self.decode_frame(frame))
        return out

    def decode_frame(self, frame: PaveFrame) -> list[DecodedFrame]:
        """Decode one parsed PaVE frame (never raises)."""
        try:
            images = self._decoder.decode(frame.payload)
        except VideoError as error:
            self.counters.record(error)
            return []
        if not images:
            self.counters.increment("video.no_picture")
            return []
        self.counters.increment("video.ok", len(images))
        return [DecodedFrame(image, frame.header) for image in images]


@dataclass(frozen=True)
class EncodedAccessUnit:
    """One encoded frame: Annex-B bytes and whether it is an IDR (with SPS/PPS)."""

    payload: bytes
    is_idr: bool
    index: int


class H264Encoder:
    """libx264 encoder producing the drone's stream format.

    Args:
        width, height: image size [px] (640 × 360 like the drone).
        fps: frame rate [Hz] (30).
        gop: frames between IDRs (15, as the drone).
        bitrate: target bitrate [bit/s].
    """

    def __init__(
        self,
        width: int = 640,
        height: int = 360,
        fps: int = 30,
        gop: int = 15,
        bitrate: int = 1_000_000,
    ) -> None:
        if width <= 0 or height <= 0 or width % 2 or height % 2:
            raise VideoError("bad_size", f"{width}x{height}: need positive even sizes")
        if fps <= 0 or gop <= 0:
            raise VideoError("bad_setting", f"fps={fps}, gop={gop} must be positive")
        self.width, self.height, self.fps, self.gop = width, height, fps, gop
        ctx = av.CodecContext.create("libx264", "w")
        ctx.width = width
        ctx.height = height
        ctx.pix_fmt = "yuv420p"
        ctx.time_base = Fraction(1, fps)
        ctx.framerate = Fraction(fps, 1)
        ctx.gop_size = gop
        ctx.max_b_frames = 0
        ctx.bit_rate = bitrate
        # zerolatency: no look-ahead, no frame delay (the emulator streams live);
        # repeat-headers: SPS/PPS before every IDR as the drone does; one thread
        # without sliced threads gives one slice per frame (PaVE total_slices 1).
        ctx.options = {
            "profile": "baseline",
            "preset": "ultrafast",
            "tune": "zerolatency",
            "x264-params": (
                f"keyint={gop}:min-keyint={gop}:scenecut=0:bframes=0:"
                "repeat-headers=1:sliced-threads=0:threads=1:aud=0"
            ),
        }
        self._ctx = ctx
        self._count = 0

    def encode(self, image_bgr: np.ndarray) -> list[EncodedAccessUnit]:
        """Encode one BGR ``uint8`` image (height × width × 3).

        Returns the access units produced (one per image with zerolatency).
        SEI NAL units (x264's version banner) are removed: the drone sends
        SPS, PPS, IDR slice only.

        Raises:
            VideoError: ``bad_image`` (shape/dtype), ``encode_failed``.
        """
        image = np.asarray(image_bgr)
        if image.dtype != np.uint8 or image.shape != (self.height, self.width, 3):
            raise VideoError(
                "bad_image",
                f"expected uint8 {(self.height, self.width, 3)}, got {image.dtype} {image.shape}",
            )
        try:
            frame = av.VideoFrame.from_ndarray(np.ascontiguousarray(image), format="bgr24")
            frame = frame.reformat(format="yuv420p")
            frame.pts = self._count
            # Force the IDR cadence whatever x264 decides.
            if self._count % self.gop == 0:
                frame.pict_type = av.video.frame.PictureType.I
            self._count += 1
            packets = self._ctx.encode(frame)
        except (av.error.FFmpegError, ValueError, TypeError) as exc:
            raise VideoError("encode_failed", str(exc)) from exc
        return [self._unit(bytes(p)) for p in packets]

    def _unit(self, data: bytes) -> EncodedAccessUnit:
        nals = [n for n in split_annexb(data) if _nal_type(n) != NAL_SEI]
        types = {_nal_type(n) for n in nals}
        index = self._count - 1
        return EncodedAccessUnit(b"".join(nals), NAL_IDR in types, index)


class PaveVideoEncoder:
    """Images in, PaVE-wrapped frames out: what the emulator writes on TCP 5555.

    Args:
        width, height, fps, gop: as :class:`H264Encoder`.
        header_size: PaVE header size, 64 (or 68 like newer firmware).
    """

    def __init__(
        self,
        width: int = 640,
        height: int = 360,
        fps: int = 30,
        gop: int = 15,
        header_size: int = 64,
    ) -> None:
        self._encoder = H264Encoder(width, height, fps, gop)
        self.header_size = header_size
        self._frame_number = 0
        self._stream_position = 0

    def encode(self, image_bgr: np.ndarray, timestamp_ms: int) -> list[bytes]:
        """Encode one image captured at ``timestamp_ms`` (drone clock [ms]).

        Returns PaVE frames (header + access unit), normally one.
        """
        out = []
        for unit in self._encoder.encode(image_bgr):
            out.append(
                build_pave_frame(
                    unit.payload,
                    frame_number=self._frame_number,
                    timestamp_ms=timestamp_ms,
                    frame_type=FRAME_TYPE_IDR if unit.is_idr else FRAME_TYPE_P,
                    stream_byte_position=self._stream_position,
                    width=self._encoder.width,
                    height=self._encoder.height,
                    header_size=self.header_size,
                )
            )
            self._frame_number += 1
            self._stream_position += len(unit.payload)
        return out
