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
    'mission': ('collab_uav_tools.commands.mission', 'run',
                'fly a scenario through the node graph in simulation and record a bag'),
    'sweep': ('collab_uav_tools.commands.sweep', 'run',
              'many missions side by side (seeds, parameter grid): summary of every figure'),
    'report': ('collab_uav_tools.commands.report', 'run',
               "the paper's figures of merit from a bag: metrics.json, report.md, plots"),
    'topic': ('collab_uav_tools.commands.topic', 'run', 'list, info, echo, hz: like `ros2 topic`'),
    'replay': ('collab_uav_tools.commands.replay', 'run', 'republish a bag with its timing'),
    'teleop': ('collab_uav_tools.commands.teleop', 'run',
               "keyboard control of the front UAV's reference"),
    'emulate': ('collab_uav_tools.commands.emulate', 'run',
                'emulated AR.Drone 2.0s on loopback addresses, backed by the simulator'),
    'fly': ('collab_uav_tools.commands.fly', 'run',
            'the flight graph with two ardrone_bridge processes (real or emulated drones)'),
    'graph': ('collab_uav_tools.commands.graph', 'run',
              'draw the live node graph (nodes and topics) as a PNG'),
    'record': ('collab_uav_tools.commands.record', 'run', 'record topics into a rosbag2 MCAP bag'),
    'demo': ('collab_uav_tools.commands.demo', 'run', 'what `make demo` runs'),
    # offline tools: they regenerate a packaged config file from data
    'identify-model': ('collab_uav_control.identification', 'main',
                       'fit the AR.Drone design model to the DevKit responses '
                       '(--write: config/ardrone_model.yaml)'),
    'fit-colours': ('collab_uav_estimation.fit_colours', 'main',
                    "fit the target markers' YCbCr colour models from labelled images"),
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
