"""AR.Drone 2.0 AT commands (UDP 5556): encoder, datagram batcher and parser.

Wire format (``docs/ardrone_protocol_notes.md``, reference §2): ASCII
``AT*<NAME>=<seq>[,<arg>...]`` terminated by CR (0x0D). Integers are decimal
text; strings (CONFIG, CONFIG_IDS only) are double-quoted; floats are never
written as decimals: the 4 bytes of the IEEE-754 single are reinterpreted as a
signed 32-bit integer (``-0.8`` -> ``-1085485875``).

* :class:`AtEncoder` owns the single sequence counter of a link (starts at 1,
  +1 per *command*, thread safe) and packs commands into datagrams of at most
  1024 bytes without ever splitting a command.
* :func:`parse_at_datagram` / :func:`parse_at_command` are the drone-side
  parser for the emulator (accepts CR, LF or CRLF terminators);
  :class:`AtSequenceFilter` applies the drone's sequence rules.

Commands are frozen dataclasses *without* their sequence number; the number is
assigned when encoding (:class:`AtEncoder`) and reported next to the command
when parsing (:class:`AtFrame`).
"""

from __future__ import annotations

import math
import re
import struct
import threading
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from typing import ClassVar, Union

from .errors import AtCommandError, ConfigValueError

__all__ = [
    "MAX_DATAGRAM_BYTES",
    "REF_BASE",
    "REF_EMERGENCY_BIT",
    "REF_TAKEOFF_BIT",
    "PCMD_FLAG_PROGRESSIVE",
    "PCMD_FLAG_COMBINED_YAW",
    "PCMD_FLAG_ABSOLUTE",
    "CTRL_MODE_NONE",
    "CTRL_MODE_CFG_GET",
    "CTRL_MODE_ACK",
    "CTRL_MODE_CUSTOM_CFG_GET",
    "float_to_int_bits",
    "int_bits_to_float",
    "config_value_text",
    "Ref",
    "Pcmd",
    "PcmdMag",
    "Ftrim",
    "Calib",
    "Config",
    "ConfigIds",
    "Ctrl",
    "Comwdg",
    "UnknownAt",
    "AtCommand",
    "AtFrame",
    "AtDatagram",
    "AtEncoder",
    "encode_command",
    "parse_at_command",
    "parse_at_datagram",
    "AtSequenceFilter",
]

#: Developer Guide: longer datagrams are rejected entirely; SDK buffer size.
MAX_DATAGRAM_BYTES = 1024

#: AT*REF bits 18, 20, 22, 24, 28: neutral legacy pad value the DG asks for.
REF_BASE = 0x11540000
#: AT*REF bit 8: emergency / "select" (cut motors, or leave emergency).
REF_EMERGENCY_BIT = 1 << 8
#: AT*REF bit 9: start (1 = take off / stay flying, 0 = land); a level.
REF_TAKEOFF_BIT = 1 << 9

#: PCMD flag bit 0: use the four values (0 = hover over the ground).
PCMD_FLAG_PROGRESSIVE = 1
#: PCMD flag bit 1: combined yaw (roll also yaws).
PCMD_FLAG_COMBINED_YAW = 2
#: PCMD flag bit 2: absolute (magnetometer) control, with PCMD_MAG.
PCMD_FLAG_ABSOLUTE = 4

CTRL_MODE_NONE = 0
CTRL_MODE_CFG_GET = 4
CTRL_MODE_ACK = 5
CTRL_MODE_CUSTOM_CFG_GET = 6

_INT32_MIN = -(2**31)
_INT32_MAX = 2**31 - 1
_UINT32_MAX = 2**32 - 1

_F32 = struct.Struct("<f")
_I32 = struct.Struct("<i")


def float_to_int_bits(value: float) -> int:
    """IEEE-754 single bit pattern of ``value`` as a signed int32 (AT float).

    Args:
        value: finite float; rounded to float32.
    Raises:
        AtCommandError: reason ``"non_finite"`` for NaN/inf, ``"out_of_range"``
            if it overflows float32.
    """
    if not math.isfinite(value):
        raise AtCommandError("non_finite", f"float argument {value!r} is not finite")
    try:
        packed = _F32.pack(value)
    except (OverflowError, struct.error) as exc:
        raise AtCommandError("out_of_range", f"{value!r} overflows float32") from exc
    return _I32.unpack(packed)[0]


