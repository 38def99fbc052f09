#!/usr/bin/env python3
"""Regenerate the small mission bags of tests/data/ (see tests/data/README.md).

    cd /work/main
    ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST .venv/bin/python tests/data/make_bags.py

Each bag is a short lockstep mission (``collab-uav mission --scenario S --duration D --seed 1``),
so it is a pure function of the code, the scenario and the seed. What lands in tests/data/<name>/:
``bag/`` (rosbag2 MCAP, every topic of the run but camera images), ``metrics.json`` and
``report.md`` (the report computed at recording time, which the replay tests must reproduce), and
``mission.json``. Bags over ``MAX_BYTES`` are refused.
"""
from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

HERE = Path(__file__).resolve().parent
MAX_BYTES = 2_000_000

# name → (scenario, sim seconds). 12 s: 5 s of hover, the step at 5 s, 7 s of response.
BAGS: dict[str, tuple[str, float]] = {
    'step_x_12s': ('step_x', 12.0),
    'intermediary_filters_y_12s': ('intermediary_filters_y', 12.0),
    'vision_x_12s': ('vision_x', 12.0),
}


def make(name: str, scenario: str, duration_s: float, domain_id: int) -> Path:
    cli = str(Path(sys.executable).parent / 'collab-uav')
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / name
        env = dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST')
        cmd = [cli, 'mission', '--scenario', scenario, '--duration', f'{duration_s:g}',
               '--seed', '1', '--out', str(out), '--domain-id', str(domain_id), '--quiet']
        print(' '.join(cmd), file=sys.stderr)
        result = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=300)
        if result.returncode != 0:
            raise SystemExit(f'{name}: mission failed ({result.returncode}):\n'
                             f'{result.stderr[-3000:]}')
        size = sum(f.stat().st_size for f in (out / 'bag').iterdir())
        if size > MAX_BYTES:
            raise SystemExit(f'{name}: bag is {size} bytes, over the {MAX_BYTES} limit')
        target = HERE / name
        if target.exists():
            shutil.rmtree(target)
        target.mkdir()
        shutil.copytree(out / 'bag', target / 'bag')
        for f in ('metrics.json', 'report.md', 'mission.json'):
            shutil.copy2(out / f, target / f)
        # The report names the bag it read: keep the committed copy independent of the tmp dir.
        report = (target / 'report.md').read_text().replace(str(out), f'tests/data/{name}')
        (target / 'report.md').write_text(report)
        print(f'{target}: {size} bytes', file=sys.stderr)
        return target


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument('names', nargs='*', choices=[[], *BAGS], metavar='NAME',
                        help=f'bags to make (default all: {", ".join(BAGS)})')
    parser.add_argument('--domain-id', type=int, default=int(os.environ.get('ROS_DOMAIN_ID',
                                                                               '47')))
    args = parser.parse_args()
    for name in args.names or list(BAGS):
        scenario, duration = BAGS[name]
        make(name, scenario, duration, args.domain_id)
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
