"""The link's I/O: the sockets and threads that drive :class:`~ardrone_bridge.link.core.LinkCore`.

:class:`ArdroneLink` owns the AT and navdata UDP sockets (bound to ``bind_address``, ephemeral
ports) and three threads: the tick thread (the core's :meth:`~LinkCore.tick` every ``tick_s`` on
the steady clock, :func:`~ardrone_bridge.link.core.next_tick`'s absolute schedule), the navdata
receive thread (every datagram to :meth:`~LinkCore.on_navdata` with its source and receive time),
and the video thread, which reads the frames of the video worker process
(:mod:`ardrone_bridge.link.video_worker`). A lock serialises the core between them and the
callers' commands. Pure Python (no rclpy).
"""
from __future__ import annotations

import collections
import os
import select
import socket
import sys
import threading
import time
from collections.abc import Callable

from ..at_commands import Pcmd
from ..errors import DecodeCounters
from ..navdata import NavdataPacket
from ..video import DecodedFrame
from .core import NAVDATA_TRIGGER, LinkConfig, LinkCore, SecurityAlarm, next_tick
from .video_worker import read_message, start_video_worker, stop_video_worker

__all__ = ['ArdroneLink']


class ArdroneLink:
    """Sockets and threads of one drone link around :class:`LinkCore`.

    Args:
        config: the link settings.
        on_navdata: called with ``(packet, receive_time)`` for every accepted navdata packet
            (receive thread).
        on_video_frame: called with ``(frame, receive_time)`` for every decoded image (video
            thread).
        clock: steady clock [s] (``time.monotonic``); tests may pass their own.
        on_security_alarm: called with ``(alarm, receive_time)`` when a SECURITY alarm is
            latched (receive thread, right after the offending packet and before
            ``on_navdata``: the alarm goes out first).
    """

    def __init__(self, config: LinkConfig,
                 on_navdata: Callable[[NavdataPacket, float], None] | None = None,
                 on_video_frame: Callable[[DecodedFrame, float], None] | None = None,
                 clock: Callable[[], float] = time.monotonic,
                 on_security_alarm: Callable[[SecurityAlarm, float], None] | None = None,
                 ) -> None:
        self.config = config
        self.clock = clock
        self.counters = DecodeCounters()
        self.core = LinkCore(config, self.counters)
        self.on_navdata = on_navdata
        self.on_video_frame = on_video_frame
        self.on_security_alarm = on_security_alarm
        self.lock = threading.Lock()
        self._stop = threading.Event()
        self._threads: list[threading.Thread] = []
        self.at_sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.nav_sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        try:
            self.at_sock.bind((config.bind_address, 0))
            self.nav_sock.bind((config.bind_address, 0))
        except OSError:
            self.close()
            raise
        self.video_connected = False
        self.video_counters: dict[str, int] = {}
        self.tick_nice = 0
        self.tick_gaps: collections.deque[float] = collections.deque(maxlen=2000)

    # ------------------------------------------------------------------ life cycle
    def start(self) -> None:
        """Start the tick, navdata and (if enabled) video threads.

        The interpreter's thread switch interval is lowered to 1 ms so the tick thread gets the
        GIL promptly after its sleep (the default 5 ms, times a few busy threads, shows in the
        keep-alive gaps).
        """
        if sys.getswitchinterval() > 0.001:
            sys.setswitchinterval(0.001)
        targets = [self._tick_loop, self._navdata_loop]
        if self.config.video:
            targets.append(self._video_loop)
        for target in targets:
            thread = threading.Thread(target=target, name=f'ardrone-{target.__name__}',
                                      daemon=True)
            thread.start()
            self._threads.append(thread)

    def stop(self) -> None:
        """Stop the threads and close the sockets (no further packet is sent)."""
        self._stop.set()
        for thread in self._threads:
            thread.join(timeout=2.0)
        self._threads.clear()
        self.close()

    def close(self) -> None:
        for sock in (self.at_sock, self.nav_sock):
            try:
                sock.close()
            except OSError:
                pass

    def local_addresses(self) -> dict[str, tuple[str, int]]:
        """``getsockname()`` of the AT and navdata sockets."""
        return {'at': self.at_sock.getsockname(), 'navdata': self.nav_sock.getsockname()}

    # ------------------------------------------------------------------ commands (any thread)
    def set_command(self, pcmd: Pcmd | None) -> None:
        with self.lock:
            self.core.set_command(pcmd, self.clock())

    def takeoff(self) -> None:
        with self.lock:
            self.core.takeoff(self.clock())

    def land(self) -> None:
        with self.lock:
            self.core.land(self.clock())

    def reset(self) -> bool:
        with self.lock:
            return self.core.reset(self.clock())

    def clear_security_alarm(self) -> bool:
        with self.lock:
            return self.core.clear_security_alarm(self.clock())

    def status(self) -> dict[str, object]:
        with self.lock:
            out = self.core.status(self.clock())
        gaps = sorted(self.tick_gaps)
        if gaps:
            out['tick_gap_p99_ms'] = round(1000 * gaps[min(len(gaps) - 1,
                                                           int(0.99 * len(gaps)))], 1)
            out['tick_gap_max_ms'] = round(1000 * gaps[-1], 1)
        out.update(self.video_counters)
        out['video_connected'] = self.video_connected
        out['tick_nice'] = self.tick_nice
        return out

    # ------------------------------------------------------------------ threads
    def _tick_loop(self) -> None:
        c = self.config
        # The keep-alive is the safety-critical thread: ask the kernel to prefer it. Lowering
        # the nice value needs privilege (root, CAP_SYS_NICE or `ulimit -e`); without it the
        # thread keeps the default priority and the attempt is only reported.
        if c.tick_nice < 0:
            try:
                os.setpriority(os.PRIO_PROCESS, threading.get_native_id(), c.tick_nice)
                self.tick_nice = c.tick_nice
            except (AttributeError, OSError):
                self.counters.increment('link.tick_priority_refused')
        next_at = self.clock()
        last_sent: float | None = None
        while not self._stop.is_set():
            now = self.clock()
            with self.lock:
                out = self.core.tick(now)
            try:
                if out.send_trigger:
                    self.nav_sock.sendto(NAVDATA_TRIGGER, (c.drone_ip, c.navdata_port))
                for datagram in out.datagrams:
                    self.at_sock.sendto(datagram, (c.drone_ip, c.at_port))
            except OSError:
                self.counters.increment('link.send_errors')
            if last_sent is not None:
                self.tick_gaps.append(now - last_sent)
            last_sent = now
            # Absolute schedule on the steady clock: no drift; after a stall, resynchronise.
            next_at, delay = next_tick(next_at, self.clock(), c.tick_s)
            if delay > 0:
                self._stop.wait(delay)

    def _navdata_loop(self) -> None:
        while not self._stop.is_set():
            try:
                ready, _, _ = select.select([self.nav_sock], [], [], 0.1)
                if not ready:
                    continue
                data, source = self.nav_sock.recvfrom(65535)
            except (OSError, ValueError):
                if self._stop.is_set():
                    return
                self.counters.increment('link.receive_errors')
                time.sleep(0.01)
                continue
            now = self.clock()
            with self.lock:
                latched = self.core.security_alarm
                packet = self.core.on_navdata(data, source, now)
                raised = self.core.security_alarm
            if raised is not None and raised is not latched and self.on_security_alarm:
                self.on_security_alarm(raised, now)
            if packet is not None and self.on_navdata is not None:
                self.on_navdata(packet, now)

    def _video_loop(self) -> None:
        """Receive decoded frames from the video worker process and hand them to the callback
        (the worker keeps H.264 decoding off this interpreter's GIL, see
        :mod:`~ardrone_bridge.link.video_worker`)."""
        c = self.config
        try:
            worker = start_video_worker(c.drone_ip, c.video_port, c.bind_address,
                                        c.video_reconnect_s)
        except OSError:
            self.counters.increment('link.video_worker_failed')
            return
        assert worker.stdout is not None
        reader = worker.stdout
        try:
            while not self._stop.is_set():
                ready, _, _ = select.select([reader], [], [], 0.2)
                if not ready:
                    if worker.poll() is not None:
                        self.counters.increment('link.video_worker_died')
                        return
                    continue
                message = read_message(reader)
                if message is None:
                    return
                kind, payload = message
                if kind == 'frame':
                    frame, = payload
                    if self.on_video_frame is not None:
                        self.on_video_frame(frame, self.clock())
                elif kind == 'status':
                    counters, connected = payload
                    self.video_counters = counters
                    self.video_connected = connected
        finally:
            self.video_connected = False
            stop_video_worker(worker)
