"""The processes of a flight on two AR.Drone 2.0 (``collab-uav fly``): two bridges in place of
the simulator, the front autopilot and the rear relative controller, on the wall clock."""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from collab_uav_common.config import config_path

from collab_uav_tools.bringup import ProcessSpec, executable

#: ultrasound frequency of each UAV (pic:ultrasound_freq; paper §7.1: different on the two)
ULTRASOUND = {'front': 8, 'rear': 7}


@dataclass(frozen=True)
class FlightOptions:
    """The drones' addresses and where the controllers take their state from."""

    front_ip: str
    rear_ip: str
    allow_non_loopback: bool = False               # real drones are outside 127.0.0.0/8
    front_state: str = 'mocap'                     # mocap | odom
    relative_state: str = 'mocap'                  # mocap | camera
    relative_reference: tuple[float, float, float] = (3.5, 0.0, 0.0)  # rear UAV [m]


def bridge_spec(name: str, ip: str, allow_non_loopback: bool, run_dir: Path | None, video: bool,
                use_sim_time: bool = False) -> ProcessSpec:
    """One ``ardrone_bridge`` in namespace ``/<name>``; ``run_dir`` None = the bridges' default
    lock folder (machine-wide per user: no other bridge of this user may share the address or
    the ultrasound frequency)."""
    params = ['-r', f'__ns:=/{name}', '-p', f'drone_ip:={ip}',
              '-p', f'ultrasound_freq:={ULTRASOUND[name]}',
              '-p', f'video:={"true" if video else "false"}',
              '-p', f'use_sim_time:={"true" if use_sim_time else "false"}']
    if run_dir is not None:
        params += ['-p', f'run_dir:={run_dir}']
    if allow_non_loopback:
        params += ['-p', 'allow_non_loopback:=true']
    return ProcessSpec(f'{name}_bridge', executable('ardrone_bridge'), params)


def _list(values) -> str:
    return '[' + ','.join(f'{float(v)!r}' for v in values) + ']'


def flight_specs(options: FlightOptions) -> list[ProcessSpec]:
    """Bridges and controllers of a real-time flight (the bridges' machine-wide locks)."""
    camera = options.relative_state == 'camera'
    specs = [bridge_spec('front', options.front_ip, options.allow_non_loopback, None,
                         video=False),
             bridge_spec('rear', options.rear_ip, options.allow_non_loopback, None,
                         video=camera)]
    # A motion-capture driver is not ours and usually offers no DDS deadline, which a reader
    # requesting one would not match: mocap-fed controllers rely on the steady-clock watchdog.
    def no_deadline(source: str) -> list[str]:
        return ['-p', 'input_deadline_s:=0.0'] if source == 'mocap' else []
    specs.append(ProcessSpec('front_autopilot', executable('front_autopilot'), [
        '-r', '__ns:=/front', '--params-file', str(config_path('front_autopilot')),
        '-p', f'state_source:={options.front_state}', *no_deadline(options.front_state)]))
    specs.append(ProcessSpec('rear_controller', executable('rear_controller'), [
        '-r', '__ns:=/rear', '--params-file', str(config_path('rear_controller')),
        '-p', f'state_source:={options.relative_state}',
        '-p', 'relative_reference_m:=' + _list(options.relative_reference),
        *no_deadline(options.relative_state)]))
    # The supervisor turns the operator's formation take-off and landing into both drones'
    # commands and lands both when either is not airborne in time (docs/safety.md).
    specs.append(ProcessSpec('safety_supervisor', executable('safety_supervisor'), [
        '--params-file', str(config_path('safety_supervisor')),
        '-p', f'estimator_enabled:={"true" if camera else "false"}']))
    return specs
