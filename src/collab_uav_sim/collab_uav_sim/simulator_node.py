"""The simulator node: two AR.Drones and the load, their sensors, motion capture and ``/clock``.

It offers each vehicle's interface of DESIGN.md in its namespace (``front``, ``rear``), publishes
motion capture (``/mocap/<name>/pose``), ground truth (``/sim/<name>/pose``, ``/sim/load/pose``,
``/sim/relative_pose``) and ``/clock``, and plays a scenario's references at their exact sim times.

Lockstep mode (default): the simulator publishes the state of period k, then advances to k+1 only
when every vehicle in ``lockstep_vehicles`` has sent a ``cmd_vel`` stamped with period k's time. If
one does not within ``command_timeout_s`` (wall clock), its command stream counts as lost (its
controller crashed or hung): as the AR.Drone bridge would, the simulator flies that vehicle's last
command until 0.25 s of sim time after it, then hovers it, counts and reports it, and no longer
waits for it, so the rest of the formation flies on at the lockstep's speed; the vehicle rejoins the
lockstep with its first command for a current period. A period's outputs are re-sent every
``resend_period_s`` while waiting, so a lost message during discovery cannot stall the run. With
``camera_ack_topic`` set (camera missions in lockstep), a period also waits until the camera
pipeline has acknowledged every frame already published (it returns each frame's header once its fix
is out or the frame is rejected): the fixes then reach the relative estimator within a period of sim
time however slow the machine, instead of queueing behind a lockstep that outruns the camera node
(docs/decisions.md, "The camera-synchronous lockstep"). A pipeline silent for
``camera_ack_timeout_s`` is not waited for again until it answers. The protocol is the pure state
machine :mod:`collab_uav_sim.lockstep`; this node feeds it commands, acknowledgements, its
publications and a 20 ms steady-clock tick, and does what it decides (start, re-send, advance).
Real-time mode steps on the wall clock with the latest commands. A run is a pure function of the
scenario and the seed. ``/sim/status`` (latched) says ``waiting``, ``running`` once the first
period is out (lockstep) or the first tick stepped (real time), and ``complete`` at the end; with
``hold_at_end`` the simulator then keeps re-publishing the final state (clock, motion capture,
ground truth frozen at the end time) every control period of wall time, so a graph started by
hand does not go quiet.

Faults: the scenario's ``faults:`` (collab_uav_sim.faults) are applied at exact sim times: camera
frames dropped or rendered with the target displaced, sensor samples dropped or corrupted before
publication, a vehicle's commands replaced as its link would (last command for the bridge
watchdog's 0.25 s, then hover). Active faults are listed in ``/diagnostics`` (value
``active_faults``, level WARN), published at once when the set changes.
"""
from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
from geometry_msgs.msg import PoseStamped, TwistStamped
from rclpy.clock import Clock, ClockType
from rclpy.duration import Duration
from rclpy.node import Node
from rosgraph_msgs.msg import Clock as ClockMsg
from sensor_msgs.msg import BatteryState, CameraInfo, Image, Imu, Range
from std_msgs.msg import Empty, Header, String

from collab_uav_common.errors import ConfigError
from collab_uav_common.geometry import quaternion_from_rpy
from collab_uav_common.params import param
from collab_uav_common.ros import conversions, qos
from collab_uav_common.ros.entry import run_node
from collab_uav_common.ros.parameters import declare_config
from collab_uav_sim import sim_messages as sm
from collab_uav_sim.faults import COMMAND_WATCHDOG_S, FaultSchedule
from collab_uav_sim.lockstep import (ADVANCE, CAMERA_BACK, CAMERA_TIMEOUT, COMMAND_BACK,
                                     COMMAND_LOST, RESEND, START, Decision, Lockstep,
                                     LockstepConfig)
from collab_uav_sim.scenario import Scenario, load_scenario
from collab_uav_sim.sim_setup import build_simulation

