"""``collab-uav demo`` (what ``make demo`` runs).

Until the simulator and the mission runner land, the demo prints the LQR gain table that the
identified model reproduces (paper Tables 3 and 4).
"""
from __future__ import annotations

import argparse


def run(argv: list[str]) -> int:
    parser = argparse.ArgumentParser(prog='collab-uav demo', description=__doc__)
    parser.parse_args(argv)
    from collab_uav_control.gains_cli import run as gains
    return gains([])
