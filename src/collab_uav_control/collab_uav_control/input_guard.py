"""Freshness and validity of controller inputs, on a steady clock (pure; the node injects the clock).

Safety decisions use a monotonic clock, not ROS time, so they still fire when ``/clock`` stops.
"""
from __future__ import annotations

import time
from collections.abc import Callable, Iterable


class InputGuard:
    """Tracks when each named input last arrived valid, and counts rejected (non-finite) inputs."""

    def __init__(self, names: Iterable[str], timeout_s: float,
                 clock: Callable[[], float] = time.monotonic):
        if not timeout_s > 0.0:
            raise ValueError(f'timeout_s must be > 0, got {timeout_s}')
        self.timeout_s = timeout_s
        self.clock = clock
        self._last: dict[str, float | None] = {n: None for n in names}
        self.rejected: dict[str, int] = {n: 0 for n in self._last}
        self.hover_periods = 0

    def mark_fresh(self, name: str) -> None:
        """Record a valid sample of ``name`` now."""
        self._last[name] = self.clock()

    def mark_rejected(self, name: str) -> None:
        """Count an invalid (non-finite or malformed) sample of ``name``; it does not refresh it."""
        self.rejected[name] += 1

    def mark_stale(self, name: str) -> None:
        """Treat ``name`` as stale now (its DDS deadline was missed), until its next sample."""
        self._last[name] = -float('inf')

    def stale_inputs(self) -> list[str]:
        """Inputs never received, or not received within the timeout."""
        now = self.clock()
        return [n for n, t in self._last.items() if t is None or now - t > self.timeout_s]

    def age_s(self, name: str) -> float | None:
        t = self._last[name]
        return None if t is None else self.clock() - t
