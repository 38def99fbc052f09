"""``collab-uav mission``: fly a scenario through the node graph and leave a bag of the run.

Starts the bag recorder, the simulator and the controllers (and, in camera mode, the estimators)
as separate processes over DDS, on loopback and a private domain; shows progress (sim time against
the total); stops everything cleanly at the end, on Ctrl-C or when a process dies; and leaves in
``--out`` a rosbag2 bag in MCAP format with every topic of the run (camera images only with
``--record-images``) and the logs of every process.
"""
from __future__ import annotations

import argparse
import json
import os
import sys
import time
from datetime import datetime, timezone
from pathlib import Path

from collab_uav_common.errors import ConfigError
from collab_uav_sim.scenario import available_scenarios, load_scenario

from collab_uav_tools.bringup import Graph, GraphError
from collab_uav_tools.common import OneLineParser, parse_or_report
from collab_uav_tools.specs.mission import MissionOptions, graph_specs


def build_parser() -> argparse.ArgumentParser:
    parser = OneLineParser(
        prog='collab-uav mission',
        description='Fly a scenario in simulation through the ROS 2 graph and record a bag.',
        epilog='Scenarios: ' + ', '.join(available_scenarios()))
    parser.add_argument('--scenario', default='step_x', metavar='NAME|FILE',
                        help='scenario name in config/scenarios/ or a YAML file (default step_x)')
    parser.add_argument('--duration', type=float, metavar='S',
                        help="sim seconds to fly (default: the scenario's duration)")
    parser.add_argument('--seed', type=int, metavar='N', help="random seed (default: the "
                        "scenario's)")
    parser.add_argument('--out', metavar='DIR', help='output folder (default '
                        'runs/<scenario>-<UTC time>); the bag is DIR/bag')
    parser.add_argument('--realtime', action='store_true',
                        help='pace the simulation on the wall clock instead of lockstep')
    parser.add_argument('--record-images', action='store_true',
                        help='also record camera images (large)')
    parser.add_argument('--domain-id', type=int, metavar='ID',
                        help='ROS_DOMAIN_ID of the run (default: $ROS_DOMAIN_ID, else 42)')
    parser.add_argument('--over-wire', action='store_true',
                        help='fly through emulated AR.Drones and two ardrone_bridge processes '
                        'speaking the real protocol on loopback (real time)')
    parser.add_argument('--formation-takeoff', action='store_true',
                        help='--over-wire, experimental: the drones start landed and take off and '
                        'land as a formation through the safety supervisor (docs/safety.md)')
    parser.add_argument('--front-ip', metavar='ADDR', help='--over-wire: loopback address of '
                        'the emulated front drone (default 127.0.0.2)')
    parser.add_argument('--rear-ip', metavar='ADDR', help='--over-wire: loopback address of '
                        'the emulated rear drone (default 127.0.0.3)')
    parser.add_argument('--safety', action='store_true',
                        help='also run the formation safety supervisor (on by default for '
                        'scenarios with faults)')
    parser.add_argument('--quiet', action='store_true', help='no progress line')
    parser.add_argument('--no-report', action='store_true',
                        help='do not compute the report (metrics.json, report.md, plots)')
    parser.add_argument('--no-plots', action='store_true',
                        help='report without its plots (metrics.json and report.md only)')
    return parser


#: A mission whose sim time has not moved for this long (wall) is stopped with an error [s]: a
#: lockstep period waits at most the simulator's timeouts (2 s; 30 s before the first period).
STALL_LIMIT_S = 120.0


