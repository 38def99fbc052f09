"""The emulated drones' sockets: UDP 5554 (navdata), UDP 5556 (AT), TCP 5555 (PaVE video).

:class:`EmulatorPorts` holds the port numbers (reference §1). :class:`EmulatorWire` binds them on
each drone's own address (the node accepts loopback addresses only: 127.0.0.2, 127.0.0.3 ...) and
serves every drone from one thread: it hands AT datagrams (stamped with the kernel's receive time,
``SO_TIMESTAMPNS``, when available) and navdata triggers to the drone under the lock it shares
with the simulator thread, sends the navdata the drone has due from port 5554 to the trigger's
source (holding the copies a navdata delay fault delays until they are due), and writes the PaVE
frames the runner hands it to the video clients.

Imports socket, select, threading, time (its default steady clock),
:mod:`collab_uav_emulator.drone` (what it serves) and :mod:`collab_uav_emulator.errors`: no
simulator, no rclpy.
"""
from __future__ import annotations

import heapq
import select
import socket
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass

from collab_uav_emulator.drone import EmulatedDrone
from collab_uav_emulator.errors import EmulatorError

__all__ = ['EmulatorPorts', 'EmulatorWire']


@dataclass(frozen=True)
class EmulatorPorts:
    """The drone's ports (reference §1)."""

    navdata: int = 5554
    video: int = 5555
    at: int = 5556


class _Endpoint:
    """The sockets of one emulated drone on its own address."""

    def __init__(self, drone: EmulatedDrone, ports: EmulatorPorts) -> None:
        ip = drone.config.ip
        self.drone = drone
        self.nav = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.at = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.video = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
        self.video.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        self.video_clients: list[socket.socket] = []
        self.video_needs_idr = False
        try:
            self.nav.bind((ip, ports.navdata))
            self.at.bind((ip, ports.at))
            self.video.bind((ip, ports.video))
            self.video.listen(2)
        except OSError as err:
            self.close()
            raise EmulatorError(f'{drone.config.name}: cannot bind {ip} ports '
                                f'{ports.navdata}/{ports.at}/{ports.video}: {err}') from None
        for s in (self.nav, self.at, self.video):
            s.setblocking(False)
        # Kernel receive timestamps on the AT socket: the record of command times must not
        # include this process's own scheduling delays (reliability cases #1, #2).
        self.kernel_stamps = False
        option = getattr(socket, 'SO_TIMESTAMPNS', None)
        if option is not None:
            try:
                self.at.setsockopt(socket.SOL_SOCKET, option, 1)
                self.kernel_stamps = True
            except OSError:
                pass

    def close(self) -> None:
        for s in (self.nav, self.at, self.video, *self.video_clients):
            try:
                s.close()
            except OSError:
                pass
        self.video_clients = []


