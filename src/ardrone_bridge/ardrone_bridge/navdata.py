"""AR.Drone 2.0 navdata (UDP 5554): decoder and encoder.

Packet (all little-endian, packed, no alignment):

====== ====== ==============================================================
offset type   field
====== ====== ==============================================================
0      uint32 magic 0x55667788 (bytes ``88 77 66 55``)
4      uint32 drone state bit field (:class:`DroneState`, 32 named bits)
8      uint32 sequence number (+1 per packet)
12     uint32 vision flag (SDK ``bool_t``)
16     ...    options ``{uint16 tag, uint16 size, payload}``; ``size``
              includes the 4-byte tag/size header
last 8        checksum option: tag 0xFFFF, size 8, uint32 = byte sum of
              everything before it
====== ====== ==============================================================

Every option of the SDK (tags 0–27, ``navdata_common.h`` as vendored by
ardrone_autonomy; layouts in the project reference §3.4–3.7) is decoded into a
frozen dataclass whose fields keep the names and the **raw units the drone
sends** (milli-degrees, mm, mm/s, mg, deg/s ...). Conversion to SI / REP 103
lives only in :mod:`ardrone_bridge.frames`.

An unknown tag, or a known tag whose size differs from the AR.Drone 2.0
layout (AR.Drone 1.0 sizes, the 480-byte GPS of firmware 2.4.7), is skipped
by its size and kept as a :class:`RawOption` (so the encoder can reproduce the
packet byte for byte).

:func:`decode_navdata` raises :class:`~ardrone_bridge.errors.NavdataError`
(reasons: ``not_bytes``, ``truncated``, ``bad_magic``, ``bad_option_size``,
``option_overrun``, ``too_many_options``, ``missing_checksum``, ``bad_checksum_option``,
``trailing_data``, ``bad_checksum``) and nothing else, for any input;
:func:`encode_navdata` is its inverse: ``decode_navdata(encode_navdata(p)) == p``
for every valid packet without NaN fields.
"""

from __future__ import annotations

import dataclasses
import struct
from dataclasses import dataclass, field
from enum import IntEnum, IntFlag
from typing import Any, ClassVar, TypeVar, Union

from .errors import NavdataError

__all__ = [
    "NAVDATA_MAGIC",
    "CHECKSUM_TAG",
    "NAVDATA_HEADER_SIZE",
    "MAX_OPTIONS",
    "DroneStateFlag",
    "DroneState",
    "ControlState",
    "NavdataOption",
    "RawOption",
    "NavdataPacket",
    "OPTION_CLASSES",
    "decode_navdata",
    "encode_navdata",
    "navdata_checksum",
    "FULL_OPTION_MASK",
    "DEFAULT_DEMO_OPTION_MASK",
]

NAVDATA_MAGIC = 0x55667788
CHECKSUM_TAG = 0xFFFF
NAVDATA_HEADER_SIZE = 16
_CHECKSUM_SIZE = 8
#: A real packet carries at most 29 options (tags 0-27 + checksum); the cap
#: bounds the decode time of a hostile datagram of thousands of 4-byte options.
MAX_OPTIONS = 64
_HEADER = struct.Struct("<IIII")
_OPTION_HEADER = struct.Struct("<HH")
_U32 = struct.Struct("<I")

#: ``general:navdata_options`` value asking for every regular option (tags 0–27).
FULL_OPTION_MASK = (1 << 28) - 1
#: SDK default ``general:navdata_options`` in demo mode: demo | vision_detect.
DEFAULT_DEMO_OPTION_MASK = (1 << 0) | (1 << 16)


# --------------------------------------------------------------------------- state word


class DroneStateFlag(IntFlag):
    """The 32 bits of the navdata state word (SDK ``def_ardrone_state_mask_t``)."""

    FLY = 1 << 0
    VIDEO = 1 << 1
    VISION = 1 << 2
    CONTROL = 1 << 3
    ALTITUDE = 1 << 4
    USER_FEEDBACK_START = 1 << 5
    COMMAND = 1 << 6
    CAMERA = 1 << 7
    TRAVELLING = 1 << 8
    USB = 1 << 9
    NAVDATA_DEMO = 1 << 10
    NAVDATA_BOOTSTRAP = 1 << 11
    MOTORS = 1 << 12
    COM_LOST = 1 << 13
    SOFTWARE_FAULT = 1 << 14
    VBAT_LOW = 1 << 15
    USER_EL = 1 << 16
    TIMER_ELAPSED = 1 << 17
    MAGNETO_NEEDS_CALIB = 1 << 18
    ANGLES_OUT_OF_RANGE = 1 << 19
    WIND = 1 << 20
    ULTRASOUND = 1 << 21
    CUTOUT = 1 << 22
    PIC_VERSION = 1 << 23
    ATCODEC_THREAD_ON = 1 << 24
    NAVDATA_THREAD_ON = 1 << 25
    VIDEO_THREAD_ON = 1 << 26
    ACQ_THREAD_ON = 1 << 27
    CTRL_WATCHDOG = 1 << 28
    ADC_WATCHDOG = 1 << 29
    COM_WATCHDOG = 1 << 30
    EMERGENCY = 1 << 31


