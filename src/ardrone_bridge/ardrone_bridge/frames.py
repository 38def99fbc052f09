"""The ONLY place converting AR.Drone 2.0 conventions to REP 103 and back.

AR.Drone side (raw navdata, reference §3.5–3.7 and §7): angles in
milli-degrees, velocities in mm/s, accelerations in mg, rates in deg/s,
altitude in mm; body axes x forward, y right, z down (FRD); theta > 0 nose
up, phi > 0 right side down, psi > 0 clockwise seen from above; vz > 0 down.
PCMD (reference §2.4): roll + = tilt right, pitch + = nose up (fly backward),
gaz + = climb, yaw + = spin clockwise; each a fraction of the vehicle limits.

REP 103 side: body FLU (x forward, y left, z up), rad, m/s, m/s², m, rates
rad/s, yaw counter-clockwise. The project's ``cmd_vel`` follows
ardrone_autonomy: ``linear.x`` forward tilt, ``linear.y`` left tilt,
``linear.z`` climb rate, ``angular.z`` CCW yaw rate, fractions in [-1, 1].

FRD → FLU is the rotation by π about x: (x, y, z) → (x, -y, -z) for vectors,
(roll, pitch, yaw) → (roll, -pitch, -yaw) for the Euler angles; this is what
ardrone_autonomy does (rotX = phi, rotY = -theta, rotZ = -psi, vy → -vy,
vz → -vz, accs y/z negated, gyros y/z negated).

Every function name says its direction (``navdata_..._to_flu`` /
``flu_..._to_navdata``); the emulator uses the inverse functions so the two
sides can never disagree.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from .at_commands import PCMD_FLAG_PROGRESSIVE, Pcmd
from .errors import FramesError, VehicleLimitsError

__all__ = [
    "STANDARD_GRAVITY",
    "mdeg_to_rad",
    "rad_to_mdeg",
    "wrap_angle_rad",
    "navdata_attitude_to_flu",
    "flu_attitude_to_navdata",
    "navdata_velocity_to_flu",
    "flu_velocity_to_navdata",
    "phys_accs_to_flu_specific_force",
    "flu_specific_force_to_phys_accs",
    "phys_gyros_to_flu_rates",
    "flu_rates_to_phys_gyros",
    "altitude_mm_to_m",
    "altitude_m_to_mm",
    "battery_percent_to_fraction",
    "pressure_temperature_to_celsius",
    "navdata_time_to_seconds",
    "seconds_to_navdata_time",
    "VehicleLimits",
    "CmdVelFractions",
    "FluSetpoints",
    "clamp_unit",
    "cmd_vel_to_pcmd",
    "pcmd_to_cmd_vel",
    "cmd_vel_to_setpoints",
    "setpoints_to_cmd_vel",
    "pcmd_to_setpoints",
]

#: Conversion of mg to m/s² [m/s² per g] (ISO 80000 standard gravity).
STANDARD_GRAVITY = 9.80665

_MDEG_TO_RAD = math.pi / 180000.0


def mdeg_to_rad(mdeg: float) -> float:
    """Milli-degrees → radians."""
    return mdeg * _MDEG_TO_RAD


def rad_to_mdeg(rad: float) -> float:
    """Radians → milli-degrees."""
    return rad / _MDEG_TO_RAD


def wrap_angle_rad(angle: float) -> float:
    """Angle wrapped to [-π, π) [rad]."""
    return (angle + math.pi) % (2.0 * math.pi) - math.pi


# --------------------------------------------------------------------------- state


def navdata_attitude_to_flu(
    theta_mdeg: float, phi_mdeg: float, psi_mdeg: float, yaw_offset_rad: float = 0.0
) -> tuple[float, float, float]:
    """Navdata demo attitude → REP 103 body FLU Euler angles.

    Args:
        theta_mdeg: pitch, + nose up [mdeg].
        phi_mdeg: roll, + right side down [mdeg].
        psi_mdeg: heading, + clockwise seen from above [mdeg].
        yaw_offset_rad: yaw of the drone's psi = 0 direction in the target
            frame, CCW [rad]. 0 (default) = ardrone_autonomy's convention
            (yaw = -psi); π/2 if psi is a compass heading from north and the
            target frame is ENU.
    Returns:
        (roll, pitch, yaw) [rad], FLU: roll + = right side down, pitch + =
        nose down, yaw + = CCW, yaw wrapped to [-π, π).
    """
    roll = mdeg_to_rad(phi_mdeg)
    pitch = -mdeg_to_rad(theta_mdeg)
    yaw = wrap_angle_rad(yaw_offset_rad - mdeg_to_rad(psi_mdeg))
    return roll, pitch, yaw


def flu_attitude_to_navdata(
    roll_rad: float, pitch_rad: float, yaw_rad: float, yaw_offset_rad: float = 0.0
) -> tuple[float, float, float]:
    """Inverse of :func:`navdata_attitude_to_flu` (emulator side).

    Returns:
        (theta, phi, psi) [mdeg]; psi wrapped to [-180000, 180000).
    """
    theta = -rad_to_mdeg(pitch_rad)
    phi = rad_to_mdeg(roll_rad)
    psi = rad_to_mdeg(wrap_angle_rad(yaw_offset_rad - yaw_rad))
    return theta, phi, psi


def navdata_velocity_to_flu(
    vx_mmps: float, vy_mmps: float, vz_mmps: float
) -> tuple[float, float, float]:
    """Navdata velocity (x fwd, y right, z down) [mm/s] → FLU [m/s].

    The frame is the drone's (heading-aligned) body frame; see the notes doc
    for the doubt on whether vx/vy are tilt-compensated.
    """
    return vx_mmps / 1000.0, -vy_mmps / 1000.0, -vz_mmps / 1000.0


def flu_velocity_to_navdata(
    vx_mps: float, vy_mps: float, vz_mps: float
) -> tuple[float, float, float]:
    """FLU velocity [m/s] → navdata vx, vy, vz (x fwd, y right, z down) [mm/s]."""
    return vx_mps * 1000.0, -vy_mps * 1000.0, -vz_mps * 1000.0


def phys_accs_to_flu_specific_force(
    ax_mg: float, ay_mg: float, az_mg: float
) -> tuple[float, float, float]:
    """phys_measures.phys_accs (FRD) [mg] → FLU specific force [m/s²].

    At rest the drone reports z ≈ -1000 mg; the result is then ≈ (0, 0, +9.81),
    what sensor_msgs/Imu expects.
    """
    k = STANDARD_GRAVITY / 1000.0
    return ax_mg * k, -ay_mg * k, -az_mg * k


def flu_specific_force_to_phys_accs(
    fx_mps2: float, fy_mps2: float, fz_mps2: float
) -> tuple[float, float, float]:
    """FLU specific force [m/s²] → phys_accs (FRD) [mg]."""
    k = 1000.0 / STANDARD_GRAVITY
    return fx_mps2 * k, -fy_mps2 * k, -fz_mps2 * k


def phys_gyros_to_flu_rates(
    p_dps: float, q_dps: float, r_dps: float
) -> tuple[float, float, float]:
    """phys_measures.phys_gyros (FRD) [deg/s] → FLU body rates [rad/s]."""
    k = math.pi / 180.0
    return p_dps * k, -q_dps * k, -r_dps * k


def flu_rates_to_phys_gyros(
    wx_radps: float, wy_radps: float, wz_radps: float
) -> tuple[float, float, float]:
    """FLU body rates [rad/s] → phys_gyros (FRD) [deg/s]."""
    k = 180.0 / math.pi
    return wx_radps * k, -wy_radps * k, -wz_radps * k


def altitude_mm_to_m(altitude_mm: float) -> float:
    """Altitude above ground (demo altitude, ultrasound altitude_raw) [mm] → [m], + up."""
    return altitude_mm / 1000.0


def altitude_m_to_mm(altitude_m: float) -> int:
    """Altitude [m] → int32 [mm] (rounded, saturated to int32).

    Raises:
        FramesError: ``non_finite``.
    """
    if not math.isfinite(altitude_m):
        raise FramesError("non_finite", f"altitude {altitude_m!r} m")
    return max(-(2**31), min(2**31 - 1, round(altitude_m * 1000.0)))


def battery_percent_to_fraction(percent: float) -> float:
    """demo.vbat_flying_percentage [%] → fraction in [0, 1] (BatteryState.percentage)."""
    if not math.isfinite(percent):
        return math.nan
    return min(1.0, max(0.0, percent / 100.0))


def pressure_temperature_to_celsius(temperature_decideg: float) -> float:
    """pressure_raw.temperature [0.1 °C] → [°C]."""
    return temperature_decideg / 10.0


def navdata_time_to_seconds(word: int) -> float:
    """TSECDEC time word (11 bits s, 21 bits µs) → seconds."""
    return (word >> 21) + (word & 0x1FFFFF) * 1e-6


def seconds_to_navdata_time(t_s: float) -> int:
    """Seconds → TSECDEC word (seconds wrap modulo 2048).

    Raises:
        FramesError: ``non_finite`` or negative time.
    """
    if not math.isfinite(t_s) or t_s < 0:
        raise FramesError("non_finite", f"time {t_s!r} s")
    seconds = int(t_s)
    micros = min(999_999, round((t_s - seconds) * 1e6))
    return ((seconds & 0x7FF) << 21) | micros


# --------------------------------------------------------------------------- commands


@dataclass(frozen=True)
class VehicleLimits:
    """The drone's command scaling (what a PCMD fraction of 1 means).

    Args:
        euler_angle_max_rad: ``control:euler_angle_max`` [rad], (0, 0.52].
        control_vz_max_mps: ``control:control_vz_max`` [m/s], [0.2, 2.0]
            (Developer Guide range 200–2000 mm/s).
        control_yaw_radps: ``control:control_yaw`` [rad/s], [0.7, 6.11].
    Defaults are the indoor firmware defaults (12°, 0.7 m/s, 100°/s).

    Raises:
        VehicleLimitsError: ``out_of_range`` (non-finite included).
    """

    euler_angle_max_rad: float = 0.20943952
    control_vz_max_mps: float = 0.7
    control_yaw_radps: float = 1.7453293

    # Not a field (no annotation): accepted range of each limit.
    _RANGES = {
        "euler_angle_max_rad": (0.0, 0.52),
        "control_vz_max_mps": (0.2, 2.0),
        "control_yaw_radps": (0.7, 6.11),
    }

    def __post_init__(self) -> None:
        for name, (lo, hi) in self._RANGES.items():
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                raise VehicleLimitsError("bad_type", f"{name} must be a number")
            above = lo < value if lo == 0.0 else lo <= value  # 0 itself is not a limit
            ok = math.isfinite(value) and above and value <= hi
            if not ok:
                raise VehicleLimitsError("out_of_range", f"{name}={value!r} outside [{lo}, {hi}]")

    @classmethod
    def from_drone_config(
        cls, euler_angle_max: float, control_vz_max: float, control_yaw: float
    ) -> VehicleLimits:
        """From the drone's config values: [rad], [mm/s], [rad/s]."""
        return cls(euler_angle_max, control_vz_max / 1000.0, control_yaw)

    def to_drone_config(self) -> dict[str, str]:
        """``AT*CONFIG`` key → value text that sets these limits on the drone."""
        return {
            "control:euler_angle_max": repr(float(self.euler_angle_max_rad)),
            "control:control_vz_max": repr(float(round(self.control_vz_max_mps * 1000.0, 3))),
            "control:control_yaw": repr(float(self.control_yaw_radps)),
        }



