"""The physical plant (config/plant.yaml): the front UAV's 1 m step with the paper's controllers.

The controller cores (collab_uav_control) close the loop on the Simulation as the mission graph does
in lockstep: motion-capture poses, velocities and rates from the same PoseDifferentiator, one
command per control period, the rear holding the relative reference. No ROS.
"""
from __future__ import annotations

import numpy as np
import pytest

from collab_uav_common.errors import ConfigError
from collab_uav_control.controllers import (FrontAutopilot, PoseDifferentiator, RearController,
                                            VehicleState, relative_state_from_poses)
from collab_uav_control.gains import vehicle_gains
from collab_uav_tools.metrics import front_axis_metrics
from collab_uav_sim.scenario import load_scenario
from collab_uav_sim.sim_config import SimConfig, plant_config_from_mapping
from collab_uav_sim.sim_setup import scenario_sim_config
from collab_uav_sim.simulation import Simulation

TS = 0.065
# Paper §7.2: the front UAV's 5 % settling time and maximum overshoot of the flights.
FLIGHT = {'x': (5.4, 0.038), 'y': (5.6, 0.036), 'z': (8.9, 0.0)}


def fly_step(axis: str, config: SimConfig | None = None, duration_s: float = 22.0,
             seed: int = 1) -> dict:
    """Fly scenario plant_step_<axis> on the simulator alone; the front UAV's metrics of that axis."""
    scenario = load_scenario(f'plant_step_{axis}')
    sim = Simulation(config or scenario_sim_config(scenario), seed=seed)
    front = FrontAutopilot(vehicle_gains('front', 1.0), TS)
    rear = RearController(vehicle_gains('rear', 1.0), TS)
    d_front, d_rear = PoseDifferentiator(0.1), PoseDifferentiator(0.1)
    fi, ri = sim.index['front'], sim.index['rear']
    truth = sim.truth()
    times, pos, refs = [], [], []
    for k in range(int(round(duration_s / TS))):
        t = k * TS
        pf, af, pr, ar = (truth.uav_position[fi], truth.uav_rpy[fi], truth.uav_position[ri],
                          truth.uav_rpy[ri])
        d_front.update(t, pf, af)
        d_rear.update(t, pr, ar)
        r = scenario.front_reference_at(t)
        ref = np.array([*r.position_m, r.yaw_rad])
        rel = relative_state_from_poses(pf, af, d_front.velocity_mps, d_front.rates_radps, pr, ar,
                                        d_rear.velocity_mps, d_rear.rates_radps)
        cmd = {'front': front.step(ref, VehicleState(pf, d_front.velocity_mps, af,
                                                     d_front.rates_radps)),
               'rear': rear.step(np.array(scenario.relative_reference_m), rel)}
        times.append(t)
        pos.append(pf.copy())
        refs.append(ref[:3])
        truth = sim.step(cmd).truth
    i = 'xyz'.index(axis)
    return front_axis_metrics(np.array(times), np.array(pos)[:, i], np.array(refs)[:, i],
                              scenario.first_reference_change_s())


_METRICS: dict[str, dict] = {}


def _step_metrics(axis: str) -> dict:
    if axis not in _METRICS:
        _METRICS[axis] = fly_step(axis)
    return _METRICS[axis]


@pytest.mark.parametrize('axis', ['x', 'y', 'z'])
def test_front_step_on_the_plant_overshoots_like_the_flights(axis: str) -> None:
    """Drag (x, y) is fitted to this overshoot; z must not overshoot."""
    m = _step_metrics(axis)
    assert m['overshoot_m'] == pytest.approx(FLIGHT[axis][1], abs=0.015), m


@pytest.mark.parametrize('axis', [
    pytest.param('x', marks=pytest.mark.xfail(
        strict=True, reason='predicted 6.7 s: the load pulls the front back through the links '
        'while the rear lags (docs/simulator.md §2.1); with a massless load 5.3 s')),
    'y', 'z'])
