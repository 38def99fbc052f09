"""Per-axis Kalman filters at the control period and the vehicle odometry facade."""
from __future__ import annotations

import math
import subprocess
import sys

import numpy as np
import pytest
import scipy.signal

from collab_uav_common.errors import ConfigError
from collab_uav_estimation.filter_config import StateFilterConfig, load_estimation_config
from collab_uav_estimation.state_filters import (AxisKalmanFilter, AxisModel, FrontOdometry,
                                                 VehicleStateEstimator, axis_model_from_dict,
                                                 discretize_process_noise, discretize_zoh,
                                                 load_axis_models)

TS = 0.065
G = 9.80665


def toy_axis() -> AxisModel:
    """A 4-state axis like the AR.Drone X channel: attitude loop, velocity lag, integrator."""
    a = np.array([[0.0, 1.0, 0.0, 0.0], [0.0, -0.665, 6.15, 0.0], [0.0, 0.0, 0.0, 1.0],
                  [0.0, 0.0, -11.9, -3.98]])
    b = np.array([0.0, 0.0, 2.5, -5.2])
    return AxisModel('x', a, b, np.eye(4), np.array([0.0, 0.0, 0.0, 2.5]),
                     ('position', 'velocity', 'angle', 'rate'))


def make_filter(**kw) -> AxisKalmanFilter:
    noise = {'position': 0.01, 'velocity': 0.05, 'angle': 0.005, 'rate': 0.02}
    return AxisKalmanFilter(toy_axis(), TS, [0.01, 0.2, 0.05, 0.5], 0.05, noise,
                            [0.05, 1.0, 0.3, 1.0], **kw)


def test_generic_axis_from_a_b_only():
    m = AxisModel.from_state_space('z', [[0.0, 1.0], [0.0, -5.8]], [[0.15], [4.2]])
    assert m.outputs == ('position', 'velocity')
    np.testing.assert_array_equal(m.c, np.eye(2))
    with pytest.raises(ConfigError):
        AxisModel.from_state_space('q', np.eye(3), np.ones(3))
    with pytest.raises(ConfigError):
        AxisModel.from_state_space('x', np.full((4, 4), np.nan), np.ones(4))


def test_zoh_discretisation_matches_scipy():
    m = toy_axis()
    ad, bd = discretize_zoh(m.a, m.b, TS)
    ref = scipy.signal.cont2discrete((m.a, m.b.reshape(-1, 1), np.eye(4), np.zeros((4, 1))), TS,
                                     method='zoh')
    np.testing.assert_allclose(ad, ref[0], atol=1e-12)
    np.testing.assert_allclose(bd, ref[1].ravel(), atol=1e-12)


def test_van_loan_process_noise_of_an_integrator():
    # Double integrator with white acceleration q: Q_d = q [[T³/3, T²/2], [T²/2, T]].
    a = np.array([[0.0, 1.0], [0.0, 0.0]])
    qd = discretize_process_noise(a, np.diag([0.0, 2.0]), 0.1)
    np.testing.assert_allclose(qd, 2.0 * np.array([[0.1 ** 3 / 3, 0.1 ** 2 / 2],
                                                   [0.1 ** 2 / 2, 0.1]]), rtol=1e-10)


def simulate_axis(filt, steps=400, seed=0, with_position=False, u_fn=None):
    """Truth = the discrete model itself with process noise; noisy measurements."""
    rng = np.random.default_rng(seed)
    m = filt.model
    ad, bd = discretize_zoh(m.a, m.b, TS)
    x = np.zeros(4)
    u = u_prev = 0.0
    log = []
    for k in range(steps):
        t = k * TS
        # Sampled just before the new command is applied: the feedthrough sees the previous one.
        y = m.c @ x + m.d * u_prev
        meas = {'velocity': y[1] + rng.normal(0, 0.05), 'angle': y[2] + rng.normal(0, 0.005),
                'rate': y[3] + rng.normal(0, 0.02)}
        if with_position:
            meas['position'] = y[0] + rng.normal(0, 0.01)
        filt.step(t, meas, u)
        # The filter holds u from now on; so does the truth.
        u_next = u_fn(t) if u_fn else 0.0
        log.append((x.copy(), filt.x.copy(), filt.p.copy()))
        x = ad @ x + bd * u + rng.normal(0, 1, 4) * np.array([0.002, 0.02, 0.005, 0.05])
        u_prev, u = u, u_next
    return log


