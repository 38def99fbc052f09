"""``collab-uav mission --over-wire``: the mission graph with emulated drones and bridges.

:func:`over_wire_specs` returns the processes of :func:`collab_uav_tools.specs.mission.graph_specs`
with the simulator replaced by the AR.Drone emulator (both UAVs of ONE simulation, on loopback
addresses) and two ``ardrone_bridge`` processes speaking the real protocol to it. Everything else
(recorder, controllers, estimators) is unchanged and runs on sim time: the emulator publishes
``/clock`` (real-time pace) and stamps truth, motion capture and references with sim time; the
bridges stamp their messages from the same ``/clock``; every watchdog is on the steady clock.

With ``formation_takeoff`` (experimental, docs/safety.md) the emulated drones start on the ground
(``start_landed``) and the mission takes them off and lands them as a formation
(``collab_uav_tools.pilot.FormationPilot``: the mission is the operator, publishing
``/formation/takeoff`` once the simulation runs and ``/formation/land`` at the end of the
scenario; the safety supervisor sends both drones' commands). The emulator then simulates
``LANDING_RUN_ON_S`` past the scenario's duration for the landing; the report measures the
scenario's duration only. Without it the drones start airborne, as the scenario says.

Start-up: the emulated drones answer navdata triggers only once both controllers have sent a
first ``cmd_vel`` (hover counts), and the simulation starts when both bridges finished their
handshake; until then the emulator re-publishes the initial motion capture, so the controllers
command before the bridges' 2 s land watchdog could fire.
"""
from __future__ import annotations

import dataclasses
from pathlib import Path

from collab_uav_sim.scenario import Scenario

from collab_uav_tools.bringup import ProcessSpec
from collab_uav_tools.specs.emulator import EmulatorOptions, emulator_spec
from collab_uav_tools.specs.flight import bridge_spec
from collab_uav_tools.specs.mission import MissionOptions, graph_specs

DEFAULT_FRONT_IP = '127.0.0.2'
DEFAULT_REAR_IP = '127.0.0.3'
#: the emulator simulates this long after the scenario's end, for the formation landing [s]
LANDING_RUN_ON_S = 30.0


def over_wire_specs(scenario: Scenario, out: Path, options: MissionOptions,
                    duration_s: float, seed: int) -> list[ProcessSpec]:
    """The processes of a mission flown over the wire (recorder first, as in the mission).

    ``options.front_ip`` / ``options.rear_ip`` choose the loopback addresses (default
    127.0.0.2 / 127.0.0.3).
    """
    front_ip = options.front_ip or DEFAULT_FRONT_IP
    rear_ip = options.rear_ip or DEFAULT_REAR_IP
    camera = scenario.relative_state == 'camera'
    emulator = emulator_spec([front_ip, rear_ip], ['front', 'rear'], EmulatorOptions(
        seed=seed, camera=camera, camera_rate_hz=30.0, scenario=scenario.source), extra=[
        '-p', 'clock:=sim', '-p', f'duration_s:={float(duration_s)}',
        *(['-p', f'run_on_s:={LANDING_RUN_ON_S}', '-p', 'start_landed:=true',
           '-p', 'diagnostics_period_s:=0.25'] if options.formation_takeoff else []),
        '-p', "wait_for_controllers:=['front','rear']"])
    locks = Path(out) / 'bridge_locks'
    bridges = [bridge_spec('front', front_ip, False, locks, video=False, use_sim_time=True),
               bridge_spec('rear', rear_ip, False, locks, video=camera, use_sim_time=True)]
    # The graph runs in real time: estimators trigger on their timers, not once per /clock.
    realtime = dataclasses.replace(scenario, mode='realtime')
    specs = []
    for spec in graph_specs(realtime, Path(out), options, duration_s, seed):
        if spec.name == 'simulator':
            specs += [emulator, *bridges]
        else:
            specs.append(spec)
    return specs
