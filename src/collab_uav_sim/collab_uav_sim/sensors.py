"""AR.Drone 2.0 sensor models: IMU, optical-flow velocity, ultrasound, battery, motion capture.

Each sensor of each UAV has its own rate, noise and bias and its own random stream (a numpy
Generator spawned from the run seed with ``SeedSequence``), so a run is a pure function of config
and seed, and switching one sensor off does not change the noise of the others.

Samples are taken at their own schedule ``t_k = k / rate``; the truth at ``t_k`` is interpolated
linearly between the two integration grid points around it (the grid step is ~13 ms, so the error
is far below the sensor noise).

Frames (REP 103): IMU attitude is body FLU → world ENU, rates in body FLU, specific force in body
FLU (m/s^2, reads +g upwards at rest); optical-flow velocity in the body-yaw (heading) frame, m/s;
ultrasound range along the body −z axis to the floor z = 0, m.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from collab_uav_sim.sim_config import SimConfig

GRAVITY_UP = np.array([0.0, 0.0, 1.0])


@dataclass
class SensorSample:
    """One sensor reading: ``sensor`` in {imu, velocity, sonar_height, battery, mocap}, ``uav``
    name, ``stamp`` (sim time, s) and ``data`` (field name → value, units in the module doc)."""

    sensor: str
    uav: str
    stamp: float
    data: dict[str, Any] = field(default_factory=dict)


@dataclass
class TruthSnapshot:
    """Truth of all UAVs at one grid time (arrays (n, ...), world ENU / body FLU, SI).

    pos, vel, acc (m, m/s, m/s^2 world); rpy (rad, yaw unwrapped); rates (body rad/s);
    airborne (bool (n,)); flying motors (bool (n,)).
    """

    time: float
    pos: np.ndarray
    vel: np.ndarray
    acc: np.ndarray
    rpy: np.ndarray
    rates: np.ndarray
    airborne: np.ndarray

    def lerp(self, other: TruthSnapshot, t: float) -> TruthSnapshot:
        """Linear interpolation towards ``other`` at time ``t``."""
        span = other.time - self.time
        a = 0.0 if span <= 0.0 else min(max((t - self.time) / span, 0.0), 1.0)
        def mix(x: np.ndarray, y: np.ndarray) -> np.ndarray:
            return x + a * (y - x)
        return TruthSnapshot(t, mix(self.pos, other.pos), mix(self.vel, other.vel),
                             mix(self.acc, other.acc), mix(self.rpy, other.rpy),
                             mix(self.rates, other.rates),
                             other.airborne if a > 0.5 else self.airborne)


def rotation_from_rpy(rpy: np.ndarray) -> np.ndarray:
    """(n,3,3) rotations body FLU → world ENU, R = Rz(yaw) Ry(pitch) Rx(roll)."""
    r, p, y = rpy[:, 0], rpy[:, 1], rpy[:, 2]
    cr, sr, cp, sp, cy, sy = np.cos(r), np.sin(r), np.cos(p), np.sin(p), np.cos(y), np.sin(y)
    R = np.empty((rpy.shape[0], 3, 3))
    R[:, 0, 0] = cy * cp
    R[:, 0, 1] = cy * sp * sr - sy * cr
    R[:, 0, 2] = cy * sp * cr + sy * sr
    R[:, 1, 0] = sy * cp
    R[:, 1, 1] = sy * sp * sr + cy * cr
    R[:, 1, 2] = sy * sp * cr - cy * sr
    R[:, 2, 0] = -sp
    R[:, 2, 1] = cp * sr
    R[:, 2, 2] = cp * cr
    return R


def quaternion_from_rpy_batch(rpy: np.ndarray) -> np.ndarray:
    """(n,4) xyzw quaternions of ZYX Euler angles (n,3) (roll, pitch, yaw), rad."""
    hr, hp, hy = rpy[:, 0] / 2, rpy[:, 1] / 2, rpy[:, 2] / 2
    cr, sr, cp, sp, cy, sy = np.cos(hr), np.sin(hr), np.cos(hp), np.sin(hp), np.cos(hy), np.sin(hy)
    return np.stack([sr * cp * cy - cr * sp * sy, cr * sp * cy + sr * cp * sy,
                     cr * cp * sy - sr * sp * cy, cr * cp * cy + sr * sp * sy], axis=1)


def _wrap(a: float) -> float:
    return (a + math.pi) % (2.0 * math.pi) - math.pi


class _Schedule:
    """Next due time of a periodic sensor; samples at k * period (k = 1, 2, ...)."""

    def __init__(self, period: float):
        self.period = period
        self.k = 1

    def due(self, t_end: float) -> list[float]:
        out = []
        while self.k * self.period <= t_end + 1e-12:
            out.append(self.k * self.period)
            self.k += 1
        return out


class SensorSuite:
    """All sensors of all UAVs; call :meth:`sample` once per integration step."""

    KINDS = ('imu', 'velocity', 'sonar_height', 'battery', 'mocap')

    def __init__(self, config: SimConfig, seed: int):
        self.config = config
        self.names = tuple(u.name for u in config.uavs)
        n = len(self.names)
        s = config.sensors
        root = np.random.SeedSequence([int(seed) & 0xFFFFFFFF, 0x5E45])
        children = root.spawn(n * len(self.KINDS))
        self.rng = {(i, k): np.random.default_rng(children[i * len(self.KINDS) + j])
                    for i in range(n) for j, k in enumerate(self.KINDS)}
        self.schedules = {}
        for i, u in enumerate(config.uavs):
            imu_period = (config.physics.control_period if s.navdata_mode == 'period' else
                          1.0 / s.imu_rate_hz)
            self.schedules[(i, 'imu')] = _Schedule(imu_period)
            self.schedules[(i, 'velocity')] = _Schedule(1.0 / s.optical_flow.rate_hz)
            self.schedules[(i, 'sonar_height')] = _Schedule(1.0 / u.ultrasound_frequency)
            self.schedules[(i, 'battery')] = _Schedule(1.0 / s.battery.rate_hz)
            self.schedules[(i, 'mocap')] = _Schedule(s.mocap.period)
        imu = s.imu
        self.attitude_bias = np.zeros((n, 3))
        self.gyro_bias = np.zeros((n, 3))
        self.accel_bias = np.zeros((n, 3))
        self.yaw_drift = np.zeros(n)
        self.flow_bias = np.zeros((n, 2))
        for i in range(n):
            g = self.rng[(i, 'imu')]
            self.attitude_bias[i, :2] = g.normal(0.0, imu.attitude_bias_sigma, 2)
            self.gyro_bias[i] = g.normal(0.0, imu.gyro_bias_sigma, 3)
            self.accel_bias[i] = g.normal(0.0, imu.accel_bias_sigma, 3)
            self.flow_bias[i] = self.rng[(i, 'velocity')].normal(
                0.0, s.optical_flow.bias_initial_sigma, 2)
        self.last_imu_t = np.zeros(n)
        self.last_flow_t = np.zeros(n)
        self.battery = np.full(n, float(s.battery.initial_percent))
        self.enabled = {k: True for k in self.KINDS}
        self.same_frequency = [[j for j, v in enumerate(config.uavs) if j != i and abs(
            v.ultrasound_frequency - u.ultrasound_frequency) < 1e-6]
            for i, u in enumerate(config.uavs)]

    def discharge(self, airborne: np.ndarray, dt: float) -> None:
        """Drain the batteries over ``dt`` s (faster while airborne); clamps at 0 %."""
        b = self.config.sensors.battery
        rate = np.where(airborne, 100.0 / b.flight_endurance, 100.0 / b.idle_endurance)
        self.battery = np.maximum(self.battery - rate * dt, 0.0)

    def sample(self, s0: TruthSnapshot, s1: TruthSnapshot) -> list[SensorSample]:
        """Samples due in ``(s0.time, s1.time]`` for every UAV, in time order per sensor."""
        out: list[SensorSample] = []
        lists = None
        span = s1.time - s0.time
        for i, name in enumerate(self.names):
            for kind in self.KINDS:
                times = self.schedules[(i, kind)].due(s1.time)
                if not times or not self.enabled[kind]:
                    continue
                if lists is None:
                    lists = (s0.pos.tolist(), s0.vel.tolist(), s0.acc.tolist(), s0.rpy.tolist(),
                             s0.rates.tolist(), s1.pos.tolist(), s1.vel.tolist(),
                             s1.acc.tolist(), s1.rpy.tolist(), s1.rates.tolist())
                for t in times:
                    a = 0.0 if span <= 0.0 else min(max((t - s0.time) / span, 0.0), 1.0)
                    row = _Row(lists, i, a, bool(s1.airborne[i] if a > 0.5 else s0.airborne[i]))
                    out.append(getattr(self, '_' + kind)(i, name, t, row, s0 if a <= 0.5 else s1))
        return out

    # ------------------------------------------------------------------ models
    def _imu(self, i: int, name: str, t: float, s: _Row, _: TruthSnapshot) -> SensorSample:
        c = self.config.sensors.imu
        g = self.rng[(i, 'imu')]
        dt = t - self.last_imu_t[i]
        self.last_imu_t[i] = t
        z = g.standard_normal(10).tolist()
        self.yaw_drift[i] += c.yaw_drift * math.sqrt(max(dt, 0.0)) * z[0]
        roll, pitch, yaw = s.rpy
        ab = self.attitude_bias[i]
        m_roll = roll + ab[0] + c.attitude_noise * z[1]
        m_pitch = pitch + ab[1] + c.attitude_noise * z[2]
        m_yaw = _wrap(yaw + self.yaw_drift[i] + c.attitude_noise * z[3])
        # specific force in body FLU: R^T (a + g e_z), R = Rz(yaw) Ry(pitch) Rx(roll)
        ax, ay, az = s.acc
        az += self.config.physics.gravity
        cr, sr, cp, sp = math.cos(roll), math.sin(roll), math.cos(pitch), math.sin(pitch)
        cy, sy = math.cos(yaw), math.sin(yaw)
        hx, hy = cy * ax + sy * ay, -sy * ax + cy * ay          # heading frame
        fx = cp * hx - sp * az
        tz = sp * hx + cp * az
        fy = cr * hy + sr * tz
        fz = -sr * hy + cr * tz
        gb, accb = self.gyro_bias[i], self.accel_bias[i]
        p_, q_, r_ = s.rates
        return SensorSample('imu', name, t, {
            'orientation': _quat(m_roll, m_pitch, m_yaw),   # xyzw, body FLU -> world ENU
            'rpy': np.array([m_roll, m_pitch, m_yaw]),
            'angular_velocity': np.array([p_ + gb[0] + c.gyro_noise * z[4],
                                          q_ + gb[1] + c.gyro_noise * z[5],
                                          r_ + gb[2] + c.gyro_noise * z[6]]),
            'linear_acceleration': np.array([fx + accb[0] + c.accel_noise * z[7],
                                             fy + accb[1] + c.accel_noise * z[8],
                                             fz + accb[2] + c.accel_noise * z[9]])})

    def _velocity(self, i: int, name: str, t: float, s: _Row, _: TruthSnapshot) -> SensorSample:
        c = self.config.sensors.optical_flow
        g = self.rng[(i, 'velocity')]
        dt = t - self.last_flow_t[i]
        self.last_flow_t[i] = t
        z = g.standard_normal(5).tolist()
        sq = c.bias_random_walk * math.sqrt(max(dt, 0.0))
        self.flow_bias[i, 0] += sq * z[0]
        self.flow_bias[i, 1] += sq * z[1]
        yaw = s.rpy[2]
        cy, sy = math.cos(yaw), math.sin(yaw)
        vx, vy, vz = s.vel
        valid = s.airborne and s.pos[2] >= c.min_altitude
        if valid:
            b = self.flow_bias[i]
            v = np.array([cy * vx + sy * vy + b[0] + c.noise * z[2],
                          -sy * vx + cy * vy + b[1] + c.noise * z[3], vz + c.noise * z[4]])
        else:
            v = np.zeros(3)
        return SensorSample('velocity', name, t, {'linear': v, 'valid': valid,
                                                 'bias_truth': self.flow_bias[i].copy()})

    def _sonar_height(self, i: int, name: str, t: float, s: _Row, snap: TruthSnapshot
                      ) -> SensorSample:
        c = self.config.sensors.ultrasound
        g = self.rng[(i, 'sonar_height')]
        roll, pitch, _ = s.rpy
        tilt = max(math.cos(roll) * math.cos(pitch), 0.2)
        true_range = max(s.pos[2], 0.0) / tilt
        reading = true_range + c.noise * float(g.standard_normal())
        interfered = False
        if c.interference:
            for j in self.same_frequency[i]:
                # Cross-talk needs the other sonar to be pinging (its UAV airborne): the echo
                # of the other burst arrives early and reads as a short range.
                if snap.airborne[j] and g.random() < c.interference_probability:
                    reading = float(g.uniform(c.min_range, max(true_range, c.min_range)))
                    interfered = True
        reading = min(max(reading, c.min_range), c.max_range)
        return SensorSample('sonar_height', name, t, {
            'range': reading, 'min_range': c.min_range, 'max_range': c.max_range,
            'interfered': interfered, 'true_range': true_range})

    def _battery(self, i: int, name: str, t: float, s: _Row, _: TruthSnapshot) -> SensorSample:
        # navdata reports an integer percentage.
        return SensorSample('battery', name, t, {'percent': float(math.floor(self.battery[i])),
                                                 'voltage': 10.0 + 2.6 * self.battery[i] / 100.0})

    def _mocap(self, i: int, name: str, t: float, s: _Row, _: TruthSnapshot) -> SensorSample:
        c = self.config.sensors.mocap
        z = self.rng[(i, 'mocap')].standard_normal(6).tolist()
        pos = np.array([s.pos[k] + c.position_noise * z[k] for k in range(3)])
        roll = s.rpy[0] + c.attitude_noise * z[3]
        pitch = s.rpy[1] + c.attitude_noise * z[4]
        yaw = _wrap(s.rpy[2] + c.attitude_noise * z[5])
        return SensorSample('mocap', name, t, {'position': pos,
                                               'rpy': np.array([roll, pitch, yaw]),
                                               'orientation': _quat(roll, pitch, yaw)})


class _Row:
    """Truth of one UAV interpolated at one sample time (Python floats)."""

    __slots__ = ('pos', 'vel', 'acc', 'rpy', 'rates', 'airborne')

    def __init__(self, lists: tuple, i: int, a: float, airborne: bool):
        def mix(x: list, y: list) -> tuple[float, float, float]:
            u, v = x[i], y[i]
            return (u[0] + a * (v[0] - u[0]), u[1] + a * (v[1] - u[1]), u[2] + a * (v[2] - u[2]))
        self.pos = mix(lists[0], lists[5])
        self.vel = mix(lists[1], lists[6])
        self.acc = mix(lists[2], lists[7])
        self.rpy = mix(lists[3], lists[8])
        self.rates = mix(lists[4], lists[9])
        self.airborne = airborne


def _quat(roll: float, pitch: float, yaw: float) -> np.ndarray:
    """xyzw quaternion of ZYX Euler angles (rad)."""
    cr, sr = math.cos(roll / 2), math.sin(roll / 2)
    cp, sp = math.cos(pitch / 2), math.sin(pitch / 2)
    cy, sy = math.cos(yaw / 2), math.sin(yaw / 2)
    return np.array([sr * cp * cy - cr * sp * sy, cr * sp * cy + sr * cp * sy,
                     cr * cp * sy - sr * sp * cy, cr * cp * cy + sr * sp * sy])
