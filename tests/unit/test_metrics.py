"""The paper's figures of merit (collab_uav_tools.metrics) on signals with analytic answers."""
from __future__ import annotations

import math

import numpy as np
import pytest

from collab_uav_tools.metrics import (FRONT_BAND_FRACTION, RELATIVE_BAND_M, first_change_time,
                                    front_axis_metrics, piecewise_reference,
                                    relative_axis_metrics, settling_time)

DT = 1e-3  # fine sampling: a settling time is exact to within one sample


def first_order_step(tau: float, step: float, t0: float, t_end: float, start: float = 0.0):
    """Position of a first-order lag after a step of the reference at t0 (reference too)."""
    t = np.arange(0.0, t_end, DT)
    after = t >= t0
    position = np.where(after, start + step * (1.0 - np.exp(-(t - t0) / tau)), start)
    reference = np.where(after, start + step, start)
    return t, position, reference


def second_order_step(zeta: float, wn: float, step: float, t0: float, t_end: float):
    """Underdamped second-order unit-gain step response (0 < zeta < 1)."""
    t = np.arange(0.0, t_end, DT)
    s = np.clip(t - t0, 0.0, None)
    wd = wn * math.sqrt(1.0 - zeta ** 2)
    phi = math.acos(zeta)
    y = 1.0 - np.exp(-zeta * wn * s) * np.sin(wd * s + phi) / math.sqrt(1.0 - zeta ** 2)
    position = np.where(t >= t0, step * y, 0.0)
    reference = np.where(t >= t0, step, 0.0)
    return t, position, reference


@pytest.mark.parametrize('tau', [0.5, 1.3, 2.0])
def test_first_order_step_settles_at_minus_tau_ln_005(tau):
    t, p, r = first_order_step(tau, 1.0, t0=5.0, t_end=30.0)
    m = front_axis_metrics(t, p, r, t0=5.0)
    assert m['settling_time_s'] == pytest.approx(-tau * math.log(FRONT_BAND_FRACTION), abs=2 * DT)
    assert m['overshoot_m'] == 0.0  # a first-order lag never overshoots
    assert m['step_m'] == pytest.approx(1.0)


def test_settling_band_is_five_percent_of_the_step_size_whatever_its_sign():
    tau = 0.8
    t, p, r = first_order_step(tau, -2.0, t0=1.0, t_end=20.0, start=3.0)
    m = front_axis_metrics(t, p, r, t0=1.0)
    assert m['step_m'] == pytest.approx(-2.0)
    assert m['settling_time_s'] == pytest.approx(-tau * math.log(0.05), abs=2 * DT)
    assert m['overshoot_m'] == 0.0


@pytest.mark.parametrize('zeta', [0.3, 0.5, 0.7])
def test_second_order_overshoot_is_exp_of_minus_zeta_pi_over_sqrt_one_minus_zeta2(zeta):
    step = 1.0
    t, p, r = second_order_step(zeta, wn=2.0, step=step, t0=2.0, t_end=40.0)
    m = front_axis_metrics(t, p, r, t0=2.0)
    expected = step * math.exp(-zeta * math.pi / math.sqrt(1.0 - zeta ** 2))
    assert m['overshoot_m'] == pytest.approx(expected, rel=1e-4)
    assert m['settling_time_s'] is not None


def test_overshoot_of_a_negative_step_is_measured_beyond_the_final_value():
    t, p, r = second_order_step(0.5, wn=2.0, step=-1.0, t0=2.0, t_end=30.0)
    m = front_axis_metrics(t, p, r, t0=2.0)
    assert m['overshoot_m'] == pytest.approx(math.exp(-0.5 * math.pi / math.sqrt(0.75)), rel=1e-4)


def test_response_that_never_settles_has_null_settling_time():
    t = np.arange(0.0, 20.0, DT)
    reference = np.where(t >= 1.0, 1.0, 0.0)
    position = reference + 0.2 * np.sin(3.0 * t)  # a sustained oscillation of 20 % of the step
    m = front_axis_metrics(t, position, reference, t0=1.0)
    assert m['settling_time_s'] is None
    rel = relative_axis_metrics(t, position, reference, t0=1.0)
    assert rel['settling_time_s'] is None


def test_run_that_ends_outside_the_band_has_null_settling_time():
    t = np.arange(0.0, 10.0, DT)
    error = np.where(t < 9.999, 0.0, 1.0)  # inside until the very last sample
    assert settling_time(t, error, band=0.05, t0=0.0) is None


def test_error_never_outside_the_band_settles_at_once():
    t = np.arange(0.0, 5.0, DT)
    assert settling_time(t, 0.01 * np.sin(t), band=0.05, t0=1.0) == 0.0


def test_settling_ignores_what_happens_before_t0():
    t = np.arange(0.0, 10.0, DT)
    error = np.where(t < 4.0, 1.0, 0.0)
    assert settling_time(t, error, band=0.05, t0=5.0) == 0.0
    assert settling_time(t, error, band=0.05, t0=2.0) == pytest.approx(2.0, abs=2 * DT)


