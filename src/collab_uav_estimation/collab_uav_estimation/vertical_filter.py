"""Vertical position/velocity complementary filter: ultrasound altitude + accelerometer (paper §6).

The paper estimates the vertical velocity with a complementary filter on the altitude (§6, ref.
[19]) because no on-board sensor measures it. This is the steady-state Kalman form of reference
vision_filters.md §4.2, in ENU (z up):

    z_{k+1} = z_k + Δ w_k + Δ²/2 (a_k − b_k),  w_{k+1} = w_k + Δ (a_k − b_k),  b_{k+1} = b_k + n_b
    y = z (tilt-corrected sonar)

with a_k = (R f_B)_z − g the vertical kinematic acceleration from the specific force f_B and the
attitude R (body FLU → world ENU), predicted at the IMU rate; updates happen only on new sonar
samples (25 Hz). It is a third-order complementary filter: the sonar is low-passed, the
double-integrated accelerometer is high-passed, and the bias state removes the accelerometer bias.

Sonar jumps larger than ``jump_threshold`` within ``jump_window`` (0.15 m in ~40 ms, as tum_ardrone
does) are floor or obstacle changes, not vehicle motion: the sample is rejected and the floor
offset is re-anchored so that the height stays continuous (counted in ``sonar_jumps``).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from collab_uav_estimation.complementary import SteadyStateGain, steady_state_kalman
from collab_uav_estimation.filter_config import VerticalFilterConfig

__all__ = ['VerticalEstimate', 'VerticalFilter', 'vertical_model', 'tilt_corrected_height']


def vertical_model(dt: float, accel_noise_std: float,
                   accel_bias_walk_std: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(A, B, Q) of one step of ``dt`` [s]: state [z, w, b], input a [m/s²] (reference §4.2)."""
    a = np.array([[1.0, dt, -0.5 * dt * dt], [0.0, 1.0, -dt], [0.0, 0.0, 1.0]])
    b = np.array([0.5 * dt * dt, dt, 0.0])
    q = np.outer(b, b) * accel_noise_std ** 2
    q[2, 2] += accel_bias_walk_std ** 2 * dt
    return a, b, q


def tilt_corrected_height(range_m: float, roll_rad: float, pitch_rad: float) -> float:
    """Vertical height [m] from a body-fixed downward range: range · cos φ cos θ."""
    return range_m * math.cos(roll_rad) * math.cos(pitch_rad)


@dataclass(frozen=True)
class VerticalEstimate:
    """Vertical state (ENU, z up).

    z : height above the initial floor [m] (continuous across floor changes).
    vz : vertical velocity [m/s].
    accel_bias : accelerometer bias along world z [m/s²].
    covariance : (3, 3) of (z, vz, bias).
    height_above_ground : z minus the floor offset (what the sonar sees) [m].
    """

    time: float
    z: float
    vz: float
    accel_bias: float
    covariance: np.ndarray
    height_above_ground: float