class Progress:
    """Follows /clock from the mission process and prints sim time against the total; the run
    is over when the simulator's latched ``/sim/status`` says ``complete`` (or /clock reaches the
    duration), so a short run that ended before our /clock subscription matched is not waited
    for forever."""

    def __init__(self, duration_s: float, quiet: bool):
        import rclpy
        from collab_uav_common.ros import qos
        from rosgraph_msgs.msg import Clock
        from std_msgs.msg import String
        self.duration_s = duration_s
        self.quiet = quiet
        self.sim_time = 0.0
        self.started_wall: float | None = None
        self.complete = False
        self.last_progress_wall = time.monotonic()
        from rclpy.signals import SignalHandlerOptions

        # Ctrl-C must reach the runner as KeyboardInterrupt, not shut rclpy's context down under
        # a running executor (docs/decisions.md, "Ctrl-C in collab-uav mission").
        rclpy.init(args=[], signal_handler_options=SignalHandlerOptions.NO)
        self.node = rclpy.create_node('mission_progress')
        self.node.create_subscription(Clock, '/clock', self._on_clock, qos.CLOCK)
        self.node.create_subscription(String, '/sim/status', self._on_status, qos.LATCHED)
        self._last_print = 0.0
        self._tty = sys.stderr.isatty()

    def _on_clock(self, msg) -> None:
        t = msg.clock.sec + msg.clock.nanosec * 1e-9
        if t > self.sim_time or self.started_wall is None:
            self.last_progress_wall = time.monotonic()
        self.sim_time = t
        if self.started_wall is None:
            self.started_wall = time.monotonic()

    def _on_status(self, msg) -> None:
        if msg.data == 'complete':
            self.complete = True
            self.sim_time = max(self.sim_time, self.duration_s)

    def stalled_s(self) -> float:
        """Wall time since sim time last moved (or since start-up, before the first /clock)."""
        return time.monotonic() - self.last_progress_wall

    def spin(self, seconds: float) -> None:
        import rclpy
        rclpy.spin_once(self.node, timeout_sec=seconds)
        now = time.monotonic()
        if not self.quiet and now - self._last_print > (0.5 if self._tty else 5.0):
            self._last_print = now
            self.show()

    def show(self, end: str | None = None) -> None:
        wall = 0.0 if self.started_wall is None else time.monotonic() - self.started_wall
        rtf = self.sim_time / wall if wall > 0.5 else 0.0
        pct = 100.0 * self.sim_time / self.duration_s if self.duration_s else 0.0
        line = (f'sim {self.sim_time:6.2f} / {self.duration_s:.2f} s ({pct:5.1f} %)'
                + (f', {rtf:.1f}x real time' if rtf else ''))
        if self._tty:
            print('\r' + line, end=end or '', file=sys.stderr, flush=True)
        else:
            print(line, file=sys.stderr, flush=True)

    def flight_wall(self) -> float | None:
        """Wall time since the first /clock [s] (None before it)."""
        return None if self.started_wall is None else time.monotonic() - self.started_wall

    def done(self) -> bool:
        return self.complete or self.sim_time >= self.duration_s - 1e-6

    def close(self) -> None:
        import rclpy
        self.node.destroy_node()
        rclpy.try_shutdown()


def mission_options(args: argparse.Namespace) -> MissionOptions:
    """The typed options of the graph builder from this command's arguments."""
    return MissionOptions(record_images=args.record_images, realtime=args.realtime,
                          over_wire=args.over_wire, front_ip=args.front_ip,
                          rear_ip=args.rear_ip, safety=args.safety,
                          formation_takeoff=args.formation_takeoff)


