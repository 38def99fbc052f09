"""Validated, frozen parameter sets of the estimation cores (defaults: ``config/estimation.yaml``).

Every noise level is a standard deviation in SI units; every period is in seconds. The dataclasses
validate themselves in ``__post_init__`` (positive noise levels, probabilities in (0, 1), periods
consistent with each other) and raise :class:`~collab_uav_common.errors.ConfigError`, so a bad
value stops a node at start-up with a message naming the key. The fields also carry
:func:`collab_uav_common.params.param` metadata, so a node can declare them as ROS parameters.

``load_estimation_config()`` reads the packaged ``estimation.yaml`` (or a given path) whose top
level has one mapping per section: ``vertical``, ``state``, ``relative_position``,
``relative_yaw``, ``relative_height``.
"""
from __future__ import annotations

import math
import os
from dataclasses import dataclass, fields
from typing import Any

from collab_uav_common.config import load_yaml, reject_unknown_keys, resolve_path
from collab_uav_common.errors import ConfigError
from collab_uav_common.params import build_config, param

__all__ = [
    'VerticalFilterConfig', 'StateFilterConfig', 'BiasObserverConfig', 'RelativeHeightConfig',
    'EstimationConfig', 'load_estimation_config', 'default_relative_yaw_config',
]


def _positive(obj: Any, *names: str) -> None:
    for name in names:
        value = getattr(obj, name)
        if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0.0):
            raise ConfigError(f'must be a positive finite number, got {value!r}', key=name)


def _non_negative(obj: Any, *names: str) -> None:
    for name in names:
        value = getattr(obj, name)
        if not (isinstance(value, (int, float)) and math.isfinite(value) and value >= 0.0):
            raise ConfigError(f'must be a non-negative finite number, got {value!r}', key=name)


def _probability(obj: Any, *names: str) -> None:
    for name in names:
        value = getattr(obj, name)
        if not (0.0 < value < 1.0):
            raise ConfigError(f'must be a probability in (0, 1), got {value!r}', key=name)


@dataclass(frozen=True)
class VerticalFilterConfig:
    """Vertical complementary filter (sonar + accelerometer, reference vision_filters.md §4.2)."""

    imu_period: float = param(0.005, 'nominal IMU (prediction) period', unit='s', low=1e-4,
                              high=1.0)
    sonar_period: float = param(0.04, 'nominal sonar (update) period, 25 Hz', unit='s',
                                low=1e-3, high=1.0)
    accel_noise_std: float = param(0.10, 'vertical accelerometer white noise per IMU sample',
                                   unit='m/s^2')
    accel_bias_walk_std: float = param(0.005, 'accelerometer bias random walk',
                                       unit='m/s^2/sqrt(s)')
    sonar_noise_std: float = param(0.02, 'sonar height noise', unit='m')
    jump_threshold: float = param(0.15, 'sonar jump treated as a floor change', unit='m')
    jump_window: float = param(0.06, 'a jump counts only within this time of the previous sample',
                               unit='s')
    reanchor_samples: int = param(5, 'samples after a floor change that refine the new datum',
                                  low=1, high=50)
    max_vertical_speed: float = param(2.0, 'speed bound used to widen the jump test after gaps',
                                      unit='m/s')
    min_range: float = param(0.05, 'sonar ranges below this are invalid', unit='m')
    max_range: float = param(6.0, 'sonar ranges above this are invalid', unit='m')
    max_tilt: float = param(0.6, 'no tilt correction or update above this tilt', unit='rad')
    initial_velocity_std: float = param(0.5, 'initial vertical velocity uncertainty', unit='m/s')
    initial_bias_std: float = param(0.3, 'initial accelerometer bias uncertainty', unit='m/s^2')
    gravity: float = param(9.80665, 'gravitational acceleration', unit='m/s^2')
    max_gap: float = param(1.0, 'an IMU gap longer than this resets the filter', unit='s')
    kalman_gain_variance_ratio: float = param(
        4.0, 'use the time-varying Kalman gain while the height variance exceeds this multiple of '
        'its steady-state value (fast start-up), the steady-state gain otherwise', low=1.0)

    def __post_init__(self) -> None:
        _positive(self, 'imu_period', 'sonar_period', 'accel_noise_std', 'accel_bias_walk_std',
                  'sonar_noise_std', 'jump_threshold', 'jump_window', 'max_vertical_speed',
                  'min_range', 'max_range', 'max_tilt', 'initial_velocity_std',
                  'initial_bias_std', 'gravity', 'max_gap', 'kalman_gain_variance_ratio')
        if self.min_range >= self.max_range:
            raise ConfigError('must be below max_range', key='min_range')


