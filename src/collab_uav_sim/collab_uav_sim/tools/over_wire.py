"""``collab-uav mission --over-wire``: the mission graph with emulated drones and bridges.

:func:`over_wire_specs` returns the processes of :func:`collab_uav_sim.tools.mission.graph_specs`
with the simulator replaced by the AR.Drone emulator (both UAVs of ONE simulation, on loopback
addresses) and two ``ardrone_bridge`` processes speaking the real protocol to it. Everything else
(recorder, controllers, estimators) is unchanged and runs on sim time: the emulator publishes
``/clock`` (real-time pace) and stamps truth, motion capture and references with sim time; the
bridges stamp their messages from the same ``/clock``; every watchdog is on the steady clock.

Take-off and landing: the emulated drones start on the ground (``start_landed``) and the
mission takes them off and lands them as a formation (:class:`FormationPilot`: the mission is
the operator, publishing ``/formation/takeoff`` once the simulation runs and ``/formation/land``
at the end of the scenario; the safety supervisor, always part of an over-the-wire mission,
sends both drones' commands). The emulator simulates ``LANDING_RUN_ON_S`` past the scenario's
duration for the landing; the report measures the scenario's duration only.

Start-up: the emulated drones answer navdata triggers only once both controllers have sent a
first ``cmd_vel`` (hover counts), and the simulation starts when both bridges finished their
handshake; until then the emulator re-publishes the initial motion capture, so the controllers
command before the bridges' 2 s land watchdog could fire.
"""
from __future__ import annotations

import argparse
import dataclasses
from pathlib import Path

from collab_uav_sim.bringup import ProcessSpec
from collab_uav_sim.scenario import Scenario
from collab_uav_sim.tools.emulate import emulator_spec
from collab_uav_sim.tools.fly import bridge_spec

DEFAULT_FRONT_IP = '127.0.0.2'
DEFAULT_REAR_IP = '127.0.0.3'
#: the emulator simulates this long after the scenario's end, for the formation landing [s]
LANDING_RUN_ON_S = 30.0
#: both emulated drones must report ``landed`` this long (wall) after the landing command [s]
LANDING_WAIT_S = 20.0
#: the formation take-off (or landing) is asked again this often until it is taken [s]
REPEAT_S = 1.0
VEHICLES = ('front', 'rear')


def over_wire_specs(scenario: Scenario, out: Path, args: argparse.Namespace,
                    duration_s: float, seed: int) -> list[ProcessSpec]:
    """The processes of a mission flown over the wire (recorder first, as in the mission).

    ``args`` is the mission's namespace; optional attributes ``front_ip`` / ``rear_ip`` choose
    the loopback addresses (default 127.0.0.2 / 127.0.0.3).
    """
    from collab_uav_sim.tools.mission import graph_specs

    front_ip = getattr(args, 'front_ip', None) or DEFAULT_FRONT_IP
    rear_ip = getattr(args, 'rear_ip', None) or DEFAULT_REAR_IP
    camera = scenario.relative_state == 'camera'
    emu_args = argparse.Namespace(seed=seed, no_camera=not camera, camera_rate=30.0,
                                  scenario=scenario.source)
    emulator = emulator_spec([front_ip, rear_ip], ['front', 'rear'], emu_args, extra=[
        '-p', 'clock:=sim', '-p', f'duration_s:={float(duration_s)}',
        '-p', f'run_on_s:={LANDING_RUN_ON_S}', '-p', 'start_landed:=true',
        '-p', 'diagnostics_period_s:=0.25',
        '-p', "wait_for_controllers:=['front','rear']"])
    locks = Path(out) / 'bridge_locks'
    bridges = [bridge_spec('front', front_ip, False, locks, video=False, use_sim_time=True),
               bridge_spec('rear', rear_ip, False, locks, video=camera, use_sim_time=True)]
    # The graph runs in real time: estimators trigger on their timers, not once per /clock.
    realtime = dataclasses.replace(scenario, mode='realtime')
    specs = []
    for spec in graph_specs(realtime, Path(out), args, duration_s, seed):
        if spec.name == 'simulator':
            specs += [emulator, *bridges]
        else:
            specs.append(spec)
    return specs


class FormationPilot:
    """The operator of an over-the-wire mission: formation take-off once the simulation runs,
    formation landing at the end, each judged from the emulator's own flight states (its
    ``/diagnostics`` values ``<vehicle>.flight_state``), not from the bridges'."""

    def __init__(self, node) -> None:
        from diagnostic_msgs.msg import DiagnosticArray
        from std_msgs.msg import Empty

        from collab_uav_common.ros import qos
        self._empty = Empty
        self.takeoff_pub = node.create_publisher(Empty, '/formation/takeoff', qos.COMMAND)
        self.land_pub = node.create_publisher(Empty, '/formation/land', qos.COMMAND)
        node.create_subscription(DiagnosticArray, '/diagnostics', self._on_diagnostics,
                                 qos.STATE)
        node.create_subscription(DiagnosticArray, '/safety/status', self._on_safety, qos.STATE)
        self.states: dict[str, str | None] = {v: None for v in VEHICLES}
        self.airborne = {v: False for v in VEHICLES}
        self.phase: str | None = None  # the supervisor's formation phase
        self.note = ''
        self.takeoff_taken = False
        self._last_sent: float | None = None

    def _on_diagnostics(self, msg) -> None:
        for status in msg.status:
            if status.name != 'ardrone_emulator':
                continue
            values = {kv.key: kv.value for kv in status.values}
            for v in VEHICLES:
                state = values.get(f'{v}.flight_state')
                if state:
                    self.states[v] = state
                    if state in ('hovering', 'flying'):
                        self.airborne[v] = True

    def _on_safety(self, msg) -> None:
        for status in msg.status:
            if status.name == 'safety_supervisor':
                values = {kv.key: kv.value for kv in status.values}
                self.phase = values.get('formation', self.phase)
                self.note = values.get('formation_note', self.note)
                if self.phase in ('taking_off', 'airborne'):
                    self.takeoff_taken = True

    def _due(self) -> bool:
        import time
        now = time.monotonic()
        if self._last_sent is not None and now - self._last_sent < REPEAT_S:
            return False
        self._last_sent = now
        return True

    def step(self, sim_time_s: float) -> None:
        """Ask for the take-off (again, once a second) until the supervisor takes it."""
        if (not self.takeoff_taken and sim_time_s > 0.0
                and all(s == 'landed' for s in self.states.values()) and self._due()):
            self.takeoff_pub.publish(self._empty())

    def both_airborne(self) -> bool:
        return all(self.airborne.values())

    def both_landed(self) -> bool:
        return all(s == 'landed' for s in self.states.values())

    def land(self, spin, timeout_s: float = LANDING_WAIT_S) -> bool:
        """Land the formation; spin (``spin(seconds)``) until both emulated drones report
        ``landed`` (True) or ``timeout_s`` passes (False)."""
        import time
        self._last_sent = None
        end = time.monotonic() + timeout_s
        while time.monotonic() < end:
            if self._due():
                self.land_pub.publish(self._empty())
            spin(0.1)
            if self.both_landed() and self.phase in (None, 'idle', 'landing'):
                return True
        return False

    def summary(self) -> dict[str, object]:
        return {'airborne': dict(self.airborne), 'final_states': dict(self.states),
                'supervisor': self.note}
