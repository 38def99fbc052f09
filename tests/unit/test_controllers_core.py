"""Pure controller cores: reference filters, clamping, relative state, differentiation, input guard."""
from __future__ import annotations

import math

import numpy as np
import pytest

from collab_uav_control.controllers import (HOVER, AxisGains, FrontAutopilot, PoseDifferentiator,
                                            RearController, ReferenceFilter, RelativeState,
                                            VehicleState, clamp_command,
                                            relative_state_from_poses)
from collab_uav_control.input_guard import InputGuard

GAINS = AxisGains(np.array([0.1, 0.1, 0.2, 0.05]), np.array([0.1, 0.2, 0.1, 0.02]),
                  np.array([0.3, 0.07]), 1.0)


def level_state(position=(0.0, 0.0, 1.0), yaw=0.0):
    return VehicleState(np.array(position), np.zeros(3), np.array([0.0, 0.0, yaw]), np.zeros(3))


def test_reference_filter_is_the_exact_first_order_step_response():
    f = ReferenceFilter([1.0, 0.0], 0.065)
    f.step(np.array([0.0, 0.0]))
    out = [f.step(np.array([1.0, 1.0])) for _ in range(100)]
    k = np.arange(1, 101)
    np.testing.assert_allclose([o[0] for o in out], 1.0 - np.exp(-k * 0.065 / 1.0), rtol=1e-12)
    assert all(o[1] == 1.0 for o in out)  # tau = 0 passes through


def test_reference_filter_rejects_negative_time_constants():
    with pytest.raises(ValueError):
        ReferenceFilter([-1.0], 0.065)


@pytest.mark.parametrize('command, expected', [
    ([2.0, -3.0, 0.5, 0.0], [1.0, -1.0, 0.5, 0.0]),
    ([math.nan, 0.0, 0.0, 0.0], [0, 0, 0, 0]),
    ([math.inf, 0.0, 0.0, 0.0], [0, 0, 0, 0]),
    ([0.1, 0.2], [0, 0, 0, 0]),
])
def test_clamp_command(command, expected):
    np.testing.assert_array_equal(clamp_command(np.array(command)), expected)


def test_front_autopilot_error_is_taken_in_the_body_yaw_frame():
    ap = FrontAutopilot(GAINS, 0.065)
    # Facing +y (yaw 90°), a reference 1 m along +y is straight ahead: pure forward tilt.
    u = ap.step(np.array([0.0, 1.0, 1.0, math.pi / 2]), level_state(yaw=math.pi / 2))
    assert u[0] == pytest.approx(0.1) and u[1] == pytest.approx(0.0, abs=1e-12)
    assert u[3] == pytest.approx(0.0, abs=1e-12)


def test_front_autopilot_hovers_on_non_finite_input():
    ap = FrontAutopilot(GAINS, 0.065)
    np.testing.assert_array_equal(ap.step(np.array([math.nan, 0, 1, 0]), level_state()), HOVER)
    bad = VehicleState(np.array([0.0, math.nan, 1.0]), np.zeros(3), np.zeros(3), np.zeros(3))
    np.testing.assert_array_equal(ap.step(np.array([1.0, 0, 1, 0]), bad), HOVER)


def test_front_yaw_command_takes_the_short_way_round():
    ap = FrontAutopilot(GAINS, 0.065)
    u = ap.step(np.array([0.0, 0.0, 1.0, math.radians(-170)]),
                level_state(yaw=math.radians(170)))
    assert u[3] == pytest.approx(math.radians(20), rel=1e-9)


def test_relative_state_from_poses_rotates_into_the_rear_yaw_frame():
    rel = relative_state_from_poses(np.array([0.0, 3.5, 1.2]), np.array([0.0, 0.0, 0.0]),
                                    np.array([0.0, 1.0, 0.0]), np.zeros(3),
                                    np.array([0.0, 0.0, 1.0]), np.array([0.0, 0.0, math.pi / 2]),
                                    np.zeros(3), np.zeros(3))
    np.testing.assert_allclose(rel.position_m, [3.5, 0.0, 0.2], atol=1e-12)
    np.testing.assert_allclose(rel.velocity_mps, [1.0, 0.0, 0.0], atol=1e-12)
    assert rel.bearing_rad == pytest.approx(0.0, abs=1e-12)


