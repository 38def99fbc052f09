"""``ardrone_emulator``: one or two emulated AR.Drone 2.0 on loopback addresses, one simulation.

Each drone of ``drone_ips`` speaks the drone side of the protocol on its own address (UDP 5554
navdata, UDP 5556 AT commands, TCP 5555 PaVE H.264 video; :mod:`collab_uav_emulator.drone` over
:mod:`collab_uav_emulator.wire`, driven by :mod:`collab_uav_emulator.runner`) and
flies the simulated UAV of the same position in ``vehicles``. Every UAV lives in ONE
:class:`~collab_uav_sim.simulation.Simulation` (the load couples them), stepped in real time on the
wall clock. A UAV without an emulated drone gets zero commands.

The node publishes what is not the drone's to say: ground truth ``/sim/<name>/pose``,
``/sim/load/pose``, ``/sim/relative_pose`` (for reports), motion capture ``/mocap/<name>/pose``
(an external system), the scenario's references (``/front/reference``,
``/rear/relative_reference``, stamped with their wall-clock start) and ``/diagnostics``. Stamps are
ROS time (wall clock; no ``/clock``: the over-the-wire graph runs on real time). The vehicle
interface is published by the bridges, not here.

``third_party`` schedules commands the bridges did not send (reliability case #23):
``'<vehicle>:<kind>@<sim time s>[/<hold s>]'``, e.g. ``'rear:takeoff@4.0/1.5'`` or
``'front:emergency@6.0'``; kinds of :data:`~collab_uav_emulator.drone.THIRD_PARTY_KINDS`.
"""
from __future__ import annotations

import ipaddress
import threading
import time
from dataclasses import dataclass

from ardrone_bridge.frames import VehicleLimits
from collab_uav_common.errors import ConfigError
from collab_uav_common.geometry import quaternion_from_rpy
from collab_uav_common.params import param
from collab_uav_common.ros import conversions, qos
from collab_uav_common.ros.entry import run_node
from collab_uav_common.ros.parameters import declare_config
from collab_uav_sim.scenario import load_scenario
from collab_uav_sim.sim_setup import build_simulation
from geometry_msgs.msg import PoseStamped, TwistStamped
from rclpy.clock import Clock, ClockType
from rclpy.node import Node

from collab_uav_emulator.drone import THIRD_PARTY_KINDS, EmulatedDrone, EmulatorDroneConfig
from collab_uav_emulator.errors import EmulatorError
from collab_uav_emulator.faults import FaultConfig
from collab_uav_emulator.runner import EmulatorRunner, TruthRecord
from collab_uav_emulator.wire import EmulatorPorts, EmulatorWire
from collab_uav_sim import sim_messages as sm