def test_tracks_velocity_angle_and_rate_of_the_model():
    filt = make_filter()
    log = simulate_axis(filt, u_fn=lambda t: 0.3 * math.sin(1.5 * t))
    err = np.array([xe - xt for xt, xe, _ in log[50:]])
    rms = np.sqrt(np.mean(err ** 2, axis=0))
    # Close to or better than the raw sensors (σ 0.05 m/s, 0.005 rad, 0.02 rad/s).
    assert rms[1] < 0.04 and rms[2] < 0.0055 and rms[3] < 0.03


def test_dead_reckoning_position_variance_grows_without_a_position_fix():
    filt = make_filter()
    log = simulate_axis(filt, steps=300)
    var = np.array([p[0, 0] for *_, p in log])
    assert np.all(np.diff(var) > 0.0)
    assert var[-1] > 2.5 * var[10]
    # Velocity, angle and rate stay bounded (observable).
    assert log[-1][2][1, 1] < 0.05 ** 2


def test_position_fix_bounds_the_position_variance():
    filt = make_filter()
    log = simulate_axis(filt, steps=300, with_position=True)
    var = np.array([p[0, 0] for *_, p in log])
    assert var[-1] < 0.01 ** 2
    assert abs(var[-1] - var[-50]) < 1e-7  # converged


def test_nan_measurement_is_rejected_and_counted():
    filt = make_filter()
    filt.step(0.0, {'velocity': 0.1, 'angle': 0.0, 'rate': 0.0})
    x_before = filt.x.copy()
    filt.step(TS, {'velocity': math.nan, 'angle': math.nan, 'rate': math.nan}, u=math.nan)
    assert filt.counters['measurements_rejected'] == 3
    assert filt.counters['inputs_rejected'] == 1
    assert np.all(np.isfinite(filt.x)) and np.all(np.isfinite(filt.p))
    ad, _ = discretize_zoh(filt.model.a, filt.model.b, TS)
    np.testing.assert_allclose(filt.x, ad @ x_before, atol=1e-12)  # prediction only


def test_time_jump_resets_and_is_counted():
    filt = make_filter()
    for k in range(20):
        filt.step(k * TS, {'velocity': 0.5})
    pos = filt.x[0]
    filt.step(0.5, {'velocity': 0.5})  # backwards
    assert filt.counters['time_jumps'] == 1
    assert filt.x[0] == pytest.approx(pos)  # the position is kept, the rest restarts
    filt.step(0.5, {'velocity': 0.5})  # dt == 0
    assert filt.counters['time_jumps'] == 2
    filt.step(5.0, {'velocity': 0.5})  # gap longer than max_gap
    assert filt.counters['gaps'] == 1
    assert np.all(np.isfinite(filt.p))


def test_unknown_measurement_name_is_a_config_error():
    with pytest.raises(ConfigError):
        AxisKalmanFilter(toy_axis(), TS, [0.01, 0.2, 0.05, 0.5], 0.05, {'altitude': 0.1},
                         [1, 1, 1, 1])


def test_models_from_the_identified_yaml_undo_scaling_and_feedthrough():
    data = {'A': [[0, 1, 0, 0], [0, -0.39, -0.88, 0], [0, 0, 0, 1], [0, 0, -12.9, -4.8]],
            'B': [[0], [0], [-6.5], [16.7]],
            'tf': {'attitude_state_scale': 0.2094, 'b1': -1.37}}
    m = axis_model_from_dict('y', data)
    np.testing.assert_allclose(np.diag(m.c), [1, 1, 0.2094, 0.2094])
    np.testing.assert_allclose(m.d, [0, 0, 0, -1.37])
    z = axis_model_from_dict('z', {'A': [[0, 1], [0, -5.8]], 'B': [[0.15], [4.2]],
                                   'tf': {'b1': 0.15}})
    assert z.outputs == ('position', 'velocity') and z.d[1] == 0.15
    models = load_axis_models()
    assert set(models) == {'x', 'y', 'z'}
    assert models['x'].a.shape == (4, 4) and models['z'].a.shape == (2, 2)


# --- facade --------------------------------------------------------------------------------------

def run_facade(est, duration=10.0, yaw=0.5, speed=(0.4, 0.1), nan_every=None, mocap=None):
    rng = np.random.default_rng(1)
    out = []
    k_ctrl = 0
    for k in range(int(duration / 0.005)):
        t = k * 0.005
        gyro = [0.0, 0.0, 0.0]
        acc = [0.0, 0.0, G + rng.normal(0, 0.05)]
        if nan_every and k % nan_every == 0:
            est.add_imu(t, gyro, [math.nan, 0, 0], rpy=[0.0, 0.0, yaw])
        else:
            est.add_imu(t, gyro, acc, rpy=[0.0, 0.0, yaw])
        if k % 8 == 0:
            est.add_sonar(t, 1.0 + rng.normal(0, 0.01))
        if t >= k_ctrl * TS:
            k_ctrl += 1
            est.add_velocity(t, speed[0] + rng.normal(0, 0.05), speed[1] + rng.normal(0, 0.05))
            if mocap is not None:
                est.add_position(t, *mocap(t))
            out.append(est.step(t))
    return [o for o in out if o is not None]


