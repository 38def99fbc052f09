"""``collab-uav record``: record topics into a rosbag2 MCAP bag until Ctrl-C (or --duration).

The recorder is also the process a mission starts (``python -m collab_uav_tools.recorder``), so
its command line lives with it in :mod:`collab_uav_tools.recorder`.
"""
from __future__ import annotations

from collab_uav_tools.recorder import run

__all__ = ['run']
