"""``collab-uav demo`` (what ``make demo`` runs): the paper's step experiments in simulation.

Prints the LQR gains next to the paper's Tables 3 and 4, then flies the step-analysis scenarios of
section 7.2 (``step_x``, ``step_y``, ``step_z``) through the node graph, each into its own bag under
``--out`` (default ``runs/demo-<UTC time>``), and says where the bags are.
"""
from __future__ import annotations

import argparse
import os
import sys
from datetime import datetime, timezone
from pathlib import Path

SCENARIOS = ('step_x', 'step_y', 'step_z')


def run(argv: list[str]) -> int:
    parser = argparse.ArgumentParser(prog='collab-uav demo', description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument('--out', metavar='DIR', help='output folder')
    parser.add_argument('--scenarios', nargs='+', default=list(SCENARIOS), metavar='NAME')
    parser.add_argument('--duration', type=float, metavar='S', help='sim seconds per scenario')
    args = parser.parse_args(argv)
    from collab_uav_control.gains_cli import run as gains
    from collab_uav_sim.tools.mission import run as mission

    print('== LQR gains (paper Tables 3 and 4) ==', flush=True)
    status = gains([])
    stamp = datetime.now(timezone.utc).strftime('%Y%m%dT%H%M%SZ')
    out = Path(args.out) if args.out else Path('runs') / f'demo-{stamp}'
    domain = os.environ.get('ROS_DOMAIN_ID', '42')
    bags = []
    for name in args.scenarios:
        print(f'\n== mission {name} ==', flush=True)
        extra = ['--duration', str(args.duration)] if args.duration else []
        code = mission(['--scenario', name, '--out', str(out / name), '--domain-id', domain,
                        *extra])
        if code != 0:
            print(f'collab-uav demo: mission {name} failed (exit {code})', file=sys.stderr)
            return code
        bags.append(out / name / 'bag')
    print('\nbags of this demo:')
    for bag in bags:
        print(f'  {bag}')
    return status
