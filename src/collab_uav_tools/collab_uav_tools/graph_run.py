"""Run a process graph in the foreground until Ctrl-C, a duration, or a process dying (shared by
``collab-uav emulate`` and ``collab-uav fly``). Pure Python, no rclpy."""
from __future__ import annotations

import os
import sys
import time
from datetime import datetime, timezone
from pathlib import Path

from collab_uav_tools.bringup import Graph, GraphError, ProcessSpec


def graph_env(domain_id: int | None) -> dict[str, str]:
    """The environment of the graph: loopback DDS discovery, the domain of the run."""
    env = dict(os.environ)
    env['ROS_AUTOMATIC_DISCOVERY_RANGE'] = env.get('ROS_AUTOMATIC_DISCOVERY_RANGE') or 'LOCALHOST'
    if domain_id is not None:
        env['ROS_DOMAIN_ID'] = str(domain_id)
    env.setdefault('ROS_DOMAIN_ID', '42')
    return env


def default_out(kind: str) -> Path:
    stamp = datetime.now(timezone.utc).strftime('%Y%m%dT%H%M%SZ')
    return Path('runs') / f'{kind}-{stamp}'


def run_graph(prog: str, specs: list[ProcessSpec], out: Path, env: dict[str, str],
              duration_s: float | None) -> int:
    """Start ``specs`` and wait for ``duration_s`` (None: until Ctrl-C); stop them all.

    Returns 0 on a normal stop (duration or Ctrl-C), 1 if a required process died. Logs in
    ``out/logs``.
    """
    graph = Graph(specs, out / 'logs', base_env=env)
    status = 0
    start = time.monotonic()
    try:
        graph.start()
        print(f'{prog}: started {", ".join(s.name for s in specs)} (domain '
              f'{env["ROS_DOMAIN_ID"]}, logs {out / "logs"}); Ctrl-C stops', file=sys.stderr)
        while duration_s is None or time.monotonic() - start < duration_s:
            time.sleep(0.1)
            graph.check()
    except KeyboardInterrupt:
        print(f'\n{prog}: stopping', file=sys.stderr)
    except GraphError as err:
        print(f'{prog}: error: {err}', file=sys.stderr)
        status = 1
    finally:
        codes = graph.stop()
    bad = {n: c for n, c in codes.items() if c not in (0, -2, 130)}
    if bad and status == 0 and duration_s is not None:
        print(f'{prog}: processes exited with {bad}', file=sys.stderr)
    return status
