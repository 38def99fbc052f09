"""Relative position / yaw / height observer of the rear UAV (paper eqs 26–29)."""
from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest
import scipy.stats

from collab_uav_estimation.complementary import (accumulate_process_noise,
                                                 complementary_transfer_functions,
                                                 paper_observer_gains, predictor_form_tf)
from collab_uav_estimation.filter_config import BiasObserverConfig, RelativeHeightConfig
from collab_uav_estimation.relative_observer import (FixOutcome, RelativeHeightFilter,
                                                     RelativeObserver, RelativePositionObserver,
                                                     RelativeYawObserver, yaw_reference)


def rot(angle: float) -> np.ndarray:
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[c, -s], [s, c]])


def riccati_by_iteration(a, c, q, r, iterations=20000):
    """Independent a-priori Riccati recursion iterated to convergence, update-form gain."""
    p = np.eye(a.shape[0])
    for _ in range(iterations):
        s = c @ p @ c.T + r
        p_next = a @ (p - p @ c.T @ np.linalg.inv(s) @ c @ p) @ a.T + q
        if np.max(np.abs(p_next - p)) < 1e-16:
            p = p_next
            break
        p = p_next
    return p @ c.T @ np.linalg.inv(c @ p @ c.T + r)


# --- gains ------------------------------------------------------------------------------------

@pytest.mark.parametrize('dt, sv, sb, sx, lx, lb, post_x, post_b', [
    (1 / 30, 0.05, 0.02, 0.02, 0.129, -0.170, 0.007, 0.017),
    (1 / 30, 0.10, 0.05, 0.03, 0.165, -0.278, 0.012, 0.039),
    (1 / 30, 0.10, 0.10, 0.05, 0.156, -0.335, 0.020, 0.068),
    (1 / 15, 0.10, 0.05, 0.03, 0.279, -0.366, 0.016, 0.044),
    (1 / 15, 0.20, 0.10, 0.05, 0.312, -0.428, 0.028, 0.085),
])
def test_steady_state_gains_match_reference_table(dt, sv, sb, sx, lx, lb, post_x, post_b):
    design = paper_observer_gains(dt, sv, sb, sx)
    assert design.gain[0, 0] == pytest.approx(lx, abs=1.5e-3)
    assert design.gain[1, 0] == pytest.approx(lb, abs=1.5e-3)
    assert math.sqrt(design.posterior_cov[0, 0]) == pytest.approx(post_x, abs=1e-3)
    assert math.sqrt(design.posterior_cov[1, 1]) == pytest.approx(post_b, abs=1.5e-3)


@pytest.mark.parametrize('input_period, fix_period', [(1 / 30, 1 / 30), (1 / 60, 1 / 15),
                                                      (0.005, 0.1)])
def test_gains_equal_hand_iterated_riccati(input_period, fix_period):
    a_f, q_f = accumulate_process_noise(input_period, fix_period, 0.1, 0.05, sign=-1.0)
    expected = riccati_by_iteration(a_f, np.array([[1.0, 0.0]]), q_f, np.array([[0.03 ** 2]]))
    design = paper_observer_gains(input_period, 0.1, 0.05, 0.03, fix_period=fix_period)
    np.testing.assert_allclose(design.gain, expected, rtol=1e-7, atol=1e-10)


def test_observer_uses_the_r_equals_identity_design_in_rear_body_sign():
    cfg = BiasObserverConfig(input_period=1 / 30, fix_period=1 / 30, input_noise_std=0.1,
                             bias_walk_std=0.05, measurement_noise_std=0.03)
    obs = RelativePositionObserver(cfg)
    paper = paper_observer_gains(1 / 30, 0.1, 0.05, 0.03).gain.ravel()
    l_x, l_b = obs.steady_state_gain
    assert l_x == pytest.approx(paper[0], rel=1e-9)
    assert l_b == pytest.approx(-paper[1], rel=1e-9)  # p = −Rᵀx flips the bias sign


# --- complementarity --------------------------------------------------------------------------