@dataclass(frozen=True)
class DroneState:
    """The navdata state word, one named boolean per bit (bit number in brackets)."""

    fly: bool = False  # [0] flying (0 = landed)
    video: bool = False  # [1] video enabled
    vision: bool = False  # [2] vision enabled
    control: bool = False  # [3] angular-speed control (0 = euler-angle control)
    altitude: bool = False  # [4] altitude control active
    user_feedback_start: bool = False  # [5] start button state
    command_ack: bool = False  # [6] control command (config) ACK received
    camera: bool = False  # [7] camera ready
    travelling: bool = False  # [8] travelling enabled
    usb: bool = False  # [9] USB key ready
    navdata_demo: bool = False  # [10] only demo navdata (0 = all navdata)
    navdata_bootstrap: bool = False  # [11] bootstrap mode: no options sent
    motors_problem: bool = False  # [12] motors problem
    com_lost: bool = False  # [13] communication lost
    software_fault: bool = False  # [14] software fault, land ASAP
    vbat_low: bool = False  # [15] battery too low
    user_emergency_landing: bool = False  # [16] user emergency landing on
    timer_elapsed: bool = False  # [17] timer elapsed
    magneto_needs_calib: bool = False  # [18] magnetometer needs calibration
    angles_out_of_range: bool = False  # [19] angles out of range
    too_much_wind: bool = False  # [20] too much wind
    ultrasound_deaf: bool = False  # [21] ultrasonic sensor deaf
    cutout: bool = False  # [22] cutout system detected
    pic_version_ok: bool = False  # [23] PIC version number OK
    atcodec_thread_on: bool = False  # [24]
    navdata_thread_on: bool = False  # [25]
    video_thread_on: bool = False  # [26]
    acq_thread_on: bool = False  # [27]
    ctrl_watchdog: bool = False  # [28] control loop delayed > 5 ms
    adc_watchdog: bool = False  # [29] uart2/ADC delayed > 5 ms
    com_watchdog: bool = False  # [30] communication watchdog (no AT for > 50 ms)
    emergency: bool = False  # [31] emergency (motors cut)

    @classmethod
    def from_word(cls, word: int) -> DroneState:
        """State from the 32-bit word (bits above 31 are ignored)."""
        return cls(*(bool(word >> bit & 1) for bit in range(32)))

    def to_word(self) -> int:
        """The 32-bit word."""
        word = 0
        for bit, f in enumerate(_STATE_FIELDS):
            if getattr(self, f):
                word |= 1 << bit
        return word

    @property
    def flags(self) -> DroneStateFlag:
        """The word as :class:`DroneStateFlag`."""
        return DroneStateFlag(self.to_word())


_STATE_FIELDS = tuple(f.name for f in dataclasses.fields(DroneState))
assert len(_STATE_FIELDS) == 32


class ControlState(IntEnum):
    """Major control state, ``demo.ctrl_state >> 16`` (SDK ``control_states.h``)."""

    DEFAULT = 0
    INIT = 1
    LANDED = 2
    FLYING = 3
    HOVERING = 4
    TEST = 5
    TRANS_TAKEOFF = 6
    TRANS_GOTOFIX = 7
    TRANS_LANDING = 8
    TRANS_LOOPING = 9


# --------------------------------------------------------------------------- options


class NavdataOption:
    """Base of the option dataclasses.

    Each subclass defines ``TAG``, ``SIZE`` (bytes including the 4-byte
    header) and ``CODES``: one struct code per dataclass field, in wire order.
    ``"f"`` is a scalar; ``"9f"`` a tuple of 9; ``"4x9f"`` a tuple of 4 tuples
    of 9; ``"32s"`` raw bytes.
    """

    TAG: ClassVar[int]
    SIZE: ClassVar[int]
    CODES: ClassVar[str]
    _STRUCT: ClassVar[struct.Struct]
    _PLAN: ClassVar[tuple[tuple[str, str, int, int], ...]]  # name, code, outer, inner

    @classmethod
    def _compile(cls) -> None:
        names = [f.name for f in dataclasses.fields(cls)]  # type: ignore[arg-type]
        tokens = cls.CODES.split()
        if len(names) != len(tokens):
            raise AssertionError(f"{cls.__name__}: {len(names)} fields, {len(tokens)} codes")
        fmt = "<"
        plan = []
        for name, token in zip(names, tokens):
            outer, inner, code = 0, 0, token[-1]
            counts = token[:-1]
            if code == "s":
                fmt += token
                plan.append((name, "s", 0, 0))
                continue
            if "x" in counts:
                a, b = counts.split("x")
                outer, inner = int(a), int(b)
                fmt += code * (outer * inner)
            elif counts:
                inner = int(counts)
                fmt += code * inner
            else:
                fmt += code
            plan.append((name, code, outer, inner))
        cls._STRUCT = struct.Struct(fmt)
        cls._PLAN = tuple(plan)
        if cls._STRUCT.size + 4 != cls.SIZE:
            raise AssertionError(f"{cls.__name__}: layout {cls._STRUCT.size + 4} != {cls.SIZE}")

    @classmethod
    def field_codes(cls) -> dict[str, tuple[str, int, int]]:
        """``{field: (struct code, outer count, inner count)}`` (for test strategies)."""
        return {name: (code, outer, inner) for name, code, outer, inner in cls._PLAN}

    @classmethod
    def decode_payload(cls, data: bytes, offset: int) -> NavdataOption:
        """Decode the option whose 4-byte header starts at ``data[offset]``
        (caller checked that ``SIZE`` bytes are available)."""
        flat = cls._STRUCT.unpack_from(data, offset + 4)
        values: list[Any] = []
        i = 0
        for _name, code, outer, inner in cls._PLAN:
            if code == "s" or (outer == 0 and inner == 0):
                values.append(flat[i])
                i += 1
            elif outer == 0:
                values.append(tuple(flat[i : i + inner]))
                i += inner
            else:
                values.append(
                    tuple(tuple(flat[i + k * inner : i + (k + 1) * inner]) for k in range(outer))
                )
                i += outer * inner
        return cls(*values)  # type: ignore[call-arg]

    def encode(self) -> bytes:
        """The option bytes, header included.

        Raises:
            NavdataError: ``bad_field`` if a value does not fit its wire type
                or an array has the wrong length.
        """
        flat: list[Any] = []
        for name, code, outer, inner in self._PLAN:
            value = getattr(self, name)
            try:
                if code == "s" or (outer == 0 and inner == 0):
                    flat.append(value)
                elif outer == 0:
                    if len(value) != inner:
                        raise ValueError(f"length {len(value)} != {inner}")
                    flat.extend(value)
                else:
                    if len(value) != outer or any(len(row) != inner for row in value):
                        raise ValueError(f"shape is not {outer}x{inner}")
                    for row in value:
                        flat.extend(row)
            except (TypeError, ValueError) as exc:
                raise NavdataError(
                    "bad_field", f"{type(self).__name__}.{name}: {exc}"
                ) from exc
        try:
            payload = self._STRUCT.pack(*flat)
        except (struct.error, OverflowError, TypeError) as exc:
            raise NavdataError("bad_field", f"{type(self).__name__}: {exc}") from exc
        return _OPTION_HEADER.pack(self.TAG, self.SIZE) + payload


