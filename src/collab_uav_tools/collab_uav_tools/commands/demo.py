"""``collab-uav demo`` (what ``make demo`` runs): the paper's step experiments in simulation.

Prints the LQR gains next to the paper's Tables 3 and 4, then flies the step-analysis scenarios of
section 7.2 (``step_x``, ``step_y``, ``step_z``) through the node graph, each into its own folder
under ``--out`` (default ``runs/demo-<UTC time>``: bag, logs, metrics.json, report.md, plots), and
ends with the comparison with Table 5: each axis's row from the scenario that steps that axis.
"""
from __future__ import annotations

import argparse
import json
import os
import sys
from datetime import datetime, timezone
from pathlib import Path

SCENARIOS = ('step_x', 'step_y', 'step_z')


def comparison_table(results: dict[str, dict], table: int = 5) -> str:
    """Markdown: per axis, our relative-position and front figures beside the paper's."""
    from collab_uav_tools.report import PAPER_FRONT, PAPER_RELATIVE

    def f(v, scale=1.0, digits=1, unit=''):
        return '—' if v is None else f'{v * scale:.{digits}f}{unit}'

    lines = [f'Relative position of the rear UAV (Table {table}) and front UAV step response '
             f'(section 7.2 text); ours | paper', '',
             '| axis | scenario | settling 5 cm [s] | max error [cm] | RMS error [cm] | '
             'front settling 5 % [s] | front overshoot [cm] |', '|---|---|---|---|---|---|---|']
    for axis, (name, metrics) in results.items():
        rel, front = metrics['relative'][axis], metrics['front'][axis]
        p_rel = PAPER_RELATIVE[table].get(axis, (None, None, None))
        p_front = PAPER_FRONT[table].get(axis, (None, None))
        lines.append(
            f'| {axis} | {name} | {f(rel["settling_time_s"])} \\| {f(p_rel[0])} | '
            f'{f(rel["max_error_m"], 100)} \\| {f(p_rel[1], 100)} | '
            f'{f(rel["rms_error_m"], 100, 2)} \\| {f(p_rel[2], 100, 2)} | '
            f'{f(front["settling_time_s"])} \\| {f(p_front[0])} | '
            f'{f(front["overshoot_m"], 100)} \\| {f(p_front[1], 100)} |')
    return '\n'.join(lines)


def run(argv: list[str]) -> int:
    parser = argparse.ArgumentParser(prog='collab-uav demo', description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument('--out', metavar='DIR', help='output folder')
    parser.add_argument('--duration', type=float, metavar='S', help='sim seconds per scenario')
    args = parser.parse_args(argv)
    from collab_uav_control.gains_cli import run as gains

    from collab_uav_tools.commands.mission import run as mission

    print('== LQR gains (paper Tables 3 and 4) ==', flush=True)
    status = gains([])
    stamp = datetime.now(timezone.utc).strftime('%Y%m%dT%H%M%SZ')
    out = Path(args.out) if args.out else Path('runs') / f'demo-{stamp}'
    domain = os.environ.get('ROS_DOMAIN_ID', '42')
    results = {}
    for name in SCENARIOS:
        print(f'\n== mission {name} (paper section 7.2) ==', flush=True)
        extra = ['--duration', str(args.duration)] if args.duration else []
        code = mission(['--scenario', name, '--out', str(out / name), '--domain-id', domain,
                        *extra])
        if code != 0:
            print(f'collab-uav demo: mission {name} failed (exit {code})', file=sys.stderr)
            return code
        results[name[-1]] = (name, json.loads((out / name / 'metrics.json').read_text()))
    table = comparison_table(results)
    (out / 'table5.md').write_text(table + '\n')
    print('\n== Table 5: step analysis, simulation vs the paper\'s flights ==\n')
    print(table)
    print(f'\nfolders: {", ".join(str(out / n) for n in SCENARIOS)}  (bag/, report.md, '
          'positions.png each); this table: ' + str(out / 'table5.md'))
    print('Why the numbers differ from the flights: docs/reproduction.md')
    return status