def test_complementary_pair_sums_to_one_at_all_frequencies():
    dt = 1 / 30
    l_x, l_b = paper_observer_gains(dt, 0.1, 0.05, 0.03).gain.ravel()
    t_of_z, s_of_z = complementary_transfer_functions(l_x, l_b, dt)
    tp, sp = predictor_form_tf(l_x, l_b, dt)
    for w in np.logspace(-3, math.log10(math.pi / dt * 0.999), 60):
        z = np.exp(1j * w * dt)
        assert abs(t_of_z(z) + s_of_z(z) - 1.0) < 1e-9
        assert abs(tp(z) + sp(z) - 1.0) < 1e-12
    # Vision is low-passed (T → 1 at DC), the integrated flow high-passed with a double zero.
    z_lo, z_lo2 = np.exp(1j * 1e-3 * dt), np.exp(1j * 2e-3 * dt)
    assert abs(t_of_z(z_lo) - 1.0) < 1e-5
    assert abs(s_of_z(z_lo2)) / abs(s_of_z(z_lo)) == pytest.approx(4.0, rel=1e-2)
    z_hi = np.exp(1j * 0.9 * math.pi)
    assert abs(s_of_z(z_hi)) > 0.7


# --- Monte-Carlo truth simulation ---------------------------------------------------------------

FLOW_RATE = 60.0
SIGMA_V, SIGMA_B, SIGMA_X = 0.1, 0.05, 0.03


def simulate(seed, fix_rate=30.0, compensate=True, duration=15.0, latency=0.1,
             settle=3.0, outlier_at=None, loss=None, loss_drift=None, observer=None,
             gyro_noise=0.0):
    """Leader and follower moving in the plane, rear yawing; flow bias; 3 cm fixes, 100 ms late.

    ``gyro_noise`` [rad/s]: white noise on the yaw rate given to the observer, per flow sample.

    Returns (times, truth p, truth b, estimates, covariances, observer, counters snapshot).
    """
    rng = np.random.default_rng(seed)
    dt = 1.0 / FLOW_RATE
    n_fix = int(round(FLOW_RATE / fix_rate))
    lat_steps = int(round(latency / dt))
    cfg = BiasObserverConfig(input_period=dt, fix_period=1.0 / fix_rate, input_noise_std=SIGMA_V,
                             bias_walk_std=SIGMA_B, measurement_noise_std=SIGMA_X,
                             latency=latency, latency_compensation=compensate)
    obs = observer if observer is not None else RelativePositionObserver(cfg)
    p_r, psi = np.zeros(2), 0.0
    p_f, v_f = np.array([2.5, 0.3]), np.array([0.2, 0.0])
    beta = rng.normal(0.0, 0.05, 2)  # optical-flow bias, body frame
    queue: list[tuple[int, float, np.ndarray]] = []
    log_t, log_p, log_b, log_x, log_cov, log_deg = [], [], [], [], [], []
    log_tsf = []
    for k in range(int(duration / dt)):
        t = k * dt
        r = 0.06 * math.sin(0.3 * t + seed)
        v_r = np.array([0.3 * math.sin(0.2 * t), 0.2 * math.cos(0.25 * t)]) + v_f
        rot_ib = rot(psi)
        p_true = rot_ib.T @ (p_f - p_r)
        b_true = rot_ib.T @ v_f + beta
        gyro = r + (rng.normal(0.0, gyro_noise) if gyro_noise > 0.0 else 0.0)
        obs.predict(t, rot_ib.T @ v_r + beta + rng.normal(0.0, SIGMA_V, 2), gyro)
        visible = loss is None or not (loss[0] <= t < loss[1])
        if k % n_fix == 0 and visible:
            y = p_true + rng.normal(0.0, SIGMA_X, 2)
            if outlier_at is not None and abs(t - outlier_at) < 0.5 * dt:
                y = y + np.array([1.0, 0.0])
            queue.append((k + lat_steps, t, y))
        while queue and queue[0][0] <= k:
            _, t_img, y = queue.pop(0)
            obs.update(t_img, y)
        if t >= settle:
            log_t.append(t)
            log_p.append(p_true)
            log_b.append(b_true)
            log_x.append(obs.state)
            log_cov.append(obs.covariance)
            log_deg.append(obs.degraded)
            log_tsf.append(obs.time_since_fix)
        p_f = p_f + dt * v_f
        p_r = p_r + dt * v_r
        psi += r * dt
        v_f = v_f + rng.normal(0.0, SIGMA_B * math.sqrt(dt), 2)
        if loss_drift is not None and loss is not None and loss[0] <= t < loss[1]:
            v_f = v_f + dt * np.asarray(loss_drift)  # the leader manoeuvres while unseen
    obs.logged_time_since_fix = np.array(log_tsf)  # for the target-loss test
    return (np.array(log_t), np.array(log_p), np.array(log_b), np.array(log_x),
            np.array(log_cov), np.array(log_deg), obs)