def run(argv: list[str]) -> int:
    args, status = parse_or_report(build_parser(), argv)
    if args is None:
        return status
    try:
        scenario = load_scenario(args.scenario)
    except ConfigError as err:
        print(f'collab-uav mission: error: {err}', file=sys.stderr)
        return 2
    if args.duration is not None and not args.duration > 0:
        print('collab-uav mission: error: --duration must be > 0', file=sys.stderr)
        return 2
    duration = float(args.duration if args.duration is not None else scenario.duration_s)
    seed = int(args.seed if args.seed is not None else scenario.seed)
    stamp = datetime.now(timezone.utc).strftime('%Y%m%dT%H%M%SZ')
    out = Path(args.out) if args.out else Path('runs') / f'{scenario.name}-{stamp}'
    if (out / 'bag').exists():
        print(f'collab-uav mission: error: {out / "bag"} exists; choose another --out',
              file=sys.stderr)
        return 2
    out.mkdir(parents=True, exist_ok=True)
    env = dict(os.environ)
    env['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    if args.domain_id is not None:
        env['ROS_DOMAIN_ID'] = str(args.domain_id)
    env.setdefault('ROS_DOMAIN_ID', '42')
    # A larger shared-memory segment for camera images, UDP on loopback only (config/fastdds_shm.xml)
    # unless the user brought a Fast DDS profile of their own.
    from collab_uav_common.config import config_dir
    profile = config_dir() / 'fastdds_shm.xml'
    if profile.is_file() and not (env.get('FASTRTPS_DEFAULT_PROFILES_FILE') or
                                  env.get('FASTDDS_DEFAULT_PROFILES_FILE')):
        env['FASTRTPS_DEFAULT_PROFILES_FILE'] = str(profile)
    os.environ['ROS_DOMAIN_ID'] = env['ROS_DOMAIN_ID']
    os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    options = mission_options(args)
    try:
        if options.over_wire:
            from collab_uav_tools.specs.over_wire import over_wire_specs
            specs = over_wire_specs(scenario, out, options, duration, seed)
        else:
            specs = graph_specs(scenario, out, options, duration, seed)
        # a formation take-off over the wire goes through the supervisor
        if options.safety or scenario.faults or (options.over_wire
                                                 and options.formation_takeoff):
            from collab_uav_tools.specs.safety import safety_specs
            specs += safety_specs(scenario, over_wire=options.over_wire)
        from collab_uav_sim.faults import kills
        pending_kills = kills(scenario)
    except (GraphError, ConfigError) as err:
        print(f'collab-uav mission: error: {err}', file=sys.stderr)
        return 2
    print(f'mission {scenario.name}: {scenario.description}', file=sys.stderr)
    print(f'  {duration:g} s of sim time, seed {seed}, domain {env["ROS_DOMAIN_ID"]}, '
          f'output {out}', file=sys.stderr)
    progress = Progress(duration, args.quiet)
    pilot = None
    if options.over_wire and options.formation_takeoff:
        from collab_uav_tools.pilot import FormationPilot
        pilot = FormationPilot(progress.node)
    graph = Graph(specs, out / 'logs', base_env=env)
    status = 0
    wall_start = time.monotonic()
    flight_wall = None
    try:
        graph.start()
        while not progress.done():
            progress.spin(0.1)
            if pilot is not None:
                pilot.step(progress.sim_time)
            while pending_kills and progress.sim_time >= pending_kills[0][0]:
                t_kill, victim = pending_kills.pop(0)
                print(f'\nfault: kill -9 {victim} at t={progress.sim_time:.2f} s '
                      f'(scheduled {t_kill:.2f} s)', file=sys.stderr)
                graph.kill(victim)
            graph.check()
            if progress.stalled_s() > STALL_LIMIT_S:
                raise GraphError(f'the simulation made no progress for {STALL_LIMIT_S:.0f} s '
                                 f'(sim time {progress.sim_time:.2f} s); see {out / "logs"}:\n'
                                 + graph.tail('simulator'))
        if not args.quiet:
            progress.show(end='\n')
        flight_wall = progress.flight_wall()
        if pilot is not None:
            landed = pilot.land(progress.spin)
            if not (pilot.both_airborne() and landed):
                raise GraphError(f'formation take-off and landing: airborne {pilot.airborne}, '
                                 f'at the end {pilot.states} (supervisor: {pilot.note or "-"}); '
                                 f'see {out / "logs"}')
        time.sleep(0.3)  # let the last messages reach the recorder
    except KeyboardInterrupt:
        flight_wall = progress.flight_wall()
        print(f'\ninterrupted at sim time {progress.sim_time:.2f} s of {duration:g} s: stopping '
              'the graph and closing the bag', file=sys.stderr)
        status = 130
    except GraphError as err:
        print(f'\ncollab-uav mission: error: {err}', file=sys.stderr)
        status = 1
    finally:
        codes = graph.stop([s.name for s in specs if s.name != 'recorder'])
        codes.update(graph.stop(['recorder'], grace_s=10.0))
        progress.close()
    wall = time.monotonic() - wall_start
    bag = out / 'bag'
    if (bag / 'metadata.yaml').is_file():
        # the sim time reached, not the scenario's duration: an interrupted run flew less
        print(f'bag: {bag}  (sim {progress.sim_time:.2f} s of {duration:g} s in {wall:.1f} s '
              f'wall, {progress.sim_time / max(wall, 1e-9):.1f}x real time including start-up)',
              file=sys.stderr)
        if not args.no_report and status == 130:
            print(f'report: not made for an interrupted run; `collab-uav report {out}` makes '
                  f'the report of the {progress.sim_time:.2f} s flown', file=sys.stderr)
        if not args.no_report and status == 0:
            from collab_uav_tools.bag_reader import BagError
            from collab_uav_tools.report import ReportError, markdown_report, report_bag
            try:
                metrics = report_bag(bag, out, plots=not args.no_plots)
                print(markdown_report(metrics, str(bag)))
                print(f'report: {out / "report.md"}, {out / "metrics.json"}, '
                      f'{out / "positions.png"}', file=sys.stderr)
            except (BagError, ReportError) as err:
                print(f'collab-uav mission: report failed: {err}', file=sys.stderr)
                status = 1
    else:
        print(f'collab-uav mission: error: no readable bag at {bag} (recorder exit '
              f'{codes.get("recorder")}; see {out / "logs"})', file=sys.stderr)
        status = status or 1
    summary = {
        'scenario': scenario.name, 'scenario_file': scenario.source, 'seed': seed,
        'duration_s': duration, 'over_wire': bool(args.over_wire),
        'mode': 'realtime' if (args.realtime or args.over_wire) else scenario.mode,
        'status': status, 'exit_codes': codes, 'wall_s_total': round(wall, 3),
        'interrupted': status == 130, 'sim_time_s': round(progress.sim_time, 3),
        'formation': None if pilot is None else pilot.summary(),
        # sim time over wall time from the first /clock to the end: the graph's speed
        'flight_wall_s': None if flight_wall is None else round(flight_wall, 3),
        'real_time_factor': (None if not flight_wall else
                             round(progress.sim_time / flight_wall, 3)),
    }
    (out / 'mission.json').write_text(json.dumps(summary, indent=2) + '\n')
    return status