def int_bits_to_float(bits: int) -> float:
    """Float32 whose bit pattern is the signed (or unsigned) 32-bit ``bits``.

    Raises:
        AtCommandError: reason ``"out_of_range"`` if ``bits`` does not fit 32 bits.
    """
    if not _INT32_MIN <= bits <= _UINT32_MAX:
        raise AtCommandError("out_of_range", f"{bits} does not fit in 32 bits")
    if bits > _INT32_MAX:
        bits -= 2**32
    return _F32.unpack(_I32.pack(bits))[0]


def _check_int(name: str, value: int, lo: int = _INT32_MIN, hi: int = _INT32_MAX) -> None:
    if isinstance(value, bool) or not isinstance(value, int):
        raise AtCommandError("bad_type", f"{name} must be an int, got {type(value).__name__}")
    if not lo <= value <= hi:
        raise AtCommandError("out_of_range", f"{name}={value} outside [{lo}, {hi}]")


def _check_fraction(name: str, value: float) -> None:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise AtCommandError("bad_type", f"{name} must be a float, got {type(value).__name__}")
    if not math.isfinite(value):
        raise AtCommandError("non_finite", f"{name}={value!r} is not finite")
    if not -1.0 <= value <= 1.0:
        raise AtCommandError("out_of_range", f"{name}={value!r} outside [-1, 1]")


# Only printable ASCII, no double quote: the value sits between quotes of an
# ASCII command terminated by CR, so a quote, CR or LF could inject a command.
_SAFE_TEXT = re.compile(r"[\x20\x21\x23-\x7e]*\Z")
_CONFIG_KEY = re.compile(r"[a-z0-9_]+:[a-z0-9_]+\Z")
_CONFIG_ID = re.compile(r"[0-9a-fA-F]{8}\Z")


def _check_text(name: str, value: str) -> None:
    if not isinstance(value, str):
        raise ConfigValueError("bad_type", f"{name} must be a str, got {type(value).__name__}")
    if any(c in value for c in '"\r\n'):
        raise ConfigValueError(
            "forbidden_character", f"{name} {value!r} contains a quote, CR or LF"
        )
    if not _SAFE_TEXT.match(value):
        raise ConfigValueError(
            "forbidden_character", f"{name} {value!r} has a non-printable or non-ASCII character"
        )


def config_value_text(value: bool | int | float | str) -> str:
    """Text form of a configuration value as the drone expects it.

    ``True``/``False`` -> ``TRUE``/``FALSE``; ints as decimal; floats as
    shortest round-trip decimal (``0.25``); strings unchanged (validated).

    Raises:
        ConfigValueError: non-finite float, unsupported type or unsafe string.
    """
    if isinstance(value, bool):
        return "TRUE" if value else "FALSE"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        if not math.isfinite(value):
            raise ConfigValueError("non_finite", f"config value {value!r} is not finite")
        return repr(value)
    if isinstance(value, str):
        _check_text("config value", value)
        return value
    raise ConfigValueError("bad_type", f"unsupported config value type {type(value).__name__}")


# --------------------------------------------------------------------------- commands


@dataclass(frozen=True)
class Ref:
    """``AT*REF=seq,input``: take-off / land / emergency bit field.

    Args:
        input: the 32-bit field; bit 9 take-off (level), bit 8 emergency
            toggle; normally :data:`REF_BASE` is or-ed in.
    """

    input: int = REF_BASE
    NAME: ClassVar[str] = "REF"

    @classmethod
    def land(cls) -> Ref:
        """Land / stay landed: 290717696."""
        return cls(REF_BASE)

    @classmethod
    def takeoff(cls) -> Ref:
        """Take off / stay flying: 290718208."""
        return cls(REF_BASE | REF_TAKEOFF_BIT)

    @classmethod
    def emergency(cls) -> Ref:
        """Emergency toggle: 290717952 (send, then send without bit 8)."""
        return cls(REF_BASE | REF_EMERGENCY_BIT)

    @property
    def takeoff_requested(self) -> bool:
        """Bit 9: the client asks to fly."""
        return bool(self.input & REF_TAKEOFF_BIT)

    @property
    def emergency_requested(self) -> bool:
        """Bit 8: emergency / select bit."""
        return bool(self.input & REF_EMERGENCY_BIT)

    def args(self) -> list[str]:
        # Unsigned field; written as the signed int32 the SDK's "%d" prints.
        _check_int("REF input", self.input, 0, _UINT32_MAX)
        value = self.input - 2**32 if self.input > _INT32_MAX else self.input
        return [str(value)]


