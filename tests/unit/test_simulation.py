"""Simulation facade: flight states, truth, determinism, n = 1 and n = 4, config errors."""
from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from scipy import signal

from collab_uav_common.errors import ConfigError
from collab_uav_sim.inner_loop import InnerLoopParams
from collab_uav_sim.sim_config import (PhysicsConfig, SimConfig, UavConfig, WindConfig,
                                       load_sim_config, sim_config_from_mapping)
from collab_uav_sim.simulation import FlightState, Simulation, SimulationError


def _fly(sim: Simulation, seconds: float, seed_cmd: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed_cmd)
    traj = []
    for k in range(int(seconds / 0.065)):
        cmds = {name: np.clip(rng.normal(0, 0.3, 4), -1, 1) if k % 10 == 0 else None
                for name in sim.names}
        res = sim.step({n: c for n, c in cmds.items() if c is not None})
        t = res.truth
        traj.append(np.concatenate([t.uav_position.ravel(), t.load_position, t.load_quaternion,
                                    t.thrust]))
    return np.array(traj)


def test_same_seed_gives_identical_trajectories_and_samples() -> None:
    cfg = SimConfig(initial_flight_state='hovering',
                    physics=replace(PhysicsConfig(), wind=WindConfig(enabled=True)))
    a, b = Simulation(cfg, seed=11), Simulation(cfg, seed=11)
    np.testing.assert_array_equal(_fly(a, 3.0), _fly(b, 3.0))
    c = Simulation(cfg, seed=12)      # wind gusts depend on the seed
    assert not np.array_equal(_fly(Simulation(cfg, seed=11), 3.0), _fly(c, 3.0))


def test_takeoff_climbs_to_about_one_metre_hovers_then_lands() -> None:
    sim = Simulation(SimConfig(), seed=0)
    assert sim.flight_state('front') is FlightState.LANDED
    assert np.allclose(sim.truth().uav_position[:, 2], 0.0)
    for name in sim.names:
        sim.takeoff(name)
    assert sim.flight_state('rear') is FlightState.TAKING_OFF
    for _ in range(int(5.0 / 0.065)):
        res = sim.step({})
    assert res.truth.flight_states == {'front': 'hovering', 'rear': 'hovering'}
    assert np.all(np.abs(res.truth.uav_position[:, 2] - 1.0) < 0.1)
    sim.step({'front': [0.2, 0, 0, 0]})
    assert sim.flight_state('front') is FlightState.FLYING
    for name in sim.names:
        sim.land(name)
    for _ in range(int(6.0 / 0.065)):
        res = sim.step({})
    assert res.truth.flight_states == {'front': 'landed', 'rear': 'landed'}
    assert np.allclose(res.truth.uav_position[:, 2], 0.0)
    assert res.truth.link_error < 1e-6


def test_reset_toggles_emergency_on_the_ground_only() -> None:
    sim = Simulation(SimConfig(), seed=0)
    sim.reset('front')
    assert sim.flight_state('front') is FlightState.EMERGENCY
    sim.takeoff('front')                                   # ignored in emergency
    assert sim.flight_state('front') is FlightState.EMERGENCY
    sim.reset('front')
    assert sim.flight_state('front') is FlightState.LANDED
    hover = Simulation(SimConfig(initial_flight_state='hovering'), seed=0)
    hover.reset('rear')
    assert hover.flight_state('rear') is FlightState.HOVERING


def test_uav_attitude_with_the_load_attached_still_follows_the_inner_loop_model() -> None:
    p = InnerLoopParams()
    sim = Simulation(SimConfig(initial_flight_state='hovering'), seed=0, inner_loop_params=p)
    pitch = [sim.step({'rear': [0.3, 0, 0, 0]}).truth.uav_rpy[1, 1] for _ in range(40)]
    _, expected = signal.step(signal.TransferFunction(p.pitch_num, p.pitch_den),
                              T=0.065 * np.arange(41))
    np.testing.assert_allclose(pitch, 0.3 * expected[1:], atol=1e-9)


def test_load_force_reaches_the_uavs_front_pulls_rear_along() -> None:
    sim = Simulation(SimConfig(initial_flight_state='hovering'), seed=0)
    for _ in range(int(4.0 / 0.065)):
        res = sim.step({'front': [0.3, 0, 0, 0]})          # only the front UAV tilts forward
    v = res.truth.uav_velocity
    assert v[0, 0] > 0.3 and v[1, 0] > 0.1                  # the rear is dragged by the load
    rel = res.truth.relative_position
    assert rel is not None and rel[0] > 3.5


def test_relative_pose_of_front_in_rear_frame_in_hover() -> None:
    t = Simulation(SimConfig(initial_flight_state='hovering'), seed=0).step({}).truth
    np.testing.assert_allclose(t.relative_position, [3.5, 0.0, 0.0], atol=1e-9)
    assert t.relative_yaw == pytest.approx(0.0, abs=1e-12)