@dataclass(frozen=True)
class CmdVelFractions:
    """The ``cmd_vel`` command in fractions of the vehicle limits (FLU).

    Attributes:
        linear_x: forward tilt fraction, + = nose down / accelerate forward.
        linear_y: left tilt fraction, + = left side down / accelerate left.
        linear_z: climb-rate fraction, + = up.
        angular_z: yaw-rate fraction, + = CCW seen from above.
        hover: True = the drone's own position hold (PCMD flag 0).
    """

    linear_x: float = 0.0
    linear_y: float = 0.0
    linear_z: float = 0.0
    angular_z: float = 0.0
    hover: bool = True


@dataclass(frozen=True)
class FluSetpoints:
    """Physical set points the drone's inner loop tracks (FLU, REP 103).

    Attributes:
        roll_rad: + = right side down.  pitch_rad: + = nose down (forward).
        climb_rate_mps: + = up.  yaw_rate_radps: + = CCW.
        hover: position hold (values are 0 then).
    """

    roll_rad: float = 0.0
    pitch_rad: float = 0.0
    climb_rate_mps: float = 0.0
    yaw_rate_radps: float = 0.0
    hover: bool = True


def clamp_unit(value: float) -> float:
    """Clamp to [-1, 1] (NaN is the caller's business: see :func:`cmd_vel_to_pcmd`)."""
    return -1.0 if value < -1.0 else 1.0 if value > 1.0 else float(value)