def nees_and_rms(results):
    nees, rms = [], []
    for _, p, b, x, cov, _, _ in results:
        e = np.hstack([p, b]) - x
        nees.append(np.einsum('ki,kij,kj->k', e, np.linalg.inv(cov), e))
        rms.append(math.sqrt(np.mean(np.sum((p - x[:, :2]) ** 2, axis=1))))
    return np.array(nees), np.array(rms)


@pytest.mark.parametrize('fix_rate', [30.0, 15.0])
def test_monte_carlo_filter_is_consistent_and_accurate_at_2_5_m(fix_rate):
    runs = 20
    results = [simulate(seed, fix_rate=fix_rate) for seed in range(runs)]
    nees, rms = nees_and_rms(results)
    n_state = 4
    avg = nees.mean(axis=0)  # run-averaged NEES per time step
    lo, hi = scipy.stats.chi2.ppf([0.025, 0.975], runs * n_state) / runs
    inside = np.mean((avg > lo) & (avg < hi))
    assert lo < avg.mean() < hi, (avg.mean(), lo, hi)
    assert inside > 0.85, inside
    assert rms.max() < 0.05
    assert np.mean(rms) < 0.035


def test_latency_compensation_beats_applying_late_fixes_now():
    seeds = range(8)
    with_comp = [simulate(s, compensate=True, duration=10.0) for s in seeds]
    without = [simulate(s, compensate=False, duration=10.0) for s in seeds]
    nees_c, rms_c = nees_and_rms(with_comp)
    nees_n, rms_n = nees_and_rms(without)
    assert np.mean(rms_c) < 0.8 * np.mean(rms_n)
    assert nees_c.mean() < 0.5 * nees_n.mean()  # the uncompensated filter is also overconfident


def test_noise_free_fixes_between_flow_samples_are_tracked_exactly():
    """Image stamps that fall between two flow samples are applied at the exact time."""
    cfg = BiasObserverConfig(input_period=0.01, fix_period=1 / 30, input_noise_std=0.1,
                             bias_walk_std=0.05, measurement_noise_std=0.03)
    obs = RelativePositionObserver(cfg)
    v_rear, v_front = np.array([0.4, -0.1]), np.array([0.1, 0.2])
    p0 = np.array([2.5, 0.2])

    def truth(t):
        return p0 + (v_front - v_rear) * t

    t_next_img = 0.0
    pending = []
    for k in range(1000):
        t = k * 0.01
        obs.predict(t, v_rear, 0.0)
        while t_next_img <= t:
            pending.append((t_next_img + 0.1, t_next_img))
            t_next_img += 1 / 30
        while pending and pending[0][0] <= t:
            _, t_img = pending.pop(0)
            assert obs.update(t_img, truth(t_img)) == FixOutcome.ACCEPTED
    np.testing.assert_allclose(obs.position, truth(9.99), atol=1e-6)
    np.testing.assert_allclose(obs.bias, v_front, atol=1e-5)


# --- honest reported covariance: gyro noise, correlated fix error, adaptive bias noise -----------

def _band(runs: int, dof: int) -> tuple[float, float]:
    lo, hi = scipy.stats.chi2.ppf([0.025, 0.975], runs * dof) / runs
    return float(lo), float(hi)


