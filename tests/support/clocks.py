"""Steady clocks that tests hand to nodes (``steady_clock=``), so no watchdog depends on load."""
from __future__ import annotations


class FakeSteadyClock:
    """A steady clock the test advances by hand (``clock.t += 0.3``): watchdogs fire exactly when
    the test says, however slow the machine is."""

    def __init__(self, t: float = 1000.0):
        self.t = t

    def __call__(self) -> float:
        return self.t


class FrozenSteadyClock:
    """A steady clock that never advances: inputs never go stale, no watchdog ever hovers."""

    def __call__(self) -> float:
        return 1000.0