def cmd_vel_to_pcmd(
    linear_x: float,
    linear_y: float,
    linear_z: float,
    angular_z: float,
    angular_x: float = 0.0,
    angular_y: float = 0.0,
    hover_epsilon: float = 1e-6,
) -> Pcmd:
    """``cmd_vel`` fractions → AT*PCMD arguments (ardrone_autonomy convention).

    PCMD roll = -linear_y, pitch = -linear_x, gaz = linear_z, yaw = -angular_z,
    each clamped to [-1, 1]. If every one of the six Twist components is
    within ``hover_epsilon`` of 0 the result is hover (flag 0); angular_x or
    angular_y non-zero only disable that auto-hover (as ardrone_autonomy).
    Any non-finite component → hover: a NaN must never become a tilt.

    Args:
        linear_x, linear_y, linear_z, angular_z, angular_x, angular_y:
            ``cmd_vel`` components, fractions (see :class:`CmdVelFractions`).
        hover_epsilon: magnitude under which a component counts as zero.
    """
    try:
        raw = (linear_x, linear_y, linear_z, angular_z, angular_x, angular_y)
        values = [float(v) for v in raw]
    except (TypeError, ValueError):
        return Pcmd.hover()
    if not all(math.isfinite(v) for v in values):
        return Pcmd.hover()
    if all(abs(v) <= hover_epsilon for v in values):
        return Pcmd.hover()
    linear_x, linear_y, linear_z, angular_z = values[:4]
    return Pcmd(
        flag=PCMD_FLAG_PROGRESSIVE,
        roll=_plus_zero(-clamp_unit(linear_y)),
        pitch=_plus_zero(-clamp_unit(linear_x)),
        gaz=_plus_zero(clamp_unit(linear_z)),
        yaw=_plus_zero(-clamp_unit(angular_z)),
    )