@dataclass(frozen=True)
class EmulatorConfig:
    """Parameters of the emulator node."""

    drone_ips: list[str] = param(['127.0.0.2', '127.0.0.3'], 'loopback address of each emulated '
                                 'drone (one or two)', read_only=True)
    vehicles: list[str] = param(['front', 'rear'], 'simulated UAV flown by each address, in the '
                                'same order', read_only=True)
    scenario: str = param('', 'scenario name or file (initial state, sim overrides, references); '
                          'empty: none', read_only=True)
    seed: int = param(-1, "random seed (-1: the scenario's, or 0)", low=-1, high=2 ** 31 - 1,
                      read_only=True)
    sim_config_file: str = param('', 'simulator YAML (empty: the packaged config/sim.yaml)',
                                 read_only=True)
    camera_enabled: bool = param(True, 'render and stream the camera vehicle\'s front camera',
                                 read_only=True)
    camera_vehicle: str = param('rear', 'vehicle that carries the camera', read_only=True)
    camera_rate_hz: float = param(30.0, 'video frame rate', unit='Hz', low=1.0, high=30.0,
                                  read_only=True)
    navdata_loss: float = param(0.0, 'probability of dropping a navdata packet', low=0.0,
                                high=1.0, read_only=True)
    navdata_delay_s: float = param(0.0, 'extra navdata latency', unit='s', low=0.0, high=10.0,
                                   read_only=True)
    navdata_duplicate: float = param(0.0, 'probability of duplicating a navdata packet', low=0.0,
                                     high=1.0, read_only=True)
    navdata_corrupt: float = param(0.0, 'probability of flipping a bit of a navdata packet',
                                   low=0.0, high=1.0, read_only=True)
    at_loss: float = param(0.0, 'probability of losing an AT datagram', low=0.0, high=1.0,
                           read_only=True)
    fault_seed: int = param(0, 'seed of the fault injection', low=0, high=2 ** 31 - 1,
                            read_only=True)
    navdata_port: int = param(5554, 'navdata UDP port', low=1, high=65535, read_only=True)
    video_port: int = param(5555, 'video TCP port', low=1, high=65535, read_only=True)
    at_port: int = param(5556, 'AT command UDP port', low=1, high=65535, read_only=True)
    clock: str = param('wall', 'stamps: wall (ROS time, no /clock: a real-time graph as with real '
                       'drones) or sim (sim time, and /clock is published: a mission graph on '
                       'use_sim_time)', choices=('wall', 'sim'), read_only=True)
    wait_for_controllers: list[str] = param([], 'vehicles whose controller must have sent a '
                                            'cmd_vel (hover counts) before the drones answer '
                                            'navdata triggers and the simulation starts',
                                            read_only=True)
    startup_timeout_s: float = param(60.0, 'start anyway after this wall time', unit='s',
                                     low=0.1, high=600.0, read_only=True)
    duration_s: float = param(0.0, 'the flight\'s sim time (0: unlimited): the simulation stops '
                              'at duration_s + run_on_s', unit='s', low=0.0, high=1e6,
                              read_only=True)
    run_on_s: float = param(0.0, 'keep simulating this long after duration_s (the formation '
                            'landing at the end of an over-the-wire mission)', unit='s', low=0.0,
                            high=600.0, read_only=True)
    start_landed: bool = param(False, 'start both UAVs on the ground even when the scenario '
                               'starts airborne (an over-the-wire mission takes off as a '
                               'formation; docs/bridge.md)', read_only=True)
    diagnostics_period_s: float = param(1.0, 'diagnostics period', unit='s', low=0.05,
                                        high=60.0)
    third_party: list[str] = param([], "commands no bridge sent (case #23): "
                                   "'<vehicle>:<kind>@<sim time s>[/<hold s>]', kind takeoff, "
                                   "land, emergency or config", read_only=True)

    def __post_init__(self) -> None:
        if not 1 <= len(self.drone_ips) <= 2:
            raise ConfigError('one or two addresses', key='drone_ips')
        if len(self.vehicles) < len(self.drone_ips):
            raise ConfigError('one vehicle per address', key='vehicles')
        for ip in self.drone_ips:
            try:
                loopback = ipaddress.IPv4Address(ip).is_loopback
            except ValueError:
                raise ConfigError(f'{ip!r} is not an IPv4 address', key='drone_ips') from None
            if not loopback:
                raise ConfigError(f'{ip} is not a loopback address: the emulator only serves '
                                  '127.0.0.x', key='drone_ips')
        if len(set(self.drone_ips)) != len(self.drone_ips):
            raise ConfigError('two drones cannot share an address', key='drone_ips')
        self.third_party_schedule()

    def third_party_schedule(self) -> list[tuple[float, str, str, float]]:
        """``third_party`` parsed: ``[(sim time s, vehicle, kind, hold s)]`` in time order."""
        out = []
        for entry in self.third_party:
            try:
                who, rest = entry.split(':', 1)
                kind, when = rest.split('@', 1)
                at, _, hold = when.partition('/')
                item = (float(at), who.strip(), kind.strip(), float(hold) if hold else 0.0)
            except ValueError:
                raise ConfigError(f'{entry!r} is not <vehicle>:<kind>@<t>[/<hold>]',
                                  key='third_party') from None
            if item[2] not in THIRD_PARTY_KINDS or not item[0] >= 0.0 or not (
                    0.0 <= item[3] <= 60.0) or item[1] not in self.vehicles[:len(self.drone_ips)]:
                raise ConfigError(f'{entry!r}: kind one of {", ".join(THIRD_PARTY_KINDS)}, '
                                  'an emulated vehicle, t >= 0 and hold in [0, 60] s',
                                  key='third_party')
            out.append(item)
        return sorted(out)