_Z3 = (0.0, 0.0, 0.0)
_Z9 = (0.0,) * 9
_M33x4 = (_Z9,) * 4
_V31x4 = (_Z3,) * 4
_I4 = (0, 0, 0, 0)
_F4 = (0.0, 0.0, 0.0, 0.0)


@dataclass(frozen=True)
class DemoOption(NavdataOption):
    """Tag 0, 148 bytes: the demo-mode state (≈15 Hz).

    Angles in milli-degrees, drone body frame x fwd / y right / z down:
    theta > 0 nose up, phi > 0 right side down, psi clockwise seen from above
    (±180000). altitude in mm (SDK comment says cm; every 2.0 client uses mm).
    vx, vy, vz in mm/s (vz > 0 downward). vbat_flying_percentage in percent.
    """

    TAG: ClassVar[int] = 0
    SIZE: ClassVar[int] = 148
    CODES: ClassVar[str] = "I I f f f i f f f I 9f 3f I I 9f 3f"
    ctrl_state: int = 0  # major << 16 | minor
    vbat_flying_percentage: int = 0  # [%]
    theta: float = 0.0  # [mdeg] pitch, + nose up
    phi: float = 0.0  # [mdeg] roll, + right side down
    psi: float = 0.0  # [mdeg] yaw, + clockwise from above
    altitude: int = 0  # [mm]
    vx: float = 0.0  # [mm/s] forward
    vy: float = 0.0  # [mm/s] right
    vz: float = 0.0  # [mm/s] down
    num_frames: int = 0
    detection_camera_rot: tuple[float, ...] = _Z9  # deprecated
    detection_camera_trans: tuple[float, ...] = _Z3  # deprecated
    detection_tag_index: int = 0  # deprecated
    detection_camera_type: int = 0  # tag type searched
    drone_camera_rot: tuple[float, ...] = _Z9  # deprecated
    drone_camera_trans: tuple[float, ...] = _Z3  # deprecated

    @property
    def control_state(self) -> int:
        """Major control state (compare with :class:`ControlState`)."""
        return self.ctrl_state >> 16

    @property
    def control_minor(self) -> int:
        """Minor state (meaning depends on the major state)."""
        return self.ctrl_state & 0xFFFF


@dataclass(frozen=True)
class TimeOption(NavdataOption):
    """Tag 1, 8 bytes: drone time; high 11 bits seconds, low 21 bits µs (TSECDEC)."""

    TAG: ClassVar[int] = 1
    SIZE: ClassVar[int] = 8
    CODES: ClassVar[str] = "I"
    time: int = 0

    @property
    def seconds(self) -> int:
        return self.time >> 21

    @property
    def microseconds(self) -> int:
        return self.time & 0x1FFFFF


