"""Validated simulator configuration (``config/sim.yaml``) as frozen dataclasses.

Every key of the file maps to one field here; an unknown key, a missing key or a wrong type raises
:class:`collab_uav_common.errors.ConfigError` naming the file and the key. Units are SI, frames
REP 103 (world ENU with z = 0 on the floor, bodies FLU).
"""
from __future__ import annotations

import copy
from collections.abc import Mapping
import math
from dataclasses import dataclass, field, replace
from os import PathLike
from pathlib import Path
from typing import Any

from collab_uav_common import schema
from collab_uav_common.config import config_path, load_yaml
from collab_uav_common.errors import ConfigError

from collab_uav_sim.inner_loop import InnerLoopError, InnerLoopParams, VehicleLimits


@dataclass(frozen=True)
class WindConfig:
    """Wind: mean (m/s, world ENU) plus first-order (OU) horizontal gusts (m/s std, s)."""

    enabled: bool = False
    mean: tuple[float, float, float] = (0.0, 0.0, 0.0)
    gust_sigma: float = 0.3
    gust_time_constant: float = 2.0


@dataclass(frozen=True)
class PhysicsConfig:
    """Integration settings. control_period s; substeps RK4 steps per period; Baumgarte w rad/s."""

    gravity: float = 9.80665
    control_period: float = 0.065
    substeps: int = 4
    baumgarte_frequency: float = 10.0
    baumgarte_damping: float = 1.0
    wind: WindConfig = field(default_factory=WindConfig)


@dataclass(frozen=True)
class VehicleConfig:
    """AR.Drone 2.0 vehicle parameters (see config/sim.yaml for units).

    ``drag`` is ``'model'`` (derive the linear drag per unit mass from the identified speed poles)
    or a pair (body-heading x, y) in 1/s. ``tilt_force_gain`` is ``'model'`` (ratio of the
    identified high-frequency speed gain to g, which reproduces the DevKit θ→u transfer function
    exactly) or a number or pair (1.0 = the horizontal thrust component of a rigid body).
    """

    mass: float = 0.42
    inertia: tuple[float, float, float] = (2.2e-3, 2.9e-3, 5.3e-3)
    euler_angle_max: float = math.radians(12.0)
    control_vz_max: float = 0.7
    control_yaw: float = math.radians(100.0)
    vz_feedback_gain: float = 8.0
    vz_integral_gain: float = 16.0
    drag: str | tuple[float, float] = 'model'
    tilt_force_gain: str | tuple[float, float] = 'model'
    takeoff_altitude: float = 1.0
    takeoff_climb_rate: float = 0.5
    landing_descent_rate: float = 0.4
    emergency_tilt: float = 1.0
    inner_loop_model: str = 'ardrone_model'

    @property
    def limits(self) -> VehicleLimits:
        """The firmware limits that scale the cmd_vel fractions."""
        return VehicleLimits(self.euler_angle_max, self.control_vz_max, self.control_yaw)


@dataclass(frozen=True)
class LoadConfig:
    """Rigid load: a thin-walled tube along its body x axis (kg, m, rad)."""

    mass: float = 0.1
    length: float = 4.0
    radius: float = 0.01
    initial_xy: tuple[float, float] = (0.0, 0.0)
    initial_yaw: float = 0.0

    @property
    def inertia(self) -> tuple[float, float, float]:
        """Principal inertias of a thin-walled tube about its centre, kg m^2 (x = axis)."""
        m, L, r = self.mass, self.length, self.radius
        return (m * r * r, m * (L * L / 12.0 + r * r / 2.0), m * (L * L / 12.0 + r * r / 2.0))


@dataclass(frozen=True)
class UavConfig:
    """One UAV: name (ROS namespace), attachment rho_i (m, load body), link length (m), ultrasound
    burst frequency (Hz; equal frequencies on two UAVs interfere)."""

    name: str
    attachment: tuple[float, float, float]
    link_length: float = 0.5
    ultrasound_frequency: float = 25.0


