"""AR.Drone sensor models: rates, noise, biases, ultrasound interference, determinism."""
from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from collab_uav_sim.sim_config import SensorsConfig, SimConfig, UavConfig, UltrasoundConfig
from collab_uav_sim.simulation import Simulation


def _hover_samples(cfg: SimConfig, seconds: float, seed: int = 1) -> list:
    sim = Simulation(cfg, seed=seed)
    out = []
    for _ in range(int(round(seconds / 0.065))):
        out += sim.step({}).samples
    return out


def _select(samples: list, sensor: str, uav: str) -> list:
    return [s for s in samples if s.sensor == sensor and s.uav == uav]


@pytest.fixture(scope='module')
def hover10() -> list:
    return _hover_samples(SimConfig(initial_flight_state='hovering'), 13.0)


def test_each_sensor_runs_at_its_own_rate(hover10: list) -> None:
    t_end = int(round(13.0 / 0.065)) * 0.065
    expected = {('imu', 'front'): 200.0, ('velocity', 'front'): 60.0,
                ('sonar_height', 'front'): 25.0, ('sonar_height', 'rear'): 22.22,
                ('battery', 'rear'): 1.0, ('mocap', 'rear'): 1 / 0.065}
    for (sensor, uav), rate in expected.items():
        got = _select(hover10, sensor, uav)
        assert abs(len(got) - rate * t_end) <= 1.0, (sensor, uav, len(got))
        stamps = np.array([s.stamp for s in got])
        assert np.all(np.diff(stamps) > 0) and stamps[-1] <= t_end + 1e-9


def test_demo_navdata_mode_gives_15_hz_imu() -> None:
    cfg = SimConfig(initial_flight_state='hovering', sensors=SensorsConfig(navdata_mode='demo'))
    imu = _select(_hover_samples(cfg, 2.6), 'imu', 'front')
    assert abs(len(imu) - 15 * 2.6) <= 1


def test_imu_at_rest_reads_gravity_with_bias_and_configured_noise(hover10: list) -> None:
    cfg = SimConfig().sensors.imu
    imu = _select(hover10, 'imu', 'front')
    acc = np.array([s.data['linear_acceleration'] for s in imu])
    gyro = np.array([s.data['angular_velocity'] for s in imu])
    sim = Simulation(SimConfig(initial_flight_state='hovering'), seed=1)
    np.testing.assert_allclose(acc.mean(axis=0), sim.sensors.accel_bias[0]
                               + [0.0, 0.0, 9.80665], atol=4 * cfg.accel_noise / np.sqrt(len(acc)))
    np.testing.assert_allclose(gyro.mean(axis=0), sim.sensors.gyro_bias[0],
                               atol=4 * cfg.gyro_noise / np.sqrt(len(gyro)))
    np.testing.assert_allclose(acc.std(axis=0), cfg.accel_noise, rtol=0.08)
    np.testing.assert_allclose(gyro.std(axis=0), cfg.gyro_noise, rtol=0.08)


def test_optical_flow_bias_is_a_random_walk_with_the_configured_intensity(hover10: list) -> None:
    cfg = SimConfig().sensors.optical_flow
    flow = _select(hover10, 'velocity', 'front') + _select(hover10, 'velocity', 'rear')
    bias = np.array([s.data['bias_truth'] for s in flow[:len(flow) // 2]])
    steps = np.diff(bias, axis=0).ravel()
    assert steps.std() == pytest.approx(cfg.bias_random_walk * np.sqrt(1 / cfg.rate_hz), rel=0.1)
    # the measured velocity (UAV at rest) is the bias plus white noise
    v = np.array([s.data['linear'][:2] for s in flow[:len(flow) // 2]])
    assert (v - bias).std() == pytest.approx(cfg.noise, rel=0.1)


def _sonar(freqs: tuple[float, float], interference: bool) -> list:
    base = SimConfig(initial_flight_state='hovering')
    cfg = replace(base, uavs=(UavConfig('front', (1.75, 0, 0), 0.5, freqs[0]),
                              UavConfig('rear', (-1.75, 0, 0), 0.5, freqs[1])),
                  sensors=replace(base.sensors, ultrasound=UltrasoundConfig(
                      interference=interference)))
    return _select(_hover_samples(cfg, 6.5), 'sonar_height', 'front')


def test_ultrasound_interference_only_with_equal_frequencies_and_when_enabled() -> None:
    same_on = _sonar((25.0, 25.0), True)
    ranges = np.array([s.data['range'] for s in same_on])
    hit = np.array([s.data['interfered'] for s in same_on])
    assert 0.05 < hit.mean() < 0.3
    assert np.all(ranges[hit] <= 1.0 + 1e-9)              # spurious readings are short
    assert np.all(np.abs(ranges[~hit] - 1.0) < 0.03)
    for freqs, on in (((25.0, 22.22), True), ((25.0, 25.0), False)):
        quiet = _sonar(freqs, on)
        assert not any(s.data['interfered'] for s in quiet)
        assert np.std([s.data['range'] for s in quiet]) == pytest.approx(0.005, rel=0.25)


def test_battery_discharges_slowly_while_airborne(hover10: list) -> None:
    pct = [s.data['percent'] for s in _select(hover10, 'battery', 'front')]
    assert pct[0] == 99.0 and pct[-1] == 98.0 and all(np.diff(pct) <= 0)


def test_mocap_is_truth_plus_small_noise(hover10: list) -> None:
    sim = Simulation(SimConfig(initial_flight_state='hovering'), seed=1)
    truth = sim.truth().uav_position[1]
    pos = np.array([s.data['position'] for s in _select(hover10, 'mocap', 'rear')])
    assert np.max(np.abs(pos - truth)) < 6 * 0.001
    assert pos.std(axis=0) == pytest.approx([0.001] * 3, rel=0.25)


def test_same_seed_same_samples_other_seed_other_noise() -> None:
    cfg = SimConfig(initial_flight_state='hovering')
    a, b, c = (_hover_samples(cfg, 1.3, seed) for seed in (5, 5, 6))
    assert [s.stamp for s in a] == [s.stamp for s in b]
    for sa, sb in zip(a, b):
        for key, val in sa.data.items():
            assert np.array_equal(val, sb.data[key])
    imu_a = np.array([s.data['angular_velocity'] for s in a if s.sensor == 'imu'])
    imu_c = np.array([s.data['angular_velocity'] for s in c if s.sensor == 'imu'])
    assert not np.allclose(imu_a, imu_c)


def test_optical_flow_is_invalid_on_the_ground() -> None:
    flow = _select(_hover_samples(SimConfig(), 1.3), 'velocity', 'rear')
    assert flow and not any(s.data['valid'] for s in flow)
    assert all(np.array_equal(s.data['linear'], np.zeros(3)) for s in flow)
