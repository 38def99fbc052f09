"""Typed errors of the AR.Drone 2.0 codecs and a per-reason decode counter.

One consistent API for every codec of this package:

* the one-shot public functions (``decode_navdata``, ``parse_at_command``,
  ``parse_pave_header``, ``H264Decoder.decode`` ...) either return a value or
  raise a subclass of :class:`BridgeProtocolError` (itself a ``ValueError``);
  nothing else escapes them for any byte input;
* every error carries a short, stable machine-readable ``reason`` (for example
  ``"truncated"`` or ``"bad_checksum"``) next to a human-readable message, so
  a node can count failures per reason (:class:`DecodeCounters`) and publish
  them on ``/diagnostics`` without parsing messages;
* the incremental stream parsers (PaVE over TCP, the video decoder) never
  raise: a broken frame is dropped and its reason counted, the stream goes on.
"""

from __future__ import annotations

import threading
from collections import Counter
from collections.abc import Callable
from typing import TypeVar

T = TypeVar("T")

__all__ = [
    "BridgeProtocolError",
    "AtCommandError",
    "ConfigValueError",
    "NavdataError",
    "PaveError",
    "VideoError",
    "VehicleLimitsError",
    "FramesError",
    "DecodeCounters",
]


class BridgeProtocolError(ValueError):
    """Base class of every AR.Drone codec error.

    Args:
        reason: short stable identifier of the failure (snake_case), used as
            the counter key; e.g. ``"truncated"``, ``"bad_magic"``.
        message: human-readable detail (offsets, sizes, offending value).
    """

    #: codec family, used as a prefix in counters ("navdata", "at", ...)
    codec: str = "bridge"

    def __init__(self, reason: str, message: str = "") -> None:
        self.reason = reason
        self.message = message or reason
        super().__init__(f"{self.codec}: {reason}: {self.message}")

    def __reduce__(self):  # keep pickling (multiprocessing, logging) working
        return (type(self), (self.reason, self.message))


class AtCommandError(BridgeProtocolError):
    """An AT command cannot be encoded, or an AT text cannot be parsed."""

    codec = "at"


class ConfigValueError(AtCommandError):
    """An AT*CONFIG / AT*CONFIG_IDS key or value is refused (quote, CR, LF,
    non-printable or non-ASCII character, malformed key): such a value could
    terminate the quoted string and inject a second command."""


class NavdataError(BridgeProtocolError):
    """A navdata datagram is malformed (magic, sizes, checksum) or a navdata
    structure cannot be encoded."""

    codec = "navdata"


class PaveError(BridgeProtocolError):
    """A PaVE video header is malformed or cannot be encoded."""

    codec = "pave"


class VideoError(BridgeProtocolError):
    """An H.264 access unit cannot be decoded, or an image cannot be encoded."""

    codec = "video"


class VehicleLimitsError(BridgeProtocolError):
    """Vehicle limits (tilt, climb rate, yaw rate) outside the AR.Drone's
    accepted ranges, or non-finite."""

    codec = "limits"


class FramesError(BridgeProtocolError):
    """A value cannot be converted between REP 103 and the AR.Drone's units
    (non-finite input to a conversion that produces a wire integer)."""

    codec = "frames"


class DecodeCounters:
    """Thread-safe count of decode outcomes per ``"<codec>.<reason>"`` key.

    Successes are counted under ``"<codec>.ok"`` when :meth:`guard` is used.
    """

    def __init__(self) -> None:
        self._counts: Counter[str] = Counter()
        self._lock = threading.Lock()

    def record(self, error: BridgeProtocolError) -> None:
        """Count one failure under ``error.codec + "." + error.reason``."""
        self.increment(f"{error.codec}.{error.reason}")

    def increment(self, key: str, amount: int = 1) -> None:
        """Add ``amount`` to the counter ``key``."""
        with self._lock:
            self._counts[key] += amount

    def guard(self, codec: str, fn: Callable[..., T], *args: object) -> T | None:
        """Call ``fn(*args)``; count ``"<codec>.ok"`` and return its value, or
        count the :class:`BridgeProtocolError` it raised and return ``None``."""
        try:
            value = fn(*args)
        except BridgeProtocolError as error:
            self.record(error)
            return None
        self.increment(f"{codec}.ok")
        return value

    def get(self, key: str) -> int:
        """Current value of counter ``key`` (0 if never incremented)."""
        with self._lock:
            return self._counts.get(key, 0)

    def snapshot(self) -> dict[str, int]:
        """Copy of all counters, sorted by key (for diagnostics)."""
        with self._lock:
            return dict(sorted(self._counts.items()))

    def total_errors(self) -> int:
        """Sum of every counter whose key does not end with ``.ok``."""
        with self._lock:
            return sum(v for k, v in self._counts.items() if not k.endswith(".ok"))

    def clear(self) -> None:
        """Reset every counter to zero."""
        with self._lock:
            self._counts.clear()