@dataclass(frozen=True)
class ImuConfig:
    """IMU noise (rad, rad/s, m/s^2) and biases; yaw_drift in rad/sqrt(s)."""

    attitude_noise: float = 0.003
    attitude_bias_sigma: float = 0.005
    yaw_drift: float = 0.002
    gyro_noise: float = 0.01
    gyro_bias_sigma: float = 0.005
    accel_noise: float = 0.08
    accel_bias_sigma: float = 0.1


@dataclass(frozen=True)
class OpticalFlowConfig:
    """Optical-flow velocity: rate Hz, noise m/s, bias m/s and m/s/sqrt(s), min altitude m."""

    rate_hz: float = 60.0
    noise: float = 0.03
    bias_initial_sigma: float = 0.02
    bias_random_walk: float = 0.005
    min_altitude: float = 0.15


@dataclass(frozen=True)
class UltrasoundConfig:
    """Ultrasound altimeter: noise m, range m, cross-interference switch and probability."""

    noise: float = 0.005
    min_range: float = 0.2
    max_range: float = 6.0
    interference: bool = True
    interference_probability: float = 0.15


@dataclass(frozen=True)
class BatteryConfig:
    """Battery: publish rate Hz, initial %, endurance (s from 100 % to 0 %) flying and idle."""

    rate_hz: float = 1.0
    initial_percent: float = 100.0
    flight_endurance: float = 720.0
    idle_endurance: float = 7200.0


@dataclass(frozen=True)
class MocapConfig:
    """Motion capture: period s, noise m and rad."""

    period: float = 0.065
    position_noise: float = 0.001
    attitude_noise: float = 0.002


@dataclass(frozen=True)
class CameraConfig:
    """Front camera (rendered by ``collab_uav_sim.camera_render``, 640x360): ``centroid_sigma_px``
    is the effective per-axis centroid error [px] of the rendered markers as the vision pipeline
    segments them (measured, see sim.yaml); simulated missions give it to the camera pipeline as
    its centroid-noise floor so the fix covariance describes the simulated fix error."""

    centroid_sigma_px: float = 0.06


@dataclass(frozen=True)
class SensorsConfig:
    """All sensors; navdata_mode 'full' (IMU 200 Hz), 'demo' (15 Hz) or 'period' (one sample
    per control period, stamped at the period's time: what a controller polling navdata every
    0.065 s sees, as the paper's DevKit does, and what makes lockstep runs exact)."""

    navdata_mode: str = 'full'
    imu: ImuConfig = field(default_factory=ImuConfig)
    optical_flow: OpticalFlowConfig = field(default_factory=OpticalFlowConfig)
    ultrasound: UltrasoundConfig = field(default_factory=UltrasoundConfig)
    battery: BatteryConfig = field(default_factory=BatteryConfig)
    mocap: MocapConfig = field(default_factory=MocapConfig)
    camera: CameraConfig = field(default_factory=CameraConfig)

    @property
    def imu_rate_hz(self) -> float:
        """Navdata (IMU) rate: 200 Hz full, 15 Hz demo."""
        return {'full': 200.0, 'demo': 15.0}.get(self.navdata_mode, 15.0)


def _default_uavs() -> tuple[UavConfig, ...]:
    return (UavConfig('front', (1.75, 0.0, 0.0), 0.5, 25.0),
            UavConfig('rear', (-1.75, 0.0, 0.0), 0.5, 22.22))


