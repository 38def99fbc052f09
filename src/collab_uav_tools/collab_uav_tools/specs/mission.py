"""The processes of a simulated mission (``collab-uav mission``): the bag recorder, the simulator,
the controllers and, for on-board scenarios, the estimators, with the parameters the scenario asks."""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from collab_uav_common.config import config_path
from collab_uav_sim.scenario import Scenario

from collab_uav_tools.bringup import ProcessSpec, executable, python_module
from collab_uav_tools.specs.estimation import estimation_specs

#: Where the camera pipeline (target_pose_estimator in /rear) acknowledges each frame.
CAMERA_ACK_TOPIC = '/rear/camera_frames_done'

#: The controllers' input timeout in lockstep missions [s]: the simulator's command_timeout_s.
LOCKSTEP_INPUT_TIMEOUT_S = 2.0


@dataclass(frozen=True)
class MissionOptions:
    """How a mission's graph is built, beside its scenario, duration and seed."""

    record_images: bool = False   # also record camera images (large)
    realtime: bool = False        # pace the simulator on the wall clock instead of lockstep
    over_wire: bool = False       # emulated drones and two bridges in place of the simulator
    front_ip: str | None = None   # over the wire: the emulated front drone's loopback address
    rear_ip: str | None = None    # over the wire: the emulated rear drone's loopback address
    safety: bool = False          # also run the safety supervisor (always with faults)
    formation_takeoff: bool = False  # over the wire: start landed, take off and land as one


def graph_specs(scenario: Scenario, out: Path, options: MissionOptions,
                duration_s: float, seed: int) -> list[ProcessSpec]:
    """The processes of a simulated mission, recorder first so it sees every topic."""
    recorder = [*python_module('collab_uav_tools.recorder'), '--out', str(out / 'bag'),
                '--use-sim-time']
    if options.record_images:
        recorder.append('--include-images')
    mode = 'realtime' if options.realtime else scenario.mode
    sim_args = ['-p', f'scenario:={scenario.source}', '-p', f'seed:={seed}',
                '-p', 'wait_for_recorder:=collab_uav_recorder', '-p', 'hold_at_end:=false',
                '-p', f'duration_s:={duration_s}', '-p', f'mode:={mode}']
    if scenario.relative_state == 'camera':
        sim_args += ['-p', 'camera_enabled:=true']
        if mode == 'lockstep':  # one navdata sample per period: pair the rear IMU by stamp
            rear_sync = ['-p', 'camera_sync:=exact']
            # and each period waits for the camera pipeline's answer to the frames before it
            sim_args += ['-p', f'camera_ack_topic:={CAMERA_ACK_TOPIC}']
        else:
            rear_sync = []
    else:
        rear_sync = []
    # A lockstep period lasts as long as the slowest process needs, so wall-clock staleness says
    # nothing about the vehicles there: a 0.4 s watchdog or DDS deadline would fire whenever the
    # machine is slow and inject hovers (and their model updates) that a real flight never sees,
    # making runs depend on the load. In lockstep the controllers' watchdog waits as long as the
    # simulator waits for a command (its command_timeout_s); a dead process is still caught (the
    # simulator then flies the bridge watchdog, the supervisor sees the lost liveliness lease).
    # Real-time missions and real flights keep the packaged 0.4 s and the deadline; case 18's test
    # runs them against a stopped simulator.
    watchdog = (['-p', f'input_timeout_s:={LOCKSTEP_INPUT_TIMEOUT_S}',
                 '-p', 'input_deadline_s:=0.0'] if mode == 'lockstep' else [])
    front_args = ['-r', '__ns:=/front', '--params-file', str(config_path('front_autopilot')),
                  '-p', 'use_sim_time:=true', '-p', f'state_source:={scenario.front_state}',
                  '-p', 'reference_filter_tau_s:=' + _list(scenario.front_reference_filter_tau_s),
                  '-p', f'yaw_gain:={scenario.front_yaw_gain}', *watchdog]
    rear_args = ['-r', '__ns:=/rear', '--params-file', str(config_path('rear_controller')),
                 '-p', 'use_sim_time:=true', '-p', f'state_source:={scenario.relative_state}',
                 '-p', 'reference_filter_tau_s:=' + _list(scenario.rear_reference_filter_tau_s),
                 '-p', 'relative_reference_m:=' + _list(scenario.relative_reference_m),
                 '-p', f'yaw_gain:={scenario.rear_yaw_gain}', *rear_sync, *watchdog]
    specs = [
        ProcessSpec('recorder', recorder),
        ProcessSpec('simulator', executable('simulator'), sim_args),
        # the on-board estimators the scenario needs (none with motion capture)
        *estimation_specs(scenario),
        ProcessSpec('front_autopilot', executable('front_autopilot'), front_args),
        ProcessSpec('rear_controller', executable('rear_controller'), rear_args),
    ]
    return specs


def _list(values) -> str:
    return '[' + ','.join(f'{float(v)!r}' for v in values) + ']'
