"""The ``ardrone_emulator`` process: emulated AR.Drone 2.0s on loopback addresses."""
from __future__ import annotations

from dataclasses import dataclass

from collab_uav_tools.bringup import ProcessSpec, executable


@dataclass(frozen=True)
class EmulatorOptions:
    """What the emulated drones do beside flying the simulator (packet faults are seeded)."""

    seed: int = -1                  # simulation seed (-1: the scenario's)
    camera: bool = True             # stream PaVE H.264 video
    camera_rate_hz: float = 30.0
    scenario: str = ''              # initial state and sim overrides ('' = none)
    navdata_loss: float = 0.0       # probability that a navdata packet is dropped
    navdata_delay_s: float = 0.0
    navdata_duplicate: float = 0.0
    navdata_corrupt: float = 0.0
    at_loss: float = 0.0            # probability that an AT datagram is dropped
    fault_seed: int = 0


def emulator_spec(ips: list[str], vehicles: list[str], options: EmulatorOptions,
                  extra: list[str] | None = None) -> ProcessSpec:
    """The ``ardrone_emulator`` process for ``ips`` flying ``vehicles``."""
    params = ['-p', 'drone_ips:=[' + ','.join(f"'{ip}'" for ip in ips) + ']',
              '-p', 'vehicles:=[' + ','.join(f"'{v}'" for v in vehicles) + ']',
              '-p', f'seed:={options.seed}',
              '-p', f'camera_enabled:={"true" if options.camera else "false"}',
              '-p', f'camera_rate_hz:={float(options.camera_rate_hz)}']
    if options.scenario:
        params += ['-p', f'scenario:={options.scenario}']
    for key in ('navdata_loss', 'navdata_delay_s', 'navdata_duplicate', 'navdata_corrupt',
                'at_loss'):
        value = float(getattr(options, key) or 0.0)
        if value:
            params += ['-p', f'{key}:={value}']
    if options.fault_seed:
        params += ['-p', f'fault_seed:={options.fault_seed}']
    return ProcessSpec('emulator', executable('ardrone_emulator'), params + list(extra or []))
