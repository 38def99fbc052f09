"""Build a :class:`Simulation` for a scenario: sim.yaml, the scenario's overrides, the seed (pure)."""
from __future__ import annotations

from collab_uav_sim.scenario import Scenario
from collab_uav_sim.sim_config import SimConfig, sim_config_with_overrides
from collab_uav_sim.simulation import Simulation


def scenario_sim_config(scenario: Scenario | None, sim_config_file: str = '') -> SimConfig:
    """The simulator configuration of a run: sim.yaml with the scenario's ``sim:`` overrides."""
    if scenario is None:
        return sim_config_with_overrides({}, sim_config_file=sim_config_file)
    return sim_config_with_overrides(scenario.sim_overrides, scenario.initial_airborne,
                                     scenario.initial_height_m, scenario.source,
                                     sim_config_file)


def build_simulation(scenario: Scenario | None, sim_config_file: str = '',
                     seed: int = 0) -> tuple[Simulation, SimConfig]:
    """A fresh simulation of the scenario (deterministic for the seed) and its configuration."""
    config = scenario_sim_config(scenario, sim_config_file)
    return Simulation(config, seed=seed), config
