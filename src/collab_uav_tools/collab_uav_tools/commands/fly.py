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

from collab_uav_tools.bringup import GraphError
from collab_uav_tools.common import OneLineParser, parse_or_report
from collab_uav_tools.graph_run import default_out, graph_env, run_graph
from collab_uav_tools.specs.flight import FlightOptions, flight_specs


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


def flight_options(args: argparse.Namespace) -> FlightOptions:
    """The typed options of the graph builder from this command's arguments."""
    return FlightOptions(front_ip=args.front_ip, rear_ip=args.rear_ip,
                         allow_non_loopback=args.allow_non_loopback,
                         front_state=args.front_state, relative_state=args.relative_state,
                         relative_reference=tuple(args.relative_reference))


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
        specs = flight_specs(flight_options(args))
    except GraphError as err:
        print(f'{prog}: error: {err}', file=sys.stderr)
        return 2
    return run_graph(prog, specs, out, graph_env(args.domain_id), args.duration)
