"""``collab-uav fly``: the flight graph on two AR.Drone 2.0 over WiFi (or two emulated drones).

::

    collab-uav fly --front-ip A --rear-ip B [--allow-non-loopback] [--relative-state mocap|camera]

Starts two bridges (``/front`` on ultrasound frequency 8, ``/rear`` on 7, as the paper) in place
of the simulator, the front autopilot, the rear relative controller and the formation safety
supervisor, on the wall clock (no ``/clock``). The operator moves ``/front/reference`` and takes
the formation off and lands it (``/formation/takeoff``, ``/formation/land``: the supervisor sends
both drones' commands; ``collab-uav teleop``'s ``t`` and ``l``; docs/safety.md). Real drones have
addresses outside 127.0.0.0/8: ``--allow-non-loopback`` is then required (docs/bridge.md).
"""
from __future__ import annotations

import argparse
import ipaddress
import sys
from pathlib import Path

from collab_uav_common.config import config_path
from collab_uav_sim.bringup import GraphError, ProcessSpec, executable
from collab_uav_sim.tools._graph_run import default_out, graph_env, run_graph
from collab_uav_sim.tools.common import OneLineParser, parse_or_report

#: ultrasound frequency of each UAV (pic:ultrasound_freq; paper §7.1: different on the two)
ULTRASOUND = {'front': 8, 'rear': 7}


def build_parser() -> argparse.ArgumentParser:
    parser = OneLineParser(prog='collab-uav fly',
                           description='Fly the two-UAV graph through two AR.Drone bridges.')
    parser.add_argument('--front-ip', required=True, metavar='ADDR', help='front drone address')
    parser.add_argument('--rear-ip', required=True, metavar='ADDR', help='rear drone address')
    parser.add_argument('--allow-non-loopback', action='store_true',
                        help='allow addresses outside 127.0.0.0/8 (real drones)')
    parser.add_argument('--front-state', choices=('mocap', 'odom'), default='mocap')
    parser.add_argument('--relative-state', choices=('mocap', 'camera'), default='mocap')
    parser.add_argument('--relative-reference', type=float, nargs=3, default=[3.5, 0.0, 0.0],
                        metavar=('X', 'Y', 'Z'), help='rear UAV relative reference [m]')
    parser.add_argument('--duration', type=float, metavar='S', help='stop after S seconds')
    parser.add_argument('--domain-id', type=int, metavar='ID')
    parser.add_argument('--out', metavar='DIR', help='log folder (default runs/fly-<time>)')
    return parser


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


def flight_specs(args: argparse.Namespace, out: Path) -> list[ProcessSpec]:
    """Bridges and controllers of a real-time flight (the bridges' machine-wide locks)."""
    camera = args.relative_state == 'camera'
    specs = [bridge_spec('front', args.front_ip, args.allow_non_loopback, None, video=False),
             bridge_spec('rear', args.rear_ip, args.allow_non_loopback, None, video=camera)]
    # A motion-capture driver is not ours and usually offers no DDS deadline, which a reader
    # requesting one would not match: mocap-fed controllers rely on the steady-clock watchdog.
    def no_deadline(source: str) -> list[str]:
        return ['-p', 'input_deadline_s:=0.0'] if source == 'mocap' else []
    specs.append(ProcessSpec('front_autopilot', executable('front_autopilot'), [
        '-r', '__ns:=/front', '--params-file', str(config_path('front_autopilot')),
        '-p', f'state_source:={args.front_state}', *no_deadline(args.front_state)]))
    specs.append(ProcessSpec('rear_controller', executable('rear_controller'), [
        '-r', '__ns:=/rear', '--params-file', str(config_path('rear_controller')),
        '-p', f'state_source:={args.relative_state}',
        '-p', 'relative_reference_m:=' + _list(args.relative_reference),
        *no_deadline(args.relative_state)]))
    # The supervisor turns the operator's formation take-off and landing into both drones'
    # commands and lands both when either is not airborne in time (docs/safety.md).
    specs.append(ProcessSpec('safety_supervisor', executable('safety_supervisor'), [
        '--params-file', str(config_path('safety_supervisor')),
        '-p', f'estimator_enabled:={"true" if camera else "false"}']))
    return specs


def check_addresses(front: str, rear: str, allow_non_loopback: bool) -> str | None:
    for ip in (front, rear):
        try:
            address = ipaddress.IPv4Address(ip)
        except ValueError:
            return f'{ip!r} is not an IPv4 address'
        if not address.is_loopback and not allow_non_loopback:
            return (f'{ip} is not a loopback address: add --allow-non-loopback to fly real '
                    'drones (docs/bridge.md)')
    if front == rear:
        return ('the two drones need distinct addresses (a factory AR.Drone is 192.168.1.1: '
                're-configure them first, docs/bridge.md)')
    return None


def run(argv: list[str]) -> int:
    args, status = parse_or_report(build_parser(), argv)
    if args is None:
        return status
    prog = 'collab-uav fly'
    error = check_addresses(args.front_ip, args.rear_ip, args.allow_non_loopback)
    if error is None and args.duration is not None and not args.duration > 0:
        error = '--duration must be > 0'
    if error:
        print(f'{prog}: error: {error}', file=sys.stderr)
        return 2
    out = Path(args.out) if args.out else default_out('fly')
    try:
        specs = flight_specs(args, out)
    except GraphError as err:
        print(f'{prog}: error: {err}', file=sys.stderr)
        return 2
    return run_graph(prog, specs, out, graph_env(args.domain_id), args.duration)