@dataclass(frozen=True)
class RawMeasuresOption(NavdataOption):
    """Tag 2, 52 bytes: raw sensor values (LSB) ; vbat_raw in mV; alt_temp_raw mm."""

    TAG: ClassVar[int] = 2
    SIZE: ClassVar[int] = 52
    CODES: ClassVar[str] = "3H 3h 2h I H H H H H H H H H I i h"
    raw_accs: tuple[int, ...] = (0, 0, 0)  # [LSB]
    raw_gyros: tuple[int, ...] = (0, 0, 0)  # [LSB]
    raw_gyros_110: tuple[int, ...] = (0, 0)  # [LSB] x/y 110 deg/s gyros
    vbat_raw: int = 0  # [mV]
    us_debut_echo: int = 0
    us_fin_echo: int = 0
    us_association_echo: int = 0
    us_distance_echo: int = 0
    us_courbe_temps: int = 0
    us_courbe_valeur: int = 0
    us_courbe_ref: int = 0
    flag_echo_ini: int = 0
    nb_echo: int = 0
    sum_echo: int = 0
    alt_temp_raw: int = 0  # [mm]
    gradient: int = 0


@dataclass(frozen=True)
class PhysMeasuresOption(NavdataOption):
    """Tag 3, 46 bytes: calibrated IMU; phys_accs in mg (at rest z ≈ -1000,
    FRD axes), phys_gyros in deg/s (FRD axes)."""

    TAG: ClassVar[int] = 3
    SIZE: ClassVar[int] = 46
    CODES: ClassVar[str] = "f H 3f 3f I I I"
    accs_temp: float = 0.0
    gyro_temp: int = 0
    phys_accs: tuple[float, ...] = _Z3  # [mg]
    phys_gyros: tuple[float, ...] = _Z3  # [deg/s]
    alim3V3: int = 0  # [LSB]
    vrefEpson: int = 0  # [LSB]
    vrefIDG: int = 0  # [LSB]


@dataclass(frozen=True)
class GyrosOffsetsOption(NavdataOption):
    """Tag 4, 16 bytes: gyro offsets."""

    TAG: ClassVar[int] = 4
    SIZE: ClassVar[int] = 16
    CODES: ClassVar[str] = "3f"
    offset_g: tuple[float, ...] = _Z3


@dataclass(frozen=True)
class EulerAnglesOption(NavdataOption):
    """Tag 5, 12 bytes: accelerometer angles [mdeg]."""

    TAG: ClassVar[int] = 5
    SIZE: ClassVar[int] = 12
    CODES: ClassVar[str] = "f f"
    theta_a: float = 0.0  # [mdeg]
    phi_a: float = 0.0  # [mdeg]


@dataclass(frozen=True)
class ReferencesOption(NavdataOption):
    """Tag 6, 88 bytes: controller references (angles in mdeg)."""

    TAG: ClassVar[int] = 6
    SIZE: ClassVar[int] = 88
    CODES: ClassVar[str] = "i i i i i i i i f f f f f f I f f f f f i"
    ref_theta: int = 0
    ref_phi: int = 0
    ref_theta_I: int = 0
    ref_phi_I: int = 0
    ref_pitch: int = 0
    ref_roll: int = 0
    ref_yaw: int = 0
    ref_psi: int = 0
    vx_ref: float = 0.0
    vy_ref: float = 0.0
    theta_mod: float = 0.0
    phi_mod: float = 0.0
    k_v_x: float = 0.0
    k_v_y: float = 0.0
    k_mode: int = 0
    ui_time: float = 0.0
    ui_theta: float = 0.0
    ui_phi: float = 0.0
    ui_psi: float = 0.0
    ui_psi_accuracy: float = 0.0
    ui_seq: int = 0


@dataclass(frozen=True)
class TrimsOption(NavdataOption):
    """Tag 7, 16 bytes: trims."""

    TAG: ClassVar[int] = 7
    SIZE: ClassVar[int] = 16
    CODES: ClassVar[str] = "f f f"
    angular_rates_trim_r: float = 0.0
    euler_angles_trim_theta: float = 0.0
    euler_angles_trim_phi: float = 0.0


@dataclass(frozen=True)
class RcReferencesOption(NavdataOption):
    """Tag 8, 24 bytes: RC references."""

    TAG: ClassVar[int] = 8
    SIZE: ClassVar[int] = 24
    CODES: ClassVar[str] = "i i i i i"
    rc_ref_pitch: int = 0
    rc_ref_roll: int = 0
    rc_ref_yaw: int = 0
    rc_ref_gaz: int = 0
    rc_ref_ag: int = 0


@dataclass(frozen=True)
class PwmOption(NavdataOption):
    """Tag 9, 76 bytes: motor PWM (0–255) and controller internals."""

    TAG: ClassVar[int] = 9
    SIZE: ClassVar[int] = 76
    CODES: ClassVar[str] = "B B B B B B B B f f f f i i i f i i i f H H H H f f"
    motor1: int = 0
    motor2: int = 0
    motor3: int = 0
    motor4: int = 0
    sat_motor1: int = 0
    sat_motor2: int = 0
    sat_motor3: int = 0
    sat_motor4: int = 0
    gaz_feed_forward: float = 0.0
    gaz_altitude: float = 0.0
    altitude_integral: float = 0.0
    vz_ref: float = 0.0
    u_pitch: int = 0
    u_roll: int = 0
    u_yaw: int = 0
    yaw_u_I: float = 0.0
    u_pitch_planif: int = 0
    u_roll_planif: int = 0
    u_yaw_planif: int = 0
    u_gaz_planif: float = 0.0
    current_motor1: int = 0
    current_motor2: int = 0
    current_motor3: int = 0
    current_motor4: int = 0
    altitude_prop: float = 0.0
    altitude_der: float = 0.0


