"""The video client of the link, in a worker process of its own, and the pipe to it.

Decoding H.264 holds an interpreter's GIL for milliseconds at a time; in a process of its own it
cannot delay the 30 ms keep-alive of the link's tick thread. The worker is a plain
``python -c`` child (:func:`start_video_worker`: no fork of a process with DDS threads, no
re-import of ``__main__``) that runs :func:`video_worker`: TCP to the drone's video port, PaVE
parsing and H.264 decoding (:class:`~ardrone_bridge.video.ArdroneVideoDecoder`). Messages come
back on its stdout, pickled and length-prefixed (:func:`encode_message`, :func:`read_message`);
closing its stdin stops it (:func:`stop_video_worker`).
"""
from __future__ import annotations

import os
import pickle
import select
import socket
import subprocess
import sys
import time
from typing import BinaryIO

from ..video import ArdroneVideoDecoder

__all__ = [
    'WORKER_CODE',
    'start_video_worker',
    'stop_video_worker',
    'encode_message',
    'read_message',
    'video_worker_main',
    'video_worker',
]

#: What the worker's interpreter runs (``python -c``); its argv is ``video_worker_main``'s.
WORKER_CODE = ('import sys; from ardrone_bridge.link.video_worker import video_worker_main; '
               'video_worker_main(sys.argv[1:])')


# ---------------------------------------------------------------------- the parent's side
def start_video_worker(drone_ip: str, video_port: int, bind_address: str,
                       reconnect_s: float) -> subprocess.Popen:
    """Start the worker process (stdin and stdout are pipes, unbuffered).

    Raises:
        OSError: the interpreter could not be started.
    """
    return subprocess.Popen(
        [sys.executable, '-c', WORKER_CODE, drone_ip, str(video_port), bind_address,
         repr(float(reconnect_s))],
        stdin=subprocess.PIPE, stdout=subprocess.PIPE, bufsize=0)


def stop_video_worker(worker: subprocess.Popen) -> None:
    """Close its stdin (the worker's stop signal), wait 1 s for it (then kill it), close its
    stdout."""
    assert worker.stdin is not None and worker.stdout is not None
    try:
        worker.stdin.close()
    except OSError:
        pass
    try:
        worker.wait(timeout=1.0)
    except subprocess.TimeoutExpired:
        worker.kill()
        worker.wait(timeout=1.0)
    worker.stdout.close()


def encode_message(message: tuple) -> bytes:
    """One message on the pipe: its pickle, after its length (4 bytes, little-endian)."""
    data = pickle.dumps(message, protocol=pickle.HIGHEST_PROTOCOL)
    return len(data).to_bytes(4, 'little') + data


def read_message(stream: BinaryIO) -> tuple | None:
    """The next message of :func:`encode_message` on ``stream`` (blocks until it is complete);
    None at the end of the stream."""
    head = _read_exactly(stream, 4)
    if head is None:
        return None
    body = _read_exactly(stream, int.from_bytes(head, 'little'))
    if body is None:
        return None
    return pickle.loads(body)  # our own child: trusted


def _read_exactly(stream: BinaryIO, size: int) -> bytes | None:
    chunks = []
    while size > 0:
        chunk = stream.read(size)
        if not chunk:
            return None
        chunks.append(chunk)
        size -= len(chunk)
    return b''.join(chunks)


# ---------------------------------------------------------------------- the worker's side
class _StdioChannel:
    """The worker's side: pickled, length-prefixed messages on stdout; stdin EOF = stop."""

    def __init__(self) -> None:
        self._out = os.fdopen(1, 'wb', buffering=0, closefd=False)

    def send(self, message) -> None:
        self._out.write(encode_message(message))

    def poll(self) -> bool:
        ready, _, _ = select.select([0], [], [], 0)
        return bool(ready)

    def recv(self):
        data = os.read(0, 4096)
        return ('stop', None) if not data else ('noop', None)


def video_worker_main(argv: list[str]) -> None:
    """Entry of the video worker process: ``drone_ip video_port bind_address reconnect_s``."""
    drone_ip, port, bind_address, reconnect_s = argv
    try:
        video_worker(_StdioChannel(), drone_ip, int(port), bind_address, float(reconnect_s))
    except (BrokenPipeError, KeyboardInterrupt):
        pass


def video_worker(conn, drone_ip: str, video_port: int, bind_address: str,
                 reconnect_s: float) -> None:
    """The video client, in a process of its own: TCP to ``(drone_ip, video_port)`` only, PaVE
    parsing and H.264 decoding; sends ``('frame', (DecodedFrame,))`` and, every second,
    ``('status', (counters, connected))`` on ``conn``. Stops on ``('stop', _)``, a closed pipe or
    the death of its parent."""
    parent_pid = os.getppid()
    decoder = ArdroneVideoDecoder()
    connected = False
    last_status = 0.0

    def report(force: bool = False) -> bool:
        nonlocal last_status
        now = time.monotonic()
        if force or now - last_status >= 1.0:
            last_status = now
            try:
                conn.send(('status', (decoder.counters.snapshot(), connected)))
            except (OSError, ValueError):
                return False
        return True

    def should_stop() -> bool:
        if os.getppid() != parent_pid:
            return True
        try:
            return conn.poll() and conn.recv()[0] == 'stop'
        except (EOFError, OSError):
            return True

    while not should_stop():
        sock = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
        try:
            sock.bind((bind_address, 0))
            sock.settimeout(1.0)
            sock.connect((drone_ip, video_port))
            if tuple(sock.getpeername()[:2]) != (drone_ip, video_port):
                decoder.counters.increment('link.foreign_video')
                raise OSError('unexpected video peer')
            connected = True
            decoder.counters.increment('link.video_connections')
            decoder.reset()
            report(force=True)
            sock.settimeout(0.2)
            while not should_stop():
                try:
                    chunk = sock.recv(65536)
                except socket.timeout:
                    if not report():
                        return
                    continue
                if not chunk:
                    break  # the drone closed the stream
                for frame in decoder.feed(chunk):
                    conn.send(('frame', (frame,)))
                if not report():
                    return
        except (OSError, ValueError):
            pass
        finally:
            connected = False
            sock.close()
        if not report(force=True):
            return
        deadline = time.monotonic() + reconnect_s
        while time.monotonic() < deadline:
            if should_stop():
                return
            time.sleep(0.05)