@dataclass(frozen=True)
class SimulatorConfig:
    """Parameters of the simulator node (config/simulator.yaml)."""

    scenario: str = param('', 'scenario name (config/scenarios/) or file; its references are '
                          'played at exact sim times; empty: none', read_only=True)
    seed: int = param(-1, "random seed (-1: the scenario's seed, or 0)", low=-1,
                      high=2 ** 31 - 1, read_only=True)
    mode: str = param('lockstep', 'lockstep (deterministic, as fast as the graph) or realtime',
                      choices=('lockstep', 'realtime'), read_only=True)
    sim_config_file: str = param('', 'simulator YAML (empty: the packaged config/sim.yaml)',
                                 read_only=True)
    lockstep_vehicles: list[str] = param(['front', 'rear'], 'vehicles whose cmd_vel each '
                                         'lockstep period waits for', read_only=True)
    command_timeout_s: float = param(2.0, 'lockstep: a vehicle whose cmd_vel has not come after '
                                     'this wall time has lost its command stream (the bridge\'s '
                                     'watchdog hovers it; the lockstep stops waiting for it)',
                                     unit='s', low=0.01, high=60.0)
    startup_timeout_s: float = param(30.0, 'lockstep: wall time allowed for the controllers to '
                                     'appear before the first period', unit='s', low=0.1,
                                     high=600.0)
    resend_period_s: float = param(0.25, 'lockstep: re-send a period\'s outputs after this wall '
                                   'time without all commands', unit='s', low=0.01, high=10.0)
    realtime_factor: float = param(1.0, 'realtime mode: sim seconds per wall second', low=0.01,
                                   high=100.0)
    duration_s: float = param(0.0, 'stop advancing at this sim time (0: the scenario\'s '
                              'duration, or never)', unit='s', low=0.0, high=1e6)
    camera_enabled: bool = param(False, 'render and publish the rear UAV front camera',
                                 read_only=True)
    camera_vehicle: str = param('rear', 'vehicle that carries the camera', read_only=True)
    camera_rate_hz: float = param(30.0, 'camera frame rate', unit='Hz', low=1.0, high=120.0,
                                  read_only=True)
    camera_latency_s: float = param(0.0, 'delay from exposure to publication of a frame '
                                    '(stamps keep the exposure time)', unit='s', low=0.0,
                                    high=1.0, read_only=True)
    camera_hd: bool = param(False, 'render 1280x720 instead of 640x360', read_only=True)
    camera_ack_topic: str = param(
        '', 'lockstep: the topic (std_msgs/Header) on which the camera pipeline returns the '
        'header of each frame it is done with; a period then also waits until the frames '
        'already published are acknowledged, so their fixes reach the estimator within a period '
        'whatever the load of the machine. Empty: frames are not waited for', read_only=True)
    camera_ack_timeout_s: float = param(2.0, 'lockstep: a camera pipeline that has not '
                                        'acknowledged a frame after this wall time is not '
                                        'waited for again until it acknowledges one', unit='s',
                                        low=0.01, high=60.0)
    publish_sensors: bool = param(True, 'publish imu, velocity, sonar_height, battery',
                                  read_only=True)
    diagnostics_period_s: float = param(1.0, 'diagnostics period (wall)', unit='s', low=0.05,
                                        high=60.0)
    wait_for_recorder: str = param('', 'lockstep: before the first period, wait until the node '
                                   'of this name (a bag recorder) subscribes to the topics of '
                                   'the run, so the bag holds them from t = 0', read_only=True)
    wait_for_nodes: list[str] = param(
        [], 'lockstep: before the first period, also wait until each of these nodes subscribes '
        "to every vehicle's motion capture (an observer that must see the flight from t = 0, "
        "e.g. a test's wall-clock watcher)", read_only=True)
    hold_at_end: bool = param(
        True, 'at the end of the scenario, keep re-publishing the final state (clock, motion '
        'capture, ground truth frozen at the end time) every control period of wall time until '
        'stopped, so a graph started by hand stays inspectable; collab-uav mission sets false',
        read_only=True)


#: At the end of a run, wait at most this long (wall) for the readers to acknowledge [s].
FINAL_DELIVERY_S = 5.0


