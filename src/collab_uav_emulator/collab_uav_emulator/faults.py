"""Seeded packet faults on one stream: loss, delay, duplication, corruption (pure).

:class:`FaultConfig` says what happens to a stream's packets; :class:`FaultInjector` decides it
for one packet at a time: ``apply(data)`` returns the copies to send and their delays (none when
the packet is lost), every draw from the stream's own seeded generator, so a run repeats. It
only decides: the owner of the stream applies the delays
(:class:`~collab_uav_emulator.wire.EmulatorWire` holds delayed navdata until due;
:class:`~collab_uav_emulator.drone.EmulatedDrone` applies the copies of an AT datagram at once).

Imports numpy and :mod:`collab_uav_emulator.errors` only: no sockets, no threads, no clock, no
rclpy.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from collab_uav_emulator.errors import EmulatorError

__all__ = ['FaultConfig', 'FaultInjector']


@dataclass(frozen=True)
class FaultConfig:
    """Seeded faults applied to one packet stream.

    Args:
        loss: probability of dropping a packet, [0, 1].
        delay_s: extra latency of every packet [s] (>= 0).
        duplicate: probability of sending a packet twice, [0, 1].
        corrupt: probability of flipping one random byte of a packet, [0, 1].
        seed: random seed of the stream.
    """

    loss: float = 0.0
    delay_s: float = 0.0
    duplicate: float = 0.0
    corrupt: float = 0.0
    seed: int = 0

    def __post_init__(self) -> None:
        for name in ('loss', 'duplicate', 'corrupt'):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and 0.0 <= value <= 1.0):
                raise EmulatorError(f'fault {name}={value!r} must be a probability in [0, 1]')
        if not (isinstance(self.delay_s, (int, float)) and 0.0 <= self.delay_s <= 10.0):
            raise EmulatorError(f'fault delay_s={self.delay_s!r} must be in [0, 10] s')

    @property
    def active(self) -> bool:
        return bool(self.loss or self.delay_s or self.duplicate or self.corrupt)


class FaultInjector:
    """Applies a :class:`FaultConfig` to packets: ``apply(data) -> [(delay_s, bytes), ...]``."""

    def __init__(self, config: FaultConfig) -> None:
        self.config = config
        self.rng = np.random.default_rng(config.seed)
        self.counts = {'lost': 0, 'duplicated': 0, 'corrupted': 0, 'passed': 0}

    def apply(self, data: bytes) -> list[tuple[float, bytes]]:
        """The copies of ``data`` to send and their delays [s] (empty when lost)."""
        c = self.config
        if not c.active:
            self.counts['passed'] += 1
            return [(0.0, data)]
        if c.loss and self.rng.random() < c.loss:
            self.counts['lost'] += 1
            return []
        if c.corrupt and data and self.rng.random() < c.corrupt:
            buf = bytearray(data)
            i = int(self.rng.integers(len(buf)))
            buf[i] ^= 1 << int(self.rng.integers(8))
            data = bytes(buf)
            self.counts['corrupted'] += 1
        out = [(c.delay_s, data)]
        if c.duplicate and self.rng.random() < c.duplicate:
            out.append((c.delay_s, data))
            self.counts['duplicated'] += 1
        self.counts['passed'] += 1
        return out