@dataclass(frozen=True)
class Pcmd:
    """``AT*PCMD=seq,flag,roll,pitch,gaz,yaw``: progressive motion.

    Args:
        flag: bit 0 progressive (0 = hover, values ignored), bit 1 combined yaw.
        roll: fraction of ``control:euler_angle_max`` in [-1, 1]; + = tilt right.
        pitch: fraction of ``euler_angle_max``; - = nose down = fly forward.
        gaz: fraction of ``control:control_vz_max``; + = climb.
        yaw: fraction of ``control:control_yaw``; + = spin clockwise from above.
    """

    flag: int = 0
    roll: float = 0.0
    pitch: float = 0.0
    gaz: float = 0.0
    yaw: float = 0.0
    NAME: ClassVar[str] = "PCMD"

    @classmethod
    def hover(cls) -> Pcmd:
        """``AT*PCMD=seq,0,0,0,0,0``: hold position over the ground."""
        return cls()

    @property
    def is_hover(self) -> bool:
        """True when the progressive bit is clear (the drone hovers)."""
        return not self.flag & PCMD_FLAG_PROGRESSIVE

    def _value_args(self) -> list[str]:
        _check_int("PCMD flag", self.flag, 0, _INT32_MAX)
        out = []
        for name in ("roll", "pitch", "gaz", "yaw"):
            value = getattr(self, name)
            _check_fraction(name, value)
            out.append(str(float_to_int_bits(float(value))))
        return [str(self.flag), *out]

    def args(self) -> list[str]:
        return self._value_args()


@dataclass(frozen=True)
class PcmdMag(Pcmd):
    """``AT*PCMD_MAG=seq,flag,roll,pitch,gaz,yaw,psi,psi_accuracy`` (2.0).

    Args:
        psi: controller's magnetic heading, normalised to [-1, 1].
        psi_accuracy: its accuracy, in [-1, 1]. Both 0 unless flag bit 2.
    """

    psi: float = 0.0
    psi_accuracy: float = 0.0
    NAME: ClassVar[str] = "PCMD_MAG"

    def args(self) -> list[str]:
        out = self._value_args()
        for name in ("psi", "psi_accuracy"):
            value = getattr(self, name)
            _check_fraction(name, value)
            out.append(str(float_to_int_bits(float(value))))
        return out


@dataclass(frozen=True)
class Ftrim:
    """``AT*FTRIM=seq``: flat trim (on the ground only)."""

    NAME: ClassVar[str] = "FTRIM"

    def args(self) -> list[str]:
        return []


@dataclass(frozen=True)
class Calib:
    """``AT*CALIB=seq,device``: calibrate (0 = magnetometer; only in flight)."""

    device: int = 0
    NAME: ClassVar[str] = "CALIB"

    def args(self) -> list[str]:
        _check_int("CALIB device", self.device)
        return [str(self.device)]


@dataclass(frozen=True)
class Config:
    """``AT*CONFIG=seq,"section:key","value"``.

    Args:
        key: ``section:key`` in lower case (``general:navdata_demo``).
        value: the value as text (see :func:`config_value_text`); refused
            (:class:`ConfigValueError`) if it contains a quote, CR, LF or a
            non-printable/non-ASCII character.
    """

    key: str
    value: str
    NAME: ClassVar[str] = "CONFIG"

    def args(self) -> list[str]:
        _check_text("config key", self.key)
        if not _CONFIG_KEY.match(self.key):
            raise ConfigValueError("bad_key", f"config key {self.key!r} is not 'section:key'")
        _check_text("config value", self.value)
        return [f'"{self.key}"', f'"{self.value}"']


@dataclass(frozen=True)
class ConfigIds:
    """``AT*CONFIG_IDS=seq,"session","profile","application"`` (8 hex digits each)."""

    session: str = "00000000"
    profile: str = "00000000"
    application: str = "00000000"
    NAME: ClassVar[str] = "CONFIG_IDS"

    def args(self) -> list[str]:
        out = []
        for name in ("session", "profile", "application"):
            value = getattr(self, name)
            _check_text(f"CONFIG_IDS {name}", value)
            if not _CONFIG_ID.match(value):
                raise ConfigValueError("bad_id", f"{name} id {value!r} is not 8 hex digits")
            out.append(f'"{value}"')
        return out


