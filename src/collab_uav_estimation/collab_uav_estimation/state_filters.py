"""Per-axis discrete linear Kalman filters giving the LQRs their full state (paper §2, §5.2, §7.1).

The paper feeds its LQRs with full state per axis: X/Y = [position, velocity, attitude angle,
attitude rate] and Z = [height, vertical velocity], estimated by "discrete linear Kalman filters"
at the control period (0.065 s). This module is generic: an :class:`AxisModel` holds the continuous
(A, B) of one axis (from ``config/ardrone_model.yaml``, REP 103 code convention) plus the output
map y_phys = C x + D u from the model state to the physical quantities. :class:`AxisKalmanFilter`
discretises it with a zero-order hold and fuses whichever measurements are present: velocity
(optical flow), angle and rate (IMU), height (vertical filter) and, optionally, an absolute
position (motion capture). Without a position measurement, position is dead reckoning: its
variance grows without bound, which the covariance reports honestly.

:class:`VehicleStateEstimator` is the facade a node calls with raw sensor samples. The front UAV
"integrates its ground velocities corrected by its yaw angle to estimate its position" (§7.4), so
the world (``map``, ENU) position is the integral of R(ψ) times the heading-frame position
increments of the X/Y filters: it drifts, as in the paper, unless motion capture is fused.
"""
from __future__ import annotations

import math
import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import scipy.linalg

from collab_uav_common.model_file import load_model_file
from collab_uav_common.errors import ConfigError
from collab_uav_common.geometry import (quaternion_from_rpy, rotation_from_quaternion,
                                        rpy_from_quaternion, yaw_rotation)
from collab_uav_estimation.filter_config import StateFilterConfig, VerticalFilterConfig
from collab_uav_estimation.vertical_filter import VerticalFilter

__all__ = [
    'AxisModel', 'axis_model_from_dict', 'load_axis_models', 'discretize_zoh',
    'discretize_process_noise', 'AxisKalmanFilter', 'OdometryEstimate', 'VehicleStateEstimator',
    'FrontOdometry', 'HORIZONTAL_OUTPUTS', 'VERTICAL_OUTPUTS',
]

HORIZONTAL_OUTPUTS = ('position', 'velocity', 'angle', 'rate')
VERTICAL_OUTPUTS = ('position', 'velocity')


@dataclass(frozen=True)
class AxisModel:
    """Continuous linear model of one axis: ẋ = A x + B u, y_phys = C x + D u.

    a : (n, n); b : (n,); c : (m, n) and d : (m,) map the model state to the physical outputs named
    in ``outputs`` (X/Y: position [m], velocity [m/s], angle [rad], rate [rad/s]; Z: position
    (height) [m], velocity [m/s]). u is the normalised command (cmd_vel convention).
    """

    name: str
    a: np.ndarray
    b: np.ndarray
    c: np.ndarray
    d: np.ndarray
    outputs: tuple[str, ...]

    def __post_init__(self) -> None:
        n = self.a.shape[0]
        m = len(self.outputs)
        if (self.a.shape != (n, n) or self.b.shape != (n,) or self.c.shape != (m, n)
                or self.d.shape != (m,)):
            raise ConfigError(f'axis {self.name}: inconsistent model matrix shapes')
        for arr in (self.a, self.b, self.c, self.d):
            if not np.all(np.isfinite(arr)):
                raise ConfigError(f'axis {self.name}: model matrices must be finite')

    @classmethod
    def from_state_space(cls, name: str, a: Any, b: Any, c: Any = None,
                         d: Any = None) -> AxisModel:
        """An axis from continuous (A, B); C defaults to I (states are the physical outputs).

        4 states are named (position, velocity, angle, rate), 2 states (position, velocity).
        """
        a_arr = np.atleast_2d(np.asarray(a, dtype=float))
        n = a_arr.shape[0]
        outputs = {4: HORIZONTAL_OUTPUTS, 2: VERTICAL_OUTPUTS}.get(n)
        if outputs is None:
            raise ConfigError(f'axis {name}: expected 4 or 2 states, got {n}')
        c_arr = np.eye(n) if c is None else np.atleast_2d(np.asarray(c, dtype=float))
        d_arr = np.zeros(n) if d is None else np.asarray(d, dtype=float).reshape(-1)
        return cls(name, a_arr, np.asarray(b, dtype=float).reshape(-1), c_arr, d_arr, outputs)