def test_front_step_on_the_plant_settles_like_the_flights(axis: str) -> None:
    """x, y: a prediction (only the overshoot was fitted); z: the fitted vertical-speed gain."""
    m = _step_metrics(axis)
    assert m['settling_time_s'] == pytest.approx(FLIGHT[axis][0], rel=0.2), m


def test_x_is_slowed_by_the_load_coupling_not_by_the_plant() -> None:
    """A massless load gives the flights' x settling time: the slowdown is the load's pull (its
    weight and the wakes on it, through the tilted links)."""
    from dataclasses import replace
    config = scenario_sim_config(load_scenario('plant_step_x'))
    # a massless load, and no wake pushing on it (which would load the links again)
    light = replace(config, load=replace(config.load, mass=1e-3),
                    plant=replace(config.plant, downwash=replace(config.plant.downwash,
                                                                 enabled=False)))
    m = fly_step('x', light)
    assert m['settling_time_s'] == pytest.approx(FLIGHT['x'][0], rel=0.2), m
    assert m['settling_time_s'] < _step_metrics('x')['settling_time_s'] - 0.8


def test_the_design_model_plant_is_the_old_slow_loop() -> None:
    """Without the plant section the vehicles fly the identified model: about 17 s on x."""
    config = scenario_sim_config(load_scenario('plant_step_x'))
    from dataclasses import replace
    m = fly_step('x', replace(config, plant=None))
    assert m['settling_time_s'] > 12.0 and m['overshoot_m'] < 0.01, m


def test_command_delay_holds_each_command_for_whole_periods() -> None:
    plant = plant_config_from_mapping({'file': 'plant', 'command_delay_s': 0.26}, '<test>')
    sim = Simulation(SimConfig(initial_flight_state='hovering', plant=plant))
    assert sim.command_delay_steps == 4
    pitch = []
    for k in range(8):
        res = sim.step({'front': [0.5, 0, 0, 0]} if k == 0 else None)
        pitch.append(res.truth.uav_rpy[0, 1])
    # the first command reaches the inner loop 4 periods after it was sent
    assert all(abs(p) < 1e-12 for p in pitch[:4]) and pitch[4] > 1e-3


def test_sensor_delay_hands_samples_on_late_stamped_on_arrival() -> None:
    plant = plant_config_from_mapping({'file': 'plant', 'sensor_delay_s': 0.13}, '<test>')
    delayed = Simulation(SimConfig(initial_flight_state='hovering', plant=plant), seed=3)
    prompt = Simulation(SimConfig(initial_flight_state='hovering',
                                  plant=plant_config_from_mapping({'file': 'plant'}, '<t>')),
                        seed=3)
    a = [s for _ in range(6) for s in delayed.step().samples if s.sensor == 'mocap']
    b = [s for _ in range(6) for s in prompt.step().samples if s.sensor == 'mocap']
    assert len(a) == len(b) - 4       # 2 periods x 2 UAVs still in transit
    assert a[0].stamp == pytest.approx(b[0].stamp + 0.13)
    np.testing.assert_array_equal(a[0].data['position'], b[0].data['position'])


@pytest.mark.parametrize('bad, key', [({'drag': [-0.1, 0.2]}, 'plant.drag'), ({'drag': 'model'}, 'plant.drag'),
                                      ({'command_delay_s': -1.0}, 'plant.command_delay_s'),
                                      ({'tilt_acceleration_gain': 'big'},
                                       'plant.tilt_acceleration_gain'),
                                      ({'vertical_speed_gain_scale': 0.0},
                                       'plant.vertical_speed_gain_scale'),
                                      ({'colour': 1}, 'plant.colour'),
                                      ({'file': '/nonexistent/plant.yaml'}, None)])
def test_bad_plant_parameters_are_rejected_by_name(bad: dict, key: str | None) -> None:
    with pytest.raises(ConfigError) as err:
        plant_config_from_mapping({'file': 'plant', **bad}, '<test>')
    if key:
        assert key in str(err.value)


