"""Waiting for events in-process: one ``spin_until`` for every executor-driven test."""
from __future__ import annotations

import time
from collections.abc import Callable


def spin_until(executor, predicate: Callable[[], bool], timeout_s: float = 5.0,
               step_s: float = 0.01) -> bool:
    """Spin ``executor`` until ``predicate()`` holds; False if it still does not after ``timeout_s``.

    The timeout is a give-up bound for a broken graph, not a timing requirement: make it generous
    (a busy machine delays discovery and delivery by seconds) and assert on the event itself.
    """
    deadline = time.monotonic() + timeout_s
    while True:
        executor.spin_once(timeout_sec=step_s)  # first: what was just published is taken in
        if predicate():
            return True
        if time.monotonic() >= deadline:
            return False


def spin_for_events(executor, count: Callable[[], int], at_least: int,
                    timeout_s: float = 10.0) -> int:
    """Spin until ``count()`` reaches ``at_least``; returns the final count (for the message)."""
    spin_until(executor, lambda: count() >= at_least, timeout_s)
    return count()


class Spinner:
    """Gives ``spin_until`` anything that spins with ``spin(timeout_s)`` (e.g. the mission's
    Progress follower)."""

    def __init__(self, spin: Callable[[float], object]):
        self._spin = spin

    def spin_once(self, timeout_sec: float) -> None:
        self._spin(timeout_sec)