def test_relative_settling_uses_the_5_cm_band_in_metres():
    tau = 1.0
    # A 1 m relative error decaying: |e| < 0.05 m after -tau ln(0.05) as well (1 m error).
    t = np.arange(0.0, 20.0, DT)
    reference = np.full_like(t, 3.5)
    position = 3.5 - np.exp(-t / tau)
    m = relative_axis_metrics(t, position, reference, t0=0.0)
    assert RELATIVE_BAND_M == 0.05
    assert m['settling_time_s'] == pytest.approx(-tau * math.log(0.05), abs=2 * DT)
    # A 0.5 m initial error reaches 5 cm sooner: -tau ln(0.1).
    m = relative_axis_metrics(t, 3.5 - 0.5 * np.exp(-t / tau), reference, t0=0.0)
    assert m['settling_time_s'] == pytest.approx(-tau * math.log(0.1), abs=2 * DT)


def test_rms_and_max_error_of_a_sine_over_whole_periods():
    amplitude = 0.3
    t = np.arange(0.0, 10.0, DT)  # 10 whole periods of 1 Hz
    reference = np.full_like(t, 3.5)
    position = reference - amplitude * np.sin(2 * math.pi * t)
    m = relative_axis_metrics(t, position, reference, t0=0.0)
    assert m['rms_error_m'] == pytest.approx(amplitude / math.sqrt(2.0), rel=1e-6)
    assert m['max_error_m'] == pytest.approx(amplitude, rel=1e-6)


def test_rms_is_taken_from_t0_only():
    t = np.arange(0.0, 10.0, DT)
    reference = np.zeros_like(t)
    position = np.where(t < 5.0, 100.0, 0.2)  # a huge error before t0 must not count
    m = relative_axis_metrics(t, position, reference, t0=5.0)
    assert m['rms_error_m'] == pytest.approx(0.2)
    assert m['max_error_m'] == pytest.approx(0.2)


def test_error_sign_convention_is_reference_minus_position():
    # The metrics are magnitudes, so only a constant offset shows the convention via max/RMS.
    t = np.arange(0.0, 1.0, DT)
    m = relative_axis_metrics(t, np.full_like(t, 3.4), np.full_like(t, 3.5), t0=0.0)
    assert m['max_error_m'] == pytest.approx(0.1)
    assert m['rms_error_m'] == pytest.approx(0.1)


def test_axis_without_a_step_reports_deviation_and_no_settling():
    t = np.arange(0.0, 10.0, DT)
    reference = np.full_like(t, 1.0)
    position = 1.0 + 0.03 * np.sin(t)
    m = front_axis_metrics(t, position, reference, t0=5.0)
    assert m['settling_time_s'] is None and m['overshoot_m'] is None
    assert m['step_m'] == 0.0
    assert m['max_deviation_m'] == pytest.approx(0.03 * np.max(np.abs(np.sin(t[t >= 5.0]))))


def test_relative_metrics_without_samples_after_t0_are_nan_and_null():
    t = np.arange(0.0, 1.0, 0.1)
    m = relative_axis_metrics(t, np.zeros_like(t), np.zeros_like(t), t0=5.0)
    assert m['settling_time_s'] is None
    assert math.isnan(m['max_error_m']) and math.isnan(m['rms_error_m'])


def test_piecewise_reference_holds_each_value_from_its_activation_time():
    changes = np.array([0.0, 5.0, 7.0])
    values = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 2.0]])
    samples = np.array([0.0, 4.999, 5.0, 6.0, 7.0, 100.0])
    out = piecewise_reference(samples, changes, values)
    np.testing.assert_array_equal(out[:, 0], [0, 0, 1, 1, 1, 1])
    np.testing.assert_array_equal(out[:, 1], [0, 0, 0, 0, 2, 2])


def test_piecewise_reference_uses_the_default_before_the_first_change_and_when_empty():
    out = piecewise_reference(np.array([0.0, 2.0]), np.array([1.0]), np.array([[9.0]]),
                              default=np.array([3.5]))
    np.testing.assert_array_equal(out[:, 0], [3.5, 9.0])
    out = piecewise_reference(np.array([0.0, 2.0]), np.zeros(0), np.zeros((0, 3)),
                              default=np.array([3.5, 0.0, 0.0]))
    np.testing.assert_array_equal(out, [[3.5, 0, 0], [3.5, 0, 0]])
    with pytest.raises(ValueError):
        piecewise_reference(np.array([0.0]), np.zeros(0), np.zeros((0, 3)))


def test_first_change_time_skips_repeats_of_the_initial_reference():
    times = np.array([0.0, 0.0, 0.0, 5.0])  # the simulator re-sends the initial reference
    values = np.array([[1.75, 0, 1], [1.75, 0, 1], [1.75, 0, 1], [2.75, 0, 1]])
    assert first_change_time(times, values) == 5.0
    assert first_change_time(times[:3], values[:3]) is None