def test_yaw_rate_noise_of_the_body_rotation_is_in_the_reported_covariance():
    """A noisy gyro rotates the front position across the line of sight (|p| · yaw error): with
    its density configured the filter stays consistent, without it is overconfident."""
    runs, sigma_r = 12, 0.3  # rad/s per 60 Hz sample: 0.75 m/s across the line of sight at 2.5 m
    base = BiasObserverConfig(input_period=1 / FLOW_RATE, fix_period=1 / 30,
                              input_noise_std=SIGMA_V, bias_walk_std=SIGMA_B,
                              measurement_noise_std=SIGMA_X, latency=0.1)
    modelled = replace(base, yaw_rate_noise_density=sigma_r * math.sqrt(1 / FLOW_RATE))
    lo, hi = _band(runs, 4)
    means = []
    for cfg in (modelled, base):
        results = [simulate(seed, observer=RelativePositionObserver(cfg), gyro_noise=sigma_r,
                            duration=10.0) for seed in range(runs)]
        means.append(nees_and_rms(results)[0].mean())
    assert lo < means[0] < hi, (means, lo, hi)
    assert means[1] > 2.0 * hi, means


def _still_target(seed: int, correlated_fraction: float, sigma_c: float = 0.004,
                  sigma_w: float = 0.002) -> float:
    """Position NEES after 5 s of fixes with a constant per-run error (sigma_c) plus white noise
    (sigma_w), the fix covariance being the total; flow 60 Hz, fixes 30 Hz."""
    rng = np.random.default_rng(seed)
    cfg = BiasObserverConfig(input_period=1 / 60, fix_period=1 / 30, input_noise_std=0.03,
                             bias_walk_std=0.05, measurement_noise_std=0.005,
                             fix_correlated_fraction=correlated_fraction)
    obs = RelativePositionObserver(cfg)
    p, offset = np.array([2.5, 0.2]), rng.normal(0.0, sigma_c, 2)
    r = (sigma_c ** 2 + sigma_w ** 2) * np.eye(2)
    for k in range(300):
        obs.predict(k / 60, rng.normal(0.0, 0.03, 2), 0.0)
        if k % 2 == 0:
            obs.update(k / 60, p + offset + rng.normal(0.0, sigma_w, 2), r)
    e = obs.position - p
    return float(e @ np.linalg.solve(obs.covariance[:2, :2], e))


def test_correlated_fix_error_is_reported_as_a_consider_term():
    """A fix error that does not average out (pose-dependent RPnP error) passes to the estimate
    (T(1) = 1): reported as a consider term the covariance covers it; fused as white noise the
    filter averages it away on paper and is overconfident."""
    runs = 30
    lo, hi = _band(runs, 2)
    share = 0.004 ** 2 / (0.004 ** 2 + 0.002 ** 2)
    consider = np.mean([_still_target(seed, share) for seed in range(runs)])
    white = np.mean([_still_target(seed, 0.0) for seed in range(runs)])
    assert lo < consider < hi, (consider, lo, hi)
    assert white > hi, white


def _leader_manoeuvre(seed: int, adaptive: bool, duration: float = 14.0):
    """Leader at constant velocity, 1 s of 1.1 m/s² acceleration from t = 5 s, then constant
    again; paper-like gains (σ_v 0.03 at 60 Hz, σ_b 0.05, σ_x 3 cm), 1 cm fixes at 30 Hz.
    Returns times, the adapted bias walk (sqrt of its largest eigenvalue) and the position NEES."""
    rng = np.random.default_rng(seed)
    dt = 1 / 60
    cfg = BiasObserverConfig(input_period=dt, fix_period=1 / 30, input_noise_std=0.03,
                             bias_walk_std=0.05, measurement_noise_std=0.03,
                             adaptive_bias_noise=adaptive, bias_walk_rest_std=0.01)
    obs = RelativePositionObserver(cfg)
    p_f, v_f, p_r = np.array([2.5, 0.1]), np.array([0.1, 0.0]), np.zeros(2)
    flow_bias = rng.normal(0.0, 0.02, 2)
    log_t, log_q, log_nees = [], [], []
    for k in range(int(duration / dt)):
        t = k * dt
        v_r = np.array([0.1 * math.sin(0.5 * t), 0.05 * math.cos(0.3 * t)])
        obs.predict(t, v_r + flow_bias + rng.normal(0.0, 0.03, 2), 0.0)
        if k % 2 == 0:
            obs.update(t, p_f - p_r + rng.normal(0.0, 0.01, 2), 0.01 ** 2 * np.eye(2))
        e = (p_f - p_r) - obs.position
        log_t.append(t)
        log_q.append(math.sqrt(np.linalg.eigvalsh(obs.adapted_bias_walk)[-1]))
        log_nees.append(float(e @ np.linalg.solve(obs.covariance[:2, :2], e)))
        a = np.array([1.0, -0.5]) if 5.0 <= t < 6.0 else np.zeros(2)
        p_f = p_f + dt * v_f + 0.5 * dt * dt * a
        v_f = v_f + dt * a
        p_r = p_r + dt * v_r
    return np.array(log_t), np.array(log_q), np.array(log_nees)