def landed_scenario(scenario):
    """``scenario`` started on the ground, taking off to its initial height (None stays None)."""
    if scenario is None or not scenario.initial_airborne:
        return scenario
    import dataclasses
    overrides = dict(scenario.sim_overrides)
    vehicle = dict(overrides.get('vehicle', {}))
    vehicle.setdefault('takeoff_altitude', scenario.initial_height_m)
    overrides['vehicle'] = vehicle
    return dataclasses.replace(scenario, initial_airborne=False, sim_overrides=overrides)


def scenario_json(scenario, seed: int, duration_s: float, control_period_s: float) -> str:
    """``/sim/scenario`` of an emulated run: the simulator node's keys, mode ``realtime``."""
    import json
    sc = scenario
    info = {'name': sc.name if sc else None, 'description': sc.description if sc else '',
            'paper': sc.paper if sc else {}, 'seed': seed,
            'duration_s': duration_s or (sc.duration_s if sc else 0.0), 'mode': 'realtime',
            'front_state': sc.front_state if sc else None,
            'relative_state': sc.relative_state if sc else None,
            'relative_reference_m': list(sc.relative_reference_m) if sc else None,
            'control_period_s': control_period_s, 'over_wire': True}
    return json.dumps(info, sort_keys=True)


#: clock wall: a sample stamped this much older than now means the simulation fell behind [s]
WALL_SLIP_S = 0.05


