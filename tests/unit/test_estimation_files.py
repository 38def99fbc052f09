"""config/estimation_sim.yaml (simulated missions) is config/estimation.yaml (real drones) with
the relative observer tuned to the simulator: only those keys may differ, both files load."""
from __future__ import annotations

import yaml

from collab_uav_common.config import config_path
from collab_uav_estimation.filter_config import load_estimation_config

#: The keys tuned to the simulator's sensor models (docs/estimation.md, sim-in-the-loop tuning).
SIM_TUNED = {('relative_position', k) for k in (
    'input_period', 'input_noise_std', 'bias_walk_std', 'measurement_noise_std')}


def _flat(path) -> dict[tuple[str, str], object]:
    data = yaml.safe_load(path.read_text())
    return {(section, key): value for section, body in data.items() for key, value in body.items()}


def test_the_simulation_file_differs_from_the_flight_file_only_in_the_sim_tuned_keys():
    flight, sim = _flat(config_path('estimation')), _flat(config_path('estimation_sim'))
    assert set(flight) == set(sim), set(flight) ^ set(sim)
    differ = {k for k in flight if flight[k] != sim[k]}
    assert differ == SIM_TUNED, differ


def test_both_files_load_and_the_gains_differ_where_the_tuning_does():
    flight = load_estimation_config(config_path('estimation'))
    sim = load_estimation_config(config_path('estimation_sim'))
    assert flight.relative_position.measurement_noise_std == 0.03
    assert sim.relative_position.measurement_noise_std < flight.relative_position.measurement_noise_std
    assert flight.vertical == sim.vertical and flight.relative_yaw == sim.relative_yaw