@dataclass(frozen=True)
class AltitudeOption(NavdataOption):
    """Tag 10, 56 bytes: altitude estimator; altitude_vision/raw in mm
    (altitude_raw = ultrasound), altitude_vz in mm/s."""

    TAG: ClassVar[int] = 10
    SIZE: ClassVar[int] = 56
    CODES: ClassVar[str] = "i f i i f f 3f I 2f I"
    altitude_vision: int = 0  # [mm]
    altitude_vz: float = 0.0  # [mm/s]
    altitude_ref: int = 0  # [mm]
    altitude_raw: int = 0  # [mm] ultrasound
    obs_accZ: float = 0.0
    obs_alt: float = 0.0
    obs_x: tuple[float, ...] = _Z3
    obs_state: int = 0
    est_vb: tuple[float, ...] = (0.0, 0.0)
    est_state: int = 0


@dataclass(frozen=True)
class VisionRawOption(NavdataOption):
    """Tag 11, 16 bytes."""

    TAG: ClassVar[int] = 11
    SIZE: ClassVar[int] = 16
    CODES: ClassVar[str] = "f f f"
    vision_tx_raw: float = 0.0
    vision_ty_raw: float = 0.0
    vision_tz_raw: float = 0.0


@dataclass(frozen=True)
class VisionOfOption(NavdataOption):
    """Tag 12, 44 bytes: optical-flow displacements."""

    TAG: ClassVar[int] = 12
    SIZE: ClassVar[int] = 44
    CODES: ClassVar[str] = "5f 5f"
    of_dx: tuple[float, ...] = (0.0,) * 5
    of_dy: tuple[float, ...] = (0.0,) * 5


@dataclass(frozen=True)
class VisionOption(NavdataOption):
    """Tag 13, 92 bytes: vision state; *_capture angles in mdeg, altitude mm,
    time_capture in TSECDEC format, body_v in mm/s."""

    TAG: ClassVar[int] = 13
    SIZE: ClassVar[int] = 92
    CODES: ClassVar[str] = "I i f f f f i f f f i I 3f f f f I I f f"
    vision_state: int = 0
    vision_misc: int = 0
    vision_phi_trim: float = 0.0
    vision_phi_ref_prop: float = 0.0
    vision_theta_trim: float = 0.0
    vision_theta_ref_prop: float = 0.0
    new_raw_picture: int = 0
    theta_capture: float = 0.0
    phi_capture: float = 0.0
    psi_capture: float = 0.0
    altitude_capture: int = 0
    time_capture: int = 0
    body_v: tuple[float, ...] = _Z3
    delta_phi: float = 0.0
    delta_theta: float = 0.0
    delta_psi: float = 0.0
    gold_defined: int = 0
    gold_reset: int = 0
    gold_x: float = 0.0
    gold_y: float = 0.0


@dataclass(frozen=True)
class VisionPerfOption(NavdataOption):
    """Tag 14, 108 bytes: vision timings."""

    TAG: ClassVar[int] = 14
    SIZE: ClassVar[int] = 108
    CODES: ClassVar[str] = "f f f f f f 20f"
    time_szo: float = 0.0
    time_corners: float = 0.0
    time_compute: float = 0.0
    time_tracking: float = 0.0
    time_trans: float = 0.0
    time_update: float = 0.0
    time_custom: tuple[float, ...] = (0.0,) * 20


@dataclass(frozen=True)
class TrackersSendOption(NavdataOption):
    """Tag 15, 364 bytes: 30 trackers (6 × 5 grid): locked flags, (x, y) points."""

    TAG: ClassVar[int] = 15
    SIZE: ClassVar[int] = 364
    CODES: ClassVar[str] = "30i 30x2i"
    locked: tuple[int, ...] = (0,) * 30
    point: tuple[tuple[int, ...], ...] = ((0, 0),) * 30


@dataclass(frozen=True)
class VisionDetectOption(NavdataOption):
    """Tag 16, 328 bytes: up to 4 detected tags. xc/yc/width/height
    normalised 0–1000, dist in cm, orientation_angle in degrees,
    type = (source << 16) | tag_type."""

    TAG: ClassVar[int] = 16
    SIZE: ClassVar[int] = 328
    CODES: ClassVar[str] = "I 4I 4I 4I 4I 4I 4I 4f 4x9f 4x3f 4I"
    nb_detected: int = 0
    type: tuple[int, ...] = _I4
    xc: tuple[int, ...] = _I4
    yc: tuple[int, ...] = _I4
    width: tuple[int, ...] = _I4
    height: tuple[int, ...] = _I4
    dist: tuple[int, ...] = _I4  # [cm]
    orientation_angle: tuple[float, ...] = _F4  # [deg]
    rotation: tuple[tuple[float, ...], ...] = _M33x4
    translation: tuple[tuple[float, ...], ...] = _V31x4
    camera_source: tuple[int, ...] = _I4


@dataclass(frozen=True)
class WatchdogOption(NavdataOption):
    """Tag 17, 8 bytes."""

    TAG: ClassVar[int] = 17
    SIZE: ClassVar[int] = 8
    CODES: ClassVar[str] = "i"
    watchdog: int = 0


