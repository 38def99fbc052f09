"""Build a :class:`Simulation` for a scenario: sim.yaml, the scenario's overrides, the seed (pure)."""
from __future__ import annotations

import copy
from typing import Any

from collab_uav_common.config import config_path, load_yaml
from collab_uav_sim.scenario import Scenario
from collab_uav_sim.sim_config import SimConfig, sim_config_from_mapping
from collab_uav_sim.simulation import Simulation


def deep_merge(base: dict[str, Any], overrides: dict[str, Any]) -> dict[str, Any]:
    """``base`` with ``overrides`` merged in: mappings recursively, anything else replaced.

    The ``uavs`` list is merged by UAV name, so a scenario can change one UAV's field.
    """
    out = copy.deepcopy(base)
    for key, value in overrides.items():
        if key == 'uavs' and isinstance(value, list) and isinstance(out.get(key), list):
            by_name = {u.get('name'): u for u in out[key] if isinstance(u, dict)}
            for u in value:
                if isinstance(u, dict) and u.get('name') in by_name:
                    by_name[u['name']].update(copy.deepcopy(u))
                else:
                    out[key].append(copy.deepcopy(u))
        elif isinstance(value, dict) and isinstance(out.get(key), dict):
            out[key] = deep_merge(out[key], value)
        else:
            out[key] = copy.deepcopy(value)
    return out


def scenario_sim_config(scenario: Scenario | None, sim_config_file: str = '') -> SimConfig:
    """The simulator configuration of a run: sim.yaml with the scenario's ``sim:`` overrides."""
    path = sim_config_file or str(config_path('sim'))
    data = load_yaml(path)
    source = path
    if scenario is not None:
        overrides = dict(scenario.sim_overrides)
        if scenario.initial_airborne:
            overrides.setdefault('initial_flight_state', 'hovering')
            vehicle = dict(overrides.get('vehicle', {}))
            vehicle.setdefault('takeoff_altitude', scenario.initial_height_m)
            overrides['vehicle'] = vehicle
        data = deep_merge(data, overrides)
        source = f'{path} with the sim: overrides of {scenario.source}'
    return sim_config_from_mapping(data, source=source)


def build_simulation(scenario: Scenario | None, sim_config_file: str = '',
                     seed: int = 0) -> tuple[Simulation, SimConfig]:
    """A fresh simulation of the scenario (deterministic for the seed) and its configuration."""
    config = scenario_sim_config(scenario, sim_config_file)
    return Simulation(config, seed=seed), config
