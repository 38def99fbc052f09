"""The ``collab-uav`` application: what a user runs in place of launch files and the ros2 CLI.

- ``cli``: the ``collab-uav`` console script; one module per subcommand in ``commands/``.
- ``specs/``: the process-graph builder (which nodes a mission, a flight or an emulation starts,
  with which parameters), from a typed options object; ``bringup`` starts and stops such a graph.
- ``recorder`` and ``bag_reader``: rosbag2 MCAP bags written and read; ``metrics`` and ``report``:
  the paper's figures of merit from a bag.

Modules are imported only when used, so ``collab-uav gains`` starts fast and needs no ROS graph.
"""

__version__ = "0.1.0"
