"""The AR.Drone 2.0 link: AT commands out, navdata and video in, with the bridge's safety timers.

Pure Python (no rclpy), in three layers:

* :mod:`.core` — :class:`LinkCore`, the protocol state machine (handshake, keep-alive and
  command watchdogs, navdata sequence and session supervision, the SECURITY detector): no
  sockets, no threads, no clock; time comes in as ``now``. Unit tests drive it on a fake clock.
* :mod:`.io` — :class:`ArdroneLink`, the sockets and threads that drive the core.
* :mod:`.video_worker` — the video client in a worker process of its own, so H.264 decoding
  never holds the GIL the keep-alive needs.

This package re-exports the names its users import (``from ardrone_bridge.link import ...``);
those of the I/O layers on first use, so importing the core loads no socket, process or codec.
"""
from __future__ import annotations

import importlib

from .core import (NAVDATA_TRIGGER, SECURITY_REASONS, LinkConfig, LinkConfigError, LinkCore,
                   SecurityAlarm, TickOutput, check_drone_address, flight_phase, next_tick,
                   resolve_bind_address)

#: name → module of the names imported on first use
_LAZY = {'ArdroneLink': '.io', 'video_worker': '.video_worker',
         'video_worker_main': '.video_worker'}

__all__ = [
    'NAVDATA_TRIGGER',
    'LinkConfigError',
    'LinkConfig',
    'TickOutput',
    'SecurityAlarm',
    'SECURITY_REASONS',
    'flight_phase',
    'next_tick',
    'LinkCore',
    'ArdroneLink',
    'video_worker',
    'video_worker_main',
    'check_drone_address',
    'resolve_bind_address',
]


def __getattr__(name: str):
    module = _LAZY.get(name)
    if module is None:
        raise AttributeError(f'module {__name__!r} has no attribute {name!r}')
    return getattr(importlib.import_module(module, __name__), name)
