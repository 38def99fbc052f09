"""AR.Drone 2.0 embedded inner loops as identified linear models (DevKit transfer functions).

The AR.Drone firmware closes attitude, vertical-speed and yaw-rate loops on board; a client only
sends references (PCMD fractions of the vehicle limits). This module reproduces the closed-loop
responses of those loops with the transfer functions identified by the AR Drone Simulink
Development Kit (see ``docs/reference/vision_filters.md`` §5.1 and
config/ardrone_model.yaml):

* pitch command → pitch angle ``theta = (b1 s + b0)/(s^2 + a1 s + a0) u_pitch``
* roll command → roll angle, same structure;
* vertical-speed command → vertical speed, first order ``K/(tau s + 1)``;
* yaw-rate command → yaw rate, gain (optionally first order).

Frames and signs: the DevKit models are written in NED/FRD with AR.Drone PCMD signs. In this
project's REP 103 convention (body FLU, cmd_vel as in ardrone_autonomy): ``cmd.linear.x > 0`` tilts
forward, which is a *positive* FLU pitch (nose down), so ``theta_FLU = G_pitch * linear.x``;
``cmd.linear.y > 0`` tilts left, a *negative* FLU roll, so ``phi_FLU = -G_roll * linear.y``;
``linear.z`` is the climb rate and ``angular.z`` the CCW (ENU) yaw rate.

The command fractions are scaled by ``limit / identified_limit`` per channel, so with the limits in
force during identification (the firmware defaults) the responses are exactly the identified ones,
and a different ``euler_angle_max`` etc. scales them the way the firmware does.

The loops are linear time-invariant: they are advanced with an exact zero-order-hold discretisation
(matrix exponential), so a step response matches ``scipy.signal.step`` of the transfer function
to round-off.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from os import PathLike
from typing import Any

import numpy as np
from scipy.linalg import expm

from collab_uav_common.errors import ConfigError
from collab_uav_common.model_file import load_model_file


class InnerLoopError(ConfigError):
    """Invalid inner-loop parameters or model file."""


@dataclass(frozen=True)
class InnerLoopParams:
    """Identified AR.Drone inner-loop transfer functions (DevKit defaults).

    Attributes
    ----------
    pitch_num, pitch_den:
        Pitch command (fraction) → pitch angle (rad) numerator ``(b1, b0)`` and monic denominator
        ``(1, a1, a0)`` coefficients, descending powers of s.
    roll_num, roll_den:
        Same for roll.
    vz_gain:
        Vertical-speed DC gain, (m/s) per unit command.
    vz_time_constant:
        Vertical-speed time constant, s.
    yaw_rate_gain:
        Yaw rate per unit command, rad/s.
    yaw_rate_time_constant:
        Optional first-order lag of the yaw rate, s (0 = the identified pure gain).
    pitch_to_speed_gain, pitch_to_speed_pole:
        Identified translational response ``u = b/(s + a) theta`` (forward speed, m/s, per rad of
        forward tilt; the DevKit's NED form is ``-6.1543/(s + 0.6650)``). Used by the simulator
        to derive the drag that reproduces it.
    roll_to_speed_gain, roll_to_speed_pole:
        Same for lateral speed vs. right-down roll (DevKit ``4.7737/(s + 0.4596)``).
    identified_euler_angle_max, identified_control_vz_max, identified_control_yaw:
        Vehicle limits (rad, m/s, rad/s) in force when the models were identified; the command is
        scaled by ``limit / identified_limit``.
    source:
        Where the numbers come from (free text, for logs and docs).
    """

    pitch_num: tuple[float, ...] = (2.5139, 4.8661)
    pitch_den: tuple[float, ...] = (1.0, 3.9784, 11.9184)
    roll_num: tuple[float, ...] = (1.4834, 3.5236)
    roll_den: tuple[float, ...] = (1.0, 4.2683, 12.6865)
    vz_gain: float = 5.15291 / 5.81998
    vz_time_constant: float = 1.0 / 5.81998
    yaw_rate_gain: float = 1.26527
    yaw_rate_time_constant: float = 0.0
    pitch_to_speed_gain: float = 6.1543
    pitch_to_speed_pole: float = 0.6650
    roll_to_speed_gain: float = 4.7737
    roll_to_speed_pole: float = 0.4596
    identified_euler_angle_max: float = math.radians(12.0)
    identified_control_vz_max: float = 0.7
    identified_control_yaw: float = math.radians(100.0)
    source: str = 'AR Drone Simulink Development Kit V1.1 (tfest models, vision_filters.md §5.1)'

    def __post_init__(self) -> None:
        for name in ('pitch', 'roll'):
            num = tuple(float(c) for c in getattr(self, f'{name}_num'))
            den = tuple(float(c) for c in getattr(self, f'{name}_den'))
            if len(den) != 3 or not 1 <= len(num) <= 2:
                raise InnerLoopError(
                    f'{name}: need a second-order denominator (3 coefficients) and a numerator of '
                    f'order <= 1, got num={num} den={den}')
            if not all(math.isfinite(c) for c in num + den) or den[0] == 0.0:
                raise InnerLoopError(f'{name}: coefficients must be finite, leading den != 0')
            # Normalise to a monic denominator so the canonical realisation is direct.
            num = tuple(c / den[0] for c in ((0.0,) * (2 - len(num)) + num))
            den = tuple(c / den[0] for c in den)
            if den[1] <= 0.0 or den[2] <= 0.0:
                raise InnerLoopError(f'{name}: denominator {den} is not stable')
            object.__setattr__(self, f'{name}_num', num)
            object.__setattr__(self, f'{name}_den', den)
        for name in ('vz_gain', 'vz_time_constant', 'yaw_rate_gain', 'pitch_to_speed_gain',
                     'pitch_to_speed_pole', 'roll_to_speed_gain', 'roll_to_speed_pole',
                     'identified_euler_angle_max', 'identified_control_vz_max',
                     'identified_control_yaw'):
            value = float(getattr(self, name))
            if not (math.isfinite(value) and value > 0.0):
                raise InnerLoopError(f'{name} must be finite and positive, got {value}')
            object.__setattr__(self, name, value)
        tau = float(self.yaw_rate_time_constant)
        if not (math.isfinite(tau) and tau >= 0.0):
            raise InnerLoopError(f'yaw_rate_time_constant must be >= 0, got {tau}')
        object.__setattr__(self, 'yaw_rate_time_constant', tau)

    @classmethod
    def from_model_yaml(cls, path: str | PathLike[str]) -> InnerLoopParams:
        """Read the identified model from ``config/ardrone_model.yaml``.

        Keys not present keep their DevKit defaults. Accepted layout (a mapping, optionally under a
        top-level ``ardrone_model`` key)::

            pitch:          {num: [b1, b0], den: [1, a1, a0]}       # cmd -> theta (rad)
            roll:           {num: [...], den: [...]}
            vertical_speed: {gain: K, time_constant: tau}           # or num/den of K/(tau s+1)
            yaw_rate:       {gain: k}      # or yaw: {rate_gain: k} or {num: [k], den: [1, p]}
            limits:         {euler_angle_max, control_vz_max, control_yaw}  # at identification
            pitch_to_speed: {num: [b], den: [1, a]}                 # signs ignored (NED form)
            roll_to_speed:  {num: [b], den: [1, a]}
        """
        try:  # the one parser of the model file (collab_uav_common.model_file); any subset
            data, source = load_model_file(path, require=())
        except ConfigError as err:
            raise InnerLoopError.from_error(err) from None
        return cls.from_mapping(data, source=source)

    @classmethod
    def from_mapping(cls, data: dict[str, Any], source: str = '<mapping>') -> InnerLoopParams:
        """Build from an already-parsed model mapping (layout: :meth:`from_model_yaml`)."""
        if 'ardrone_model' in data and isinstance(data['ardrone_model'], dict):
            data = data['ardrone_model']
        kw: dict[str, Any] = {'source': source}

        def tf(key: str) -> tuple[tuple[float, ...], tuple[float, ...]] | None:
            block = data.get(key)
            if block is None:
                return None
            if not isinstance(block, dict) or 'num' not in block or 'den' not in block:
                raise InnerLoopError(f'{source}: key {key!r}: expected a mapping with num and den')
            try:
                return (tuple(float(c) for c in block['num']),
                        tuple(float(c) for c in block['den']))
            except (TypeError, ValueError):
                raise InnerLoopError(
                    f'{source}: key {key!r}: num/den must be number lists') from None

        for key in ('pitch', 'roll'):
            got = tf(key)
            if got is not None:
                kw[f'{key}_num'], kw[f'{key}_den'] = got
        vz = data.get('vertical_speed')
        if isinstance(vz, dict):
            if 'gain' in vz and 'time_constant' in vz:
                kw['vz_gain'] = float(vz['gain'])
                kw['vz_time_constant'] = float(vz['time_constant'])
            elif 'num' in vz and 'den' in vz:
                num, den = tf('vertical_speed') or ((), ())
                if len(den) != 2 or den[1] == 0.0:
                    raise InnerLoopError(f'{source}: vertical_speed must be first order')
                kw['vz_gain'] = num[-1] / den[1]
                kw['vz_time_constant'] = den[0] / den[1]
        yaw = data.get('yaw_rate')
        if isinstance(yaw, dict) and 'gain' in yaw:
            kw['yaw_rate_gain'] = float(yaw['gain'])
            if 'time_constant' in yaw:
                kw['yaw_rate_time_constant'] = float(yaw['time_constant'])
        elif isinstance(data.get('yaw'), dict):
            block = data['yaw']
            if 'rate_gain' in block:
                kw['yaw_rate_gain'] = abs(float(block['rate_gain']))
            else:
                got = tf('yaw')
                if got is not None:
                    kw['yaw_rate_gain'] = abs(got[0][-1] / got[1][0])
        limits = data.get('limits')
        if isinstance(limits, dict):
            # The limits in force during identification: full-scale command = these values.
            for key in ('euler_angle_max', 'control_vz_max', 'control_yaw'):
                if key in limits:
                    kw[f'identified_{key}'] = float(limits[key])
        for key, prefix in (('pitch_to_speed', 'pitch_to_speed'), ('roll_to_speed',
                                                                     'roll_to_speed')):
            got = tf(key)
            if got is not None:
                num, den = got
                if len(den) != 2 or den[0] == 0.0:
                    raise InnerLoopError(f'{source}: {key} must be first order')
                kw[f'{prefix}_gain'] = abs(num[-1] / den[0])
                kw[f'{prefix}_pole'] = abs(den[1] / den[0])
        return cls(**kw)


@dataclass(frozen=True)
class VehicleLimits:
    """Firmware limits that scale the command fractions (AR.Drone indoor defaults).

    euler_angle_max (rad), control_vz_max (m/s), control_yaw (rad/s).
    """

    euler_angle_max: float = math.radians(12.0)
    control_vz_max: float = 0.7
    control_yaw: float = math.radians(100.0)


@dataclass
class InnerLoopOutputs:
    """Inner-loop state of n UAVs at one instant (arrays of shape (n,), FLU/ENU, SI).

    roll, pitch (rad), roll_rate, pitch_rate (Euler-angle rates, rad/s), yaw (rad, unwrapped),
    yaw_rate (rad/s), vz (vertical speed reference, m/s), vz_dot (m/s^2), z_ref (integral of
    vz, m).
    """

    roll: np.ndarray
    pitch: np.ndarray
    yaw: np.ndarray
    roll_rate: np.ndarray
    pitch_rate: np.ndarray
    yaw_rate: np.ndarray
    vz: np.ndarray
    vz_dot: np.ndarray
    z_ref: np.ndarray


class InnerLoop:
    """n AR.Drone inner loops advanced on a fixed grid ``dt`` with exact ZOH discretisation.

    State per UAV: ``[xi_p, xi_p_dot, xi_r, xi_r_dot, vz, r, psi, z_ref]`` (controllable
    canonical realisations of the pitch and roll loops; vertical speed; yaw-rate lag state; yaw
    angle; integral of the vertical-speed reference, m, used by the simulator's altitude-hold
    integral action).
    """

    N_STATES = 8

    def __init__(self, params: InnerLoopParams, n: int, dt: float,
                 limits: VehicleLimits | None = None):
        if n < 1:
            raise InnerLoopError('need at least one UAV')
        if not (math.isfinite(dt) and dt > 0.0):
            raise InnerLoopError(f'dt must be positive, got {dt}')
        self.params = params
        self.limits = limits or VehicleLimits()
        self.n = n
        self.dt = dt
        self.A, self.B = self._continuous()
        self.C, self.D = self._outputs()
        self._steps: dict[float, tuple[np.ndarray, np.ndarray]] = {}
        self.Ad, self.Bd = self.transition(dt)
        self.z = np.zeros((n, self.N_STATES))
        self.u = np.zeros((n, 4))
        lim, p = self.limits, params
        self.scale = np.array([lim.euler_angle_max / p.identified_euler_angle_max,
                               -lim.euler_angle_max / p.identified_euler_angle_max,
                               lim.control_vz_max / p.identified_control_vz_max,
                               lim.control_yaw / p.identified_control_yaw])

    def _continuous(self) -> tuple[np.ndarray, np.ndarray]:
        p = self.params
        A = np.zeros((8, 8))
        B = np.zeros((8, 4))
        A[7, 4] = 1.0
        for k, den in ((0, p.pitch_den), (2, p.roll_den)):
            A[k, k + 1] = 1.0
            A[k + 1, k] = -den[2]
            A[k + 1, k + 1] = -den[1]
            B[k + 1, k // 2] = 1.0
        A[4, 4] = -1.0 / p.vz_time_constant
        B[4, 2] = p.vz_gain / p.vz_time_constant
        if p.yaw_rate_time_constant > 0.0:
            A[5, 5] = -1.0 / p.yaw_rate_time_constant
            B[5, 3] = p.yaw_rate_gain / p.yaw_rate_time_constant
            A[6, 5] = 1.0
        else:
            B[6, 3] = p.yaw_rate_gain
        return A, B

    def _outputs(self) -> tuple[np.ndarray, np.ndarray]:
        """Output map y = C z + D u for [roll, pitch, yaw, roll_rate, pitch_rate, yaw_rate, vz,
        vz_dot, z_ref]."""
        p = self.params
        C = np.zeros((9, 8))
        D = np.zeros((9, 4))
        C[8, 7] = 1.0
        # pitch: theta = b0 xi + b1 xi_dot ; theta_dot = b0 xi_dot + b1 xi_ddot
        for row_angle, row_rate, k, num, den, ch in ((1, 4, 0, p.pitch_num, p.pitch_den, 0),
                                                      (0, 3, 2, p.roll_num, p.roll_den, 1)):
            b1, b0 = num
            C[row_angle, k] = b0
            C[row_angle, k + 1] = b1
            C[row_rate, k] = -b1 * den[2]
            C[row_rate, k + 1] = b0 - b1 * den[1]
            D[row_rate, ch] = b1
        C[2, 6] = 1.0
        if p.yaw_rate_time_constant > 0.0:
            C[5, 5] = 1.0
        else:
            D[5, 3] = p.yaw_rate_gain
        C[6, 4] = 1.0
        C[7, 4] = -1.0 / p.vz_time_constant
        D[7, 2] = p.vz_gain / p.vz_time_constant
        return C, D

    def transition(self, h: float) -> tuple[np.ndarray, np.ndarray]:
        """Exact ZOH transition ``z(t+h) = Ad z(t) + Bd u`` (cached per h)."""
        key = round(h, 15)
        if key not in self._steps:
            k = self.N_STATES
            m = np.zeros((k + 4, k + 4))
            m[:k, :k] = self.A * h
            m[:k, k:] = self.B * h
            e = expm(m)
            self._steps[key] = (e[:k, :k].copy(), e[:k, k:].copy())
        return self._steps[key]

    def reset(self, index: int | None = None, yaw: float | None = None) -> None:
        """Zero the state of one UAV (or all); optionally set its yaw (rad)."""
        rows = slice(None) if index is None else slice(index, index + 1)
        self.z[rows] = 0.0
        self.u[rows] = 0.0
        if yaw is not None:
            self.z[rows, 6] = yaw

    def set_command(self, cmd: np.ndarray) -> None:
        """Set the (n,4) cmd_vel fractions [linear.x, linear.y, linear.z, angular.z] (clipped to
        [-1, 1]; NaN → 0) as the loop inputs for the following steps."""
        c = np.asarray(cmd, dtype=float).reshape(self.n, 4)
        c = np.clip(np.nan_to_num(c, nan=0.0, posinf=1.0, neginf=-1.0), -1.0, 1.0)
        self.u = c * self.scale

    def step(self, h: float | None = None) -> None:
        """Advance every loop by ``h`` (default ``dt``) s with the current command held."""
        Ad, Bd = (self.Ad, self.Bd) if h is None else self.transition(h)
        self.z = self.z @ Ad.T + self.u @ Bd.T

    def predict(self, h: float) -> np.ndarray:
        """State after ``h`` s without changing the loop (for RK4 stage times)."""
        Ad, Bd = self.transition(h)
        return self.z @ Ad.T + self.u @ Bd.T

    def outputs(self, z: np.ndarray | None = None) -> InnerLoopOutputs:
        """Outputs for the current state (or the given (n,8) state)."""
        zz = self.z if z is None else z
        y = zz @ self.C.T + self.u @ self.D.T
        return InnerLoopOutputs(roll=y[:, 0], pitch=y[:, 1], yaw=y[:, 2], roll_rate=y[:, 3],
                                pitch_rate=y[:, 4], yaw_rate=y[:, 5], vz=y[:, 6],
                                vz_dot=y[:, 7], z_ref=y[:, 8])

    def output_matrix(self, z: np.ndarray) -> np.ndarray:
        """(n,9) outputs [roll, pitch, yaw, roll_rate, pitch_rate, yaw_rate, vz, vz_dot, z_ref]."""
        return z @ self.C.T + self.u @ self.D.T