class EmulatorNode(Node):
    """Thin adapter: :class:`EmulatorRunner` → truth, mocap, references and diagnostics."""

    def __init__(self, **kwargs):
        super().__init__('ardrone_emulator', **kwargs)
        self.config = declare_config(self, EmulatorConfig)
        c = self.config
        self.scenario = load_scenario(c.scenario) if c.scenario else None
        seed = c.seed if c.seed >= 0 else (self.scenario.seed if self.scenario else 0)
        self.sim, self.sim_config = build_simulation(
            landed_scenario(self.scenario) if c.start_landed else self.scenario,
            c.sim_config_file, seed)
        names = list(self.sim.names)
        vehicles = list(c.vehicles[:len(c.drone_ips)])
        for name in vehicles:
            if name not in names:
                raise ConfigError(f'{name!r} is not a simulated UAV ({", ".join(names)})',
                                  key='vehicles')
        veh = self.sim_config.vehicle
        sim_limits = VehicleLimits(veh.euler_angle_max, veh.control_vz_max, veh.control_yaw)
        drones = []
        for k, (ip, name) in enumerate(zip(c.drone_ips, vehicles)):
            drones.append(EmulatedDrone(EmulatorDroneConfig(
                name=name, ip=ip, sim_limits=sim_limits,
                navdata_faults=FaultConfig(c.navdata_loss, c.navdata_delay_s, c.navdata_duplicate,
                                           c.navdata_corrupt, c.fault_seed * 16 + 2 * k),
                at_faults=FaultConfig(loss=c.at_loss, seed=c.fault_seed * 16 + 2 * k + 1))))
        try:
            wire = EmulatorWire(drones, EmulatorPorts(c.navdata_port, c.video_port, c.at_port))
        except EmulatorError as err:
            raise ConfigError(str(err), key='drone_ips') from None
        camera = None
        if c.camera_enabled and c.camera_vehicle in vehicles:
            from collab_uav_sim.camera_render import CameraRenderer
            camera = (c.camera_vehicle, CameraRenderer.from_config(), c.camera_rate_hz, seed)
        self.truth_pubs = {n: self.create_publisher(PoseStamped, f'/sim/{n}/pose', qos.STATE)
                           for n in names}
        self.mocap_pubs = {n: self.create_publisher(PoseStamped, f'/mocap/{n}/pose',
                                                    qos.SENSOR_OUT) for n in names}
        self.load_pub = self.create_publisher(PoseStamped, '/sim/load/pose', qos.STATE)
        self.relative_pub = self.create_publisher(PoseStamped, '/sim/relative_pose', qos.STATE)
        self.reference_pub = self.create_publisher(PoseStamped, '/front/reference', qos.COMMAND)
        self.relative_reference_pub = self.create_publisher(PoseStamped,
                                                            '/rear/relative_reference',
                                                            qos.COMMAND)
        self.diag_pub = self.create_publisher(conversions.DiagnosticArray, '/diagnostics',
                                              qos.STATE)
        # What the simulator says about its scenario (latched), so reports of over-the-wire
        # runs name it and compare with the paper.
        from std_msgs.msg import String
        self.scenario_pub = self.create_publisher(String, '/sim/scenario', qos.LATCHED)
        self.scenario_pub.publish(String(data=scenario_json(
            self.scenario, seed, c.duration_s, self.sim_config.physics.control_period)))
        self.steady = Clock(clock_type=ClockType.STEADY_TIME)
        self.clock_pub = None
        if c.clock == 'sim':
            from rosgraph_msgs.msg import Clock as ClockMsg
            self._clock_msg = ClockMsg
            self.clock_pub = self.create_publisher(ClockMsg, '/clock', qos.CLOCK)
        self._created = time.monotonic()
        self._ready = threading.Event()
        self._controllers_seen = not c.wait_for_controllers
        # A publisher in the graph is not a controller that commands: a controller node creates
        # its cmd_vel publisher first and then designs its gains, which took 2 s on a loaded
        # machine. The simulation started in between and the bridge's 2 s land watchdog landed
        # the rear drone. So wait for a first message (the hover of a controller without its
        # inputs counts: the bridges only need fresh commands).
        self._commanded: set[str] = set()
        self._command_subs = [
            self.create_subscription(TwistStamped, f'/{v}/cmd_vel',
                                     lambda _msg, v=v: self._commanded.add(v), qos.COMMAND)
            for v in c.wait_for_controllers]
        wire.answer_triggers = self._controllers_seen
        self.runner = EmulatorRunner(self.sim, drones, wire, on_step=self._on_step,
                                     on_sample=self._on_sample, camera=camera,
                                     start_condition=self._ready.is_set, on_idle=self._on_idle)
        self._third_party = c.third_party_schedule()
        self._sent_refs: list[tuple[float, PoseStamped, object]] = []  # (t_s, msg, publisher)
        self._published_refs = 0
        self._published_rel_refs = 0
        self._done = False
        self._epoch_s: float | None = None
        self.runner.start()
        self.create_timer(0.05, self._check_start, clock=self.steady)
        if self.clock_pub is not None:
            self.create_timer(0.01, self._publish_clock, clock=self.steady)
        self.create_timer(0.02, self._publish_references, clock=self.steady)
        self.create_timer(c.diagnostics_period_s, self._publish_diagnostics, clock=self.steady)
        self.get_logger().info(
            'emulating ' + ', '.join(f'{n} at {ip}' for ip, n in zip(c.drone_ips, vehicles)) +
            f' (one simulation of {", ".join(names)}; seed {seed}; scenario '
            f'{self.scenario.name if self.scenario else "(none)"})')

    def _check_start(self) -> None:
        """Start when the controllers are in the graph and every drone finished its handshake."""
        if self._ready.is_set():
            return
        c = self.config
        late = time.monotonic() - self._created > c.startup_timeout_s
        if not self._controllers_seen:
            if self._commanded >= set(c.wait_for_controllers) or late:
                self._controllers_seen = True
                self.runner.wire.answer_triggers = True
                for sub in self._command_subs:
                    self.destroy_subscription(sub)
                self._command_subs = []
            return
        with self.runner.lock:
            configured = all(d.navdata_demo is not None and not d.command_ack
                             for d in self.runner.drones)
        if configured or late or not c.wait_for_controllers:
            self._ready.set()
            self.get_logger().info('simulation started' + (' (start-up timeout)' if late else ''))

    def _on_idle(self) -> None:
        """Before the start: the initial motion capture (and /clock 0), so controllers that are
        up already command (and the bridges' command watchdogs see fresh commands)."""
        if not self.context.ok():
            return
        truth = self.sim.truth()
        for i, name in enumerate(self.sim.names):
            self.mocap_pubs[name].publish(sm.pose_msg(self.stamp_s(0.0), 'map',
                                                      truth.uav_position[i],
                                                      truth.uav_quaternion[i]))

    def _publish_clock(self) -> None:
        self.clock_pub.publish(self._clock_msg(
            clock=conversions.seconds_to_stamp(self.runner.sim_now())))

    def stamp_s(self, sim_time: float, current: bool = False) -> float:
        """Header stamp of sim time ``sim_time``: itself (clock sim) or its wall-clock time;
        ``current``: ``sim_time`` is the simulation's present (truth, a sensor sample)."""
        if self.config.clock == 'sim':
            return sim_time
        if self.runner.t0 is None:
            return self.get_clock().now().nanoseconds * 1e-9
        ros_now = self.get_clock().now().nanoseconds * 1e-9
        if self._epoch_s is None:
            self._epoch_s = ros_now - (time.monotonic() - self.runner.t0)
        elif current and ros_now - (self._epoch_s + sim_time) > WALL_SLIP_S:
            # The simulation fell behind the wall clock (a loaded machine): the emulated world
            # runs slow, it is not stale; re-anchor so its stamps stay current, and monotonic.
            self._epoch_s = ros_now - sim_time
        return self._epoch_s + sim_time

    # ------------------------------------------------------------------ simulator thread
    def _on_step(self, record: TruthRecord) -> None:
        try:
            self._publish_truth(record)
        except Exception:  # noqa: BLE001 - shutting down: the context went away under the thread
            if self.context.ok():
                raise

    def _inject_due(self, sim_time: float) -> None:
        """Scheduled third-party commands (case #23), on the drones' steady clock."""
        while self._third_party and self._third_party[0][0] <= sim_time:
            at, vehicle, kind, hold = self._third_party.pop(0)
            drone = self.runner.by_name[vehicle]
            with self.runner.lock:
                drone.inject_third_party(kind, time.monotonic(), hold)
            self.get_logger().warning(f'third party: {kind} sent to {vehicle} at sim '
                                      f'{sim_time:.3f} s (scheduled {at:.3f} s, hold {hold} s)')

    def _publish_truth(self, record: TruthRecord) -> None:
        c = self.config
        self._inject_due(record.time)
        if c.duration_s and record.time >= c.duration_s + c.run_on_s and not self._done:
            self._done = True
            self.get_logger().info(f'duration {c.duration_s} s (+ {c.run_on_s} s run-on) '
                                   'reached: simulation stops')
            self.runner._stop.set()
        t = self.stamp_s(record.time, current=True)
        truth = record.truth
        for i, name in enumerate(self.sim.names):
            self.truth_pubs[name].publish(sm.pose_msg(t, 'map', truth.uav_position[i],
                                                      truth.uav_quaternion[i]))
        self.load_pub.publish(sm.pose_msg(t, 'map', truth.load_position, truth.load_quaternion))
        if truth.relative_position is not None:
            self.relative_pub.publish(sm.pose_msg(
                t, 'rear/base_link', truth.relative_position,
                quaternion_from_rpy(0.0, 0.0, float(truth.relative_yaw))))

    def _on_sample(self, sample) -> None:
        if sample.sensor != 'mocap':
            return
        try:
            self.mocap_pubs[sample.uav].publish(sm.pose_msg(
                self.stamp_s(sample.stamp, current=True), 'map', sample.data['position'],
                sample.data['orientation']))
        except Exception:  # noqa: BLE001 - see _on_step
            if self.context.ok():
                raise

    # ------------------------------------------------------------------ timers
    def _publish_references(self) -> None:
        if self.scenario is None:
            return
        horizon = self.runner.sim_now() + self.sim_config.physics.control_period
        refs = self.scenario.references
        while self._published_refs < len(refs) and refs[self._published_refs].t_s <= horizon:
            ref = refs[self._published_refs]
            msg = sm.pose_msg(self.stamp_s(ref.t_s), 'map', ref.position_m,
                              quaternion_from_rpy(0, 0, ref.yaw_rad))
            self._sent_refs.append((ref.t_s, msg, self.reference_pub))
            self.reference_pub.publish(msg)
            self._published_refs += 1
        rel = self.scenario.relative_references
        while self._published_rel_refs < len(rel) and rel[self._published_rel_refs].t_s <= \
                horizon:
            ref = rel[self._published_rel_refs]
            msg = sm.pose_msg(self.stamp_s(ref.t_s), 'rear/base_link', ref.position_m,
                              (0.0, 0.0, 0.0, 1.0))
            self._sent_refs.append((ref.t_s, msg, self.relative_reference_pub))
            self.relative_reference_pub.publish(msg)
            self._published_rel_refs += 1

    def _publish_diagnostics(self) -> None:
        runner = self.runner
        values: dict[str, object] = {'sim_time_s': f'{self.sim.time:.3f}', 'steps': runner.steps,
                                     'late_steps': runner.late_steps}
        for drone in runner.drones:
            n = drone.config.name
            with runner.lock:
                for key, value in drone.counts.items():
                    values[f'{n}.{key}'] = value
                values[f'{n}.client'] = drone.client
                values[f'{n}.navdata_mode'] = {None: 'bootstrap', True: 'demo',
                                               False: 'full'}[drone.navdata_demo]
                values[f'{n}.flight_state'] = drone.flight_state
                values[f'{n}.com_lost'] = drone.com_lost
        if runner.wire is not None:
            values['video_bytes_dropped'] = runner.wire.video_bytes_dropped
        self.diag_pub.publish(conversions.diagnostic_array(
            self.get_clock().now().to_msg(),
            [('ardrone_emulator', conversions.OK, 'running', values)]))
        for msg, pub in self.references_to_resend(self.runner.sim_now()):
            pub.publish(msg)

    def references_to_resend(self, sim_now: float) -> list[tuple[PoseStamped, object]]:
        """What late joiners (controllers started after the emulator) get again: per topic, the
        reference in force at ``sim_now`` and the ones pending after it, in time order.

        Never an older one: the scenario's first reference is stamped 0 ("at once"), so sent
        again after the step it would put the front reference back for a period.
        """
        out = []
        for pub in (self.reference_pub, self.relative_reference_pub):
            sent = [(t, msg) for t, msg, p in self._sent_refs if p is pub]
            in_force = [i for i, (t, _) in enumerate(sent) if t <= sim_now + 1e-9]
            first = in_force[-1] if in_force else 0
            out += [(msg, pub) for _, msg in sent[first:]]
        return out

    def destroy_node(self):
        runner = getattr(self, 'runner', None)
        if runner is not None:
            runner.stop()
        return super().destroy_node()


def main(args: list[str] | None = None) -> int:
    return run_node(EmulatorNode, args)


if __name__ == '__main__':
    raise SystemExit(main())
