"""Vertical complementary filter: sonar + accelerometer with bias, floor-jump rejection."""
from __future__ import annotations

import math

import numpy as np
import pytest

from collab_uav_common.errors import ConfigError
from collab_uav_estimation.filter_config import VerticalFilterConfig
from collab_uav_estimation.vertical_filter import (VerticalFilter, tilt_corrected_height,
                                                   vertical_model)

G = 9.80665


def riccati_by_iteration(a, c, q, r, iterations=200000):
    p = np.eye(a.shape[0])
    for _ in range(iterations):
        s = c @ p @ c.T + r
        p_next = a @ (p - p @ c.T @ np.linalg.inv(s) @ c @ p) @ a.T + q
        if np.max(np.abs(p_next - p)) < 1e-18:
            p = p_next
            break
        p = p_next
    return p @ c.T @ np.linalg.inv(c @ p @ c.T + r)


@pytest.mark.parametrize('dt, sa, sba, sz, expected', [
    (1 / 200, 0.10, 0.005, 0.02, (0.0188, 0.0357, -0.0175)),
    (1 / 25, 0.10, 0.005, 0.02, (0.127, 0.216, -0.047)),
    (1 / 15, 0.30, 0.01, 0.03, (0.264, 0.605, -0.074)),
])
def test_gains_match_reference_table_and_hand_riccati(dt, sa, sba, sz, expected):
    cfg = VerticalFilterConfig(imu_period=dt, sonar_period=dt, accel_noise_std=sa,
                               accel_bias_walk_std=sba, sonar_noise_std=sz)
    gain = VerticalFilter(cfg).design.gain.ravel()
    np.testing.assert_allclose(gain, expected, atol=1.5e-3)
    a, _, q = vertical_model(dt, sa, sba)
    hand = riccati_by_iteration(a, np.array([[1.0, 0.0, 0.0]]), q, np.array([[sz ** 2]]))
    np.testing.assert_allclose(gain, hand.ravel(), rtol=1e-6, atol=1e-9)


def test_multi_rate_design_is_the_dare_solution_over_one_sonar_period():
    cfg = VerticalFilterConfig()  # IMU 200 Hz, sonar 25 Hz
    filt = VerticalFilter(cfg)
    a_s, _, q_s = vertical_model(cfg.imu_period, cfg.accel_noise_std, cfg.accel_bias_walk_std)
    a_f, q_f = np.eye(3), np.zeros((3, 3))
    for _ in range(8):
        q_f = a_s @ q_f @ a_s.T + q_s
        a_f = a_s @ a_f
    hand = riccati_by_iteration(a_f, np.array([[1.0, 0.0, 0.0]]), q_f,
                                np.array([[cfg.sonar_noise_std ** 2]]))
    np.testing.assert_allclose(filt.design.gain.ravel(), hand.ravel(), rtol=1e-6)


def fly(duration=20.0, accel_bias=0.2, seed=0, height=lambda t: 1.0 + 0.3 * math.sin(0.5 * t),
        floor=lambda t: 0.0, roll=0.0, config=None):
    """Truth: height profile, accelerometer with bias and noise at 200 Hz, sonar at 25 Hz."""
    rng = np.random.default_rng(seed)
    cfg = config or VerticalFilterConfig()
    filt = VerticalFilter(cfg)
    dt = cfg.imu_period
    log = []
    c, s = math.cos(roll), math.sin(roll)
    rot = np.array([[1, 0, 0], [0, c, -s], [0, s, c]])
    for k in range(int(duration / dt)):
        t = k * dt
        h = 0.5 * (height(t + 1e-4) - height(t - 1e-4)) / 1e-4
        acc = (height(t + 1e-3) - 2 * height(t) + height(t - 1e-3)) / 1e-6
        # Specific force along world z = a + g; in body FLU for the given roll.
        f_world = np.array([0.0, 0.0, acc + G + accel_bias + rng.normal(0, cfg.accel_noise_std)])
        filt.predict(t, rot.T @ f_world, rot)
        outcome = None
        if k % int(round(cfg.sonar_period / dt)) == 0:
            rng_m = (height(t) - floor(t)) / (c * 1.0) + rng.normal(0, cfg.sonar_noise_std)
            outcome = filt.update_sonar(t, rng_m, roll, 0.0)
        est = filt.estimate()
        log.append((t, height(t), h, est.z, est.vz, est.accel_bias, est.height_above_ground,
                    outcome))
    return filt, log


