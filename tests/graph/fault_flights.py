"""Shared simulated flights of the fault-injection tests (issue 7), each flown once per session.

``fly(scenario, out, domain_id, ...)`` runs the processes of ``collab-uav mission`` (the mission
runner's ``graph_specs``, plus the estimators and the safety supervisor if it does not start them
yet) in lockstep and returns the bag folder. ``separation_violations`` is the separation checker
of the graph tests (its negative control is in the tests).
"""
from __future__ import annotations

import functools
import os
import signal
import tempfile
import time
from pathlib import Path
from typing import Callable

import numpy as np
from collab_uav_sim.scenario import load_scenario
from collab_uav_tools.bringup import Graph, ProcessSpec
from collab_uav_tools.specs.estimation import estimation_specs
from collab_uav_tools.specs.mission import MissionOptions, graph_specs
from collab_uav_tools.specs.safety import safety_specs

D_MIN_M = 1.5          # safe separation of the UAV centres (docs/safety.md)
LOAD_SLACK_MAX_M = 4.5  # load length 4.0 m + 0.5 m slack


def mission_specs(scenario_name: str, out: Path, duration_s: float,
                  supervisor: bool = True,
                  supervisor_overrides: dict[str, object] | None = None) -> list[ProcessSpec]:
    """The processes of a mission, as the runner starts them (estimators, supervisor added).

    ``supervisor_overrides``: parameters of the safety supervisor to change (safety_specs'
    ``overrides``), e.g. ``{'battery_enabled': False}``."""
    scenario = load_scenario(scenario_name)
    specs = graph_specs(scenario, out, MissionOptions(), duration_s, scenario.seed)
    names = {s.name for s in specs}
    specs += [s for s in estimation_specs(scenario) if s.name not in names]
    if supervisor_overrides and 'safety_supervisor' in names:
        raise ValueError('the mission runner starts the supervisor: apply the overrides there')
    if supervisor and 'safety_supervisor' not in names:
        specs += safety_specs(scenario, overrides=supervisor_overrides)
    elif not supervisor:
        specs = [s for s in specs if s.name != 'safety_supervisor']
    return specs


def fly(specs: list[ProcessSpec], out: Path, domain_id: int, timeout_s: float = 120.0,
        during: Callable[[Graph, float], None] | None = None,
        until: Callable[[], bool] | None = None) -> tuple[Path, dict[str, int]]:
    """Run ``specs`` until the simulator logs the end; return (bag folder, exit codes).

    ``during(graph, elapsed_s)`` is called every 0.1 s (fault actions of a test); ``until()``,
    checked as often, ends the flight early when it returns True (a test that has seen what it
    waits for: the scenario's duration is then only an upper bound)."""
    from collab_uav_common.config import config_dir
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain_id), ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST',
               FASTRTPS_DEFAULT_PROFILES_FILE=str(config_dir() / 'fastdds_shm.xml'))
    log = out / 'logs' / 'simulator.log'
    start = time.monotonic()
    graph = Graph(specs, out / 'logs', base_env=env)
    codes: dict[str, int] = {}
    try:
        graph.start()
        while 'scenario complete' not in (log.read_text() if log.is_file() else ''):
            if until is not None and until():
                break
            if during is not None:
                during(graph, time.monotonic() - start)
            else:
                graph.check()
            assert time.monotonic() - start < timeout_s, (
                'the mission did not finish:\n' + graph.tail('simulator'))
            time.sleep(0.1)
        # the recorder stops last, after the others have left one at a time (Graph.stop)
        codes.update(graph.stop([s.name for s in specs if s.name != 'recorder']))
        codes.update(graph.stop(['recorder'], grace_s=10.0))
    finally:
        for proc in list(graph.procs.values()):  # a test may have stopped one (SIGSTOP)
            if proc.poll() is None:
                try:
                    os.kill(proc.pid, signal.SIGCONT)
                except ProcessLookupError:
                    pass
        codes.update(graph.stop())
    return out / 'bag', codes


@functools.lru_cache(maxsize=None)
def faults_flight(duration_s: float = 18.0) -> tuple[Path, dict[str, int]]:
    """The ``faults`` scenario flown once per test session (bag folder, exit codes)."""
    from conftest import next_domain_id
    out = Path(tempfile.mkdtemp(prefix='faults-flight-'))
    # the camera graph flies at a fraction of real time; 300 s only gives up on a broken graph
    return fly(mission_specs('faults', out, duration_s), out, next_domain_id(), timeout_s=300.0)


def separation_violations(front: np.ndarray, rear: np.ndarray, d_min: float = D_MIN_M,
                          d_max: float = LOAD_SLACK_MAX_M) -> np.ndarray:
    """Indices of the samples where the UAV centre distance [m] is outside [d_min, d_max].

    ``front``, ``rear``: (n, 3) positions [m, map] at the same n instants."""
    d = np.linalg.norm(np.asarray(front) - np.asarray(rear), axis=1)
    return np.flatnonzero((d < d_min) | (d > d_max))