class SimulatorNode(Node):
    """Thin adapter around :class:`collab_uav_sim.simulation.Simulation`."""

    def __init__(self, **kwargs):
        super().__init__('simulator', **kwargs)
        self.config = declare_config(self, SimulatorConfig)
        c = self.config
        self.scenario: Scenario | None = load_scenario(c.scenario) if c.scenario else None
        seed = c.seed if c.seed >= 0 else (self.scenario.seed if self.scenario else 0)
        self.sim, self.sim_config = build_simulation(self.scenario, c.sim_config_file, seed)
        self.names = list(self.sim.names)
        # The scenario's fault injections (collab_uav_sim.faults), applied at exact sim times.
        self.faults = (FaultSchedule.from_scenario(self.scenario, self.names, seed)
                       if self.scenario is not None else FaultSchedule(()))
        self._active_faults: tuple[str, ...] = ()
        self.ts = self.sim_config.physics.control_period
        self.duration_s = c.duration_s or (self.scenario.duration_s if self.scenario else 0.0)
        self.steady = Clock(clock_type=ClockType.STEADY_TIME)

        # --- interfaces -----------------------------------------------------------------------
        self.clock_pub = self.create_publisher(ClockMsg, '/clock', qos.CLOCK)
        self.pubs: dict[str, dict[str, object]] = {}
        self.commands: dict[str, np.ndarray] = {n: np.zeros(4) for n in self.names}
        for name in self.names:
            p = {
                'mocap': self.create_publisher(PoseStamped, f'/mocap/{name}/pose', qos.SENSOR_OUT),
                'truth': self.create_publisher(PoseStamped, f'/sim/{name}/pose', qos.STATE),
                'flight_state': self.create_publisher(String, f'/{name}/flight_state',
                                                      qos.LATCHED),
            }
            if c.publish_sensors:
                p['imu'] = self.create_publisher(Imu, f'/{name}/imu', qos.SENSOR_OUT)
                p['velocity'] = self.create_publisher(TwistStamped, f'/{name}/velocity',
                                                      qos.SENSOR_OUT)
                p['sonar_height'] = self.create_publisher(Range, f'/{name}/sonar_height',
                                                          qos.SENSOR_OUT)
                p['battery'] = self.create_publisher(BatteryState, f'/{name}/battery',
                                                     qos.SENSOR_OUT)
            self.pubs[name] = p
            self.create_subscription(TwistStamped, f'/{name}/cmd_vel',
                                     lambda m, n=name: self._on_cmd(n, m), qos.COMMAND)
            for action in ('takeoff', 'land', 'reset'):
                self.create_subscription(Empty, f'/{name}/{action}',
                                         lambda _m, n=name, a=action: self._on_action(n, a),
                                         qos.COMMAND)
        self.load_pub = self.create_publisher(PoseStamped, '/sim/load/pose', qos.STATE)
        self.relative_pub = self.create_publisher(PoseStamped, '/sim/relative_pose', qos.STATE)
        self.reference_pub = self.create_publisher(PoseStamped, '/front/reference', qos.COMMAND)
        self.relative_reference_pub = self.create_publisher(PoseStamped,
                                                            '/rear/relative_reference',
                                                            qos.COMMAND)
        self.diag_pub = self.create_publisher(conversions.DiagnosticArray, '/diagnostics',
                                              qos.STATE)
        # What this run is, for reports computed from the bag alone.
        self.scenario_pub = self.create_publisher(String, '/sim/scenario', qos.LATCHED)
        self.scenario_pub.publish(String(data=self._scenario_json(seed)))
        # Where the run is (waiting, running, complete), latched: a process that joins late, or
        # whose /clock subscription matched only after a short run ended, still learns the end.
        self.status_pub = self.create_publisher(String, '/sim/status', qos.LATCHED)
        self.status = ''
        self._set_status('waiting')
        self._published_refs = 0
        self._published_rel_refs = 0
        self._sent_refs: list[tuple[PoseStamped, object]] = []
        self.camera = None
        if c.camera_enabled:
            self._setup_camera()
        # Camera-synchronous lockstep: periods also wait for the camera pipeline's
        # acknowledgements of the frames published.
        self.camera_sync = bool(c.camera_ack_topic) and c.camera_enabled and c.mode == 'lockstep'
        if self.camera_sync:
            self.create_subscription(Header, c.camera_ack_topic, self._on_frame_done, qos.STATE)

        # --- state of the run -------------------------------------------------------------------
        # The lockstep protocol (collab_uav_sim.lockstep); in real time only its counters are read.
        self.lockstep = Lockstep(LockstepConfig(
            vehicles=tuple(c.lockstep_vehicles), period_s=self.ts,
            command_timeout_s=c.command_timeout_s, startup_timeout_s=c.startup_timeout_s,
            resend_period_s=c.resend_period_s, camera_sync=self.camera_sync,
            camera_ack_timeout_s=c.camera_ack_timeout_s), self.names, time.monotonic())
        self.step_count = 0
        self.last_flight_states: dict[str, str] = {}
        self.done = False
        self._hold_timer = None
        self.held_publications = 0
        self._truth = self.sim.truth()
        self._prev_truth = self._truth
        # Period 0 has no sensor samples yet (they come with steps): motion capture starts from
        # the initial truth, so the controllers can act on the first period.
        from collab_uav_sim.sensors import SensorSample
        self._last_mocap = {
            name: SensorSample('mocap', name, self.sim.time, {
                'position': self._truth.uav_position[i],
                'orientation': self._truth.uav_quaternion[i]})
            for i, name in enumerate(self.names)}
        self._wall_start = time.monotonic()
        self.create_timer(0.02 if c.mode == 'lockstep' else self.ts / c.realtime_factor,
                          self._tick, clock=self.steady)
        self.create_timer(c.diagnostics_period_s, self._publish_diagnostics, clock=self.steady)
        self.get_logger().info(
            f'simulator: {len(self.names)} UAVs ({", ".join(self.names)}), mode {c.mode}, seed '
            f'{seed}, scenario {self.scenario.name if self.scenario else "(none)"}, '
            f'duration {self.duration_s or "unlimited"} s')

    def _scenario_json(self, seed: int) -> str:
        import json
        sc = self.scenario
        info = {'name': sc.name if sc else None, 'description': sc.description if sc else '',
                'paper': sc.paper if sc else {}, 'seed': seed, 'duration_s': self.duration_s,
                'mode': self.config.mode, 'front_state': sc.front_state if sc else None,
                'relative_state': sc.relative_state if sc else None,
                'relative_reference_m': list(sc.relative_reference_m) if sc else None,
                'control_period_s': self.ts}
        return json.dumps(info, sort_keys=True)

    # ------------------------------------------------------------------------------ inputs
    def _on_cmd(self, name: str, msg: TwistStamped) -> None:
        command = conversions.twist_command(msg)
        if not np.all(np.isfinite(command)):
            command = np.zeros(4)  # the AR.Drone bridge does the same: non-finite → hover
        command = np.clip(command, -1.0, 1.0)
        if self.config.mode == 'realtime':
            self.commands[name] = command
            return
        if self.done:
            return
        self._do(self.lockstep.on_command(name, conversions.stamp_to_ns(msg.header.stamp),
                                          command))

    def _on_frame_done(self, header: Header) -> None:
        if not self.done:
            self._do(self.lockstep.on_frame_done(conversions.stamp_to_ns(header.stamp)))

    def _on_action(self, name: str, action: str) -> None:
        getattr(self.sim, action)(name)
        self.get_logger().info(f'{name}: {action}')

    # ------------------------------------------------------------------------------ stepping
    def _tick(self) -> None:
        if self.done:
            return
        if self.config.mode == 'realtime':
            self._set_status('running')
            self._advance(dict(self.commands))
            return
        self._do(self.lockstep.tick(time.monotonic(), self._controllers_ready))

    def _do(self, decision: Decision) -> None:
        """Log the lockstep's events, then carry out its decision."""
        log = self.get_logger()
        for e in decision.events:
            if e.kind == COMMAND_LOST:
                log.warning(
                    f'{e.vehicle}: no cmd_vel for t={self.sim.time:.3f} s within {e.timeout_s} s: '
                    f'its command stream is lost; its last command flies until '
                    f'{COMMAND_WATCHDOG_S} s after it, then it hovers (bridge watchdog); the '
                    f'lockstep no longer waits for it')
            elif e.kind == COMMAND_BACK:
                log.info(f'{e.vehicle}: cmd_vel is back at t={self.sim.time:.3f} s: in lockstep '
                         f'again')
            elif e.kind == CAMERA_TIMEOUT:
                log.warning(
                    f'camera pipeline: no acknowledgement of the frame stamped '
                    f'{e.frame_ns * 1e-9:.3f} s within {e.timeout_s} s; the lockstep goes on '
                    f'without waiting for frames until it answers again')
            elif e.kind == CAMERA_BACK:
                log.info(f'camera pipeline answers again at t={self.sim.time:.3f} s: frames in '
                         f'lockstep again')
        if decision.action == START:
            self._set_status('running')
            self.scenario_pub.publish(String(data=self._scenario_json(self.sim.seed)))
            self._publish_period()
        elif decision.action == RESEND:
            self._publish_period(resend=True)
        elif decision.action == ADVANCE:
            self._advance(dict(decision.commands))

    def _set_status(self, status: str) -> None:
        if status != self.status:
            self.status = status
            self.status_pub.publish(String(data=status))

    def _controllers_ready(self) -> bool:
        for name in self.config.lockstep_vehicles:
            if self.count_publishers(f'/{name}/cmd_vel') == 0:
                return False
        if self.camera_sync and self.count_publishers(self.config.camera_ack_topic) == 0:
            return False
        for observer in self.config.wait_for_nodes:
            for name in self.names:
                nodes = {i.node_name for i in
                         self.get_subscriptions_info_by_topic(f'/mocap/{name}/pose')}
                if observer not in nodes:
                    return False
        recorder = self.config.wait_for_recorder
        if recorder:
            topics = ['/clock', '/sim/relative_pose', '/front/reference', '/sim/scenario',
                      '/rear/relative_reference'] + [f'/mocap/{n}/pose' for n in self.names] + [
                f'/{n}/cmd_vel' for n in self.config.lockstep_vehicles]
            for topic in topics:
                nodes = {i.node_name for i in self.get_subscriptions_info_by_topic(topic)}
                if recorder not in nodes:
                    return False
        return True

    def _advance(self, commands: dict[str, np.ndarray]) -> None:
        if self.done:
            return
        if self.duration_s and self.sim.time >= self.duration_s - 1e-9:
            self._finish()
            return
        for name, command in commands.items():
            self.commands[name] = np.asarray(command, dtype=float)
        # What reaches each vehicle over its link (a command_loss fault drops commands).
        applied = ({n: self.faults.command(n, self.sim.time, c) for n, c in self.commands.items()}
                   if self.faults else self.commands)
        self._prev_truth = self._truth
        result = self.sim.step(applied)
        self._truth = result.truth
        self.step_count += 1
        if self.faults:
            active = tuple(f.label() for f in self.faults.active(self.sim.time))
            if active != self._active_faults:
                started = sorted(set(active) - set(self._active_faults))
                ended = sorted(set(self._active_faults) - set(active))
                self._active_faults = active
                self.get_logger().info(f't={self.sim.time:.3f} s: fault start {started}, '
                                       f'end {ended}')
                self._publish_diagnostics()
        if self.config.publish_sensors:
            samples = self.faults.apply(result.samples) if self.faults else result.samples
            self._publish_samples(samples)
        if self.camera is not None:
            self._publish_camera_frames()
        self._publish_period()
        if self.duration_s and self.sim.time >= self.duration_s - 1e-9:
            self._finish()

    def _finish(self) -> None:
        self.done = True
        # The end is announced once every reliable reader (the bag recorder above all) holds
        # what was published: a mission stops the graph on 'complete', and a recorder starved of
        # CPU can be periods behind. Bounded, so a reader that never acknowledges cannot hold it.
        deadline = time.monotonic() + FINAL_DELIVERY_S
        unacked = []
        for pub in self.publishers:
            left = deadline - time.monotonic()
            if not pub.wait_for_all_acked(Duration(nanoseconds=max(int(left * 1e9), 0))):
                unacked.append(pub.topic_name)
        if unacked:
            self.get_logger().warning(f'not every reader acknowledged the last messages within '
                                      f'{FINAL_DELIVERY_S} s: {", ".join(sorted(unacked))}')
        self._set_status('complete')
        wall = time.monotonic() - self._wall_start
        self.get_logger().info(
            f'scenario complete at t={self.sim.time:.3f} s after {self.step_count} periods, '
            f'{wall:.1f} s wall ({self.sim.time / max(wall, 1e-9):.1f}x real time); command '
            f'timeouts {self.lockstep.command_timeouts}, resends {self.lockstep.resends}')
        if self.config.hold_at_end:
            # A graph started by hand keeps a state to inspect: its controllers answer each
            # re-sent period with a command, which is no longer flown.
            self._hold_timer = self.create_timer(self.ts, self._publish_held, clock=self.steady)
            self.get_logger().info(
                f'holding the final state: /clock, motion capture and ground truth stay at '
                f't={self.sim.time:.3f} s, re-published every {self.ts} s (wall) until stopped '
                f'(hold_at_end:=false ends quiet)')
        self._publish_diagnostics()

    def _publish_held(self) -> None:
        """Re-publish the final period: /clock, ground truth and motion capture at the end time."""
        t = self.sim.time
        self.clock_pub.publish(ClockMsg(clock=conversions.seconds_to_stamp(t)))
        truth = self._truth
        for i, name in enumerate(self.names):
            self.pubs[name]['truth'].publish(sm.pose_msg(t, 'map', truth.uav_position[i],
                                                         truth.uav_quaternion[i]))
        self.load_pub.publish(sm.pose_msg(t, 'map', truth.load_position, truth.load_quaternion))
        if truth.relative_position is not None:
            self.relative_pub.publish(sm.pose_msg(
                t, 'rear/base_link', truth.relative_position,
                quaternion_from_rpy(0.0, 0.0, float(truth.relative_yaw))))
        for sample in self._last_mocap.values():
            self._publish_mocap(sample)
        self.held_publications += 1

    # ------------------------------------------------------------------------------ outputs
    def _publish_period(self, resend: bool = False) -> None:
        """Publish everything stamped at the current sim time (references, truth, mocap, clock)."""
        t = self.sim.time
        self.clock_pub.publish(ClockMsg(clock=conversions.seconds_to_stamp(t)))
        self._publish_references(t, resend)
        truth = self._truth
        for i, name in enumerate(self.names):
            if not resend:  # truth once per period: a re-send is for the controllers
                self.pubs[name]['truth'].publish(sm.pose_msg(t, 'map', truth.uav_position[i],
                                                             truth.uav_quaternion[i]))
            state = self.sim.flight_state(name).value
            if resend or self.last_flight_states.get(name) != state:
                self.pubs[name]['flight_state'].publish(String(data=state))
                self.last_flight_states[name] = state
        if not resend:
            self.load_pub.publish(sm.pose_msg(t, 'map', truth.load_position,
                                              truth.load_quaternion))
        if truth.relative_position is not None and not resend:
            self.relative_pub.publish(sm.pose_msg(
                t, 'rear/base_link', truth.relative_position,
                quaternion_from_rpy(0.0, 0.0, float(truth.relative_yaw))))
        if self.step_count == 0 and self.config.publish_sensors:
            # re-sent with the period too: a camera-mode rear controller, which pairs its IMU by
            # stamp, whose IMU subscription matched after the first publish would wait for period
            # 0 until the 30 s start-up timeout
            self._publish_initial_imu()
        if self.step_count == 0 and self.camera is not None:
            # The frame exposed at t = 0 with period 0 (like the initial IMU sample), so the
            # camera-mode rear controller can act on the first period instead of waiting out
            # startup_timeout_s; re-sent with the period while the vision pipeline joins.
            if not resend:
                self._publish_camera_frames()
            elif self._initial_frame is not None:
                self.info_pub.publish(self._initial_frame[1])
                self.image_pub.publish(self._initial_frame[0])
        if resend or self.step_count == 0:
            for sample in self._last_mocap.values():
                self._publish_mocap(sample)
        self.lockstep.published(time.monotonic(), t, resend)

    def _publish_initial_imu(self) -> None:
        """An IMU sample at t = 0 from the initial truth (noise-free), like the initial motion
        capture: the navdata stream of a drone that is already flying, so on-board estimators and
        the camera-mode rear controller can act on period 0."""
        from collab_uav_common.geometry import rotation_from_quaternion
        truth, imu_cfg = self._truth, self.sim_config.sensors.imu
        gravity = self.sim_config.physics.gravity
        for i, name in enumerate(self.names):
            q = truth.uav_quaternion[i]
            specific_force = rotation_from_quaternion(q).T @ (
                np.asarray(truth.uav_acceleration[i]) + np.array([0.0, 0.0, gravity]))
            data = {'orientation': q, 'angular_velocity': truth.uav_body_rates[i],
                    'linear_acceleration': specific_force}
            self.pubs[name]['imu'].publish(sm.imu_msg(
                self.sim.time, f'{name}/base_link', data, imu_cfg.attitude_noise ** 2,
                imu_cfg.gyro_noise ** 2, imu_cfg.accel_noise ** 2))

    def _publish_mocap(self, sample) -> None:
        self.pubs[sample.uav]['mocap'].publish(sm.pose_msg(
            sample.stamp, 'map', sample.data['position'], sample.data['orientation']))

    def _publish_samples(self, samples) -> None:
        sensors = self.sim_config.sensors
        imu_cfg = sensors.imu
        last_mocap = {}
        for s in samples:
            frame = f'{s.uav}/base_link'
            pubs = self.pubs[s.uav]
            if s.sensor == 'mocap':
                last_mocap[s.uav] = s
                continue
            if s.sensor == 'imu':
                pubs['imu'].publish(sm.imu_msg(s.stamp, frame, s.data, imu_cfg.attitude_noise ** 2,
                                               imu_cfg.gyro_noise ** 2, imu_cfg.accel_noise ** 2))
            elif s.sensor == 'velocity':
                pubs['velocity'].publish(sm.velocity_msg(s.stamp, f'{s.uav}/base_footprint',
                                                         s.data))
            elif s.sensor == 'sonar_height':
                pubs['sonar_height'].publish(sm.range_msg(s.stamp, f'{s.uav}/sonar', s.data))
            elif s.sensor == 'battery':
                pubs['battery'].publish(sm.battery_msg(s.stamp, frame, s.data))
        # Motion capture last: controllers act on it, after every other sample of the period.
        for sample in last_mocap.values():
            self._publish_mocap(sample)
        if last_mocap:
            self._last_mocap = last_mocap

    def _publish_references(self, t: float, resend: bool) -> None:
        """Publish scenario references due by the next period, stamped with their start time."""
        if self.scenario is None:
            return
        horizon = t + self.ts + 1e-9
        refs = self.scenario.references
        while self._published_refs < len(refs) and refs[self._published_refs].t_s <= horizon:
            ref = refs[self._published_refs]
            msg = sm.pose_msg(ref.t_s, 'map', ref.position_m, quaternion_from_rpy(0, 0,
                                                                                  ref.yaw_rad))
            self._sent_refs.append((msg, self.reference_pub))
            self.reference_pub.publish(msg)
            self._published_refs += 1
        rel = self.scenario.relative_references
        while self._published_rel_refs < len(rel) and rel[self._published_rel_refs].t_s <= \
                horizon:
            ref = rel[self._published_rel_refs]
            msg = sm.pose_msg(ref.t_s, 'rear/base_link', ref.position_m, (0.0, 0.0, 0.0, 1.0))
            self._sent_refs.append((msg, self.relative_reference_pub))
            self.relative_reference_pub.publish(msg)
            self._published_rel_refs += 1
        if resend:  # late joiners: the references already sent, in order (stamps make it safe)
            for msg, pub in self._sent_refs[-4:]:
                pub.publish(msg)

    # ------------------------------------------------------------------------------ camera
    def _setup_camera(self) -> None:
        from collab_uav_sim.camera_render import CameraRenderer
        c = self.config
        if c.camera_vehicle not in self.names:
            raise ConfigError(f'{c.camera_vehicle!r} is not a simulated vehicle',
                              key='camera_vehicle')
        self.camera = CameraRenderer.from_config(hd=c.camera_hd)
        self.camera_rng = np.random.default_rng([self.sim.seed, 7])
        ns = c.camera_vehicle
        self.image_pub = self.create_publisher(Image, f'/{ns}/front_camera/image_raw',
                                               qos.IMAGE_OUT)
        self.info_pub = self.create_publisher(CameraInfo, f'/{ns}/front_camera/camera_info',
                                              qos.SENSOR_OUT)
        self.camera_period = 1.0 / c.camera_rate_hz
        self.next_frame_t = 0.0
        self.frame_queue: list[tuple[float, Image, CameraInfo]] = []
        self.frames_rendered = 0
        self.frames_dropped = 0
        self._initial_frame: tuple[Image, CameraInfo] | None = None

    def _publish_camera_frames(self) -> None:
        from collab_uav_common.geometry import rotation_from_quaternion
        t0, t1 = self._prev_truth.time, self._truth.time
        front = self.names.index('front') if 'front' in self.names else 0
        rear = self.names.index(self.config.camera_vehicle)
        frame_id = f'{self.config.camera_vehicle}/front_camera_optical'
        while self.next_frame_t <= t1 + 1e-9:
            t = self.next_frame_t
            publish, offset = self.faults.camera_frame(t)
            if not publish:  # camera_dropout: no frame for this exposure
                self.frames_dropped += 1
                self.next_frame_t = t + self.camera_period
                continue
            a = 0.0 if t1 <= t0 else min(max((t - t0) / (t1 - t0), 0.0), 1.0)

            def lerp(x0, x1):
                return (1 - a) * np.asarray(x0) + a * np.asarray(x1)

            def rot(i):
                q = lerp(self._prev_truth.uav_quaternion[i], self._truth.uav_quaternion[i])
                return rotation_from_quaternion(q)

            result = self.camera.render_from_poses(
                lerp(self._prev_truth.uav_position[rear], self._truth.uav_position[rear]),
                rot(rear),
                lerp(self._prev_truth.uav_position[front], self._truth.uav_position[front])
                + offset,  # camera_outlier: the markers are seen where they are not
                rot(front), rng=self.camera_rng)
            self.frames_rendered += 1
            image = sm.image_msg(t, frame_id, result.image)
            info = sm.camera_info_msg(t, frame_id, self.camera.width, self.camera.height,
                                      self.camera.camera_matrix, self.camera.distortion)
            self.frame_queue.append((t + self.config.camera_latency_s, image, info))
            self.next_frame_t = t + self.camera_period
        while self.frame_queue and self.frame_queue[0][0] <= t1 + 1e-9:
            _, image, info = self.frame_queue.pop(0)
            if self.step_count == 0:
                self._initial_frame = (image, info)
            self.info_pub.publish(info)
            self.image_pub.publish(image)
            self.lockstep.on_frame_published(conversions.stamp_to_ns(image.header.stamp))

    # ------------------------------------------------------------------------------ diagnostics
    def _publish_diagnostics(self) -> None:
        wall = time.monotonic() - self._wall_start
        ls = self.lockstep
        values = {
            'sim_time_s': f'{self.sim.time:.3f}', 'periods': self.step_count,
            'real_time_factor': f'{self.sim.time / max(wall, 1e-9):.2f}',
            'resends': ls.resends, 'done': self.done,
            'link_error_m': f'{self._truth.link_error:.2e}',
        }
        for name, count in ls.command_timeouts.items():
            values[f'command_timeouts_{name}'] = count
        values['command_lost'] = ' '.join(sorted(ls.absent)) or 'none'
        if self.camera is not None:
            values['frames_rendered'] = self.frames_rendered
            values['frames_dropped'] = self.frames_dropped
        if self.camera_sync:
            values['camera_ack_timeouts'] = ls.camera_ack_timeouts
            values['camera_lockstep'] = 'absent' if ls.camera_absent else 'waiting for frames'
        if self.faults:
            values['active_faults'] = ' '.join(self._active_faults) or 'none'
            values['faults_scheduled'] = len(self.faults.faults)
        timeouts = sum(ls.command_timeouts.values())
        level = (conversions.WARN if timeouts or self._active_faults else conversions.OK)
        message = 'scenario complete' if self.done else ('running' if self.status == 'running'
                                                         else 'waiting for controllers')
        if self._hold_timer is not None:
            message += '; holding the final state'
            values['holding_final_state'] = True
        if timeouts:
            message += f'; {timeouts} command timeouts'
        if ls.absent:
            message += f'; command stream lost, hovering: {", ".join(sorted(ls.absent))}'
        if self._active_faults:
            message += f'; injected faults: {", ".join(self._active_faults)}'
        self.diag_pub.publish(conversions.diagnostic_array(
            conversions.seconds_to_stamp(self.sim.time),
            [('simulator', level, message, values)]))


def main(args: list[str] | None = None) -> int:
    return run_node(SimulatorNode, args)


if __name__ == '__main__':
    raise SystemExit(main())
