"""Units and frames: hand-checked AR.Drone ↔ REP 103 cases, round trips,
cmd_vel → PCMD (signs, clamping, hover, non-finite), vehicle limits."""

from __future__ import annotations

import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from ardrone_bridge import frames as fr
from ardrone_bridge.at_commands import Pcmd, encode_command
from ardrone_bridge.errors import FramesError, VehicleLimitsError
from ardrone_bridge.frames import CmdVelFractions, VehicleLimits

approx = pytest.approx


def test_attitude_hand_checked():
    # Nose up 10 deg (theta +10000 mdeg) is a negative FLU pitch.
    assert fr.navdata_attitude_to_flu(10000.0, 0.0, 0.0) == approx((0.0, -math.radians(10), 0.0))
    # Right side down 5 deg (phi +5000) is a positive FLU roll.
    assert fr.navdata_attitude_to_flu(0.0, 5000.0, 0.0) == approx((math.radians(5), 0.0, 0.0))
    # Heading +90 deg clockwise is yaw -pi/2 (CCW positive).
    assert fr.navdata_attitude_to_flu(0.0, 0.0, 90000.0) == approx((0.0, 0.0, -math.pi / 2))
    # psi = 0 is north; with a compass offset pi/2 the ENU yaw of north is +pi/2.
    north = fr.navdata_attitude_to_flu(0, 0, 0, yaw_offset_rad=math.pi / 2)
    assert north[2] == approx(math.pi / 2)
    # East (psi = 90 deg) in ENU is yaw 0.
    assert fr.navdata_attitude_to_flu(0, 0, 90000, yaw_offset_rad=math.pi / 2)[2] == approx(0.0)
    assert fr.mdeg_to_rad(180000.0) == approx(math.pi)


def test_velocity_acceleration_rates_altitude_hand_checked():
    # vx forward 1 m/s, vy 0.5 m/s to the right, vz 0.2 m/s down.
    assert fr.navdata_velocity_to_flu(1000.0, 500.0, 200.0) == approx((1.0, -0.5, -0.2))
    # At rest the drone reports about -1000 mg on z: +g up in FLU.
    assert fr.phys_accs_to_flu_specific_force(0.0, 0.0, -1000.0) == approx((0.0, 0.0, 9.80665))
    f = fr.phys_accs_to_flu_specific_force(100.0, 200.0, 0.0)
    assert f == approx((0.980665, -1.96133, 0.0))
    # Rolling right at 90 deg/s (p > 0), yawing clockwise at 45 deg/s (r > 0).
    assert fr.phys_gyros_to_flu_rates(90.0, 0.0, 45.0) == approx((math.pi / 2, 0.0, -math.pi / 4))
    assert fr.altitude_mm_to_m(1234) == 1.234
    assert fr.altitude_m_to_mm(1.2346) == 1235
    assert fr.altitude_m_to_mm(1e12) == 2**31 - 1
    with pytest.raises(FramesError):
        fr.altitude_m_to_mm(float("nan"))
    assert fr.battery_percent_to_fraction(87) == 0.87
    assert fr.battery_percent_to_fraction(150) == 1.0
    assert fr.pressure_temperature_to_celsius(435) == 43.5
    assert fr.navdata_time_to_seconds(0x2D4EF0B5) == approx(362.979125)
    assert fr.seconds_to_navdata_time(362.979125) == 0x2D4EF0B5


_finite = st.floats(-1e4, 1e4, allow_nan=False)


@settings(max_examples=200, deadline=None)
@given(_finite, _finite, st.floats(-179999.0, 179999.0), _finite, _finite, _finite)
def test_state_conversions_round_trip(theta, phi, psi, a, b, c):
    back = fr.flu_attitude_to_navdata(*fr.navdata_attitude_to_flu(theta, phi, psi))
    assert back == approx((theta, phi, psi), abs=1e-6)
    assert fr.flu_velocity_to_navdata(*fr.navdata_velocity_to_flu(a, b, c)) == approx((a, b, c))
    force = fr.phys_accs_to_flu_specific_force(a, b, c)
    assert fr.flu_specific_force_to_phys_accs(*force) == approx((a, b, c))
    assert fr.flu_rates_to_phys_gyros(*fr.phys_gyros_to_flu_rates(a, b, c)) == approx((a, b, c))


def test_cmd_vel_to_pcmd_signs_match_ardrone_autonomy():
    # Forward (linear.x > 0) = nose down = negative PCMD pitch.
    assert fr.cmd_vel_to_pcmd(0.5, 0, 0, 0) == Pcmd(1, 0.0, -0.5, 0.0, 0.0)
    # Left (linear.y > 0) = negative PCMD roll.
    assert fr.cmd_vel_to_pcmd(0, 0.2, 0, 0) == Pcmd(1, -0.2, 0.0, 0.0, 0.0)
    # Up = positive gaz; CCW (angular.z > 0) = negative PCMD yaw.
    assert fr.cmd_vel_to_pcmd(0, 0, 0.1, 0) == Pcmd(1, 0.0, 0.0, 0.1, 0.0)
    assert fr.cmd_vel_to_pcmd(0, 0, 0, 1.0) == Pcmd(1, 0.0, 0.0, 0.0, -1.0)
    # The full wire form of "forward at half tilt": pitch -0.5 -> -1090519040.
    wire = encode_command(fr.cmd_vel_to_pcmd(0.5, 0, 0, 0), 7)
    assert wire == b"AT*PCMD=7,1,0,-1090519040,0,0\r"