@dataclass(frozen=True)
class SimConfig:
    """The whole simulator configuration; defaults = the paper's two-UAV case."""

    physics: PhysicsConfig = field(default_factory=PhysicsConfig)
    vehicle: VehicleConfig = field(default_factory=VehicleConfig)
    load: LoadConfig = field(default_factory=LoadConfig)
    uavs: tuple[UavConfig, ...] = field(default_factory=_default_uavs)
    initial_flight_state: str = 'landed'
    sensors: SensorsConfig = field(default_factory=SensorsConfig)
    source: str = '<defaults>'

    def __post_init__(self) -> None:
        src = self.source
        if not 1 <= len(self.uavs) <= 4:
            raise ConfigError(f'need 1 to 4 UAVs, got {len(self.uavs)}', source=src, key='uavs')
        names = [u.name for u in self.uavs]
        if len(set(names)) != len(names):
            raise ConfigError(f'UAV names must be unique, got {names}', source=src, key='uavs')
        if self.initial_flight_state not in ('landed', 'hovering'):
            raise ConfigError("must be 'landed' or 'hovering'", source=src,
                              key='initial_flight_state')
        if self.sensors.navdata_mode not in ('full', 'demo', 'period'):
            raise ConfigError("must be 'full', 'demo' or 'period'", source=src,
                              key='sensors.navdata_mode')
        positive = {
            'physics.gravity': self.physics.gravity,
            'physics.control_period': self.physics.control_period,
            'physics.baumgarte_frequency': self.physics.baumgarte_frequency,
            'vehicle.mass': self.vehicle.mass, 'load.mass': self.load.mass,
            'load.length': self.load.length, 'load.radius': self.load.radius,
            'vehicle.takeoff_altitude': self.vehicle.takeoff_altitude,
            'vehicle.takeoff_climb_rate': self.vehicle.takeoff_climb_rate,
            'vehicle.landing_descent_rate': self.vehicle.landing_descent_rate,
            'vehicle.vz_feedback_gain': self.vehicle.vz_feedback_gain,
            'vehicle.vz_integral_gain': self.vehicle.vz_integral_gain,
            'vehicle.euler_angle_max': self.vehicle.euler_angle_max,
            'vehicle.control_vz_max': self.vehicle.control_vz_max,
            'vehicle.control_yaw': self.vehicle.control_yaw,
            'sensors.optical_flow.rate_hz': self.sensors.optical_flow.rate_hz,
            'sensors.battery.rate_hz': self.sensors.battery.rate_hz,
            'sensors.mocap.period': self.sensors.mocap.period,
            'sensors.camera.centroid_sigma_px': self.sensors.camera.centroid_sigma_px,
        }
        for u in self.uavs:
            positive[f'uavs.{u.name}.link_length'] = u.link_length
            positive[f'uavs.{u.name}.ultrasound_frequency'] = u.ultrasound_frequency
        for key, value in positive.items():
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
                raise ConfigError(f'must be a positive number, got {value!r}', source=src, key=key)
        if not (isinstance(self.physics.substeps, int) and self.physics.substeps >= 1):
            raise ConfigError('must be an integer >= 1', source=src, key='physics.substeps')
        if any(v <= 0 for v in self.vehicle.inertia) or len(self.vehicle.inertia) != 3:
            raise ConfigError('need 3 positive principal moments', source=src,
                              key='vehicle.inertia')
        p = self.sensors.ultrasound.interference_probability
        if not 0.0 <= p <= 1.0:
            raise ConfigError('must be in [0, 1]', source=src,
                              key='sensors.ultrasound.interference_probability')

    @property
    def n(self) -> int:
        """Number of UAVs."""
        return len(self.uavs)

    @property
    def substep(self) -> float:
        """Integration step, s."""
        return self.physics.control_period / self.physics.substeps

    def inner_loop_params(self) -> InnerLoopParams:
        """Identified inner-loop model: ``config/<vehicle.inner_loop_model>.yaml`` if it exists
        (and the name is not empty), else the DevKit defaults."""
        name = self.vehicle.inner_loop_model
        if not name:
            return InnerLoopParams()
        try:
            path = config_path(name)
        except ConfigError:
            return InnerLoopParams()
        try:
            return InnerLoopParams.from_model_yaml(path)
        except InnerLoopError as err:
            if err.source is None:
                raise ConfigError(str(err), source=str(path)) from None
            raise

    def with_overrides(self, **changes: Any) -> SimConfig:
        """Copy with top-level fields replaced (``dataclasses.replace``)."""
        return replace(self, **changes)