def _matrix(value: Any, where: str) -> np.ndarray:
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ConfigError('expected a numeric matrix', key=where) from None
    return arr


def axis_model_from_dict(name: str, data: Mapping[str, Any]) -> AxisModel:
    """Build an :class:`AxisModel` from one ``axes.<name>`` entry of ``ardrone_model.yaml``.

    X/Y states are [p, v, att/scale, (att_rate − b1 u)/scale] and Z states [z, vz − b1 u] (see the
    header of ``ardrone_model.yaml``); the output map undoes the scaling and the feedthrough.
    """
    try:
        a = _matrix(data['A'], f'axes.{name}.A')
        b = _matrix(data['B'], f'axes.{name}.B').reshape(-1)
        tf = data.get('tf', {}) or {}
    except KeyError as err:
        raise ConfigError('missing', key=f'axes.{name}.{err.args[0]}') from None
    n = a.shape[0]
    if n == 4:
        scale = float(tf.get('attitude_state_scale', 1.0))
        b1 = float(tf.get('b1', 0.0))
        c = np.diag([1.0, 1.0, scale, scale])
        d = np.array([0.0, 0.0, 0.0, b1])
        return AxisModel(name, a, b, c, d, HORIZONTAL_OUTPUTS)
    if n == 2:
        b1 = float(tf.get('b1', 0.0))
        return AxisModel(name, a, b, np.eye(2), np.array([0.0, b1]), VERTICAL_OUTPUTS)
    raise ConfigError(f'expected 4 (X/Y) or 2 (Z) states, got {n}', key=f'axes.{name}.A')


def load_axis_models(path: str | os.PathLike[str] | None = None) -> dict[str, AxisModel]:
    """The x, y and z axis models of ``ardrone_model.yaml`` (configuration folder or ``path``),
    read by the one parser of that file (:mod:`collab_uav_common.model_file`)."""
    data, _ = load_model_file(path, require=('axes',))
    axes = data['axes']
    return {name: axis_model_from_dict(name, axes[name]) for name in ('x', 'y', 'z')}


def discretize_zoh(a: np.ndarray, b: np.ndarray, ts: float) -> tuple[np.ndarray, np.ndarray]:
    """Zero-order-hold discretisation over ``ts`` [s]: (A_d, B_d) = exp([[A, B], [0, 0]] ts)."""
    n = a.shape[0]
    m = np.zeros((n + 1, n + 1))
    m[:n, :n] = a
    m[:n, n] = b
    e = scipy.linalg.expm(m * ts)
    return e[:n, :n], e[:n, n]


def discretize_process_noise(a: np.ndarray, qc: np.ndarray, ts: float) -> np.ndarray:
    """Van Loan: Q_d = ∫₀^ts e^{Aτ} Q_c e^{Aᵀτ} dτ for a continuous white-noise density Q_c."""
    n = a.shape[0]
    m = np.zeros((2 * n, 2 * n))
    m[:n, :n] = -a
    m[:n, n:] = qc
    m[n:, n:] = a.T
    e = scipy.linalg.expm(m * ts)
    phi = e[n:, n:].T
    qd = phi @ e[:n, n:]
    return 0.5 * (qd + qd.T)