def test_adaptive_bias_noise_rises_under_a_leader_manoeuvre_and_returns_at_rest():
    seeds = range(6)
    adaptive = [_leader_manoeuvre(seed, True) for seed in seeds]
    fixed = [_leader_manoeuvre(seed, False) for seed in seeds]
    t = adaptive[0][0]
    q = np.array([run[1] for run in adaptive])
    before, during, after = (t >= 3) & (t < 5), (t >= 5.5) & (t < 7), (t >= 11)
    # At rest the innovations show nothing more than the rest-level walk (0.01 m/s/√s) ...
    assert np.max(q[:, before]) == pytest.approx(0.01, abs=1e-9)
    # ... under the manoeuvre the matched walk rises well above the design's 0.05 ...
    assert np.min(np.max(q[:, during], axis=1)) > 0.3
    # ... and it comes back once the leader flies straight again.
    assert np.mean(q[:, after]) < 0.1 * np.mean(q[:, during])
    # The reported covariance follows the lag: far smaller NEES than the fixed random walk's.
    nees_adaptive = np.mean([run[2][during] for run in adaptive])
    nees_fixed = np.mean([run[2][during] for run in fixed])
    assert nees_adaptive < 0.5 * nees_fixed, (nees_adaptive, nees_fixed)
    assert nees_adaptive < 4.0


def test_monte_carlo_with_adaptive_bias_noise():
    """Random-walk leader (σ_b = 0.05): with the rest level right the adaptive filter stays
    consistent; with it 10x too small the reported position covariance is still consistent,
    where the fixed filter with that walk is far overconfident."""
    runs = 12
    lo4, hi4 = _band(runs, 4)
    _, hi2 = _band(runs, 2)

    base = BiasObserverConfig(input_period=1 / FLOW_RATE, fix_period=1 / 30,
                              input_noise_std=SIGMA_V, bias_walk_std=SIGMA_B,
                              measurement_noise_std=SIGMA_X, latency=0.1)

    def run(**changes):
        cfg = replace(base, **changes)
        results = [simulate(seed, observer=RelativePositionObserver(cfg), duration=10.0)
                   for seed in range(runs)]
        full = nees_and_rms(results)[0].mean()
        position = np.mean([np.einsum('ki,kij,kj->k', p - x[:, :2],
                                      np.linalg.inv(cov[:, :2, :2]), p - x[:, :2]).mean()
                            for _, p, _, x, cov, _, _ in results])
        return full, position

    right, _ = run(adaptive_bias_noise=True, bias_walk_rest_std=SIGMA_B)
    assert lo4 < right < hi4, (right, lo4, hi4)
    _, low_rest = run(adaptive_bias_noise=True, bias_walk_rest_std=0.1 * SIGMA_B)
    assert low_rest < hi2, (low_rest, hi2)
    _, fixed_low = run(bias_walk_std=0.1 * SIGMA_B)
    assert fixed_low > 3.0 * hi2, fixed_low


def test_fix_covariance_scale_multiplies_the_supplied_covariance():
    r = np.diag([0.02 ** 2, 0.03 ** 2])
    variances = []
    for scale in (1.0, 0.25):
        obs = RelativePositionObserver(BiasObserverConfig(fix_covariance_scale=scale))
        obs.predict(0.0, np.zeros(2), 0.0)
        obs.update(0.0, np.array([2.5, 0.0]), r)  # first fix: Kalman gain, P_pp ≈ R
        variances.append(np.diag(obs.covariance)[:2])
    np.testing.assert_allclose(variances[0], np.diag(r), rtol=1e-3)
    np.testing.assert_allclose(variances[1], 0.25 * np.diag(r), rtol=1e-3)