def test_front_odometry_integrates_yaw_corrected_velocity_and_reports_growing_covariance():
    est = FrontOdometry(load_axis_models())
    outs = run_facade(est, yaw=0.5)
    last = outs[-1]
    direction = np.array([math.cos(0.5), math.sin(0.5)])
    # It moved along the yaw-rotated velocity (the model's velocity lag makes it shorter).
    heading = last.position[:2] / np.linalg.norm(last.position[:2])
    lateral = np.array([-math.sin(0.5), math.cos(0.5)])
    assert heading @ direction > 0.95 and last.position[:2] @ lateral > 0.0
    assert last.position[2] == pytest.approx(1.0, abs=0.03)
    var = np.array([o.pose_covariance[0, 0] + o.pose_covariance[1, 1] for o in outs])
    assert np.all(np.diff(var[5:]) > 0.0) and var[-1] > 1.8 * var[5]
    for o in (outs[5], last):
        for cov in (o.pose_covariance, o.twist_covariance):
            assert cov.shape == (6, 6)
            np.testing.assert_allclose(cov, cov.T, atol=1e-15)
            assert np.all(np.linalg.eigvalsh(cov) >= -1e-15)
    np.testing.assert_allclose(np.linalg.norm(last.orientation_xyzw), 1.0)
    assert set(last.lqr_states) == {'x', 'y', 'z'}
    assert last.lqr_states['x'].shape == (4,) and last.lqr_states['z'].shape == (2,)


def test_motion_capture_fix_bounds_the_world_position_covariance():
    est = VehicleStateEstimator(load_axis_models())
    outs = run_facade(est, mocap=lambda t: (0.1 * t, 0.0))
    assert outs[-1].pose_covariance[0, 0] < 0.02 ** 2
    assert outs[-1].position[0] == pytest.approx(0.1 * outs[-1].time, abs=0.05)


def test_facade_rejects_nan_samples_and_counts_time_jumps():
    est = VehicleStateEstimator(load_axis_models())
    outs = run_facade(est, duration=2.0, nan_every=10)
    assert outs[-1].counters['imu_rejected'] == 40
    est.add_velocity(1.0, math.nan, 0.0)
    est.add_sonar(1.0, math.nan)
    est.add_command(math.nan, 0.0, 0.0)
    est.add_position(1.0, math.nan, 0.0)
    last = est.step(outs[-1].time)  # same time again: dt = 0
    assert last is not None
    c = last.counters
    assert c['velocity_rejected'] == 1 and c['sonar_rejected'] == 1
    assert c['command_rejected'] == 1 and c['position_rejected'] == 1
    assert c['time_jumps'] == 1 and c['x_time_jumps'] == 1
    assert np.all(np.isfinite(last.position)) and np.all(np.isfinite(last.pose_covariance))


def test_no_output_before_attitude_is_known():
    est = VehicleStateEstimator(load_axis_models())
    est.add_velocity(0.0, 0.1, 0.0)
    assert est.step(0.0) is None


# --- configuration -------------------------------------------------------------------------------

def test_state_filter_config_rejects_non_positive_noise():
    with pytest.raises(ConfigError):
        StateFilterConfig(velocity_noise_std=0.0)


def test_packaged_estimation_yaml_loads_and_unknown_keys_fail(tmp_path):
    cfg = load_estimation_config()
    assert cfg.state.control_period == pytest.approx(0.065)
    assert cfg.relative_yaw.wrap_angle and not cfg.relative_position.wrap_angle
    bad = tmp_path / 'estimation.yaml'
    bad.write_text('vertical:\n  sonar_noise_sdt: 0.02\n')
    with pytest.raises(ConfigError, match='sonar_noise_sdt'):
        load_estimation_config(bad)
    bad.write_text('relative_position:\n  measurement_noise_std: -1.0\n')
    with pytest.raises(ConfigError, match='measurement_noise_std'):
        load_estimation_config(bad)


def test_estimation_cores_import_without_rclpy():
    code = ("import sys; sys.modules['rclpy'] = None\n"
            "import collab_uav_estimation.vertical_filter, collab_uav_estimation.state_filters\n"
            "import collab_uav_estimation.relative_observer, collab_uav_estimation.complementary\n"
            "import collab_uav_estimation.filter_config\n"
            "assert not any(m.endswith('_msgs') for m in sys.modules)\n")
    subprocess.run([sys.executable, '-c', code], check=True)
