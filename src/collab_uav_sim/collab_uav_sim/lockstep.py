"""The simulator's lockstep protocol: one pure state machine, fed events, returning decisions.

The simulator publishes the state of period k (sim time t_k) and advances to k+1 only when

- every vehicle of ``vehicles`` that is not *absent* has sent a command stamped t_k (the first
  command for a period is the one: a controller's watchdog hover sent later with the same stamp
  must not replace the command computed from the period's state), and
- with ``camera_sync``, the camera pipeline has acknowledged every frame published so far
  (``camera_frames_done``), or it is absent.

Rules on the wall clock (``now``, seconds of a steady clock):

============================  ==================================================================
start                         wait until ``ready()`` (every participant is in the graph), then
                              ``settle_s`` more for the data connections; or ``startup_timeout_s``
resend                        no advance ``resend_period_s`` after the last publication: re-send
                              the period (a message lost during discovery cannot stall the run)
command timeout               period 0: ``startup_timeout_s``; later ``command_timeout_s``: a
                              vehicle without a command for the period counts a timeout; in
                              period 0 it starts with the hover command, later its command
                              stream is lost: it becomes absent and is no longer waited for
bridge watchdog               an absent vehicle flies its last command until ``watchdog_s`` of
                              sim time after its last command that came in time, then hovers
rejoin                        an absent vehicle's command stamped within two periods before t_k
                              takes it back: it is flown from now on and waited for again
camera-ack timeout            no acknowledgement of the frames published within
                              ``camera_ack_timeout_s`` (or the command timeout) after the period's
                              publication: the pipeline is absent, not waited for
camera rejoin                 an acknowledgement of a frame from its silence on (stamped at or
                              after the frame it left unanswered): waited for again
============================  ==================================================================

No rclpy here: :class:`collab_uav_sim.simulator_node.SimulatorNode` feeds the events (commands,
frame acknowledgements, its publications, a tick of its steady clock) and does what the returned
:class:`Decision` says (start, resend, advance with the given commands), logging its events.
A period's sim time is kept as the simulator's float (the bridge watchdog compares seconds, as
the simulator always did); stamps are compared as integer nanoseconds.
"""
from __future__ import annotations

import math
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from collab_uav_common.errors import ConfigError
from collab_uav_sim.faults import COMMAND_WATCHDOG_S

NS_PER_S = 1_000_000_000

#: Decisions.
WAIT = 'wait'
START = 'start'        # publish period 0
RESEND = 'resend'      # re-send the current period's outputs
ADVANCE = 'advance'    # step with Decision.commands, then publish the next period

#: Events (Decision.events), for the node's log.
COMMAND_LOST = 'command_lost'
COMMAND_BACK = 'command_back'
CAMERA_TIMEOUT = 'camera_timeout'
CAMERA_BACK = 'camera_back'


def to_ns(t_s: float) -> int:
    return int(round(t_s * NS_PER_S))


def hover() -> np.ndarray:
    """The all-zero cmd_vel (vx, vy, vz, yaw rate fractions): level attitude, no climb."""
    return np.zeros(4)


@dataclass(frozen=True)
class LockstepConfig:
    """The lockstep's vehicles, period and timeouts (seconds; wall clock except ``period_s``)."""

    vehicles: tuple[str, ...]
    period_s: float
    command_timeout_s: float = 2.0
    startup_timeout_s: float = 30.0
    resend_period_s: float = 0.25
    camera_sync: bool = False
    camera_ack_timeout_s: float = 2.0
    settle_s: float = 0.5  # discovery matches the data connections after the graph shows a node
    watchdog_s: float = COMMAND_WATCHDOG_S

    def __post_init__(self):
        for key in ('period_s', 'command_timeout_s', 'startup_timeout_s', 'resend_period_s',
                    'camera_ack_timeout_s'):
            value = getattr(self, key)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
                raise ConfigError(f'must be a finite number > 0, got {value!r}', key=key)
        for key in ('settle_s', 'watchdog_s'):
            value = getattr(self, key)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value >= 0):
                raise ConfigError(f'must be a finite number >= 0, got {value!r}', key=key)


@dataclass(frozen=True)
class Event:
    """Something the node logs: a lost or returned command stream or camera pipeline."""

    kind: str
    vehicle: str = ''
    timeout_s: float = 0.0
    frame_ns: int = -1


@dataclass(frozen=True)
class Decision:
    action: str
    commands: Mapping[str, Any] = field(default_factory=dict)
    events: tuple[Event, ...] = ()