def test_cmd_vel_clamps_and_hovers():
    assert fr.cmd_vel_to_pcmd(3.0, -2.0, 5.0, -9.0) == Pcmd(1, 1.0, -1.0, 1.0, 1.0)
    assert fr.cmd_vel_to_pcmd(0, 0, 0, 0) == Pcmd.hover()
    assert fr.cmd_vel_to_pcmd(1e-9, 0, 0, 0) == Pcmd.hover()
    # angular.x / angular.y only disable auto-hover (ardrone_autonomy).
    assert fr.cmd_vel_to_pcmd(0, 0, 0, 0, angular_x=0.3) == Pcmd(1, 0.0, 0.0, 0.0, 0.0)
    for bad in (float("nan"), float("inf"), -float("inf")):
        assert fr.cmd_vel_to_pcmd(0.5, bad, 0, 0) == Pcmd.hover()
    assert fr.cmd_vel_to_pcmd("x", 0, 0, 0) == Pcmd.hover()  # type: ignore[arg-type]
    # No -0.0 on the wire (it would be sent as -2147483648).
    assert b"-2147483648" not in encode_command(fr.cmd_vel_to_pcmd(0.0, 0.0, 0.0, 0.5), 1)


@settings(max_examples=300, deadline=None)
@given(*[st.floats(-1.0, 1.0, width=32) for _ in range(4)])
def test_pcmd_and_cmd_vel_are_mutual_inverses(x, y, z, w):
    pcmd = fr.cmd_vel_to_pcmd(x, y, z, w)
    back = fr.pcmd_to_cmd_vel(pcmd)
    if pcmd.is_hover:
        assert back.hover
    else:
        assert (back.linear_x, back.linear_y, back.linear_z, back.angular_z) == (x, y, z, w)


def test_pcmd_to_setpoints_physical_scaling():
    limits = VehicleLimits()  # 12 deg, 0.7 m/s, 100 deg/s
    sp = fr.pcmd_to_setpoints(Pcmd(1, 0.5, -1.0, 0.5, 1.0), limits)
    # PCMD roll +0.5: right side down 6 deg = FLU roll +6 deg.
    assert sp.roll_rad == approx(math.radians(6), rel=1e-6)
    # PCMD pitch -1: nose down 12 deg = FLU pitch +12 deg (forward).
    assert sp.pitch_rad == approx(math.radians(12), rel=1e-6)
    assert sp.climb_rate_mps == approx(0.35)
    # PCMD yaw +1: clockwise 100 deg/s = FLU yaw rate -100 deg/s.
    assert sp.yaw_rate_radps == approx(-math.radians(100), rel=1e-6)
    assert fr.pcmd_to_setpoints(Pcmd.hover(), limits).hover
    assert fr.pcmd_to_setpoints(Pcmd(1, float("nan"), 0, 0, 0), limits).hover


def test_setpoints_to_cmd_vel_inverts_and_saturates():
    limits = VehicleLimits.from_drone_config(0.21, 850.0, 1.75)
    c = fr.setpoints_to_cmd_vel(-0.105, 0.042, 0.425, -0.875, limits)
    assert (c.linear_x, c.linear_y, c.linear_z, c.angular_z) == approx((0.2, 0.5, 0.5, -0.5))
    sp = fr.cmd_vel_to_setpoints(c, limits)
    assert (sp.roll_rad, sp.pitch_rad, sp.climb_rate_mps, sp.yaw_rate_radps) == approx(
        (-0.105, 0.042, 0.425, -0.875)
    )
    big = fr.setpoints_to_cmd_vel(1.0, -1.0, 10.0, 10.0, limits)
    assert (big.linear_x, big.linear_y, big.linear_z, big.angular_z) == (-1.0, -1.0, 1.0, 1.0)
    assert fr.setpoints_to_cmd_vel(float("nan"), 0, 0, 0, limits) == CmdVelFractions()


def test_vehicle_limits_validation_and_config_text():
    assert VehicleLimits().to_drone_config() == {
        "control:euler_angle_max": "0.20943952",
        "control:control_vz_max": "700.0",
        "control:control_yaw": "1.7453293",
    }
    for kwargs in (
        {"euler_angle_max_rad": 0.6},
        {"euler_angle_max_rad": 0.0},
        {"control_vz_max_mps": 0.1},
        {"control_vz_max_mps": float("nan")},
        {"control_yaw_radps": 7.0},
    ):
        with pytest.raises(VehicleLimitsError):
            VehicleLimits(**kwargs)