@dataclass(frozen=True)
class AdcDataFrameOption(NavdataOption):
    """Tag 18, 40 bytes."""

    TAG: ClassVar[int] = 18
    SIZE: ClassVar[int] = 40
    CODES: ClassVar[str] = "I 32s"
    version: int = 0
    data_frame: bytes = bytes(32)


@dataclass(frozen=True)
class VideoStreamOption(NavdataOption):
    """Tag 19, 65 bytes: video encoder state; atcmd_mean_ref_gap in ms."""

    TAG: ClassVar[int] = 19
    SIZE: ClassVar[int] = 65
    CODES: ClassVar[str] = "B I I I I f I I I i i i i i I I"
    quant: int = 0
    frame_size: int = 0
    frame_number: int = 0
    atcmd_ref_seq: int = 0
    atcmd_mean_ref_gap: int = 0  # [ms]
    atcmd_var_ref_gap: float = 0.0
    atcmd_ref_quality: int = 0
    out_bitrate: int = 0
    desired_bitrate: int = 0
    data1: int = 0
    data2: int = 0
    data3: int = 0
    data4: int = 0
    data5: int = 0
    tcp_queue_level: int = 0
    fifo_queue_level: int = 0


@dataclass(frozen=True)
class GamesOption(NavdataOption):
    """Tag 20, 12 bytes."""

    TAG: ClassVar[int] = 20
    SIZE: ClassVar[int] = 12
    CODES: ClassVar[str] = "I I"
    double_tap_counter: int = 0
    finish_line_counter: int = 0


@dataclass(frozen=True)
class PressureRawOption(NavdataOption):
    """Tag 21, 18 bytes: barometer; temperature in 0.1 °C, pressure in Pa."""

    TAG: ClassVar[int] = 21
    SIZE: ClassVar[int] = 18
    CODES: ClassVar[str] = "i h i i"
    up: int = 0
    ut: int = 0
    temperature: int = 0  # [0.1 degC]
    pressure: int = 0  # [Pa]


@dataclass(frozen=True)
class MagnetoOption(NavdataOption):
    """Tag 22, 75 bytes: magnetometer; magneto_* vectors in mG, headings in deg."""

    TAG: ClassVar[int] = 22
    SIZE: ClassVar[int] = 75
    CODES: ClassVar[str] = "h h h 3f 3f 3f f f f B I f f f"
    mx: int = 0
    my: int = 0
    mz: int = 0
    magneto_raw: tuple[float, ...] = _Z3  # [mG]
    magneto_rectified: tuple[float, ...] = _Z3
    magneto_offset: tuple[float, ...] = _Z3
    heading_unwrapped: float = 0.0  # [deg]
    heading_gyro_unwrapped: float = 0.0
    heading_fusion_unwrapped: float = 0.0
    calibration_ok: int = 0  # char (1 byte)
    magneto_state: int = 0
    radius: float = 0.0
    error_mean: float = 0.0
    error_var: float = 0.0


@dataclass(frozen=True)
class WindSpeedOption(NavdataOption):
    """Tag 23, 56 bytes: wind estimator; wind_speed m/s, wind_angle rad (SDK comment)."""

    TAG: ClassVar[int] = 23
    SIZE: ClassVar[int] = 56
    CODES: ClassVar[str] = "f f f f f f f f f f f f f"
    wind_speed: float = 0.0
    wind_angle: float = 0.0
    wind_compensation_theta: float = 0.0
    wind_compensation_phi: float = 0.0
    state_x1: float = 0.0
    state_x2: float = 0.0
    state_x3: float = 0.0
    state_x4: float = 0.0
    state_x5: float = 0.0
    state_x6: float = 0.0
    magneto_debug1: float = 0.0
    magneto_debug2: float = 0.0
    magneto_debug3: float = 0.0


@dataclass(frozen=True)
class KalmanPressureOption(NavdataOption):
    """Tag 24, 72 bytes: barometric altitude filter (SDK bool_t = 4 bytes)."""

    TAG: ClassVar[int] = 24
    SIZE: ClassVar[int] = 72
    CODES: ClassVar[str] = "f f f f f f f f f f I f I f f I I"
    offset_pressure: float = 0.0
    est_z: float = 0.0
    est_zdot: float = 0.0
    est_bias_PWM: float = 0.0
    est_biais_pression: float = 0.0
    offset_US: float = 0.0
    prediction_US: float = 0.0
    cov_alt: float = 0.0
    cov_PWM: float = 0.0
    cov_vitesse: float = 0.0
    effet_sol: int = 0  # bool_t (4 bytes)
    somme_inno: float = 0.0
    rejet_US: int = 0  # bool_t
    u_multisinus: float = 0.0
    gaz_altitude: float = 0.0
    flag_multisinus: int = 0
    flag_multisinus_debut: int = 0


@dataclass(frozen=True)
class HdvideoStreamOption(NavdataOption):
    """Tag 25, 32 bytes: HD recording; usbkey sizes in kB, remaining time in s."""

    TAG: ClassVar[int] = 25
    SIZE: ClassVar[int] = 32
    CODES: ClassVar[str] = "I I I I I I I"
    state: int = 0
    storage_fifo_nb_packets: int = 0
    storage_fifo_size: int = 0
    usbkey_size: int = 0  # [kB]
    usbkey_freespace: int = 0  # [kB]
    frame_number: int = 0
    usbkey_remaining_time: int = 0  # [s]


