"""``collab-uav emulate``: one or two emulated AR.Drone 2.0 on loopback addresses.

::

    collab-uav emulate --ip 127.0.0.2 [--ip 127.0.0.3] [--scenario NAME] [--seed N]
                       [--no-camera] [--navdata-loss P] [--navdata-delay S] ...

The first address flies the ``front`` UAV, the second the ``rear`` UAV, of ONE simulation (the
load couples them). Point ``collab-uav fly --front-ip 127.0.0.2 --rear-ip 127.0.0.3`` (or any
AR.Drone client) at them. Only loopback addresses are served. docs/bridge.md.
"""
from __future__ import annotations

import argparse
import ipaddress
import sys
from pathlib import Path

from collab_uav_tools.bringup import GraphError
from collab_uav_tools.common import OneLineParser, parse_or_report
from collab_uav_tools.graph_run import default_out, graph_env, run_graph
from collab_uav_tools.specs.emulator import EmulatorOptions, emulator_spec


def build_parser() -> argparse.ArgumentParser:
    parser = OneLineParser(prog='collab-uav emulate',
                           description='Emulated AR.Drone 2.0 (drone side of the protocol) on '
                                       'loopback addresses, flying the simulator.')
    parser.add_argument('--ip', action='append', required=True, metavar='ADDR',
                        help='loopback address of an emulated drone (once or twice: front, rear)')
    parser.add_argument('--vehicles', metavar='A[,B]', help='simulated UAV of each address '
                        '(default front for one address, front,rear for two)')
    parser.add_argument('--scenario', default='', metavar='NAME|FILE',
                        help='scenario for the initial state and sim overrides (default none)')
    parser.add_argument('--seed', type=int, default=-1, metavar='N')
    parser.add_argument('--no-camera', action='store_true', help='no video stream')
    parser.add_argument('--camera-rate', type=float, default=30.0, metavar='HZ')
    parser.add_argument('--navdata-loss', type=float, default=0.0, metavar='P')
    parser.add_argument('--navdata-delay', type=float, default=0.0, metavar='S')
    parser.add_argument('--navdata-duplicate', type=float, default=0.0, metavar='P')
    parser.add_argument('--navdata-corrupt', type=float, default=0.0, metavar='P')
    parser.add_argument('--at-loss', type=float, default=0.0, metavar='P')
    parser.add_argument('--fault-seed', type=int, default=0, metavar='N')
    parser.add_argument('--duration', type=float, metavar='S', help='stop after S wall seconds')
    parser.add_argument('--domain-id', type=int, metavar='ID')
    parser.add_argument('--out', metavar='DIR', help='log folder (default runs/emulate-<time>)')
    return parser


def emulator_options(args: argparse.Namespace) -> EmulatorOptions:
    """The typed options of the graph builder from this command's arguments."""
    return EmulatorOptions(seed=args.seed, camera=not args.no_camera,
                           camera_rate_hz=args.camera_rate, scenario=args.scenario,
                           navdata_loss=args.navdata_loss, navdata_delay_s=args.navdata_delay,
                           navdata_duplicate=args.navdata_duplicate,
                           navdata_corrupt=args.navdata_corrupt, at_loss=args.at_loss,
                           fault_seed=args.fault_seed)


def check_ips(ips: list[str]) -> str | None:
    """An error message, or None when the addresses are distinct loopback IPv4 addresses."""
    for ip in ips:
        try:
            if not ipaddress.IPv4Address(ip).is_loopback:
                return f'{ip} is not a loopback address (the emulator serves 127.0.0.x only)'
        except ValueError:
            return f'{ip!r} is not an IPv4 address'
    if len(set(ips)) != len(ips):
        return 'the drones need distinct addresses'
    return None


def run(argv: list[str]) -> int:
    args, status = parse_or_report(build_parser(), argv)
    if args is None:
        return status
    prog = 'collab-uav emulate'
    ips = list(args.ip)
    error = check_ips(ips) if len(ips) <= 2 else 'at most two --ip'
    vehicles = (args.vehicles.split(',') if args.vehicles else ['front', 'rear'][:len(ips)])
    if error is None and len(vehicles) != len(ips):
        error = '--vehicles needs one name per --ip'
    if error is None and args.duration is not None and not args.duration > 0:
        error = '--duration must be > 0'
    if error:
        print(f'{prog}: error: {error}', file=sys.stderr)
        return 2
    try:
        spec = emulator_spec(ips, vehicles, emulator_options(args))
    except GraphError as err:
        print(f'{prog}: error: {err}', file=sys.stderr)
        return 2
    out = Path(args.out) if args.out else default_out('emulate')
    print(f'{prog}: ' + ', '.join(f'{v} at {ip}' for ip, v in zip(ips, vehicles)),
          file=sys.stderr)
    return run_graph(prog, [spec], out, graph_env(args.domain_id), args.duration)