def test_converges_and_removes_the_accelerometer_bias():
    filt, log = fly(accel_bias=0.2)
    late = [row for row in log if row[0] > 12.0]
    z_err = np.array([row[3] - row[1] for row in late])
    vz_err = np.array([row[4] - row[2] for row in late])
    assert math.sqrt(np.mean(z_err ** 2)) < 0.02
    assert math.sqrt(np.mean(vz_err ** 2)) < 0.05
    assert log[-1][5] == pytest.approx(0.2, abs=0.03)
    assert filt.counters['sonar_jumps'] == 0


def test_without_bias_state_the_velocity_would_drift_but_estimate_does_not():
    _, log = fly(accel_bias=0.5, duration=25.0, height=lambda t: 1.2)
    late = [row for row in log if row[0] > 15.0]
    assert max(abs(row[4]) for row in late) < 0.05


def test_rejects_a_0_3_m_floor_step_and_stays_continuous():
    # Hover at 1.0 m; a 0.3 m box passes under the UAV between 6 s and 9 s.
    filt, log = fly(accel_bias=0.0, height=lambda t: 1.0,
                    floor=lambda t: 0.3 if 6.0 <= t < 9.0 else 0.0, duration=14.0)
    assert filt.counters['sonar_jumps'] == 2
    after_start = [row for row in log if row[0] > 3.0]
    # Without the rejection the height would step by 0.3 m; with it only the datum noise remains.
    assert max(abs(row[3] - 1.0) for row in after_start) < 0.05
    assert abs(filt.floor_offset) < 0.04  # back on the original floor: datum back near zero
    on_box = [row for row in log if 7.0 < row[0] < 8.9]
    assert np.mean([row[6] for row in on_box]) == pytest.approx(0.7, abs=0.03)
    assert sum(1 for row in log if row[7] == 'jump') == 2


def test_genuine_fast_climb_is_not_mistaken_for_a_floor_change():
    def climb(t):  # 1.6 m in 3 s from t = 2 s, peak 0.84 m/s (3.4 cm between sonar samples)
        tau = min(max(t - 2.0, 0.0), 3.0)
        return 0.5 + 0.8 * (1.0 - math.cos(math.pi * tau / 3.0))

    _, log = fly(accel_bias=0.0, height=climb, duration=8.0)
    assert sum(1 for row in log if row[7] == 'jump') == 0
    assert max(abs(row[3] - row[1]) for row in log if row[0] > 1.0) < 0.05
    assert abs(log[-1][3] - 2.1) < 0.03


def test_tilt_correction_uses_the_vertical_component_of_the_range():
    assert tilt_corrected_height(1.0, 0.3, 0.0) == pytest.approx(math.cos(0.3))
    expected = 2.0 * math.cos(0.1) * math.cos(0.2)
    assert tilt_corrected_height(2.0, 0.1, 0.2) == pytest.approx(expected)
    filt, log = fly(accel_bias=0.0, height=lambda t: 1.0, roll=0.3, duration=8.0)
    assert log[-1][3] == pytest.approx(1.0, abs=0.02)