@dataclass(frozen=True)
class WifiOption(NavdataOption):
    """Tag 26, 8 bytes: link quality word (peers read its bits as a float q and
    report 1 - q)."""

    TAG: ClassVar[int] = 26
    SIZE: ClassVar[int] = 8
    CODES: ClassVar[str] = "I"
    link_quality: int = 0


@dataclass(frozen=True)
class Zimmu3000Option(NavdataOption):
    """Tag 27 at 12 bytes (firmware < 2.4)."""

    TAG: ClassVar[int] = 27
    SIZE: ClassVar[int] = 12
    CODES: ClassVar[str] = "i f"
    vzimmuLSB: int = 0
    vzfind: float = 0.0


@dataclass(frozen=True)
class GpsOption(NavdataOption):
    """Tag 27 at 216 bytes (firmware 2.4.8, flight recorder GPS): lat/lon in
    degrees, elevation in m; last_frame_timestamp in TSECDEC format;
    satellites = 12 (sat id, c/n0) pairs. Layout from the node parser
    (ardrone_autonomy PR #95), not from the SDK."""

    TAG: ClassVar[int] = 27
    SIZE: ClassVar[int] = 216
    CODES: ClassVar[str] = (
        "d d d d i i i d d d d I f f f f f f f f f f d d f I f f f f f I 12x2B i I f f I"
    )
    lat: float = 0.0  # [deg]
    lon: float = 0.0  # [deg]
    elevation: float = 0.0
    hdop: float = 0.0
    data_available: int = 0
    zero_validated: int = 0
    wpt_validated: int = 0
    lat0: float = 0.0
    lon0: float = 0.0
    lat_fuse: float = 0.0
    lon_fuse: float = 0.0
    gps_state: int = 0
    x_traj: float = 0.0
    x_ref: float = 0.0
    y_traj: float = 0.0
    y_ref: float = 0.0
    theta_p: float = 0.0
    phi_p: float = 0.0
    theta_i: float = 0.0
    phi_i: float = 0.0
    theta_d: float = 0.0
    phi_d: float = 0.0
    vdop: float = 0.0
    pdop: float = 0.0
    speed: float = 0.0
    last_frame_timestamp: int = 0
    degree: float = 0.0
    degree_mag: float = 0.0
    ehpe: float = 0.0
    ehve: float = 0.0
    c_n0: float = 0.0
    nb_satellites: int = 0
    channels: tuple[tuple[int, ...], ...] = ((0, 0),) * 12  # (sat, cn0) pairs
    gps_plugged: int = 0
    ephemeris_status: int = 0
    vx_traj: float = 0.0
    vy_traj: float = 0.0
    firmware_status: int = 0


@dataclass(frozen=True)
class RawOption:
    """An option kept as bytes: unknown tag, or a known tag whose size is not
    the AR.Drone 2.0 one. ``payload`` excludes the 4-byte tag/size header."""

    tag: int
    payload: bytes = b""

    def encode(self) -> bytes:
        """The option bytes, header included.

        Raises:
            NavdataError: ``bad_field`` for a tag outside 0–0xFFFE or a payload
                longer than 65531 bytes.
        """
        if not 0 <= self.tag < CHECKSUM_TAG:
            raise NavdataError("bad_field", f"raw option tag {self.tag} outside 0..0xFFFE")
        size = len(self.payload) + 4
        if size > 0xFFFF:
            raise NavdataError("bad_field", f"raw option of {size} bytes > 65535")
        return _OPTION_HEADER.pack(self.tag, size) + bytes(self.payload)


OPTION_CLASSES: tuple[type[NavdataOption], ...] = (
    DemoOption,
    TimeOption,
    RawMeasuresOption,
    PhysMeasuresOption,
    GyrosOffsetsOption,
    EulerAnglesOption,
    ReferencesOption,
    TrimsOption,
    RcReferencesOption,
    PwmOption,
    AltitudeOption,
    VisionRawOption,
    VisionOfOption,
    VisionOption,
    VisionPerfOption,
    TrackersSendOption,
    VisionDetectOption,
    WatchdogOption,
    AdcDataFrameOption,
    VideoStreamOption,
    GamesOption,
    PressureRawOption,
    MagnetoOption,
    WindSpeedOption,
    KalmanPressureOption,
    HdvideoStreamOption,
    WifiOption,
    Zimmu3000Option,
    GpsOption,
)

for _cls in OPTION_CLASSES:
    _cls._compile()

#: (tag, size) -> option class
_BY_TAG_SIZE: dict[tuple[int, int], type[NavdataOption]] = {
    (c.TAG, c.SIZE): c for c in OPTION_CLASSES
}

AnyOption = Union[NavdataOption, RawOption]
O = TypeVar("O", bound=NavdataOption)


# --------------------------------------------------------------------------- packet


