"""Multibody core (paper §4): constraint drift, energy conservation, hover statics."""
from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from collab_uav_sim.multibody import (Multibody, MultibodyError, MultibodyParams,
                                      rigid_body_rotation_rk4)
from collab_uav_sim.sim_config import SimConfig, UavConfig
from collab_uav_sim.simulation import Simulation


def _params(n: int = 2) -> MultibodyParams:
    rho = {1: [[0.3, 0.0, 0.05]], 2: [[1.75, 0.0, 0.0], [-1.75, 0.0, 0.0]],
           3: [[1.5, 0.0, 0.0], [-1.0, 0.0, 0.0], [0.2, 0.0, 0.0]]}[n]
    return MultibodyParams(uav_mass=np.full(n, 0.42), load_mass=0.1,
                           load_inertia=np.array([1e-3, 0.13, 0.13]),
                           attachments=np.array(rho), link_lengths=np.full(n, 0.5))


def test_link_constraint_drift_stays_below_a_micrometre_over_60_s_of_varied_flight() -> None:
    sim = Simulation(SimConfig(initial_flight_state='hovering'), seed=3)
    for s in sim.sensors.enabled:
        sim.sensors.enabled[s] = False
    worst = 0.0
    for k in range(int(60.0 / 0.065)):
        t = k * 0.065
        sim.step({'front': [0.4 * np.sin(0.7 * t), 0.3 * np.cos(0.5 * t), 0.2 * np.sin(0.3 * t),
                            0.3 * np.sin(0.2 * t)],
                  'rear': [0.3 * np.sin(0.9 * t + 1), -0.2 * np.sin(0.4 * t),
                           0.2 * np.sin(0.3 * t), -0.2 * np.cos(0.25 * t)]})
        worst = max(worst, sim.truth().link_error)
    assert worst < 1e-6
    # the load really moved (the test is not vacuous)
    assert np.linalg.norm(sim.truth().load_velocity) > 0.01 or np.linalg.norm(
        sim.truth().load_position[:2]) > 0.5


@pytest.mark.parametrize('n', [1, 2, 3])
def test_energy_is_conserved_without_thrust_drag_and_gravity(n: int) -> None:
    mb = Multibody(_params(n))
    rng = np.random.default_rng(7)
    q0 = np.array([0.1, -0.2, 0.3, 0.9])
    q0 /= np.linalg.norm(q0)
    x0 = np.zeros(3)
    # UAVs on the link spheres, off the vertical (a swinging configuration)
    from collab_uav_sim.multibody import quat_to_rot
    r = mb.rho @ quat_to_rot(q0).T
    dirs = rng.normal(size=(n, 3))
    dirs /= np.linalg.norm(dirs, axis=1, keepdims=True)
    xu = x0 + r + 0.5 * dirs
    y = mb.pack(xu, rng.normal(0, 0.8, (n, 3)), x0, rng.normal(0, 0.3, 3), q0,
                np.array([2.0, 0.8, -1.2]))
    inv_m = mb.inv_mass_free
    mb.project(y, inv_m)
    uav_q = np.tile([0.0, 0.0, 0.0, 1.0], (n, 1))
    uav_w = rng.normal(0, 3.0, (n, 3))
    J = np.tile([2.2e-3, 2.9e-3, 5.3e-3], (n, 1))

    def total(yy: np.ndarray, ww: np.ndarray) -> float:
        return mb.energy(yy, gravity=0.0) + 0.5 * float(np.sum(J * ww ** 2))

    zero = (np.zeros((n, 3)), np.zeros(3), np.zeros(3))
    e0 = total(y, uav_w)
    lam = np.zeros(n)
    h = 0.002
    for _ in range(int(10.0 / h)):
        y, lam, _ = mb.rk4_step(y, h, lambda s, yy, lp: zero, inv_m, lam)
        uav_q, uav_w = rigid_body_rotation_rk4(uav_q, uav_w, J, np.zeros((n, 3)), h)
    rel = abs(total(y, uav_w) - e0) / e0
    assert rel < 1e-6
    assert np.max(np.abs(mb.constraint_violation(y))) < 1e-9
    assert np.linalg.norm(y[-3:]) > 0.1   # still spinning


@pytest.mark.parametrize('start', ['takeoff', 'hovering'])
def test_hover_thrusts_carry_weights_plus_load_shared_by_the_lever_rule(start: str) -> None:
    """After a take-off (or from the initial hover state) the thrusts settle to statics."""
    base = SimConfig(initial_flight_state='landed' if start == 'takeoff' else 'hovering')
    # load centre 2.0 m behind the front attachment and 1.5 m ahead of the rear one
    cfg = replace(base, uavs=(UavConfig('front', (2.0, 0.0, 0.0), 0.5, 25.0),
                              UavConfig('rear', (-1.5, 0.0, 0.0), 0.5, 22.22)))
    sim = Simulation(cfg, seed=0)
    for kind in sim.sensors.enabled:
        sim.sensors.enabled[kind] = False
    for name in sim.names:
        sim.takeoff(name)
    for _ in range(int(12.0 / 0.065)):
        res = sim.step({'front': [0, 0, 0, 0], 'rear': [0, 0, 0, 0]})
    g = cfg.physics.gravity
    m, m0 = cfg.vehicle.mass, cfg.load.mass
    share_front = m0 * g * 1.5 / 3.5
    share_rear = m0 * g * 2.0 / 3.5
    truth = res.truth
    assert truth.flight_states == {'front': 'hovering', 'rear': 'hovering'}
    np.testing.assert_allclose(truth.thrust, [m * g + share_front, m * g + share_rear],
                               atol=1e-6, rtol=0)
    np.testing.assert_allclose(truth.link_tension, [share_front, share_rear], atol=1e-6, rtol=0)
    assert abs(truth.uav_position[0, 2] - cfg.vehicle.takeoff_altitude) < 0.02


def test_an_anchored_uav_does_not_move_and_the_load_hangs_from_it() -> None:
    mb = Multibody(_params(2))
    q0 = np.array([0.0, 0.0, 0.0, 1.0])
    xu = mb.uav_positions_above_load(np.zeros(3), q0)
    y = mb.pack(xu, np.zeros((2, 3)), np.zeros(3), np.zeros(3), q0, np.zeros(3))
    inv_m = np.zeros(2)
    f = (np.zeros((2, 3)), np.array([0.0, 0.0, -0.981]), np.zeros(3))
    lam = np.zeros(2)
    for _ in range(100):
        y, lam, _ = mb.rk4_step(y, 0.01, lambda s, yy, lp: f, inv_m, lam)
    np.testing.assert_allclose(mb.unpack(y)['x_uav'], xu, atol=1e-12)
    np.testing.assert_allclose(-lam * 0.5, [0.4905, 0.4905], atol=1e-9)


def test_invalid_parameters_raise_a_multibody_error() -> None:
    with pytest.raises(MultibodyError):
        MultibodyParams(uav_mass=np.array([0.42, -1.0]), load_mass=0.1,
                        load_inertia=np.ones(3), attachments=np.zeros((2, 3)),
                        link_lengths=np.ones(2))
    with pytest.raises(MultibodyError):
        MultibodyParams(uav_mass=np.array([0.42]), load_mass=0.1, load_inertia=np.ones(3),
                        attachments=np.zeros((2, 3)), link_lengths=np.ones(1))