def test_rear_controller_drives_the_relative_error_with_the_relative_model_signs():
    rc = RearController(GAINS, 0.065)
    state = RelativeState(np.array([4.0, 0.0, 0.0]), np.zeros(3), np.zeros(2), np.zeros(2), 0.0)
    u = rc.step(np.array([3.5, 0.0, 0.0]), state)
    # u = -K x with x = p_rel - r: with these (front-like, positive) gains the sign is negative;
    # the real relative-model gains flip sign (tested in test_controller_closed_loop.py).
    assert u[0] == pytest.approx(-0.05)


def test_pose_differentiator_recovers_velocity_and_body_rates():
    d = PoseDifferentiator(tau_s=0.0)
    for k in range(10):
        t = 0.065 * k
        d.update(t, np.array([0.5 * t, -0.2 * t, 1.0]), np.array([0.0, 0.0, 0.3 * t]))
    np.testing.assert_allclose(d.velocity_mps, [0.5, -0.2, 0.0], atol=1e-9)
    np.testing.assert_allclose(d.rates_radps, [0.0, 0.0, 0.3], atol=1e-9)


def test_pose_differentiator_restarts_on_a_time_jump():
    d = PoseDifferentiator(tau_s=0.0)
    d.update(1.0, np.zeros(3), np.zeros(3))
    d.update(1.1, np.array([0.1, 0, 0]), np.zeros(3))
    d.update(0.5, np.array([5.0, 0, 0]), np.zeros(3))
    assert d.restarts == 1 and np.all(d.velocity_mps == 0.0)


def test_input_guard_staleness_on_an_injected_clock():
    now = [0.0]
    guard = InputGuard(['a', 'b'], 0.5, clock=lambda: now[0])
    assert guard.stale_inputs() == ['a', 'b']
    guard.mark_fresh('a')
    guard.mark_fresh('b')
    now[0] = 0.4
    assert guard.stale_inputs() == []
    guard.mark_fresh('b')
    now[0] = 0.6
    assert guard.stale_inputs() == ['a']
    guard.mark_rejected('b')
    assert guard.rejected == {'a': 0, 'b': 1}
    with pytest.raises(ValueError):
        InputGuard(['a'], 0.0)


def test_axis_gains_validate_shape_and_finiteness():
    with pytest.raises(ValueError, match='gain x'):
        AxisGains(np.zeros(3), np.zeros(4), np.zeros(2), 1.0)
    with pytest.raises(ValueError, match='gain z'):
        AxisGains(np.zeros(4), np.zeros(4), np.array([math.nan, 0.0]), 1.0)


def test_reference_schedule_applies_references_at_their_stamp():
    from collab_uav_control.reference_schedule import ReferenceSchedule
    s = ReferenceSchedule()
    assert s.at(0.0) is None and not s.has_any()
    s.add(5.0, np.array([1.0]))
    s.add(2.0, np.array([0.5]))
    assert s.has_any() and s.at(1.9) is None
    assert s.at(2.0)[0] == 0.5 and s.at(4.99)[0] == 0.5 and s.at(5.0)[0] == 1.0
    s.add(0.0, np.array([7.0]))  # unstamped: at once
    assert s.at(0.0)[0] == 7.0


def test_pose_differentiator_ignores_a_repeated_sample():
    d = PoseDifferentiator(tau_s=0.0)
    d.update(0.0, np.zeros(3), np.zeros(3))
    d.update(0.1, np.array([0.1, 0, 0]), np.zeros(3))
    d.update(0.1, np.array([0.1, 0, 0]), np.zeros(3))
    assert d.restarts == 0
    np.testing.assert_allclose(d.velocity_mps, [1.0, 0, 0])
