"""AR.Drone inner loops follow the identified transfer functions."""
from __future__ import annotations

import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from scipy import signal

from collab_uav_sim.inner_loop import InnerLoop, InnerLoopError, InnerLoopParams, VehicleLimits
from collab_uav_sim.sim_config import LoadConfig, SimConfig, UavConfig
from collab_uav_sim.simulation import Simulation

DT = 0.005
T = np.arange(0, 801) * DT


def _run(cmd: list[float], params: InnerLoopParams | None = None,
         limits: VehicleLimits | None = None) -> np.ndarray:
    loop = InnerLoop(params or InnerLoopParams(), 1, DT, limits)
    loop.set_command(np.array([cmd]))
    out = [loop.output_matrix(loop.z)[0]]
    for _ in T[1:]:
        loop.step()
        out.append(loop.output_matrix(loop.z)[0])
    return np.array(out)


def test_pitch_step_matches_the_devkit_transfer_function() -> None:
    p = InnerLoopParams()
    _, expected = signal.step(signal.TransferFunction(p.pitch_num, p.pitch_den), T=T)
    got = _run([1.0, 0.0, 0.0, 0.0])[:, 1]
    np.testing.assert_allclose(got[1:], expected[1:], atol=1e-9)
    assert got[-1] == pytest.approx(4.8661 / 11.9184, rel=1e-3)     # DC 0.408 rad per unit


def test_roll_step_matches_the_transfer_function_with_left_tilt_negative_in_flu() -> None:
    p = InnerLoopParams()
    _, expected = signal.step(signal.TransferFunction(p.roll_num, p.roll_den), T=T)
    got = _run([0.0, 1.0, 0.0, 0.0])[:, 0]
    # +linear.y tilts left: the left side goes down, a negative FLU roll
    np.testing.assert_allclose(got[1:], -expected[1:], atol=1e-9)


def test_vertical_speed_and_yaw_rate_responses() -> None:
    p = InnerLoopParams()
    _, vz = signal.step(signal.TransferFunction([p.vz_gain], [p.vz_time_constant, 1.0]), T=T)
    out = _run([0.0, 0.0, 1.0, 0.5])
    np.testing.assert_allclose(out[:, 6], vz, atol=1e-9)
    np.testing.assert_allclose(out[1:, 5], 0.5 * p.yaw_rate_gain, atol=1e-12)
    np.testing.assert_allclose(out[:, 2], 0.5 * p.yaw_rate_gain * T, atol=1e-9)


def test_commands_scale_with_the_vehicle_limits_and_are_clipped() -> None:
    base = _run([0.5, 0.0, 0.0, 0.0])[:, 1]
    doubled = _run([0.5, 0.0, 0.0, 0.0],
                   limits=VehicleLimits(euler_angle_max=math.radians(24.0)))[:, 1]
    np.testing.assert_allclose(doubled, 2.0 * base, atol=1e-12)
    np.testing.assert_allclose(_run([3.0, 0.0, 0.0, 0.0])[:, 1], 2.0 * base, atol=1e-12)


def test_free_uav_speed_follows_the_identified_pitch_to_speed_transfer_function() -> None:
    """Drag and tilt gain make a free UAV's forward speed match cmd→θ→u of the DevKit model."""
    cfg = SimConfig(initial_flight_state='hovering',
                    load=LoadConfig(mass=1e-7, length=0.01, radius=0.001),
                    uavs=(UavConfig('solo', (0.0, 0.0, 0.0), 0.5, 25.0),))
    sim = Simulation(cfg, seed=0, inner_loop_params=InnerLoopParams())
    p = sim.loop_params
    amp = 0.05
    n = int(8.0 / 0.065)
    speed = []
    for _ in range(n):
        speed.append(sim.step({'solo': [amp, 0.0, 0.0, 0.0]}).truth.uav_velocity[0, 0])
    t = 0.065 * np.arange(0, n + 1)     # signal.step takes t[0] as the step instant
    chain = signal.TransferFunction(np.polymul(p.pitch_num, [p.pitch_to_speed_gain]),
                                    np.polymul(p.pitch_den, [1.0, p.pitch_to_speed_pole]))
    _, expected = signal.step(chain, T=t)
    expected = amp * expected[1:]
    assert np.max(np.abs(np.array(speed) - expected)) < 2e-3 * np.max(np.abs(expected))


def test_model_yaml_is_read_and_bad_files_raise(tmp_path: Path) -> None:
    f = tmp_path / 'm.yaml'
    f.write_text('pitch: {num: [2.0, 4.0], den: [1.0, 4.0, 12.0]}\n'
                 'vertical_speed: {gain: 0.9, time_constant: 0.2}\n'
                 'yaw: {rate_gain: 1.5, pole: 0.01}\n'
                 'pitch_to_speed: {num: [-6.0], den: [1.0, 0.7]}\n')
    p = InnerLoopParams.from_model_yaml(f)
    assert p.pitch_num == (2.0, 4.0) and p.pitch_den == (1.0, 4.0, 12.0)
    assert p.vz_gain == 0.9 and p.vz_time_constant == 0.2 and p.yaw_rate_gain == 1.5
    assert p.pitch_to_speed_gain == 6.0 and p.pitch_to_speed_pole == 0.7
    assert p.roll_num == InnerLoopParams().roll_num        # absent: DevKit default
    bad = tmp_path / 'bad.yaml'
    bad.write_text('pitch: {num: [1.0], den: [1.0, -1.0, 2.0]}\n')
    with pytest.raises(InnerLoopError):
        InnerLoopParams.from_model_yaml(bad)
    with pytest.raises(InnerLoopError):
        InnerLoopParams.from_model_yaml(tmp_path / 'missing.yaml')
    with pytest.raises(InnerLoopError):
        replace(InnerLoopParams(), vz_time_constant=0.0)


def test_project_model_file_loads_when_present() -> None:
    cfg = SimConfig()
    p = cfg.inner_loop_params()
    assert len(p.pitch_den) == 3 and p.vz_gain > 0.0