# --- target loss, outliers, re-acquisition -------------------------------------------------------

@pytest.mark.parametrize('drift, reacquired', [
    ((0.06, -0.04), False),  # drift within the honest covariance: the gate lets the fixes in
    ((0.5, -0.3), True),  # drift far beyond it (2.9 m/s of unseen leader velocity change)
])
def test_coasting_grows_covariance_sets_degraded_on_time_and_rejoins_within_1_s(drift, reacquired):
    loss = (6.0, 11.0)  # 5 s without fixes, the leader manoeuvres meanwhile
    t, p, _, x, cov, degraded, obs = simulate(
        3, duration=14.0, loss=loss, loss_drift=drift, settle=4.0)
    assert (obs.counters['reacquisitions'] == 1) == reacquired
    # Last fix before the loss has image time < 6.0 and arrives 0.1 s later.
    lost = (t >= loss[0] + 0.1 + 1e-9) & (t < loss[1])
    var = cov[lost, 0, 0] + cov[lost, 1, 1]
    assert np.all(np.diff(var) > 0.0)  # grows at every prediction while coasting
    assert var[-1] > 50.0 * var[0]
    drift = np.linalg.norm(p[lost][-1] - x[lost][-1, :2])
    assert drift > 0.3  # the dead-reckoned estimate really drifted
    # Degraded exactly from the first prediction more than 100 ms after the last fix arrival.
    tsf = obs.logged_time_since_fix
    np.testing.assert_array_equal(degraded, tsf > obs.config.degraded_timeout)
    first = np.argmax(degraded & (t > loss[0]))
    assert 0.1 < tsf[first] <= 0.1 + 1.0 / FLOW_RATE + 1e-9
    assert t[first] < loss[0] + 0.1 + 0.1 + 2.0 / FLOW_RATE
    assert not np.any(degraded[(t > 4.5) & (t < loss[0])])
    # Rejoin: fixes return at t = 11 s (arriving from 11.1 s); within 1 s the estimate is back.
    back = (t >= loss[1] + 1.0) & (t < loss[1] + 1.5)
    assert not np.any(degraded[back])
    err = np.linalg.norm(p[back] - x[back, :2], axis=1)
    assert err.max() < 0.1


def test_single_one_metre_outlier_is_rejected_and_counted():
    t, p, _, x, _, _, obs = simulate(5, duration=8.0, outlier_at=5.0)
    *_, clean = simulate(5, duration=8.0)  # same seed, no outlier
    extra = obs.counters['fixes_rejected_outlier'] - clean.counters['fixes_rejected_outlier']
    assert extra == 1
    assert obs.counters['reacquisitions'] == 0
    near = (t > 5.0) & (t < 6.0)
    assert np.max(np.linalg.norm(p[near] - x[near, :2], axis=1)) < 0.06


def test_persistent_jump_beyond_the_gate_is_reacquired_by_consistent_fixes():
    cfg = BiasObserverConfig(input_period=1 / 30, fix_period=1 / 30)
    obs = RelativePositionObserver(cfg)
    rng = np.random.default_rng(11)
    target = np.array([2.5, 0.0])
    outcomes = []
    for k in range(300):
        t = k / 30
        obs.predict(t, np.zeros(2), 0.0)
        if k == 150:
            target = np.array([3.6, -0.5])  # e.g. a different target origin is now tracked
        outcomes.append(obs.update(t, target + rng.normal(0.0, 0.03, 2)))
    assert outcomes[150:155] == [FixOutcome.REJECTED_OUTLIER] * 4 + [FixOutcome.REACQUIRED]
    assert obs.counters['reacquisitions'] == 1
    np.testing.assert_allclose(obs.position, target, atol=0.05)