def _plus_zero(value: float) -> float:
    # -0.0 would be sent as -2147483648; every client sends a plain 0.
    return 0.0 if value == 0.0 else value


def pcmd_to_cmd_vel(pcmd: Pcmd) -> CmdVelFractions:
    """AT*PCMD (as parsed by the emulator) → ``cmd_vel`` fractions.

    Flag bit 0 clear, or any non-finite value → hover. Values are clamped to
    [-1, 1] as the drone would.
    """
    values = (pcmd.roll, pcmd.pitch, pcmd.gaz, pcmd.yaw)
    if pcmd.is_hover or not all(math.isfinite(v) for v in values):
        return CmdVelFractions()
    return CmdVelFractions(
        linear_x=_plus_zero(-clamp_unit(pcmd.pitch)),
        linear_y=_plus_zero(-clamp_unit(pcmd.roll)),
        linear_z=_plus_zero(clamp_unit(pcmd.gaz)),
        angular_z=_plus_zero(-clamp_unit(pcmd.yaw)),
        hover=False,
    )


def cmd_vel_to_setpoints(command: CmdVelFractions, limits: VehicleLimits) -> FluSetpoints:
    """``cmd_vel`` fractions → physical FLU set points (emulator inner loop).

    roll = -linear_y · euler_max (left tilt = left side down = negative FLU
    roll), pitch = linear_x · euler_max, climb = linear_z · vz_max, yaw rate =
    angular_z · yaw_max. Non-finite fractions → hover.
    """
    values = (command.linear_x, command.linear_y, command.linear_z, command.angular_z)
    if command.hover or not all(math.isfinite(v) for v in values):
        return FluSetpoints()
    e = limits.euler_angle_max_rad
    return FluSetpoints(
        roll_rad=-clamp_unit(command.linear_y) * e,
        pitch_rad=clamp_unit(command.linear_x) * e,
        climb_rate_mps=clamp_unit(command.linear_z) * limits.control_vz_max_mps,
        yaw_rate_radps=clamp_unit(command.angular_z) * limits.control_yaw_radps,
        hover=False,
    )


def setpoints_to_cmd_vel(
    roll_rad: float,
    pitch_rad: float,
    climb_rate_mps: float,
    yaw_rate_radps: float,
    limits: VehicleLimits,
) -> CmdVelFractions:
    """Physical FLU set points (e.g. an LQR's attitude output) → ``cmd_vel``
    fractions, saturated to [-1, 1]. Any non-finite input → hover.

    Args:
        roll_rad: + right side down [rad].  pitch_rad: + nose down [rad].
        climb_rate_mps: + up [m/s].  yaw_rate_radps: + CCW [rad/s].
        limits: the drone's configured limits.
    """
    values = (roll_rad, pitch_rad, climb_rate_mps, yaw_rate_radps)
    if not all(math.isfinite(v) for v in values):
        return CmdVelFractions()
    e = limits.euler_angle_max_rad
    return CmdVelFractions(
        linear_x=clamp_unit(pitch_rad / e),
        linear_y=_plus_zero(clamp_unit(-roll_rad / e)),
        linear_z=clamp_unit(climb_rate_mps / limits.control_vz_max_mps),
        angular_z=clamp_unit(yaw_rate_radps / limits.control_yaw_radps),
        hover=False,
    )


def pcmd_to_setpoints(pcmd: Pcmd, limits: VehicleLimits) -> FluSetpoints:
    """AT*PCMD → physical FLU set points (what the emulated drone tracks).

    Equivalent to the drone's scaling: phi_ref = roll · euler_max (right side
    down), theta_ref = pitch · euler_max (nose up), vz_ref = gaz · vz_max
    (up), psi_rate = yaw · yaw_max (clockwise), expressed in FLU.
    """
    return cmd_vel_to_setpoints(pcmd_to_cmd_vel(pcmd), limits)