def test_invalid_samples_and_time_jumps_are_counted():
    filt = VerticalFilter()
    filt.predict(0.0, [0.0, 0.0, G], np.eye(3))
    assert filt.update_sonar(0.0, 1.0) == 'initialized'
    filt.predict(0.005, [math.nan, 0.0, G], np.eye(3))
    assert filt.counters['imu_rejected'] == 1
    assert filt.update_sonar(0.04, math.nan) == 'rejected'
    assert filt.update_sonar(0.04, 0.01) == 'rejected'  # below the minimum range
    assert filt.update_sonar(0.04, 1.0, roll_rad=1.2) == 'rejected'  # too tilted
    assert filt.update_sonar(0.04, 1.0) == 'accepted'
    filt.predict(0.02, [0.0, 0.0, G], np.eye(3))  # a little late (another topic): fused
    assert filt.counters['time_jumps'] == 0 and filt.counters['late_samples'] == 1
    assert filt.initialized
    filt.predict(-0.5, [0.0, 0.0, G], np.eye(3))  # backwards in time (a reset, a looped bag)
    assert filt.counters['time_jumps'] == 1
    assert not filt.initialized
    assert filt.update_sonar(0.05, 1.0) == 'initialized'
    assert filt.estimate().z == pytest.approx(1.0)


def test_config_validation():
    with pytest.raises(ConfigError):
        VerticalFilterConfig(sonar_noise_std=0.0)
    # Navdata demo mode (15 Hz) is slower than the sonar: allowed, designed at the sonar period.
    slow = VerticalFilter(VerticalFilterConfig(imu_period=1 / 15, sonar_period=1 / 15))
    slower = VerticalFilter(VerticalFilterConfig(imu_period=0.1, sonar_period=1 / 15))
    np.testing.assert_allclose(slow.design.gain, slower.design.gain)
    with pytest.raises(ConfigError):
        VerticalFilterConfig(min_range=7.0)


def test_monte_carlo_covariance_is_consistent():
    """20 seeds of a truth that follows the filter's model: the run-averaged NEES (3 states)
    stays inside its two-sided 95 % chi-square bounds."""
    import scipy.stats

    cfg = VerticalFilterConfig()
    dt = cfg.imu_period
    runs = []
    for seed in range(20):
        rng = np.random.default_rng(100 + seed)
        filt = VerticalFilter(cfg)
        z, w, bias = 1.0, 0.0, 0.2
        nees = []
        for k in range(int(8.0 / dt)):
            t = k * dt
            a = 0.4 * math.sin(0.7 * t + seed)
            filt.predict(t, [0.0, 0.0, a + G + bias + rng.normal(0, cfg.accel_noise_std)],
                         np.eye(3))
            if k % 8 == 0:
                filt.update_sonar(t, z + rng.normal(0, cfg.sonar_noise_std))
            if t > 4.0:
                est = filt.estimate()
                e = np.array([z - est.z, w - est.vz, bias - est.accel_bias])
                nees.append(e @ np.linalg.solve(est.covariance, e))
            z += dt * w + 0.5 * dt * dt * a
            w += dt * a
            bias += rng.normal(0.0, cfg.accel_bias_walk_std * math.sqrt(dt))
        runs.append(nees)
    avg = np.mean(np.array(runs), axis=0)
    lo, hi = scipy.stats.chi2.ppf([0.025, 0.975], 20 * 3) / 20
    assert lo < avg.mean() < hi
    assert np.mean((avg > lo) & (avg < hi)) > 0.9


def test_sonar_spikes_are_dropped_not_taken_for_floor_changes():
    """Reliability case 13: +-1 m single-sample spikes (cross-talk) at 2 Hz for 10 s."""
    def spikes(t):
        slot = int(t / 0.5)
        in_spike = (t - 0.5 * slot) < 0.04  # one 25 Hz sonar sample per half second
        return (1.0 if slot % 2 else -1.0) if in_spike and t > 2.0 else 0.0

    filt, log = fly(accel_bias=0.0, height=lambda t: 2.0, floor=spikes, duration=12.0)
    after = [row for row in log if row[0] > 1.0]
    assert max(abs(row[3] - row[1]) for row in after) < 0.3  # the case's bound
    assert max(abs(row[3] - row[1]) for row in after) < 0.05  # and in fact: unaffected
    assert filt.counters['sonar_jumps'] == 0
    assert filt.counters['sonar_spikes'] >= 15