@dataclass(frozen=True)
class NavdataPacket:
    """One decoded navdata datagram.

    Args:
        state: the drone state word.
        sequence: packet sequence number (uint32).
        vision_flag: the header's vision word (uint32; SDK bool_t, 0 or 1).
        options: options in wire order (checksum excluded: computed on encode,
            verified on decode).
    """

    state: DroneState = field(default_factory=DroneState)
    sequence: int = 0
    vision_flag: int = 0
    options: tuple[AnyOption, ...] = ()

    @property
    def vision_defined(self) -> bool:
        return self.vision_flag != 0

    def get(self, option_class: type[O]) -> O | None:
        """First option of that class, or None."""
        for option in self.options:
            if type(option) is option_class:
                return option  # type: ignore[return-value]
        return None

    @property
    def demo(self) -> DemoOption | None:
        return self.get(DemoOption)

    @property
    def raw_options(self) -> tuple[RawOption, ...]:
        """Options kept as bytes (unknown tag or unexpected size)."""
        return tuple(o for o in self.options if isinstance(o, RawOption))


def navdata_checksum(data: bytes | bytearray | memoryview) -> int:
    """SDK checksum: arithmetic sum of the bytes, modulo 2**32."""
    return sum(data) & 0xFFFFFFFF


def encode_navdata(packet: NavdataPacket) -> bytes:
    """Serialise ``packet`` (header, options in order, checksum option).

    Raises:
        NavdataError: ``bad_field`` when a field does not fit its wire type.
    """
    for name in ("sequence", "vision_flag"):
        value = getattr(packet, name)
        if isinstance(value, bool) or not isinstance(value, int) or not 0 <= value <= 0xFFFFFFFF:
            raise NavdataError("bad_field", f"{name}={value!r} is not a uint32")
    out = bytearray(
        _HEADER.pack(NAVDATA_MAGIC, packet.state.to_word(), packet.sequence, packet.vision_flag)
    )
    for option in packet.options:
        if not isinstance(option, (NavdataOption, RawOption)):
            raise NavdataError("bad_field", f"not a navdata option: {type(option).__name__}")
        out += option.encode()
    out += _OPTION_HEADER.pack(CHECKSUM_TAG, _CHECKSUM_SIZE) + _U32.pack(navdata_checksum(out))
    return bytes(out)


def decode_navdata(data: bytes | bytearray | memoryview) -> NavdataPacket:
    """Decode one navdata datagram.

    Raises:
        NavdataError: for every malformed input, with reason ``not_bytes``,
            ``truncated``, ``bad_magic``, ``bad_option_size``, ``option_overrun``,
            ``too_many_options``, ``missing_checksum``, ``bad_checksum_option``,
            ``trailing_data`` or ``bad_checksum``; no other exception escapes
            (``malformed`` wraps an internal error of the decoder: a bug, never
            the answer to an input).
    """
    if not isinstance(data, (bytes, bytearray, memoryview)):
        raise NavdataError("not_bytes", f"expected bytes, got {type(data).__name__}")
    try:
        return _decode(bytes(data))
    except NavdataError:
        raise
    except (struct.error, ValueError, TypeError, IndexError, OverflowError) as exc:
        # Defensive: the contract is that only NavdataError leaves the decoder.
        raise NavdataError("malformed", f"{type(exc).__name__}: {exc}") from exc


def _decode(data: bytes) -> NavdataPacket:
    n = len(data)
    if n < NAVDATA_HEADER_SIZE + _CHECKSUM_SIZE:
        raise NavdataError("truncated", f"{n} bytes < 24 (header + checksum)")
    magic, word, sequence, vision_flag = _HEADER.unpack_from(data, 0)
    if magic != NAVDATA_MAGIC:
        raise NavdataError("bad_magic", f"magic 0x{magic:08x} != 0x{NAVDATA_MAGIC:08x}")
    options: list[AnyOption] = []
    offset = NAVDATA_HEADER_SIZE
    while True:
        if offset + 4 > n:
            raise NavdataError("missing_checksum", f"no checksum option before the end ({n} B)")
        tag, size = _OPTION_HEADER.unpack_from(data, offset)
        if tag == CHECKSUM_TAG:
            if size != _CHECKSUM_SIZE:
                raise NavdataError("bad_checksum_option", f"checksum option size {size} != 8")
            if offset + _CHECKSUM_SIZE > n:
                raise NavdataError("truncated", f"checksum option at {offset} cut at {n}")
            if offset + _CHECKSUM_SIZE != n:
                raise NavdataError(
                    "trailing_data", f"{n - offset - _CHECKSUM_SIZE} bytes after the checksum"
                )
            stored = _U32.unpack_from(data, offset + 4)[0]
            computed = navdata_checksum(memoryview(data)[:offset])
            if stored != computed:
                raise NavdataError("bad_checksum", f"stored {stored} != computed {computed}")
            break
        if size < 4:
            raise NavdataError("bad_option_size", f"option tag {tag} at {offset} has size {size}")
        if offset + size > n:
            raise NavdataError(
                "option_overrun", f"option tag {tag} size {size} at {offset} runs past {n}"
            )
        if len(options) == MAX_OPTIONS:
            raise NavdataError("too_many_options", f"more than {MAX_OPTIONS} options")
        cls = _BY_TAG_SIZE.get((tag, size))
        if cls is None:
            options.append(RawOption(tag, data[offset + 4 : offset + size]))
        else:
            options.append(cls.decode_payload(data, offset))
        offset += size
    return NavdataPacket(DroneState.from_word(word), sequence, vision_flag, tuple(options))