def test_invalid_late_and_backward_inputs_are_counted_not_fatal():
    obs = RelativePositionObserver(BiasObserverConfig())
    obs.predict(0.0, [0.0, 0.0], 0.0)
    obs.predict(0.1, [math.nan, 0.0], 0.0)
    assert obs.counters['inputs_rejected'] == 1
    assert obs.update(0.1, [math.nan, 1.0]) == FixOutcome.REJECTED_INVALID
    assert obs.update(0.0, [1.0, 2.0, 3.0]) == FixOutcome.REJECTED_INVALID
    for k in range(1, 60):
        obs.predict(k / 30, [0.0, 0.0], 0.0)
    assert obs.update(0.1, [2.5, 0.0]) == FixOutcome.REJECTED_LATE  # older than the buffer
    assert obs.update(1.9, [2.5, 0.0]) == FixOutcome.ACCEPTED
    assert obs.update(1.8, [2.5, 0.0]) == FixOutcome.REJECTED_LATE  # older than the last fix
    obs.predict(0.5, [0.0, 0.0], 0.0)  # time went backwards (bag loop, sim reset)
    assert obs.counters['time_jumps'] == 1
    assert not obs.initialized and obs.degraded


def test_first_fix_initialises_the_position():
    obs = RelativePositionObserver(BiasObserverConfig())
    assert obs.degraded and math.isinf(obs.time_since_fix)
    obs.predict(0.0, [0.0, 0.0], 0.0)
    assert obs.update(0.0, [2.4, -0.3]) == FixOutcome.ACCEPTED
    np.testing.assert_allclose(obs.position, [2.4, -0.3], atol=1e-4)
    assert not obs.degraded


# --- equivalence with the paper's eq 27 in the landmark frame ------------------------------------

def test_rear_body_form_equals_paper_eq27_for_a_constant_rotation():
    """x = −R p maps the rear-body observer onto eq 27 with K1 = L_x − Δ L_b, K2 = L_b."""
    dt = 1 / 30
    cfg = BiasObserverConfig(input_period=dt, fix_period=dt, gate_probability=1.0 - 1e-12)
    obs = RelativePositionObserver(cfg)
    rng = np.random.default_rng(2)
    r_tb = rot(0.4)  # body → {T}, constant relative yaw
    l_x, l_b = paper_observer_gains(dt, cfg.input_noise_std, cfg.bias_walk_std,
                                    cfg.measurement_noise_std).gain.ravel()
    k1, k2 = l_x - dt * l_b, l_b
    x_hat = b_hat = None
    for k in range(400):
        t = k * dt
        v = rng.normal(0.0, 0.3, 2)
        y_p = np.array([2.5, 0.1]) + rng.normal(0.0, 0.03, 2)
        obs.predict(t, v, 0.0)  # v_k is held over [t_k, t_k+1] (zero-order hold)
        if k == 200:  # start the literal eq 27 from the converged state (a-priori estimate)
            x_hat, b_hat = -r_tb @ obs.position, obs.bias.copy()
        if x_hat is not None:
            np.testing.assert_allclose(-r_tb @ obs.position, x_hat, atol=1e-12)
            np.testing.assert_allclose(obs.bias, b_hat, atol=1e-12)
        obs.update(t, y_p)
        if x_hat is not None:
            innov = -r_tb @ y_p - x_hat  # eq 27: x_k − x̂_k, with the fix mapped into {T}
            gain_x = (r_tb @ (k1 * np.eye(2) - np.eye(2)) + r_tb) @ r_tb.T
            x_hat, b_hat = (x_hat - dt * r_tb @ b_hat + dt * r_tb @ v + gain_x @ innov,
                            b_hat + k2 * r_tb.T @ innov)
    assert obs.counters['fixes_accepted'] == 400


# --- relative yaw, height, facade ----------------------------------------------------------------