class EmulatorWire:
    """UDP 5554/5556 and TCP 5555 of every emulated drone, served by one thread.

    Args:
        drones: the emulated drones (each binds its own ``config.ip``).
        ports: the port numbers.
        lock: lock shared with whoever calls the drones' :meth:`EmulatedDrone.control` /
            :meth:`EmulatedDrone.observe` (the simulator thread).
        clock: steady clock [s].
    """

    def __init__(self, drones: list[EmulatedDrone], ports: EmulatorPorts | None = None,
                 lock: threading.Lock | None = None,
                 clock: Callable[[], float] = time.monotonic) -> None:
        ips = [d.config.ip for d in drones]
        if len(set(ips)) != len(ips):
            raise EmulatorError(f'two emulated drones share an address: {ips}')
        self.ports = ports or EmulatorPorts()
        self.lock = lock or threading.Lock()
        self.clock = clock
        self.endpoints: list[_Endpoint] = []
        try:
            for drone in drones:
                self.endpoints.append(_Endpoint(drone, self.ports))
        except EmulatorError:
            self.close()
            raise
        #: while False, navdata triggers are read and dropped (the drones are "not powered
        #: yet": a launcher holds them until the controllers are up)
        self.answer_triggers = True
        self.triggers_dropped = 0
        self._delayed: list[tuple[float, int, int, bytes, tuple[str, int]]] = []
        self._counter = 0
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self.video_bytes_dropped = 0

    def start(self) -> None:
        self._thread = threading.Thread(target=self._loop, name='emulator-wire', daemon=True)
        self._thread.start()

    def stop(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=2.0)
        self.close()

    def close(self) -> None:
        for endpoint in self.endpoints:
            endpoint.close()

    def send_video(self, index: int, frames_bytes: list[bytes], is_idr: bool) -> None:
        """Write PaVE frames to the video clients of drone ``index`` (a client that cannot keep
        up loses frames and waits for the next IDR, like a congested TCP stream)."""
        endpoint = self.endpoints[index]
        if endpoint.video_needs_idr and not is_idr:
            return
        endpoint.video_needs_idr = False
        data = b''.join(frames_bytes)
        for client in list(endpoint.video_clients):
            try:
                sent = client.send(data)
                if sent < len(data):
                    # a partial frame would corrupt the stream; send the rest blocking (short)
                    client.settimeout(0.05)
                    client.sendall(data[sent:])
                    client.setblocking(False)
            except (BlockingIOError, socket.timeout):
                self.video_bytes_dropped += len(data)
                endpoint.video_needs_idr = True
                client.setblocking(False)
            except OSError:
                endpoint.video_clients.remove(client)
                client.close()

    def video_client_count(self, index: int) -> int:
        return len(self.endpoints[index].video_clients)

    def _loop(self) -> None:
        readers = {}
        for endpoint in self.endpoints:
            readers[endpoint.nav] = (endpoint, 'nav')
            readers[endpoint.at] = (endpoint, 'at')
            readers[endpoint.video] = (endpoint, 'video')
        while not self._stop.is_set():
            try:
                ready, _, _ = select.select(list(readers), [], [], self._select_timeout())
            except (OSError, ValueError):
                if self._stop.is_set():
                    return
                continue
            now = self.clock()
            for sock in ready:
                endpoint, kind = readers[sock]
                try:
                    if kind == 'video':
                        client, _ = sock.accept()
                        client.setblocking(False)
                        endpoint.video_clients.append(client)
                        endpoint.video_needs_idr = True
                        continue
                    stamp = now
                    if kind == 'at' and endpoint.kernel_stamps:
                        data, ancillary, _, source = sock.recvmsg(65535, 64)
                        stamp = self._kernel_time(ancillary, now)
                    else:
                        data, source = sock.recvfrom(65535)
                except OSError:
                    continue
                if kind == 'nav' and not self.answer_triggers:
                    self.triggers_dropped += 1
                    continue
                with self.lock:
                    if kind == 'at':
                        endpoint.drone.receive_at(data, stamp)
                    else:
                        endpoint.drone.receive_trigger(data, source, now)
            self._send_navdata(now)

    def _select_timeout(self) -> float:
        """Sleep until the next navdata packet or delayed send is due (at most 10 ms)."""
        now = self.clock()
        due = [now + 0.01]
        if self._delayed:
            due.append(self._delayed[0][0])
        with self.lock:
            for endpoint in self.endpoints:
                nxt = endpoint.drone._next_navdata_at
                if endpoint.drone.client is not None and nxt is not None:
                    due.append(nxt)
        return min(max(min(due) - now, 0.0), 0.01)

    def _kernel_time(self, ancillary, fallback: float) -> float:
        """SCM_TIMESTAMPNS (CLOCK_REALTIME) → this wire's steady clock, or ``fallback``."""
        import struct
        for level, kind, data in ancillary:
            if level == socket.SOL_SOCKET and len(data) >= 16:
                sec, nsec = struct.unpack('qq', data[:16])
                real = sec + nsec * 1e-9
                # offset realtime → steady, measured now (stable over a run; bounded by now)
                stamp = real + (self.clock() - time.time())
                return min(stamp, fallback)
        return fallback

    def _send_navdata(self, now: float) -> None:
        for i, endpoint in enumerate(self.endpoints):
            with self.lock:
                client = endpoint.drone.client
                packets = endpoint.drone.navdata_due(now) if client is not None else []
            for delay, data in packets:
                if delay > 0:
                    self._counter += 1
                    heapq.heappush(self._delayed, (now + delay, self._counter, i, data, client))
                else:
                    self._sendto(endpoint, data, client)
        while self._delayed and self._delayed[0][0] <= now:
            _, _, i, data, client = heapq.heappop(self._delayed)
            self._sendto(self.endpoints[i], data, client)

    @staticmethod
    def _sendto(endpoint: _Endpoint, data: bytes, client) -> None:
        try:
            endpoint.nav.sendto(data, client)  # from port 5554, as the drone (reference §1)
        except OSError:
            pass
