"""``collab-uav``: the command users reach for, in place of launch files and the ros2 CLI.

Each subcommand lives in its own module and is imported only when used, so ``collab-uav gains``
starts fast and needs no ROS graph.
"""
from __future__ import annotations

import importlib
import sys

# subcommand → (module, function taking argv and returning an exit status, one-line help)
SUBCOMMANDS: dict[str, tuple[str, str, str]] = {
    'gains': ('collab_uav_control.gains_cli', 'run',
              "print the LQR gains next to the paper's Tables 3 and 4"),
    'mission': ('collab_uav_sim.tools.mission', 'run',
                'fly a scenario through the node graph in simulation and record a bag'),
    'sweep': ('collab_uav_sim.tools.sweep', 'run',
              'many missions side by side (seeds, parameter grid): summary of every figure'),
    'report': ('collab_uav_sim.report', 'run',
               "the paper's figures of merit from a bag: metrics.json, report.md, plots"),
    'topic': ('collab_uav_sim.tools.topic', 'run', 'list, info, echo, hz: like `ros2 topic`'),
    'replay': ('collab_uav_sim.tools.replay', 'run', 'republish a bag with its timing'),
    'teleop': ('collab_uav_sim.tools.teleop', 'run',
               "keyboard control of the front UAV's reference"),
    'emulate': ('collab_uav_sim.tools.emulate', 'run',
                'emulated AR.Drone 2.0s on loopback addresses, backed by the simulator'),
    'fly': ('collab_uav_sim.tools.fly', 'run',
            'the flight graph with two ardrone_bridge processes (real or emulated drones)'),
    'graph': ('collab_uav_sim.tools.graph_picture', 'run',
              'draw the live node graph (nodes and topics) as a PNG'),
    'record': ('collab_uav_sim.tools.recorder', 'run', 'record topics into a rosbag2 MCAP bag'),
    'demo': ('collab_uav_sim.demo', 'run', 'what `make demo` runs'),
}

USAGE = 'usage: collab-uav {' + ','.join(SUBCOMMANDS) + '} [options]   (collab-uav CMD --help)'


def main(argv: list[str] | None = None) -> int:
    """Dispatch ``collab-uav CMD ...``; exit status 2 with a one-line reason on bad usage."""
    args = sys.argv[1:] if argv is None else list(argv)
    if not args or args[0] in ('-h', '--help'):
        print(USAGE)
        for name, (_, _, text) in SUBCOMMANDS.items():
            print(f'  {name:10s} {text}')
        return 0 if args else 2
    name, rest = args[0], args[1:]
    if name not in SUBCOMMANDS:
        print(f'collab-uav: unknown command {name!r}; {USAGE}', file=sys.stderr)
        return 2
    module, function, _ = SUBCOMMANDS[name]
    return int(getattr(importlib.import_module(module), function)(rest) or 0)


if __name__ == '__main__':
    raise SystemExit(main())