@pytest.mark.parametrize('uavs', [
    (UavConfig('solo', (0.5, 0.0, 0.0), 0.5, 25.0),),
    tuple(UavConfig(f'u{i}', (x, 0.0, 0.0), 0.5, 25.0)
          for i, x in enumerate((1.8, 0.6, -0.6, -1.8))),
])
def test_one_and_four_uav_configurations_fly_with_links_held(uavs: tuple) -> None:
    sim = Simulation(SimConfig(uavs=uavs, initial_flight_state='hovering'), seed=2)
    traj = _fly(sim, 6.0)
    assert np.all(np.isfinite(traj))
    assert sim.truth().link_error < 1e-6
    assert np.all(np.abs(traj[-1][2:3 * len(uavs):3] - 1.0) < 1.0)   # still airborne


def _scripted_flight(substeps: int, seconds: float) -> np.ndarray:
    cfg = SimConfig(initial_flight_state='hovering',
                    physics=replace(PhysicsConfig(), substeps=substeps))
    sim = Simulation(cfg, seed=0)
    for kind in sim.sensors.enabled:
        sim.sensors.enabled[kind] = False
    out = []
    for k in range(int(seconds / 0.065)):
        t = 0.065 * k
        res = sim.step({'front': [0.5 * np.sin(0.8 * t), 0.4 * np.cos(0.6 * t),
                                  0.3 * np.sin(0.5 * t), 0.5 * np.sin(0.3 * t)],
                        'rear': [0.4 * np.sin(1.1 * t + 1), -0.3 * np.sin(0.7 * t),
                                 0.2 * np.sin(0.4 * t), -0.3 * np.cos(0.2 * t)]})
        out.append(np.concatenate([res.truth.uav_position.ravel(), res.truth.load_position]))
    return np.array(out)


def test_default_substep_agrees_with_a_fine_step_reference() -> None:
    coarse, fine = _scripted_flight(4, 8.0), _scripted_flight(16, 8.0)
    assert np.ptp(fine, axis=0).max() > 1.0                  # the flight covers metres
    assert np.max(np.abs(coarse - fine)) < 1e-4              # 0.1 mm


def test_wind_pushes_a_hovering_uav_downwind() -> None:
    cfg = SimConfig(initial_flight_state='hovering',
                    physics=replace(PhysicsConfig(),
                                    wind=WindConfig(enabled=True, mean=(1.0, 0.0, 0.0),
                                                    gust_sigma=0.0)))
    sim = Simulation(cfg, seed=0)
    for _ in range(int(10.0 / 0.065)):
        res = sim.step({})
    assert np.all(res.truth.uav_velocity[:, 0] > 0.5)
    assert np.all(np.abs(res.truth.uav_velocity[:, 1]) < 1e-9)


def test_bad_use_raises_typed_errors() -> None:
    sim = Simulation(SimConfig(), seed=0)
    with pytest.raises(SimulationError):
        sim.takeoff('nobody')
    with pytest.raises(SimulationError):
        sim.step({'front': [0.0, 0.0]})
    with pytest.raises(SimulationError):
        sim.step({}, dt=-1.0)
    res = sim.step({'front': [np.nan, 0, 0, 0]})           # NaN command: treated as zero
    assert np.all(np.isfinite(res.truth.uav_position))


def test_shipped_config_loads_and_unknown_keys_are_rejected(tmp_path: Path) -> None:
    cfg = load_sim_config()
    assert cfg.n == 2 and cfg.uavs[0].name == 'front' and cfg.vehicle.mass == 0.42
    with pytest.raises(ConfigError, match='vehicle.masss'):
        sim_config_from_mapping({'vehicle': {'masss': 1.0}})
    with pytest.raises(ConfigError, match='physics.substeps'):
        sim_config_from_mapping({'physics': {'substeps': 0}})
    with pytest.raises(ConfigError):
        sim_config_from_mapping({'uavs': [{'name': 'a'}]})
    f = tmp_path / 'sim.yaml'
    f.write_text('uavs:\n  - {name: a, attachment: [0, 0, 0]}\n')
    assert load_sim_config(f).n == 1


def test_empty_battery_forces_a_landing() -> None:
    from collab_uav_sim.sim_config import BatteryConfig
    base = SimConfig(initial_flight_state='hovering')
    cfg = replace(base, sensors=replace(base.sensors, battery=BatteryConfig(flight_endurance=2.0)))
    sim = Simulation(cfg, seed=0)
    states = set()
    for _ in range(int(8.0 / 0.065)):
        states.add(sim.step({}).truth.flight_states['front'])
    assert 'landing' in states
    assert sim.flight_state('front') is FlightState.LANDED
    sim.takeoff('front')                                    # no take-off on an empty battery
    assert sim.flight_state('front') is FlightState.LANDED