@dataclass(frozen=True)
class StateFilterConfig:
    """Per-axis discrete Kalman filters at the control period (paper §2, §7.1: ts = 0.065 s)."""

    control_period: float = param(0.065, 'filter/controller sample time', unit='s', low=1e-3,
                                  high=1.0)
    input_noise_std: float = param(0.05, 'uncertainty of the commanded input (normalised)',
                                   unit='1')
    position_process_std: float = param(0.01, 'extra position random walk', unit='m/sqrt(s)')
    velocity_process_std: float = param(0.2, 'unmodelled acceleration', unit='m/s/sqrt(s)')
    angle_process_std: float = param(0.05, 'unmodelled attitude motion', unit='rad/sqrt(s)')
    rate_process_std: float = param(0.5, 'unmodelled attitude rate motion', unit='rad/s/sqrt(s)')
    velocity_noise_std: float = param(0.05, 'optical-flow ground velocity noise', unit='m/s')
    angle_noise_std: float = param(0.005, 'IMU roll/pitch noise', unit='rad')
    rate_noise_std: float = param(0.02, 'gyro rate noise', unit='rad/s')
    height_noise_std: float = param(0.02, 'height (from the vertical filter) noise', unit='m')
    vertical_velocity_noise_std: float = param(0.05, 'vertical velocity (vertical filter) noise',
                                               unit='m/s')
    position_noise_std: float = param(0.01, 'absolute position (motion capture) noise', unit='m')
    yaw_noise_std: float = param(0.02, 'IMU yaw noise (reported variance only)', unit='rad')
    initial_position_std: float = param(0.05, 'initial horizontal position uncertainty', unit='m')
    max_gap: float = param(1.0, 'a step longer than this resets the filter', unit='s')

    def __post_init__(self) -> None:
        _positive(self, *[f.name for f in fields(self)])


@dataclass(frozen=True)
class BiasObserverConfig:
    """Multi-rate position (or yaw) observer with a velocity-bias state (paper eqs 26–28).

    Noise levels are in the units of the observed quantity: metres for the relative position,
    radians for the relative yaw.
    """

    input_period: float = param(1.0 / 30.0, 'nominal optical-flow / gyro (prediction) period',
                                unit='s', low=1e-4, high=1.0)
    fix_period: float = param(1.0 / 30.0, 'nominal camera fix period the gains are designed for',
                              unit='s', low=1e-3, high=1.0)
    input_noise_std: float = param(0.10, 'white noise of one input sample (flow velocity [m/s] or '
                                   'gyro rate [rad/s])')
    bias_walk_std: float = param(0.05, 'bias random walk (leader accelerations + flow bias drift)'
                                 ' the gains are designed for (and, without adaptive_bias_noise, '
                                 'the reported covariance uses) [m/s/sqrt(s) or rad/s/sqrt(s)]')
    measurement_noise_std: float = param(0.03, 'camera fix noise the gains are designed for, and '
                                         'the fix covariance when a fix comes without one '
                                         '[m or rad]')
    initial_bias_std: float = param(0.5, 'initial / re-acquisition bias uncertainty')
    latency: float = param(0.10, 'nominal camera latency (informative; fixes carry their stamp)',
                           unit='s', low=0.0)
    latency_compensation: bool = param(True, 'apply fixes at their image time and re-propagate')
    buffer_duration: float = param(0.5, 'history kept for latency compensation', unit='s')
    degraded_timeout: float = param(0.10, 'degraded after this long without an accepted fix',
                                    unit='s')
    gate_probability: float = param(0.999, 'chi-square innovation gate probability')
    reacquire_count: int = param(5, 'consecutive consistent gated fixes that reset the state',
                                 low=2, high=100)
    reacquire_spread: float = param(0.25, 'max residual of those innovations about a straight '
                                    'line in time [m or rad]')
    kalman_gain_variance_ratio: float = param(
        4.0, 'use the time-varying Kalman gain while the variance exceeds this multiple of its '
        'steady-state value (re-acquisition after a loss), the steady-state gain otherwise',
        low=1.0)
    wrap_angle: bool = param(False, 'the observed quantity is an angle (wrap to (-pi, pi])')
    yaw_rate_noise_density: float = param(
        0.0, 'position observer only: white-noise density of the rear yaw rate that rotates the '
        'body axes (sigma_gyro * sqrt(gyro sample period) for a rate held between samples); it '
        'moves the front position across the line of sight by |p| * yaw error. 0 = not modelled',
        unit='rad/sqrt(s)', low=0.0)
    fix_covariance_scale: float = param(
        1.0, 'multiplies the covariance that comes with a fix (the vision pipeline\'s first-order '
        'RPnP covariance) before it is used; calibrates it to the measured fix error', low=1e-6,
        high=1e6)
    fix_correlated_fraction: float = param(
        0.0, 'share of a fix covariance that is correlated over the filter memory (pose-dependent '
        'RPnP error: marker rasterisation, calibration): the filter cannot average it, so only '
        'the rest is fused as white noise and this share is added to the reported position '
        'covariance (consider term; a constant fix error passes with T(1) = 1)', low=0.0,
        high=0.95)
    adaptive_bias_noise: bool = param(
        False, 'add to the bias random walk the intensity that matches the windowed innovation '
        'covariance (covariance matching for the fixed gains): the reported covariance follows '
        'the leader\'s accelerations; the gains stay the steady-state design')
    bias_walk_rest_std: float = param(
        0.01, 'with adaptive_bias_noise: the bias random walk of the reported covariance when the '
        'innovations show nothing more (flow-bias drift, hover jitter of the leader); '
        'bias_walk_std still sets the steady-state gains [m/s/sqrt(s) or rad/s/sqrt(s)]')
    adaptation_time_constant: float = param(
        0.3, 'time constant of the exponentially weighted innovation covariance', unit='s',
        low=1e-3, high=60.0)
    max_bias_walk_std: float = param(
        2.0, 'upper bound of the adapted bias random walk [m/s/sqrt(s) or rad/s/sqrt(s)]')

    def __post_init__(self) -> None:
        _positive(self, 'input_period', 'fix_period', 'input_noise_std', 'bias_walk_std',
                  'measurement_noise_std', 'initial_bias_std', 'buffer_duration',
                  'degraded_timeout', 'reacquire_spread', 'kalman_gain_variance_ratio',
                  'fix_covariance_scale', 'adaptation_time_constant', 'max_bias_walk_std',
                  'bias_walk_rest_std')
        _non_negative(self, 'latency', 'yaw_rate_noise_density')
        if not 0.0 <= self.fix_correlated_fraction <= 0.95:
            raise ConfigError(f'must be in [0, 0.95], got {self.fix_correlated_fraction!r}',
                              key='fix_correlated_fraction')
        if self.adaptive_bias_noise and self.max_bias_walk_std < self.bias_walk_rest_std:
            raise ConfigError('must be at least bias_walk_rest_std', key='max_bias_walk_std')
        _probability(self, 'gate_probability')
        if self.latency_compensation and self.buffer_duration <= self.latency:
            raise ConfigError('must exceed latency so a late fix still finds its state',
                              key='buffer_duration')