class AxisKalmanFilter:
    """Discrete linear Kalman filter of one axis (ZOH model, sequential scalar updates).

    Parameters
    ----------
    model : the continuous axis model.
    ts : nominal sample time [s] (the discretisation is cached for it; other steps are
        discretised on the fly).
    process_noise_std : continuous white-noise density per physical output (same order as
        ``model.outputs``), [unit/√s]; mapped into the model state through C⁻¹.
    input_noise_std : uncertainty of the commanded input (normalised command units).
    measurement_noise_std : standard deviation per physical output name.
    initial_std : initial standard deviation per physical output.
    max_gap : a step longer than this [s] resets the filter.
    """

    def __init__(self, model: AxisModel, ts: float, process_noise_std: Sequence[float],
                 input_noise_std: float, measurement_noise_std: Mapping[str, float],
                 initial_std: Sequence[float], max_gap: float = 1.0) -> None:
        if not (ts > 0.0 and math.isfinite(ts)):
            raise ConfigError(f'ts must be positive, got {ts}', key='ts')
        self.model = model
        self.ts = ts
        self.max_gap = max_gap
        n = model.a.shape[0]
        c_inv = np.linalg.pinv(model.c)
        qc = c_inv @ np.diag(np.asarray(process_noise_std, dtype=float) ** 2) @ c_inv.T
        qc = qc + np.outer(model.b, model.b) * input_noise_std ** 2
        self._qc = 0.5 * (qc + qc.T)
        self._disc_cache: dict[float, tuple[np.ndarray, np.ndarray, np.ndarray]] = {}
        self._discretized(ts)
        unknown = set(measurement_noise_std) - set(model.outputs)
        if unknown:
            raise ConfigError(f'axis {model.name}: unknown measurement(s) {sorted(unknown)}')
        self._r = {k: float(v) ** 2 for k, v in measurement_noise_std.items()}
        self._p0 = c_inv @ np.diag(np.asarray(initial_std, dtype=float) ** 2) @ c_inv.T
        self._n = n
        self.counters = {'time_jumps': 0, 'gaps': 0, 'measurements_rejected': 0,
                         'inputs_rejected': 0, 'steps': 0}
        self.reset()

    def _discretized(self, dt: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        key = round(dt, 9)
        hit = self._disc_cache.get(key)
        if hit is None:
            ad, bd = discretize_zoh(self.model.a, self.model.b, dt)
            qd = discretize_process_noise(self.model.a, self._qc, dt)
            hit = (ad, bd, qd)
            if len(self._disc_cache) < 64:
                self._disc_cache[key] = hit
        return hit

    def reset(self, x0: np.ndarray | None = None) -> None:
        """Initial covariance, state ``x0`` (model coordinates) or zero; time unknown."""
        self.x = np.zeros(self._n) if x0 is None else np.asarray(x0, dtype=float).copy()
        self.p = self._p0.copy()
        self.t = float('nan')
        self.u = 0.0

    def step(self, t: float, measurements: Mapping[str, float] | None = None,
             u: float | None = None) -> None:
        """Predict to ``t`` [s] with the input held since the last step, fuse ``measurements``.

        ``measurements`` maps output names (``model.outputs``) to values in physical units; NaN
        values are rejected and counted. ``u`` (normalised command) is then held for the next
        interval; a NaN ``u`` is rejected (counted) and the previous input kept. A step with
        dt ≤ 0 (time jump) or dt > ``max_gap`` resets the filter (counted) and restarts from ``t``.
        """
        if not math.isfinite(t):
            self.counters['inputs_rejected'] += 1
            return
        if math.isfinite(self.t):
            dt = t - self.t
            if dt <= 0.0:
                self.counters['time_jumps'] += 1
                self.reset(self._keep_position())
            elif dt > self.max_gap:
                self.counters['gaps'] += 1
                self.reset(self._keep_position())
            else:
                ad, bd, qd = self._discretized(dt)
                self.x = ad @ self.x + bd * self.u
                self.p = ad @ self.p @ ad.T + qd
        self.t = t
        if measurements:
            for name, value in measurements.items():
                self._update_scalar(name, value)
        if u is not None:
            if math.isfinite(u):
                self.u = float(u)
            else:
                self.counters['inputs_rejected'] += 1
        self.counters['steps'] += 1

    def _keep_position(self) -> np.ndarray:
        # A time jump must not teleport the vehicle: keep the position estimate, forget the rest.
        x = np.zeros(self._n)
        x[0] = self.x[0]
        return x

    def _update_scalar(self, name: str, value: float) -> None:
        if name not in self._r:
            raise ConfigError(f'axis {self.model.name}: no noise level for measurement {name!r}')
        if value is None or not math.isfinite(value):
            self.counters['measurements_rejected'] += 1
            return
        i = self.model.outputs.index(name)
        h = self.model.c[i]
        y_hat = float(h @ self.x + self.model.d[i] * self.u)
        s = float(h @ self.p @ h) + self._r[name]
        k = self.p @ h / s
        self.x = self.x + k * (float(value) - y_hat)
        i_kh = np.eye(self._n) - np.outer(k, h)
        self.p = i_kh @ self.p @ i_kh.T + np.outer(k, k) * self._r[name]
        self.p = 0.5 * (self.p + self.p.T)

    def outputs(self) -> tuple[np.ndarray, np.ndarray]:
        """Physical outputs (``model.outputs`` order) and their covariance C P Cᵀ."""
        y = self.model.c @ self.x + self.model.d * self.u
        return y, self.model.c @ self.p @ self.model.c.T


@dataclass(frozen=True)
class OdometryEstimate:
    """Content of a nav_msgs/Odometry, as arrays (REP 103).

    position : (3,) in ``map`` (ENU) [m]. orientation_xyzw : (4,) body (FLU) → map.
    linear_velocity, angular_velocity : (3,) in the body frame (child_frame_id) [m/s, rad/s].
    pose_covariance, twist_covariance : (6, 6) row-major [x, y, z, roll, pitch, yaw] order.
    velocity_yaw_frame : (3,) velocity in the body-yaw frame (what the LQRs use) [m/s].
    lqr_states : axis → physical state (X/Y [position in the heading frame, velocity, angle,
        rate]; Z [height, vertical velocity]).
    """

    time: float
    position: np.ndarray
    orientation_xyzw: np.ndarray
    linear_velocity: np.ndarray
    angular_velocity: np.ndarray
    pose_covariance: np.ndarray
    twist_covariance: np.ndarray
    velocity_yaw_frame: np.ndarray
    lqr_states: dict[str, np.ndarray] = field(default_factory=dict)
    counters: dict[str, int] = field(default_factory=dict)


class VehicleStateEstimator:
    """Facade: raw IMU / optical flow / sonar (+ optional motion capture) → odometry.

    Call the ``add_*`` methods as samples arrive and :meth:`step` once per control period.

    Parameters
    ----------
    models : axis name ('x', 'y', 'z') → :class:`AxisModel` (e.g. :func:`load_axis_models`).
    config : per-axis filter noise levels and the control period.
    vertical_config : the vertical complementary filter's parameters.
    initial_position : (3,) start position in ``map`` [m].
    """

    def __init__(self, models: Mapping[str, AxisModel], config: StateFilterConfig | None = None,
                 vertical_config: VerticalFilterConfig | None = None,
                 initial_position: Sequence[float] = (0.0, 0.0, 0.0)) -> None:
        self.config = cfg = config if config is not None else StateFilterConfig()
        missing = {'x', 'y', 'z'} - set(models)
        if missing:
            raise ConfigError(f'missing axis model(s) {sorted(missing)}')
        h_proc = [cfg.position_process_std, cfg.velocity_process_std, cfg.angle_process_std,
                  cfg.rate_process_std]
        h_meas = {'position': cfg.position_noise_std, 'velocity': cfg.velocity_noise_std,
                  'angle': cfg.angle_noise_std, 'rate': cfg.rate_noise_std}
        h_init = [cfg.initial_position_std, 1.0, 0.3, 1.0]
        self.axes = {
            name: AxisKalmanFilter(models[name], cfg.control_period, h_proc, cfg.input_noise_std,
                                   h_meas, h_init, cfg.max_gap) for name in ('x', 'y')}
        self.axes['z'] = AxisKalmanFilter(
            models['z'], cfg.control_period, [cfg.position_process_std, cfg.velocity_process_std],
            cfg.input_noise_std, {'position': cfg.height_noise_std,
                                  'velocity': cfg.vertical_velocity_noise_std},
            [1.0, 1.0], cfg.max_gap)
        self.vertical = VerticalFilter(vertical_config)
        p0 = np.asarray(initial_position, dtype=float).reshape(3)
        # the height starts at the given one (a drone that is already flying) until the first
        # sonar sample: without it the first odometry would say z = 0 and the autopilot climb
        self.axes['z'].reset(np.array([p0[2], 0.0]))
        self._p_world = p0[:2].copy()
        self._p_world_cov = cfg.initial_position_std ** 2 * np.eye(2)
        self._rpy = (0.0, 0.0, 0.0)
        self._omega = np.zeros(3)
        self._velocity: tuple[float, np.ndarray] | None = None
        self._position_fix: np.ndarray | None = None
        self._command = np.zeros(3)
        self._t = float('nan')
        self._have_attitude = False
        self.counters = {'imu_rejected': 0, 'velocity_rejected': 0, 'sonar_rejected': 0,
                         'position_rejected': 0, 'command_rejected': 0, 'time_jumps': 0}

    # -- samples ----------------------------------------------------------------------------------
    def add_imu(self, t: float, angular_velocity: Sequence[float],
                linear_acceleration: Sequence[float],
                orientation_xyzw: Sequence[float] | None = None,
                rpy: Sequence[float] | None = None) -> None:
        """IMU sample: body rates [rad/s] and specific force [m/s²] in FLU, attitude as a body→map
        quaternion (x, y, z, w) or (roll, pitch, yaw) [rad]. Non-finite samples are rejected."""
        try:
            omega = np.asarray(angular_velocity, dtype=float).reshape(3)
            accel = np.asarray(linear_acceleration, dtype=float).reshape(3)
            if orientation_xyzw is not None:
                rot = rotation_from_quaternion(orientation_xyzw)
                roll, pitch, yaw = rpy_from_quaternion(orientation_xyzw)
            elif rpy is not None:
                roll, pitch, yaw = (float(a) for a in rpy)
                rot = rotation_from_quaternion(quaternion_from_rpy(roll, pitch, yaw))
            else:
                raise ValueError('no attitude')
        except (ValueError, TypeError):
            self.counters['imu_rejected'] += 1
            return
        if not (math.isfinite(t) and np.all(np.isfinite(omega)) and np.all(np.isfinite(accel))
                and all(math.isfinite(a) for a in (roll, pitch, yaw))):
            self.counters['imu_rejected'] += 1
            return
        self._rpy = (roll, pitch, yaw)
        self._omega = omega
        self._have_attitude = True
        self.vertical.predict(t, accel, rot)

    def add_velocity(self, t: float, vx: float, vy: float) -> None:
        """Optical-flow ground velocity in the body-yaw frame (x forward, y left) [m/s]."""
        if not all(math.isfinite(v) for v in (t, vx, vy)):
            self.counters['velocity_rejected'] += 1
            return
        self._velocity = (t, np.array([vx, vy]))

    def add_sonar(self, t: float, range_m: float) -> None:
        """Raw ultrasound range [m]; tilt-corrected with the latest IMU attitude."""
        if not (math.isfinite(t) and math.isfinite(range_m)):
            self.counters['sonar_rejected'] += 1
            return
        outcome = self.vertical.update_sonar(t, range_m, self._rpy[0], self._rpy[1])
        if outcome == 'rejected':
            self.counters['sonar_rejected'] += 1

    def add_command(self, u_x: float, u_y: float, u_z: float) -> None:
        """The normalised command being applied (cmd_vel linear x, y, z), held until changed."""
        u = np.array([u_x, u_y, u_z], dtype=float)
        if not np.all(np.isfinite(u)):
            self.counters['command_rejected'] += 1
            return
        self._command = u

    def add_position(self, t: float, x: float, y: float) -> None:
        """Absolute horizontal position in ``map`` [m] (motion capture), fused at the next step."""
        if not all(math.isfinite(v) for v in (t, x, y)):
            self.counters['position_rejected'] += 1
            return
        self._position_fix = np.array([x, y])

    # -- filter step ------------------------------------------------------------------------------
    def step(self, t: float) -> OdometryEstimate | None:
        """Run the per-axis filters at time ``t`` [s] (call once per control period).

        Returns None until an IMU attitude is known. A time that does not advance (dt ≤ 0) resets
        the axis filters (position kept) and is counted in ``time_jumps``.
        """
        if not math.isfinite(t) or not self._have_attitude:
            return None
        if math.isfinite(self._t) and t <= self._t:
            self.counters['time_jumps'] += 1
        self._t = t
        roll, pitch, yaw = self._rpy
        fresh_velocity = (self._velocity is not None
                          and t - self._velocity[0] <= 3.0 * self.config.control_period)
        vel = self._velocity[1] if fresh_velocity and self._velocity is not None else (
            np.array([math.nan, math.nan]))
        # X: pitch (FLU, nose-down +) and pitch rate ≈ body y rate; Y: roll and body x rate.
        meas = {
            'x': {'velocity': float(vel[0]), 'angle': pitch, 'rate': float(self._omega[1])},
            'y': {'velocity': float(vel[1]), 'angle': roll, 'rate': float(self._omega[0])},
        }
        if not fresh_velocity:
            for m in meas.values():
                del m['velocity']
        increments = np.zeros(2)
        var_increments = np.zeros(2)
        for i, name in enumerate(('x', 'y')):
            f = self.axes[name]
            before_x, before_var = float(f.x[0]), float(f.p[0, 0])
            resets = f.counters['time_jumps'] + f.counters['gaps']
            f.step(t, meas[name], float(self._command[i]))
            if f.counters['time_jumps'] + f.counters['gaps'] == resets:
                increments[i] = f.x[0] - before_x
                var_increments[i] = max(0.0, float(f.p[0, 0]) - before_var)
        # Dead reckoning in map: integrate the yaw-corrected heading-frame increments (paper §7.4).
        rot = yaw_rotation(yaw)
        self._p_world = self._p_world + rot @ increments
        self._p_world_cov = self._p_world_cov + rot @ np.diag(var_increments) @ rot.T
        if self._position_fix is not None:
            r = self.config.position_noise_std ** 2 * np.eye(2)
            s = self._p_world_cov + r
            k = self._p_world_cov @ np.linalg.inv(s)
            self._p_world = self._p_world + k @ (self._position_fix - self._p_world)
            i_k = np.eye(2) - k
            self._p_world_cov = i_k @ self._p_world_cov @ i_k.T + k @ r @ k.T
            self._position_fix = None
        vert = self.vertical.estimate()
        z_meas = ({'position': vert.z, 'velocity': vert.vz} if self.vertical.initialized
                  else {})
        self.axes['z'].step(t, z_meas, float(self._command[2]))
        return self._odometry(t)

    def _odometry(self, t: float) -> OdometryEstimate:
        roll, pitch, yaw = self._rpy
        (yx, cx), (yy, cy), (yz, cz) = (self.axes[a].outputs() for a in ('x', 'y', 'z'))
        position = np.array([self._p_world[0], self._p_world[1], yz[0]])
        q = quaternion_from_rpy(roll, pitch, yaw)
        v_yaw = np.array([yx[1], yy[1], yz[1]])
        r_yaw = np.eye(3)
        r_yaw[:2, :2] = yaw_rotation(yaw)
        r_body = rotation_from_quaternion(q)
        # nav_msgs/Odometry twist is in the child (body) frame: rotate yaw-frame → map → body.
        to_body = r_body.T @ r_yaw
        v_body = to_body @ v_yaw
        pose_cov = np.zeros((6, 6))
        pose_cov[:2, :2] = self._p_world_cov
        pose_cov[2, 2] = cz[0, 0]
        pose_cov[3, 3] = cy[2, 2]
        pose_cov[4, 4] = cx[2, 2]
        pose_cov[5, 5] = self.config.yaw_noise_std ** 2
        v_cov_yaw = np.diag([cx[1, 1], cy[1, 1], cz[1, 1]])
        twist_cov = np.zeros((6, 6))
        twist_cov[:3, :3] = to_body @ v_cov_yaw @ to_body.T
        twist_cov[3, 3] = cy[3, 3]
        twist_cov[4, 4] = cx[3, 3]
        twist_cov[5, 5] = self.config.rate_noise_std ** 2
        p_heading = yaw_rotation(yaw).T @ self._p_world
        lqr = {
            'x': np.array([p_heading[0], yx[1], yx[2], yx[3]]),
            'y': np.array([p_heading[1], yy[1], yy[2], yy[3]]),
            'z': np.array([yz[0], yz[1]]),
        }
        counters = dict(self.counters)
        for name, f in self.axes.items():
            counters.update({f'{name}_{k}': v for k, v in f.counters.items()})
        counters.update({f'vertical_{k}': v for k, v in self.vertical.counters.items()})
        return OdometryEstimate(t, position, q, v_body, self._omega.copy(), pose_cov, twist_cov,
                                v_yaw, lqr, counters)


FrontOdometry = VehicleStateEstimator
"""Alias: the front UAV's odometry (dead-reckoning position, as in the paper §7.4)."""