class Lockstep:
    """The lockstep protocol of one run. ``names``: every simulated vehicle (commands of those
    outside ``config.vehicles`` are accepted but never waited for); ``now``: the wall time the
    start-up wait begins."""

    def __init__(self, config: LockstepConfig, names: Iterable[str], now: float):
        self.config = config
        self.names = list(names)
        for name in config.vehicles:
            if name not in self.names:
                raise ConfigError(f'{name!r} is not a simulated vehicle '
                                  f'({", ".join(self.names)})', key='lockstep_vehicles')
        self.vehicles = list(dict.fromkeys(config.vehicles))
        self.period_ns = to_ns(config.period_s)
        self.started = False
        self.ready_since: float | None = None
        self.accepting = False  # the current period is out; commands for it count
        self.period = -1        # index of the period last published
        self.t = 0.0            # its sim time [s]
        self.wait_started = now
        self.last_publish = now
        self.pending: dict[str, dict[int, Any]] = {n: {} for n in self.names}
        # The command each vehicle flies, and the sim time of its last command that came in
        # time (the simulated bridge watchdog's reference).
        self.last_command: dict[str, Any] = {n: hover() for n in self.names}
        self.last_fresh_s: dict[str, float] = {n: 0.0 for n in self.names}
        self.absent: set[str] = set()
        self.command_timeouts: dict[str, int] = {n: 0 for n in self.names}
        self.resends = 0
        # Camera: newest frame published and acknowledged (stamps, ns); an unanswering pipeline
        # is absent from the frame it left unanswered until it acknowledges one from there on.
        self.frame_published_ns = -1
        self.frame_done_ns = -1
        self.camera_absent = False
        self.camera_unanswered_ns = -1
        self.camera_ack_timeouts = 0

    # ------------------------------------------------------------------------------ queries
    @property
    def frames_answered(self) -> bool:
        """Every frame published so far has been acknowledged (or is not waited for)."""
        return (not self.config.camera_sync or self.camera_absent
                or self.frame_done_ns >= self.frame_published_ns)

    def waiting_for(self) -> list[str]:
        """The vehicles whose command for the current period is still missing."""
        stamp = to_ns(self.t)
        return [n for n in self.vehicles if n not in self.absent and stamp not in self.pending[n]]

    # ------------------------------------------------------------------------------ events
    def published(self, now: float, t_s: float, resend: bool = False) -> None:
        """The node has published the period at sim time ``t_s`` (or re-sent the current one)."""
        if not resend:
            self.period += 1
            self.t = t_s
            self.wait_started = now
        self.last_publish = now
        self.accepting = True

    def on_frame_published(self, stamp_ns: int) -> None:
        self.frame_published_ns = stamp_ns

    def on_command(self, vehicle: str, stamp_ns: int, command: Any) -> Decision:
        if not self.accepting or vehicle not in self.pending:
            return Decision(WAIT)
        now_ns = to_ns(self.t)
        events = []
        if vehicle in self.absent and now_ns - 2 * self.period_ns <= stamp_ns <= now_ns:
            # Back: the lockstep ran on without it, so its answer to a recent period comes a
            # period late; it is flown from now on (a late command, as over a real link).
            self.absent.discard(vehicle)
            self.last_command[vehicle] = command
            self.last_fresh_s[vehicle] = self.t
            events.append(Event(COMMAND_BACK, vehicle))
        if stamp_ns != now_ns:
            return Decision(WAIT, events=tuple(events))
        self.pending[vehicle].setdefault(stamp_ns, command)  # the first command is the one
        return self._try_advance(events)

    def on_frame_done(self, stamp_ns: int) -> Decision:
        self.frame_done_ns = max(self.frame_done_ns, stamp_ns)
        events = []
        if self.camera_absent and stamp_ns >= self.camera_unanswered_ns:
            # it answers a frame from its silence on: wait for it again (it may be behind)
            self.camera_absent = False
            events.append(Event(CAMERA_BACK))
        if not self.accepting:
            return Decision(WAIT, events=tuple(events))
        return self._try_advance(events)

    def tick(self, now: float, ready: Callable[[], bool] = lambda: True) -> Decision:
        """The wall clock moved to ``now``; ``ready()`` says whether every participant is in the
        graph (asked only before the start, until it first says so)."""
        c = self.config
        if not self.started:
            if self.ready_since is None and ready():
                self.ready_since = now
            settled = self.ready_since is not None and now - self.ready_since > c.settle_s
            if settled or now - self.wait_started > c.startup_timeout_s:
                self.started = True
                return Decision(START)
            return Decision(WAIT)
        if not self.accepting:
            return Decision(WAIT)
        waited = now - self.wait_started
        timeout = c.startup_timeout_s if self.period == 0 else c.command_timeout_s
        if waited > timeout:
            events = []
            stamp = to_ns(self.t)
            for name in self.vehicles:
                if stamp in self.pending[name] or name in self.absent:
                    continue
                self.command_timeouts[name] += 1
                if self.period == 0:  # never commanded: start with its (hover) command
                    self.pending[name][stamp] = self.last_command[name]
                    continue
                self.absent.add(name)
                events.append(Event(COMMAND_LOST, name, timeout))
            if not self.frames_answered:
                events.append(self._camera_timed_out(timeout))
            return self._try_advance(events)
        if not self.frames_answered and self.period > 0 and waited > c.camera_ack_timeout_s:
            return self._try_advance([self._camera_timed_out(c.camera_ack_timeout_s)])
        if now - self.last_publish > c.resend_period_s:
            self.resends += 1
            return Decision(RESEND)
        return Decision(WAIT)

    # ------------------------------------------------------------------------------ internals
    def _camera_timed_out(self, timeout_s: float) -> Event:
        self.camera_ack_timeouts += 1
        self.camera_absent = True
        self.camera_unanswered_ns = self.frame_published_ns
        return Event(CAMERA_TIMEOUT, timeout_s=timeout_s, frame_ns=self.frame_published_ns)

    def _try_advance(self, events: list[Event]) -> Decision:
        stamp = to_ns(self.t)
        waiting = [n for n in self.vehicles if n not in self.absent]
        if not (all(stamp in self.pending[n] for n in waiting) and self.frames_answered):
            return Decision(WAIT, events=tuple(events))
        commands = {n: self.pending[n].pop(stamp) for n in waiting}
        for n in waiting:
            self.last_fresh_s[n] = self.t
        for n in sorted(self.absent):  # what the bridge's command watchdog sends (case 1)
            late = self.t - self.last_fresh_s[n]
            commands[n] = (self.last_command[n] if late < self.config.watchdog_s - 1e-9
                           else hover())
        for n in self.names:
            self.pending[n].clear()
        self.last_command.update(commands)
        self.accepting = False
        return Decision(ADVANCE, commands, tuple(events))