def default_relative_yaw_config() -> BiasObserverConfig:
    """Relative-yaw defaults: gyro input, noisy RPnP yaw (vision_filters.md §1.7: several °)."""
    return BiasObserverConfig(input_noise_std=0.02, bias_walk_std=0.05,
                              measurement_noise_std=math.radians(8.0), initial_bias_std=0.3,
                              reacquire_spread=math.radians(15.0), wrap_angle=True)


@dataclass(frozen=True)
class RelativeHeightConfig:
    """Relative height = front height − rear height, first-order low-pass."""

    time_constant: float = param(0.2, 'low-pass time constant', unit='s')
    height_noise_std: float = param(0.03, 'std of one (front − rear) sample', unit='m')
    vertical_velocity_noise_std: float = param(0.05, 'std of one (front − rear) vertical velocity',
                                               unit='m/s')
    max_gap: float = param(1.0, 'a gap longer than this restarts the low-pass', unit='s')

    def __post_init__(self) -> None:
        _positive(self, 'time_constant', 'height_noise_std', 'vertical_velocity_noise_std',
                  'max_gap')


@dataclass(frozen=True)
class EstimationConfig:
    """All estimation parameters, one section per filter."""

    vertical: VerticalFilterConfig
    state: StateFilterConfig
    relative_position: BiasObserverConfig
    relative_yaw: BiasObserverConfig
    relative_height: RelativeHeightConfig


_SECTIONS: dict[str, type] = {
    'vertical': VerticalFilterConfig,
    'state': StateFilterConfig,
    'relative_position': BiasObserverConfig,
    'relative_yaw': BiasObserverConfig,
    'relative_height': RelativeHeightConfig,
}


def load_estimation_config(path: str | os.PathLike[str] | None = None) -> EstimationConfig:
    """Read ``estimation.yaml`` (packaged default, or ``path``) into a validated EstimationConfig.

    Raises
    ------
    ConfigError
        On a missing file, an unknown section or key, a wrong type or an invalid value; the message
        names the file and the key.
    """
    file = resolve_path(path if path is not None else 'estimation')
    source = str(file)
    data = load_yaml(file)
    reject_unknown_keys(data, set(_SECTIONS), source)
    sections: dict[str, Any] = {}
    for name, cls in _SECTIONS.items():
        raw = data.get(name, {}) or {}
        if not isinstance(raw, dict):
            raise ConfigError('must be a mapping', source=source, key=name)
        try:
            if name == 'relative_yaw':
                base = default_relative_yaw_config()
                merged = {f.name: getattr(base, f.name) for f in fields(base)}
                merged.update(raw)
                sections[name] = build_config(cls, merged, source)
            else:
                sections[name] = build_config(cls, dict(raw), source)
        except ConfigError as err:
            if err.key is not None and not str(err.key).startswith(name + '.'):
                raise ConfigError(str(err).split(': ', 2)[-1], source=source,
                                  key=f'{name}.{err.key}') from None
            raise
    return EstimationConfig(**sections)
