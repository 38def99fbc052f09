"""The on-board estimator processes of a simulated mission, for ``collab-uav mission``.

``estimation_specs(scenario)`` returns the processes a scenario needs beside the simulator and the
controllers:

* ``front_state_estimator`` (``state_estimator`` in ``/front``) when ``front_state: odom``: the
  front autopilot then flies on the front UAV's own odometry (dead reckoning, paper §7.4), which
  starts at the front UAV's initial position in ``map``;
* ``target_pose_estimator`` (camera pipeline) and ``relative_estimator`` (observer), both in
  ``/rear``, when ``relative_state: camera`` (the simulator must run with ``camera_enabled``).

Everything runs on sim time and is triggered by ``/clock`` (one output per lockstep period). The
estimators read ``config/estimation_sim.yaml``: the filters tuned to the simulator's sensor models
(real drones use ``config/estimation.yaml``).
"""
from __future__ import annotations

from collab_uav_common.config import config_path
from collab_uav_sim.scenario import Scenario
from collab_uav_sim.sim_setup import build_simulation, scenario_sim_config

from collab_uav_tools.bringup import ProcessSpec, executable


def _list(values) -> str:
    return '[' + ', '.join(f'{float(v)!r}' for v in values) + ']'


def initial_positions(scenario: Scenario) -> dict[str, list[float]]:
    """Start position [m] in ``map`` of every simulated UAV (sim.yaml + the scenario's sim:)."""
    sim, _ = build_simulation(scenario, '', scenario.seed)
    truth = sim.truth()
    return {name: [float(v) for v in truth.uav_position[i]] for i, name in enumerate(sim.names)}


def estimation_specs(scenario: Scenario) -> list[ProcessSpec]:
    """The estimator processes for ``scenario`` (empty for motion-capture scenarios)."""
    specs: list[ProcessSpec] = []
    tuning = ['-p', f'estimation_file:={config_path("estimation_sim")}']
    trigger = 'clock' if scenario.mode == 'lockstep' else 'timer'
    if scenario.front_state == 'odom':
        start = initial_positions(scenario)['front']
        specs.append(ProcessSpec('front_state_estimator', executable('state_estimator'), [
            '-r', '__ns:=/front', '--params-file', str(config_path('state_estimator')),
            '-p', 'use_sim_time:=true', '-p', f'trigger:={trigger}',
            '-p', 'initial_position_m:=' + _list(start), *tuning]))
    if scenario.relative_state == 'camera':
        params = str(config_path('relative_estimator'))
        specs.append(ProcessSpec('target_pose_estimator',
                                 executable('target_pose'), [
                                     '-r', '__ns:=/rear', '--params-file', params,
                                     '-p', 'use_sim_time:=true',
                                     # the rendered frames' centroid noise, not the real camera's
                                     '-p', 'pixel_sigma_px:=' + repr(float(
                                         scenario_sim_config(scenario).sensors.camera
                                         .centroid_sigma_px))]))
        specs.append(ProcessSpec('relative_estimator', executable('relative_estimator'), [
            '-r', '__ns:=/rear', '--params-file', params, '-p', 'use_sim_time:=true',
            '-p', f'trigger:={trigger}', '-p', 'publish_prior:=true',
            '-p', 'prior_position_m:=' + _list(scenario.relative_reference_m), *tuning]))
    return specs