def test_relative_yaw_tracks_through_the_wrap_with_a_small_gain():
    obs = RelativeYawObserver()
    pos_gain = RelativePositionObserver().steady_state_gain[0]
    assert obs.steady_state_gain[0] < 0.5 * pos_gain
    rng = np.random.default_rng(4)
    sigma = obs.config.measurement_noise_std
    psi, gyro_bias, front_rate = 2.8, 0.02, 0.15
    errs = []
    for k in range(900):
        t = k / 30
        rear_rate = 0.1 * math.sin(0.5 * t)
        obs.predict(t, rear_rate + gyro_bias + rng.normal(0, 0.02), 0.0)
        obs.update(t, math.remainder(psi + rng.normal(0, sigma), 2 * math.pi))
        if t > 10:
            errs.append(math.remainder(obs.yaw - psi, 2 * math.pi))
            assert -math.pi < obs.yaw <= math.pi
        psi += (front_rate - rear_rate) / 30
    assert psi > 2 * math.pi  # crossed the ±π wrap more than once
    assert math.sqrt(np.mean(np.square(errs))) < 0.5 * sigma
    assert obs.state[1] == pytest.approx(front_rate + gyro_bias, abs=0.05)


def test_relative_height_low_passes_front_minus_rear():
    filt = RelativeHeightFilter(RelativeHeightConfig(time_constant=0.2))
    rng = np.random.default_rng(0)
    vals = []
    for k in range(200):
        t = k * 0.04
        filt.update(t, 1.3 + rng.normal(0, 0.03), 1.0 + rng.normal(0, 0.03), 0.1, 0.0)
        vals.append(filt.height)
    assert np.mean(vals[100:]) == pytest.approx(0.3, abs=0.01)
    assert np.std(vals[100:]) < 0.03
    assert filt.vertical_velocity == pytest.approx(0.1)
    filt.update(9.0, math.nan, 1.0)
    assert filt.counters['samples_rejected'] == 1


def test_yaw_reference_is_the_bearing_of_eq_29():
    assert yaw_reference(np.array([2.5, 0.0])) == 0.0
    assert yaw_reference(np.array([2.0, 2.0])) == pytest.approx(math.pi / 4)
    assert yaw_reference(np.array([2.0, -2.0])) == pytest.approx(-math.pi / 4)


def test_facade_reports_velocity_front_minus_rear_and_degraded_flag():
    obs = RelativeObserver(BiasObserverConfig(input_period=1 / 30, fix_period=1 / 30))
    v_rear, v_front = np.array([0.3, 0.0]), np.array([0.5, 0.1])
    p = np.array([2.5, 0.0])
    for k in range(600):
        t = k / 30
        obs.predict(t, v_rear, 0.0)
        obs.update_camera(t, p, yaw=0.05)
        obs.update_heights(t, 1.2, 1.0)
        p = p + (v_front - v_rear) / 30
    est = obs.estimate()
    np.testing.assert_allclose(est.velocity[:2], v_front - v_rear, atol=0.01)
    assert est.position[2] == pytest.approx(0.2)
    assert est.yaw == pytest.approx(0.05, abs=0.01)
    assert est.yaw_reference == pytest.approx(math.atan2(est.position[1], est.position[0]))
    assert not est.degraded
    assert est.position_cov.shape == (3, 3) and est.velocity_cov.shape == (3, 3)
    for k in range(600, 610):
        obs.predict(k / 30, v_rear, 0.0)
    assert obs.estimate().degraded
    assert obs.estimate().time_since_fix == pytest.approx(10 / 30)


def test_observer_config_is_validated():
    from collab_uav_common.errors import ConfigError
    with pytest.raises(ConfigError):
        replace(BiasObserverConfig(), measurement_noise_std=-0.01)
    with pytest.raises(ConfigError):
        replace(BiasObserverConfig(), gate_probability=1.0)
    with pytest.raises(ConfigError):
        replace(BiasObserverConfig(), fix_correlated_fraction=1.0)
    with pytest.raises(ConfigError):
        replace(BiasObserverConfig(), yaw_rate_noise_density=-1e-3)
    with pytest.raises(ConfigError):
        replace(BiasObserverConfig(), adaptive_bias_noise=True, bias_walk_rest_std=0.5,
                max_bias_walk_std=0.2)
    # Inputs slower than fixes (navdata demo mode 15 Hz, camera 30 Hz): designed per fix period.
    slow = RelativePositionObserver(replace(BiasObserverConfig(), input_period=1 / 15,
                                            fix_period=1 / 30))
    single = RelativePositionObserver(replace(BiasObserverConfig(), input_period=1 / 30,
                                              fix_period=1 / 30))
    assert slow.steady_state_gain == pytest.approx(single.steady_state_gain)