class VerticalFilter:
    """Multi-rate steady-state Kalman (complementary) filter of height and vertical velocity."""

    def __init__(self, config: VerticalFilterConfig | None = None) -> None:
        self.config = cfg = config if config is not None else VerticalFilterConfig()
        # how much older than the filter a sample may be and still be fused instead of resetting
        # the filter: delivery disorder between topics on a loaded machine reaches a few control
        # periods; a real time jump (a reset, a looped bag) is seconds
        self.late_tolerance_s = max(0.3, 2.0 * max(cfg.sonar_period, cfg.imu_period))
        # Steady-state design over one sonar period made of IMU steps.
        if cfg.imu_period >= cfg.sonar_period:  # navdata demo mode: one sample carries both
            n, step = 1, cfg.sonar_period
        else:
            n, step = max(1, int(round(cfg.sonar_period / cfg.imu_period))), cfg.imu_period
        a_s, _, q_s = vertical_model(step, cfg.accel_noise_std, cfg.accel_bias_walk_std)
        a_f, q_f = np.eye(3), np.zeros((3, 3))
        for _ in range(n):
            q_f = a_s @ q_f @ a_s.T + q_s
            a_f = a_s @ a_f
        self.design: SteadyStateGain = steady_state_kalman(
            a_f, np.array([[1.0, 0.0, 0.0]]), q_f, np.array([[cfg.sonar_noise_std ** 2]]))
        self._steady_gain = self.design.gain.reshape(3)
        self._schedule_var = cfg.kalman_gain_variance_ratio * float(self.design.prior_cov[0, 0])
        self.counters = {'sonar_jumps': 0, 'sonar_spikes': 0, 'late_samples': 0,
                         'sonar_rejected': 0, 'imu_rejected': 0,
                         'time_jumps': 0, 'sonar_accepted': 0}
        self.reset()

    def reset(self) -> None:
        """Uninitialised: the next valid sonar sample sets the height (floor offset kept)."""
        self._x = np.zeros(3)
        self._p = np.diag([1.0e4, self.config.initial_velocity_std ** 2,
                           self.config.initial_bias_std ** 2])
        self._t = float('nan')
        self._accel = 0.0
        self._initialized = False
        self._last_sonar: tuple[float, float] | None = None  # (t, tilt-corrected range)
        # a sample that left the expected level: (time, the samples at its level) until it is
        # confirmed as a floor change or dropped as a spike
        self._pending: tuple[float, list[float]] | None = None
        if not hasattr(self, 'floor_offset'):
            self.floor_offset = 0.0

    @property
    def initialized(self) -> bool:
        """True after the first accepted sonar sample."""
        return self._initialized

    def _propagate_to(self, t: float) -> None:
        dt = t - self._t
        if dt <= 0.0:
            return
        cfg = self.config
        a, b, q = vertical_model(dt, cfg.accel_noise_std, cfg.accel_bias_walk_std)
        self._x = a @ self._x + b * self._accel
        self._p = a @ self._p @ a.T + q
        self._t = t

    def _check_time(self, t: float) -> bool:
        """False (and reset, counted) when time went backwards or jumped forward too far."""
        if not math.isfinite(self._t):
            self._t = t
            return True
        if self._t - self.late_tolerance_s <= t < self._t - 1e-9:
            # A sample a little older than the filter (the IMU and the sonar come on separate
            # topics, in no guaranteed order): fused at the filter's time, not a time jump.
            self.counters['late_samples'] += 1
            return True
        if t < self._t - 1e-9 or t - self._t > self.config.max_gap:
            self.counters['time_jumps'] += 1
            self.reset()
            self._t = t
            return True
        return True

    def predict(self, t: float, specific_force_body: np.ndarray,
                rotation_body_to_world: np.ndarray) -> None:
        """IMU sample at ``t`` [s]: specific force f_B [m/s²] (body FLU) and attitude R (FLU→ENU).

        The vertical acceleration (R f_B)_z − g is held until the next IMU sample (zero-order
        hold).
        Non-finite samples are rejected and counted.
        """
        f = np.asarray(specific_force_body, dtype=float).reshape(-1)
        rot = np.asarray(rotation_body_to_world, dtype=float)
        if (f.shape != (3,) or rot.shape != (3, 3) or not math.isfinite(t)
                or not np.all(np.isfinite(f)) or not np.all(np.isfinite(rot))):
            self.counters['imu_rejected'] += 1
            return
        self._check_time(t)
        self._propagate_to(t)
        self._accel = float(rot[2] @ f) - self.config.gravity

    def update_sonar(self, t: float, range_m: float, roll_rad: float = 0.0,
                     pitch_rad: float = 0.0) -> str:
        """Sonar sample at ``t`` [s]: raw range [m] along the body −z axis, attitude [rad].

        Returns 'accepted', 'initialized', 'anchoring' (a sample off the expected level, or one
        of the ``reanchor_samples`` samples that confirm it; not fused), 'jump' (the new level
        confirmed as a floor change: the datum moves so the height stays continuous) or 'rejected'
        (invalid range, tilt or non-finite values). A level that reverts before it is confirmed
        is a spike (counted in ``sonar_spikes``) and the returning sample is fused.
        """
        cfg = self.config
        if (not all(math.isfinite(v) for v in (t, range_m, roll_rad, pitch_rad))
                or not (cfg.min_range <= range_m <= cfg.max_range)
                or math.acos(max(-1.0, min(1.0, math.cos(roll_rad) * math.cos(pitch_rad))))
                > cfg.max_tilt):
            self.counters['sonar_rejected'] += 1
            return 'rejected'
        h = tilt_corrected_height(range_m, roll_rad, pitch_rad)
        self._check_time(t)
        self._propagate_to(t)
        if not self._initialized:
            self._x[0] = h + self.floor_offset
            self._p[0, 0] = cfg.sonar_noise_std ** 2
            self._p[0, 1:] = 0.0
            self._p[1:, 0] = 0.0
            self._initialized = True
            self._last_sonar = (t, h)
            return 'initialized'
        # A sample far from the expected height is a floor change (a box under the UAV) or a
        # glitch (cross-talk, a spike). It is confirmed as a floor change only when the next
        # samples stay at the new level; a return to the old level makes it a spike, dropped.
        # Until then nothing is fused: the filter coasts on the accelerometer.
        predicted = float(self._x[0]) - self.floor_offset  # expected sonar height, this floor
        if self._pending is not None:
            _, levels = self._pending
            # the prediction carries the vehicle's own motion (accelerometer), so the old level
            # is tested with the plain threshold
            if abs(h - predicted) <= cfg.jump_threshold:  # back at the old level: a spike
                self._pending = None
                self.counters['sonar_spikes'] += 1
            elif abs(h - float(np.mean(levels))) <= cfg.jump_threshold:
                levels.append(h)
                if len(levels) >= cfg.reanchor_samples:  # a new floor: keep the height
                    self.floor_offset = float(self._x[0]) - float(np.mean(levels))
                    self._pending = None
                    self.counters['sonar_jumps'] += 1
                    self._last_sonar = (t, h)
                    return 'jump'
                return 'anchoring'
            else:  # neither level: start again from this sample
                self._pending = (t, [h])
                return 'anchoring'
        if self._last_sonar is not None and t - self._last_sonar[0] <= cfg.jump_window:
            expected, threshold = self._last_sonar[1], cfg.jump_threshold
        else:
            gap = t - self._last_sonar[0] if self._last_sonar is not None else cfg.max_gap
            expected = predicted
            threshold = cfg.jump_threshold + cfg.max_vertical_speed * gap
        if self._pending is None and abs(h - expected) > threshold:
            self._pending = (t, [h])
            return 'anchoring'
        self._last_sonar = (t, h)
        e = h + self.floor_offset - self._x[0]
        s = self._p[0, 0] + cfg.sonar_noise_std ** 2
        if self._p[0, 0] > self._schedule_var:
            gain = self._p[:, 0] / s  # Kalman gain while far from steady state (start-up)
        else:
            gain = self._steady_gain
        self._x = self._x + gain * e
        i_kh = np.eye(3) - np.outer(gain, [1.0, 0.0, 0.0])
        self._p = i_kh @ self._p @ i_kh.T + np.outer(gain, gain) * cfg.sonar_noise_std ** 2
        self._p = 0.5 * (self._p + self._p.T)
        self.counters['sonar_accepted'] += 1
        return 'accepted'

    def estimate(self) -> VerticalEstimate:
        """The current vertical state (at the time of the last sample)."""
        return VerticalEstimate(self._t, float(self._x[0]), float(self._x[1]), float(self._x[2]),
                                self._p.copy(), float(self._x[0] - self.floor_offset))