def _plant(**sections) -> SimConfig:
    plant = plant_config_from_mapping({'file': 'plant', 'command_delay_s': 0.0, **sections}, '<t>')
    return SimConfig(initial_flight_state='hovering', plant=plant)


def test_dryden_gusts_have_the_mil_f_8785c_low_altitude_intensity() -> None:
    """At h = 1 m with W20 = 7.7 m/s: sigma_u = 0.1 W20 / (0.177 + 0.000823 h_ft)^0.4 = 1.53 m/s,
    L_u / V = 7.8 s; the simulated stationary std agrees (discrete Lyapunov of the filter)."""
    from scipy.linalg import solve_discrete_lyapunov
    sim = Simulation(_plant(turbulence={'enabled': True}), seed=4)
    h_ft = 1.0 / 0.3048
    sigma = 0.77 / (0.177 + 0.000823 * h_ft) ** 0.4
    assert sim.turbulence_sigma == pytest.approx(sigma)
    assert sim.turbulence_time_constant == pytest.approx(
        h_ft / (0.177 + 0.000823 * h_ft) ** 1.2 * 0.3048)
    ad, bd = sim._dryden
    p = solve_discrete_lyapunov(ad, bd @ bd.T * np.pi / sim.h)
    std = np.sqrt(np.diag(sim._dryden_C @ p @ sim._dryden_C.T))
    np.testing.assert_allclose(std, sigma, rtol=0.02)
    # and it moves a hovering UAV, reproducibly for one seed, differently for another
    def drift(seed: int) -> np.ndarray:
        s = Simulation(_plant(turbulence={'enabled': True}), seed=seed)
        for _ in range(60):
            r = s.step()
        return r.truth.uav_position[:, :2]
    a, b, c = drift(4), drift(4), drift(5)
    np.testing.assert_array_equal(a, b)
    assert np.max(np.abs(a - c)) > 1e-3 and np.max(np.abs(a)) > 1e-3


def test_downwash_pushes_the_load_down_with_a_share_of_the_thrust() -> None:
    """k = C_d D w / A = 1.2 * 0.02 * 0.5 / 0.126: each UAV then carries k T more; in hover
    the total thrust T = (m_uavs + m_load) g + k T = (m_uavs + m_load) g / (1 - k)."""
    on = Simulation(_plant(downwash={'enabled': True}))
    off = Simulation(_plant())
    k = 1.2 * 0.02 * 0.5 / 0.126
    for _ in range(40):
        r_on, r_off = on.step(), off.step()
    total = (2 * 0.42 + 0.1) * 9.80665
    assert float(np.sum(r_off.truth.thrust)) == pytest.approx(total, rel=1e-3)
    assert float(np.sum(r_on.truth.thrust)) == pytest.approx(total / (1 - k), rel=1e-3)


def test_ultrasound_crosstalk_grows_as_the_drones_come_closer() -> None:
    """Different burst rates (25 / 22.22 Hz) never interfere without the model; with it the
    rate of corrupted readings rises from 3.5 m to 2.5 m apart."""
    def rate(separation: float, enabled: bool) -> float:
        cfg = _plant(ultrasound_crosstalk={'enabled': enabled})
        from dataclasses import replace
        from collab_uav_sim.sim_config import UavConfig
        half = separation / 2
        cfg = replace(cfg, uavs=(UavConfig('front', (half, 0.0, 0.0), 0.5, 25.0),
                                 UavConfig('rear', (-half, 0.0, 0.0), 0.5, 22.22)))
        sim = Simulation(cfg, seed=2)
        hits = total = 0
        for _ in range(800):
            for smp in sim.step().samples:
                if smp.sensor == 'sonar_height':
                    total += 1
                    hits += smp.data['interfered']
        return hits / total
    assert rate(3.5, False) == 0.0
    far, near = rate(3.5, True), rate(2.5, True)
    # expected: window 2h f / c (about 0.14 at h = 1 m) times the amplitude ratio 2h / r
    assert 0.02 < far < near < 0.15, (far, near)
