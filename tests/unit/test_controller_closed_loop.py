"""Closed loops of the controller cores with the identified linear model (no ROS).

Each axis of the identified model (config/ardrone_model.yaml) is discretised with a zero-order hold
at the control period; the simulated vehicle reports what its sensors would (position, velocity,
attitude, attitude rate including the input's direct term) and the controller core closes the loop.
"""
from __future__ import annotations

import math

import numpy as np
import pytest

from collab_uav_control.controllers import (FrontAutopilot, RearController, RelativeState,
                                            VehicleState)
from collab_uav_control.gains import vehicle_gains
from collab_uav_control.model import load_model
from support.plant import AxisPlant

MODEL = load_model()
TS = MODEL.ts


def settling_time(t: np.ndarray, y: np.ndarray, target: float, band: float) -> float:
    outside = np.nonzero(np.abs(y - target) > band)[0]
    return 0.0 if outside.size == 0 else float(t[min(outside[-1] + 1, len(t) - 1)])


@pytest.mark.parametrize('axis', ['x', 'y', 'z'])
def test_front_autopilot_settles_a_unit_step_with_zero_steady_state_error(axis):
    core = FrontAutopilot(vehicle_gains('front', 1.0), TS)
    plants = {a: AxisPlant(a) for a in 'xyz'}
    reference = np.zeros(4)
    reference['xyz'.index(axis)] = 1.0
    times, outputs = [], []
    for k in range(int(40.0 / TS)):
        mx, my, mz = (plants[a].measure() for a in 'xyz')
        state = VehicleState(np.array([mx['p'], my['p'], mz['p']]),
                             np.array([mx['v'], my['v'], mz['v']]),
                             np.array([my['att'], mx['att'], 0.0]),
                             np.array([my['rate'], mx['rate'], 0.0]))
        u = core.step(reference, state)
        for i, a in enumerate('xyz'):
            plants[a].step(u[i])
        times.append(k * TS)
        outputs.append(plants[axis].measure()['p'])
    y = np.array(outputs)
    assert abs(y[-1] - 1.0) < 1e-3, f'steady-state error {y[-1] - 1.0}'
    assert settling_time(np.array(times), y, 1.0, 0.05) < 20.0
    assert y.max() < 1.2  # a well-damped LQR step, no large overshoot
    others = [plants[a].measure()['p'] for a in 'xyz' if a != axis]
    assert all(abs(o) < 1e-9 for o in others)  # axes are decoupled in the linear model


@pytest.mark.parametrize('axis', ['x', 'y', 'z'])
def test_rear_controller_settles_the_relative_position(axis):
    """The front UAV holds still; the rear starts 1 m off the relative reference."""
    core = RearController(vehicle_gains('rear', 1.0), TS)
    plants = {a: AxisPlant(a) for a in 'xyz'}
    reference = np.array([3.5, 0.0, 0.0])
    front = np.array([3.5, 0.0, 0.0])
    front['xyz'.index(axis)] += 1.0
    errors = []
    for _ in range(int(40.0 / TS)):
        m = {a: plants[a].measure() for a in 'xyz'}
        p_rel = front - np.array([m[a]['p'] for a in 'xyz'])
        v_rel = -np.array([m[a]['v'] for a in 'xyz'])
        state = RelativeState(p_rel, v_rel, -np.array([m['y']['att'], m['x']['att']]),
                              -np.array([m['y']['rate'], m['x']['rate']]), 0.0)
        u = core.step(reference, state)
        for i, a in enumerate('xyz'):
            plants[a].step(u[i])
        errors.append(p_rel - reference)
    final = errors[-1]
    assert np.all(np.abs(final) < 1e-3), final
    assert abs(errors[0]['xyz'.index(axis)]) == pytest.approx(1.0)


def test_rear_controller_loop_is_faster_than_the_front_one():
    """Section 7.1: the rear controller is designed for a faster response than the front one."""
    from collab_uav_control.lqr_design import closed_loop_eigenvalues  # noqa: F401
    front = vehicle_gains('front', 1.0)
    rear = vehicle_gains('rear', 1.0)
    for axis in 'xyz':
        plant = AxisPlant(axis)
        kf, kr = getattr(front, axis), getattr(rear, axis)
        rho_front = max(abs(np.linalg.eigvals(plant.ad - plant.bd @ kf[None, :])))
        rho_rear = max(abs(np.linalg.eigvals(plant.ad + plant.bd @ kr[None, :])))
        assert rho_rear < rho_front < 1.0, (axis, rho_front, rho_rear)
        assert math.isfinite(rho_rear)
