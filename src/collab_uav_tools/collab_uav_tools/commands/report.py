"""``collab-uav report``: the paper's figures of merit from a bag: metrics.json, report.md, plots.

Works from the bag alone (any mission folder, or a bag recorded by hand); see
:mod:`collab_uav_tools.report` for what is computed.
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

from collab_uav_tools import report as _report
from collab_uav_tools.bag_reader import BagError
from collab_uav_tools.report import ReportError, markdown_report, report_bag


def run(argv: list[str]) -> int:
    parser = argparse.ArgumentParser(prog='collab-uav report', description=_report.__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument('bag', metavar='BAG_OR_DIR', help='a bag directory, its .mcap file, or '
                        'a mission folder holding bag/')
    parser.add_argument('--out', metavar='DIR', help='where to write (default: beside the bag)')
    parser.add_argument('--no-plots', action='store_true')
    args = parser.parse_args(argv)
    target = Path(args.bag)
    if (target / 'bag').is_dir():
        target = target / 'bag'
    try:
        metrics = report_bag(target, Path(args.out) if args.out else None, not args.no_plots)
    except (BagError, ReportError) as err:
        print(f'collab-uav report: error: {err}', file=sys.stderr)
        return 2
    out = Path(args.out) if args.out else (target.parent if target.name == 'bag' else target)
    print(markdown_report(metrics, str(target)))
    print(f'wrote {out / "metrics.json"}, {out / "report.md"}'
          + ('' if args.no_plots else f', {out / "positions.png"}, {out / "axis_*.png"}'))
    return 0