@dataclass(frozen=True)
class Ctrl:
    """``AT*CTRL=seq,mode,arg``: 4 = send config (TCP 5559), 5 = ACK (clear state bit 6)."""

    mode: int = CTRL_MODE_ACK
    arg: int = 0
    NAME: ClassVar[str] = "CTRL"

    def args(self) -> list[str]:
        _check_int("CTRL mode", self.mode)
        _check_int("CTRL arg", self.arg)
        return [str(self.mode), str(self.arg)]


@dataclass(frozen=True)
class Comwdg:
    """``AT*COMWDG=seq``: reset the communication watchdog (state bit 30)."""

    NAME: ClassVar[str] = "COMWDG"

    def args(self) -> list[str]:
        return []


@dataclass(frozen=True)
class UnknownAt:
    """A syntactically valid command this codec does not interpret (parser
    only: LED, ANIM, PMODE, MISC ... ); ``args`` are the raw argument texts."""

    name: str
    raw_args: tuple[str, ...] = ()

    def args(self) -> list[str]:
        raise AtCommandError("unknown_command", f"refusing to encode unknown AT*{self.name}")


AtCommand = Union[Ref, Pcmd, PcmdMag, Ftrim, Calib, Config, ConfigIds, Ctrl, Comwdg, UnknownAt]

_ENCODABLE = (Ref, Pcmd, PcmdMag, Ftrim, Calib, Config, ConfigIds, Ctrl, Comwdg)


def encode_command(command: AtCommand, seq: int) -> bytes:
    """Encode one command with sequence number ``seq``, CR-terminated ASCII.

    Raises:
        AtCommandError: invalid argument, or the command alone exceeds 1024 bytes.
    """
    if not isinstance(command, _ENCODABLE):
        raise AtCommandError("unknown_command", f"cannot encode {type(command).__name__}")
    _check_int("sequence number", seq, 0, _UINT32_MAX)
    text = f"AT*{command.NAME}={seq}"
    args = command.args()
    if args:
        text += "," + ",".join(args)
    data = (text + "\r").encode("ascii")
    if len(data) > MAX_DATAGRAM_BYTES:
        raise AtCommandError(
            "too_long", f"AT*{command.NAME} is {len(data)} bytes > {MAX_DATAGRAM_BYTES}"
        )
    return data


class AtEncoder:
    """The one sequence counter of an AT link, and the datagram batcher.

    Every command sent to a drone must go through one instance (thread safe):
    the drone executes a command only if its number is greater than the last.

    Args:
        first_seq: number given to the first command (1: also resets the drone).
    """

    def __init__(self, first_seq: int = 1) -> None:
        _check_int("first_seq", first_seq, 1, _INT32_MAX)
        self._next = first_seq
        self._lock = threading.Lock()

    @property
    def next_seq(self) -> int:
        """Number the next command will get."""
        with self._lock:
            return self._next

    def reset(self) -> None:
        """Restart at 1 (after a link loss; seq 1 resets the drone's counter)."""
        with self._lock:
            self._next = 1

    def encode(self, command: AtCommand) -> bytes:
        """Encode one command with the next sequence number.

        The counter advances only if the command is valid.
        """
        return self.encode_batch([command])[0]

    def encode_batch(self, commands: Sequence[AtCommand]) -> list[bytes]:
        """Encode ``commands`` in order into as few datagrams as possible.

        Each datagram is at most 1024 bytes and holds whole commands only.
        All commands are validated before any number is consumed, so a refused
        command does not leave a gap (nor a partial batch) behind.

        Raises:
            AtCommandError / ConfigValueError: one command is invalid; nothing
                is encoded then.
        """
        commands = list(commands)
        with self._lock:
            # First pass with placeholder numbers validates every argument; the
            # longest possible number decides the size check later.
            for command in commands:
                encode_command(command, 0)
            encoded = [encode_command(c, self._next + i) for i, c in enumerate(commands)]
            self._next += len(commands)
        return pack_datagrams(encoded)


def pack_datagrams(encoded: Iterable[bytes]) -> list[bytes]:
    """Greedy packing of already encoded commands into ≤1024-byte datagrams,
    order kept, never splitting a command."""
    datagrams: list[bytes] = []
    current = bytearray()
    for data in encoded:
        if len(data) > MAX_DATAGRAM_BYTES:
            raise AtCommandError("too_long", f"command of {len(data)} bytes")
        if len(current) + len(data) > MAX_DATAGRAM_BYTES:
            datagrams.append(bytes(current))
            current = bytearray()
        current += data
    if current:
        datagrams.append(bytes(current))
    return datagrams


# --------------------------------------------------------------------------- parser