# ------------------------------------------------------------------------------------- loading
def _pair(value: float) -> tuple[float, float]:
    return (value, value)


#: ``'model'``, one number (both axes) or two numbers (body-heading x, y)
_MODEL_OR_PAIR = schema.OneOf((
    (schema.Text(choices=('model',)), None),
    (schema.Number(), _pair),
    (schema.Sequence(schema.Number(), length=2), None),
), "'model', a number or two numbers")

#: sim.yaml, from the dataclasses above: every key typed by its field (absent = its default)
SIM_SCHEMA = schema.record_of(SimConfig, {
    'physics': schema.record_of(PhysicsConfig),
    'vehicle': schema.record_of(VehicleConfig, {
        'drag': _MODEL_OR_PAIR, 'tilt_force_gain': _MODEL_OR_PAIR,
        'inner_loop_model': schema.Text(null_as_empty=True)}),
    'uavs': schema.Sequence(schema.record_of(UavConfig, null_as_empty=False), min_length=1),
}, exclude=('source',))


def sim_config_from_mapping(data: dict[str, Any], source: str = '<mapping>') -> SimConfig:
    """Build a :class:`SimConfig` from a parsed sim.yaml mapping (missing sections = defaults)."""
    checked = schema.validate(SIM_SCHEMA.mapping, data, source)
    return SimConfig(**checked, source=source)


def load_sim_config(path: str | PathLike[str] | None = None) -> SimConfig:
    """Load ``config/sim.yaml`` (or the given file) into a validated :class:`SimConfig`."""
    target: str | PathLike[str] = path if path is not None else 'sim'
    data = load_yaml(target)
    src = str(Path(path)) if path is not None else str(config_path('sim'))
    return sim_config_from_mapping(copy.deepcopy(data), source=src)


def deep_merge(base: dict[str, Any], overrides: dict[str, Any]) -> dict[str, Any]:
    """``base`` with ``overrides`` merged in: mappings recursively, anything else replaced.

    The ``uavs`` list is merged by UAV name, so a scenario can change one UAV's field.
    """
    out = copy.deepcopy(base)
    for key, value in overrides.items():
        if key == 'uavs' and isinstance(value, list) and isinstance(out.get(key), list):
            by_name = {u.get('name'): u for u in out[key] if isinstance(u, dict)}
            for u in value:
                if isinstance(u, dict) and u.get('name') in by_name:
                    by_name[u['name']].update(copy.deepcopy(u))
                else:
                    out[key].append(copy.deepcopy(u))
        elif isinstance(value, dict) and isinstance(out.get(key), dict):
            out[key] = deep_merge(out[key], value)
        else:
            out[key] = copy.deepcopy(value)
    return out


def sim_config_with_overrides(overrides: Mapping[str, Any], initial_airborne: bool = False,
                              initial_height_m: float = 1.0, overrides_source: str = '',
                              sim_config_file: str = '') -> SimConfig:
    """sim.yaml (or ``sim_config_file``) with a scenario's ``sim:`` overrides merged in; an
    airborne start also sets the initial flight state and take-off altitude."""
    path = sim_config_file or str(config_path('sim'))
    data = load_yaml(path)
    if not overrides and not initial_airborne:
        return sim_config_from_mapping(data, source=path)
    merged = dict(overrides)
    if initial_airborne:
        merged.setdefault('initial_flight_state', 'hovering')
        vehicle = dict(merged.get('vehicle', {}))
        vehicle.setdefault('takeoff_altitude', initial_height_m)
        merged['vehicle'] = vehicle
    return sim_config_from_mapping(deep_merge(data, merged),
                                   source=f'{path} with the sim: overrides of {overrides_source}')
