"""Benchmark: real-time factor of the two-UAV simulator without the camera.

``python -m bench.physics`` prints a JSON dict. :func:`run` measures the default
configuration (config/sim.yaml, two UAVs carrying the load) flying varying commands, once with the
physics alone (sensors off) and once with every sensor on, and reports the median real-time factor
(simulated seconds per wall-clock second, one core) of several repeats.
"""
from __future__ import annotations

import json
import math
import statistics
import time

from collab_uav_sim.sim_config import SimConfig, load_sim_config
from collab_uav_sim.simulation import Simulation


def _one(config: SimConfig, sim_seconds: float, sensors: bool) -> float:
    sim = Simulation(config, seed=0)
    if not sensors:
        for kind in sim.sensors.enabled:
            sim.sensors.enabled[kind] = False
    for name in sim.names:
        sim.takeoff(name)
    period = config.physics.control_period
    steps = int(round(sim_seconds / period))
    start = time.perf_counter()
    for k in range(steps):
        t = k * period
        sim.step({name: [0.3 * math.sin(0.5 * t + i), 0.2 * math.cos(0.4 * t + i),
                         0.1 * math.sin(0.3 * t), 0.2 * math.sin(0.2 * t)]
                  for i, name in enumerate(sim.names)})
    return steps * period / (time.perf_counter() - start)


def run(sim_seconds: float = 30.0, repeats: int = 5, config: SimConfig | None = None) -> dict:
    """Measure the simulator's real-time factor.

    Parameters
    ----------
    sim_seconds:
        Simulated time per repeat, s.
    repeats:
        Number of repeats; the median is reported.
    config:
        Configuration (default: config/sim.yaml).

    Returns
    -------
    dict with ``real_time_factor`` (physics only, the benchmark's figure),
    ``real_time_factor_with_sensors``, the repeats, substep (s) and number of UAVs.
    """
    cfg = config or load_sim_config()
    physics = [_one(cfg, sim_seconds, sensors=False) for _ in range(repeats)]
    with_sensors = [_one(cfg, sim_seconds, sensors=True) for _ in range(repeats)]
    return {'real_time_factor': statistics.median(physics),
            'real_time_factor_with_sensors': statistics.median(with_sensors),
            'repeats_physics': physics, 'repeats_with_sensors': with_sensors,
            'sim_seconds': sim_seconds, 'substep_s': cfg.substep, 'n_uavs': cfg.n}


def main() -> None:
    """Print the benchmark result as JSON."""
    print(json.dumps(run(), indent=2))


if __name__ == '__main__':
    main()