@dataclass(frozen=True)
class AtFrame:
    """One parsed command with the sequence number it carried."""

    seq: int
    command: AtCommand


@dataclass(frozen=True)
class AtDatagram:
    """Result of parsing one datagram: the well-formed commands in order, and
    one error per malformed command (the drone ignores those)."""

    frames: tuple[AtFrame, ...]
    errors: tuple[AtCommandError, ...] = ()


_LINE = re.compile(rb"AT\*([A-Z0-9_]+)=(.*)\Z", re.DOTALL)
_INT_TEXT = re.compile(r"-?[0-9]{1,11}\Z")
_ARG_TOKEN = re.compile(r'"([^"]*)"|(-?[0-9]+)')


def _split_args(text: str) -> list[tuple[str, bool]]:
    """Split ``a,"b,c",d`` into [(text, is_string)]; strings keep inner commas."""
    out: list[tuple[str, bool]] = []
    pos = 0
    n = len(text)
    while True:
        match = _ARG_TOKEN.match(text, pos)
        if match is None:
            raise AtCommandError("bad_argument", f"cannot read an argument at {pos}: {text!r}")
        if match.group(1) is not None:
            out.append((match.group(1), True))
        else:
            out.append((match.group(2), False))
        pos = match.end()
        if pos == n:
            return out
        if text[pos] != ",":
            raise AtCommandError("bad_argument", f"expected ',' at {pos}: {text!r}")
        pos += 1


def _as_int(text: str, is_string: bool, what: str) -> int:
    if is_string or not _INT_TEXT.match(text):
        raise AtCommandError("bad_argument", f"{what} {text!r} is not an integer")
    value = int(text)
    if not _INT32_MIN <= value <= _UINT32_MAX:
        raise AtCommandError("out_of_range", f"{what} {value} does not fit 32 bits")
    return value


def _as_float(text: str, is_string: bool, what: str) -> float:
    return int_bits_to_float(_as_int(text, is_string, what))


def _as_str(text: str, is_string: bool, what: str) -> str:
    if not is_string:
        raise AtCommandError("bad_argument", f"{what} {text!r} is not a quoted string")
    return text


_ARITY = {
    "REF": 1,
    "PCMD": 5,
    "PCMD_MAG": 7,
    "FTRIM": 0,
    "CALIB": 1,
    "CONFIG": 2,
    "CONFIG_IDS": 3,
    "CTRL": 2,
    "COMWDG": 0,
}


def parse_at_command(line: bytes | bytearray | memoryview) -> AtFrame:
    """Parse one command *without* its terminator (``b"AT*REF=1,290718208"``).

    Raises:
        AtCommandError: reasons ``not_bytes``, ``non_ascii``, ``bad_syntax``,
            ``bad_sequence``, ``bad_argument``, ``wrong_arity``, ``out_of_range``.
    """
    if not isinstance(line, (bytes, bytearray, memoryview)):
        raise AtCommandError("not_bytes", f"expected bytes, got {type(line).__name__}")
    try:
        return _parse_at_command(bytes(line))
    except AtCommandError:
        raise
    except (ValueError, TypeError, IndexError, OverflowError, struct.error) as exc:
        # Defensive: the contract is that only AtCommandError leaves the parser.
        raise AtCommandError("malformed", f"{type(exc).__name__}: {exc}") from exc


