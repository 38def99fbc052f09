"""References that take effect at their header stamp (pure).

A reference stamped in the future (a scenario publishes each change one control period ahead) takes
effect at the first state sample whose stamp reaches it, so lockstep simulations are deterministic
whatever the order in which DDS delivers the reference and the state. A reference stamped zero
(unset) or in the past takes effect at once, as an operator's or teleop's does.
"""
from __future__ import annotations

import bisect

import numpy as np


class ReferenceSchedule:
    """Pending references ordered by activation time, and the one in force."""

    def __init__(self, initial: np.ndarray | None = None, max_pending: int = 1000):
        self.current = None if initial is None else np.asarray(initial, dtype=float).copy()
        self._times: list[float] = []
        self._values: list[np.ndarray] = []
        self.max_pending = max_pending
        self.dropped = 0

    def add(self, activation_s: float, value: np.ndarray) -> None:
        """Queue ``value`` to take effect at sim time ``activation_s`` (0 = immediately)."""
        value = np.asarray(value, dtype=float).copy()
        if activation_s <= 0.0:
            self.current = value
            return
        i = bisect.bisect_right(self._times, activation_s)
        self._times.insert(i, activation_s)
        self._values.insert(i, value)
        if len(self._times) > self.max_pending:  # bounded memory against a flood
            self._times.pop(0)
            self._values.pop(0)
            self.dropped += 1

    def has_any(self) -> bool:
        """True once any reference has been given (in force or pending)."""
        return self.current is not None or bool(self._times)

    def at(self, t_s: float) -> np.ndarray | None:
        """The reference in force at ``t_s``, applying every pending one due by then."""
        while self._times and self._times[0] <= t_s + 1e-9:
            self._times.pop(0)
            self.current = self._values.pop(0)
        return None if self.current is None else self.current.copy()

    def reset_pending(self) -> None:
        """Drop the pending references (a time jump backwards: they belong to another timeline)."""
        self._times.clear()
        self._values.clear()
