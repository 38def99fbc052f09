"""Pure cores of the two position controllers (paper section 5.2), in the REP 103 convention.

Every axis is an LQR state feedback ``u = -K x`` on the identified AR.Drone axis model (see
:mod:`collab_uav_control.model` for the state definitions):

- X (forward, body-yaw frame): ``x = [position error, velocity, pitch/s, (pitch rate − b1 u)/s]``;
- Y (left, body-yaw frame):    ``x = [position error, velocity, roll/s, (roll rate − b1 u)/s]``;
- Z (up):                      ``x = [height error, vertical velocity − b1 u]``,

where ``s`` is the axis's attitude state scale and ``b1`` the feedthrough of the identified
attitude (or vertical-speed) transfer function: the model's last state is the rate minus its direct
response to the input, so the controller subtracts ``b1`` times the command it applied last
(:class:`AxisStateMap`). For the rear UAV's relative model the input enters with the opposite sign,
so the feedthrough does too.

Commands are the ardrone_autonomy ``cmd_vel`` fractions ``(x, y, z, yaw)`` in [-1, 1] of the
vehicle limits (DESIGN.md). Positions are in metres, angles in radians, rates in rad/s.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from collab_uav_common.geometry import wrap_angle, yaw_rotation

HOVER = np.zeros(4)


@dataclass(frozen=True)
class AxisStateMap:
    """How measured attitude and rates become the states of one identified axis model.

    attitude_scale: radians per attitude-state unit (1 when the state is in radians);
    feedthrough: b1, the direct term of the attitude (or vertical-speed) transfer function, in
    rad (or m/s) per unit command, already with the relative model's sign for the rear UAV.
    """

    attitude_scale: float = 1.0
    feedthrough: float = 0.0

    def horizontal(self, error_m: float, velocity_mps: float, attitude_rad: float,
                   rate_radps: float, last_command: float) -> np.ndarray:
        """[error, velocity, attitude state, attitude-rate state] of an X or Y axis model."""
        s = self.attitude_scale
        return np.array([error_m, velocity_mps, attitude_rad / s,
                         (rate_radps - self.feedthrough * last_command) / s])

    def vertical(self, error_m: float, velocity_mps: float, last_command: float) -> np.ndarray:
        """[error, vertical-speed state] of the Z axis model."""
        return np.array([error_m, velocity_mps - self.feedthrough * last_command])


@dataclass(frozen=True)
class AxisGains:
    """LQR gains of one vehicle in the code convention (u = -K x), plus the yaw gain.

    x, y: 4 gains on [position, velocity, angle, angle rate]; z: 2 gains on [height, vz];
    yaw: proportional gain [command fraction per rad] of equation (25).
    """

    x: np.ndarray
    y: np.ndarray
    z: np.ndarray
    yaw: float
    x_map: AxisStateMap = AxisStateMap()
    y_map: AxisStateMap = AxisStateMap()
    z_map: AxisStateMap = AxisStateMap()

    def __post_init__(self) -> None:
        for name, size in (('x', 4), ('y', 4), ('z', 2)):
            k = np.asarray(getattr(self, name), dtype=float)
            if k.shape != (size,) or not np.all(np.isfinite(k)):
                raise ValueError(f'gain {name} must be {size} finite numbers, got {k!r}')
            object.__setattr__(self, name, k)
        if not math.isfinite(self.yaw) or self.yaw < 0.0:
            raise ValueError(f'yaw gain must be finite and non-negative, got {self.yaw}')


@dataclass(frozen=True)
class VehicleState:
    """Full state of one UAV for the front autopilot.

    position_m: (x, y, z) in ``map`` (ENU); velocity_mps: (vx, vy, vz) in ``map``;
    rpy_rad: roll, pitch, yaw (FLU body → ENU); rates_radps: body rates (p, q, r), FLU.
    """

    position_m: np.ndarray
    velocity_mps: np.ndarray
    rpy_rad: np.ndarray
    rates_radps: np.ndarray

    def is_finite(self) -> bool:
        return bool(all(np.all(np.isfinite(np.asarray(a, dtype=float))) for a in
                        (self.position_m, self.velocity_mps, self.rpy_rad, self.rates_radps)))


@dataclass(frozen=True)
class RelativeState:
    """Relative state of the front UAV seen from the rear UAV (paper eq. 21–23).

    position_m: p_rel of the front UAV in the rear body-yaw frame (x forward, y left, z up);
    velocity_mps: v_rel = v_F − v_R in the same frame; attitude_rad: (roll_rel, pitch_rel) and
    rates_radps: (roll rate, pitch rate) of the relative model (front minus rear; with an unknown
    front attitude, minus the rear's own); bearing_rad: relative heading error of eq. (29) (the angle
    of the front UAV in the rear's view), used by the yaw loop.
    """

    position_m: np.ndarray
    velocity_mps: np.ndarray
    attitude_rad: np.ndarray
    rates_radps: np.ndarray
    bearing_rad: float

    def is_finite(self) -> bool:
        arrays = (self.position_m, self.velocity_mps, self.attitude_rad, self.rates_radps)
        return bool(all(np.all(np.isfinite(np.asarray(a, dtype=float))) for a in arrays)
                    and math.isfinite(self.bearing_rad))


class ReferenceFilter:
    """The intermediary low-pass filters on the references (paper section 7.3).

    A first-order discrete low-pass per channel, exact for a zero-order-hold input:
    ``r_f[k+1] = r_f[k] + (1 - exp(-ts/tau)) (r[k] - r_f[k])``. ``tau = 0`` passes the reference
    through unchanged. The filter starts at the first reference it sees.
    """

    def __init__(self, time_constants_s: np.ndarray | list[float], ts_s: float):
        taus = np.asarray(time_constants_s, dtype=float)
        if np.any(taus < 0) or not np.all(np.isfinite(taus)):
            raise ValueError('filter time constants must be finite and >= 0')
        with np.errstate(divide='ignore'):
            self._alpha = np.where(taus > 0, 1.0 - np.exp(-ts_s / np.where(taus > 0, taus, 1.0)),
                                   1.0)
        self._state: np.ndarray | None = None

    def reset(self) -> None:
        self._state = None

    def step(self, reference: np.ndarray) -> np.ndarray:
        r = np.asarray(reference, dtype=float)
        if self._state is None:
            self._state = r.copy()
        else:
            self._state = self._state + self._alpha * (r - self._state)
        return self._state.copy()


def clamp_command(command: np.ndarray) -> np.ndarray:
    """Clamp (x, y, z, yaw) fractions to [-1, 1]; anything non-finite gives hover."""
    c = np.asarray(command, dtype=float)
    if c.shape != (4,) or not np.all(np.isfinite(c)):
        return HOVER.copy()
    return np.clip(c, -1.0, 1.0)


class FrontAutopilot:
    """LQR position autopilot of the front UAV (paper section 5.2.1).

    The horizontal position error and velocity are expressed in the body-yaw frame, because the
    identified X and Y axis models act along the vehicle's heading; the yaw loop is proportional.
    """

    def __init__(self, gains: AxisGains, ts_s: float,
                 reference_filter_tau_s: tuple[float, float, float, float] = (0, 0, 0, 0)):
        self.gains = gains
        self.ts_s = ts_s
        self.reference_filter = ReferenceFilter(list(reference_filter_tau_s), ts_s)
        self.last_filtered_reference: np.ndarray | None = None
        self.last_command = HOVER.copy()

    def reset(self) -> None:
        self.reference_filter.reset()
        self.last_filtered_reference = None
        self.last_command = HOVER.copy()

    def note_applied(self, command: np.ndarray) -> None:
        """Tell the core which command the vehicle got instead of its own (e.g. a hover)."""
        self.last_command = np.asarray(command, dtype=float).copy()

    def step(self, reference: np.ndarray, state: VehicleState) -> np.ndarray:
        """One control period: reference (x, y, z [m, map], yaw [rad]) → cmd_vel fractions."""
        ref = np.asarray(reference, dtype=float)
        if ref.shape != (4,) or not np.all(np.isfinite(ref)) or not state.is_finite():
            return HOVER.copy()
        ref = ref.copy()
        # Filter the yaw reference as a continuous angle next to the current heading.
        ref[3] = state.rpy_rad[2] + wrap_angle(ref[3] - state.rpy_rad[2])
        filtered = self.reference_filter.step(ref)
        self.last_filtered_reference = filtered
        roll, pitch, yaw = (float(a) for a in state.rpy_rad)
        rot = yaw_rotation(yaw)
        error_b = rot.T @ (np.asarray(state.position_m[:2]) - filtered[:2])
        velocity_b = rot.T @ np.asarray(state.velocity_mps[:2])
        p_rate, q_rate = float(state.rates_radps[0]), float(state.rates_radps[1])
        g, last = self.gains, self.last_command
        x_state = g.x_map.horizontal(error_b[0], velocity_b[0], pitch, q_rate, last[0])
        y_state = g.y_map.horizontal(error_b[1], velocity_b[1], roll, p_rate, last[1])
        z_state = g.z_map.vertical(state.position_m[2] - filtered[2], state.velocity_mps[2],
                                   last[2])
        u = np.array([
            -self.gains.x @ x_state,
            -self.gains.y @ y_state,
            -self.gains.z @ z_state,
            self.gains.yaw * wrap_angle(filtered[3] - yaw),
        ])
        self.last_command = clamp_command(u)
        return self.last_command.copy()


class RearController:
    """Relative-position LQR of the rear UAV (paper section 5.2.2, eqs. 22, 23, 25 and 29).

    Equation (23), ``u = diag(Kx, Ky, Kz) e_p − K_xyz [v_rel, η_rel, ζ]`` with
    ``e_p = r_p − p_rel`` (eq. 22, p_rel already in the rear body-yaw frame), is the same as
    ``u = −K [p_rel − r_p, v_rel, η_rel, ζ]`` with the gains of the relative model. The yaw command
    of eq. (25) drives the bearing of the front UAV (eq. 29) to zero so the camera keeps it in view.
    """

    def __init__(self, gains: AxisGains, ts_s: float,
                 reference_filter_tau_s: tuple[float, float, float] = (0, 0, 0)):
        self.gains = gains
        self.ts_s = ts_s
        self.reference_filter = ReferenceFilter(list(reference_filter_tau_s), ts_s)
        self.last_command = HOVER.copy()

    def reset(self) -> None:
        self.reference_filter.reset()
        self.last_command = HOVER.copy()

    def note_applied(self, command: np.ndarray) -> None:
        """Tell the core which command the vehicle got instead of its own (e.g. a hover)."""
        self.last_command = np.asarray(command, dtype=float).copy()

    def step(self, relative_reference: np.ndarray, state: RelativeState) -> np.ndarray:
        """One control period: desired p_rel (x, y, z) [m, rear body-yaw] → cmd_vel fractions."""
        ref = np.asarray(relative_reference, dtype=float)
        if ref.shape != (3,) or not np.all(np.isfinite(ref)) or not state.is_finite():
            return HOVER.copy()
        r = self.reference_filter.step(ref)
        p = np.asarray(state.position_m, dtype=float)
        v = np.asarray(state.velocity_mps, dtype=float)
        roll_rel, pitch_rel = (float(a) for a in state.attitude_rad)
        roll_rate, pitch_rate = (float(a) for a in state.rates_radps)
        g, last = self.gains, self.last_command
        x_state = g.x_map.horizontal(p[0] - r[0], v[0], pitch_rel, pitch_rate, last[0])
        y_state = g.y_map.horizontal(p[1] - r[1], v[1], roll_rel, roll_rate, last[1])
        z_state = g.z_map.vertical(p[2] - r[2], v[2], last[2])
        u = np.array([
            -self.gains.x @ x_state,
            -self.gains.y @ y_state,
            -self.gains.z @ z_state,
            self.gains.yaw * wrap_angle(state.bearing_rad),
        ])
        self.last_command = clamp_command(u)
        return self.last_command.copy()


def relative_state_from_poses(front_position_m: np.ndarray, front_rpy_rad: np.ndarray,
                              front_velocity_mps: np.ndarray, front_rates_radps: np.ndarray,
                              rear_position_m: np.ndarray, rear_rpy_rad: np.ndarray,
                              rear_velocity_mps: np.ndarray,
                              rear_rates_radps: np.ndarray) -> RelativeState:
    """Relative state from two world poses (motion-capture mode, paper section 7.2).

    p_rel = R_z(ψ_R)ᵀ (p_F − p_R) (eq. 22's rotation into the rear body-yaw frame, with the
    vertical kept along world z), v_rel likewise from v_F − v_R (eq. 21), the relative attitude
    η_rel = η_F − η_R and the bearing atan2(y_rel, x_rel) of eq. (29).
    """
    rot = yaw_rotation(float(rear_rpy_rad[2]))
    dp = np.asarray(front_position_m, dtype=float) - np.asarray(rear_position_m, dtype=float)
    dv = np.asarray(front_velocity_mps, dtype=float) - np.asarray(rear_velocity_mps, dtype=float)
    p_xy = rot.T @ dp[:2]
    v_xy = rot.T @ dv[:2]
    attitude = np.array([front_rpy_rad[0] - rear_rpy_rad[0], front_rpy_rad[1] - rear_rpy_rad[1]])
    rates = np.array([front_rates_radps[0] - rear_rates_radps[0],
                      front_rates_radps[1] - rear_rates_radps[1]])
    return RelativeState(np.array([p_xy[0], p_xy[1], dp[2]]), np.array([v_xy[0], v_xy[1], dv[2]]),
                         attitude, rates, math.atan2(p_xy[1], p_xy[0]))


class PoseDifferentiator:
    """Velocity and body rates from successive poses (motion capture gives poses only).

    Finite differences at the sample interval followed by a first-order low-pass with time
    constant ``tau_s``; the first sample gives zero velocity. A repeated sample is ignored; a time
    step backwards (a reset or a looped bag) restarts the differentiator.
    """

    def __init__(self, tau_s: float = 0.1):
        if not (tau_s >= 0.0 and math.isfinite(tau_s)):
            raise ValueError('tau_s must be finite and >= 0')
        self.tau_s = tau_s
        self._last: tuple[float, np.ndarray, np.ndarray] | None = None
        self.velocity_mps = np.zeros(3)
        self.rates_radps = np.zeros(3)
        self.restarts = 0

    def update(self, t_s: float, position_m: np.ndarray, rpy_rad: np.ndarray) -> None:
        p = np.asarray(position_m, dtype=float)
        a = np.asarray(rpy_rad, dtype=float)
        if self._last is not None:
            dt = t_s - self._last[0]
            if abs(dt) < 1e-9:
                return  # the same sample again (a re-sent message): nothing new to learn
            if dt < 0.0:
                self.restarts += 1
                self._last = None
        if self._last is None:
            self._last = (t_s, p, a)
            self.velocity_mps = np.zeros(3)
            self.rates_radps = np.zeros(3)
            return
        t0, p0, a0 = self._last
        dt = t_s - t0
        v_raw = (p - p0) / dt
        da = np.array([wrap_angle(float(x)) for x in (a - a0)])
        euler_rates = da / dt
        roll, pitch = float(a[0]), float(a[1])
        # Euler-angle rates → body rates (Z-Y-X): p = φ̇ − sinθ ψ̇, q = cosφ θ̇ + sinφ cosθ ψ̇,
        # r = −sinφ θ̇ + cosφ cosθ ψ̇.
        w_raw = np.array([
            euler_rates[0] - math.sin(pitch) * euler_rates[2],
            math.cos(roll) * euler_rates[1] + math.sin(roll) * math.cos(pitch) * euler_rates[2],
            -math.sin(roll) * euler_rates[1] + math.cos(roll) * math.cos(pitch) * euler_rates[2],
        ])
        alpha = 1.0 if self.tau_s == 0.0 else 1.0 - math.exp(-dt / self.tau_s)
        self.velocity_mps = self.velocity_mps + alpha * (v_raw - self.velocity_mps)
        self.rates_radps = self.rates_radps + alpha * (w_raw - self.rates_radps)
        self._last = (t_s, p, a)