def _parse_at_command(line: bytes) -> AtFrame:
    match = _LINE.match(line)
    if match is None:
        raise AtCommandError("bad_syntax", f"not an AT command: {line[:40]!r}")
    try:
        name = match.group(1).decode("ascii")
        body = match.group(2).decode("ascii")
    except UnicodeDecodeError as exc:
        raise AtCommandError("non_ascii", f"non-ASCII byte in {line[:40]!r}") from exc
    tokens = _split_args(body)
    seq_text, seq_is_string = tokens[0]
    if seq_is_string or not _INT_TEXT.match(seq_text) or seq_text.startswith("-"):
        raise AtCommandError("bad_sequence", f"sequence number {seq_text!r} is not unsigned")
    seq = int(seq_text)
    if seq > _UINT32_MAX:
        raise AtCommandError("bad_sequence", f"sequence number {seq} does not fit 32 bits")
    args = tokens[1:]
    arity = _ARITY.get(name)
    if arity is None:
        return AtFrame(seq, UnknownAt(name, tuple(t for t, _ in args)))
    if len(args) != arity:
        raise AtCommandError(
            "wrong_arity", f"AT*{name} takes {arity} arguments, got {len(args)}"
        )
    command: AtCommand
    if name == "REF":
        command = Ref(_as_int(*args[0], "REF input") & _UINT32_MAX)
    elif name in ("PCMD", "PCMD_MAG"):
        flag = _as_int(*args[0], "PCMD flag")
        values = [_as_float(*a, "PCMD value") for a in args[1:]]
        command = Pcmd(flag, *values) if name == "PCMD" else PcmdMag(flag, *values)
    elif name == "FTRIM":
        command = Ftrim()
    elif name == "CALIB":
        command = Calib(_as_int(*args[0], "CALIB device"))
    elif name == "CONFIG":
        command = Config(_as_str(*args[0], "CONFIG key"), _as_str(*args[1], "CONFIG value"))
    elif name == "CONFIG_IDS":
        command = ConfigIds(*(_as_str(*a, "CONFIG_IDS id") for a in args))
    elif name == "CTRL":
        command = Ctrl(_as_int(*args[0], "CTRL mode"), _as_int(*args[1], "CTRL arg"))
    else:  # COMWDG
        command = Comwdg()
    return AtFrame(seq, command)


_TERMINATOR = re.compile(rb"\r\n|\r|\n")


def parse_at_datagram(data: bytes | bytearray | memoryview) -> AtDatagram:
    """Parse a whole AT datagram into commands, as the drone would.

    Terminators CR, LF and CRLF are accepted; empty lines are skipped; a
    malformed command is reported in ``errors`` and does not affect the others;
    a trailing fragment without a terminator is reported as ``unterminated``
    (commands are never split across datagrams, so it is damaged).

    Raises:
        AtCommandError: ``not_bytes`` for a non-bytes argument, or ``too_long``
            for a datagram over ``MAX_DATAGRAM_BYTES`` (1024; the Developer Guide
            says the drone rejects it entirely); nothing else, for any bytes.
            Callers that take datagrams off the wire (the emulator) catch it.
    """
    if not isinstance(data, (bytes, bytearray, memoryview)):
        raise AtCommandError("not_bytes", f"expected bytes, got {type(data).__name__}")
    data = bytes(data)
    if len(data) > MAX_DATAGRAM_BYTES:
        raise AtCommandError("too_long", f"datagram of {len(data)} bytes > {MAX_DATAGRAM_BYTES}")
    frames: list[AtFrame] = []
    errors: list[AtCommandError] = []
    parts = _TERMINATOR.split(data)
    tail = parts.pop()  # text after the last terminator (b"" when well formed)
    for part in parts:
        if not part:
            continue
        try:
            frames.append(parse_at_command(part))
        except AtCommandError as error:
            errors.append(error)
    if tail:
        errors.append(AtCommandError("unterminated", f"trailing bytes {tail[:40]!r}"))
    return AtDatagram(tuple(frames), tuple(errors))


class AtSequenceFilter:
    """The drone's sequence rules, for the emulator.

    A command is executed if it is the first one seen, if its number is
    greater than the last accepted one, if it is 1 (client reset), or if the
    client has been silent for more than ``reset_after_s`` (drone resets its
    counter). Otherwise it is ignored.

    Args:
        reset_after_s: silence after which any number is accepted [s] (2.0).
    """

    def __init__(self, reset_after_s: float = 2.0) -> None:
        self.reset_after_s = float(reset_after_s)
        self._last_seq: int | None = None
        self._last_rx_s: float | None = None
        self.accepted = 0
        self.rejected = 0

    @property
    def last_seq(self) -> int | None:
        """Number of the last accepted command (None before the first)."""
        return self._last_seq

    def reset(self) -> None:
        """Forget the last number (link lost): the next command is accepted."""
        self._last_seq = None

    def accept(self, seq: int, now_s: float) -> bool:
        """Decide whether the command numbered ``seq`` received at ``now_s``
        (monotonic clock, seconds) is executed; updates the state."""
        silent = self._last_rx_s is not None and now_s - self._last_rx_s > self.reset_after_s
        self._last_rx_s = now_s
        if self._last_seq is None or silent or seq == 1 or seq > self._last_seq:
            self._last_seq = seq
            self.accepted += 1
            return True
        self.rejected += 1
        return False

    def filter(self, frames: Iterable[AtFrame], now_s: float) -> list[AtFrame]:
        """The frames of one datagram that the drone executes, in order."""
        return [f for f in frames if self.accept(f.seq, now_s)]
