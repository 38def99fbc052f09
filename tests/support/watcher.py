"""The suite's one test subscriber for graph tests: :class:`SteadyWatcher`.

It spins in its own thread on its own rclpy context, and keeps each message with

- ``source``: the DDS source timestamp [s, system clock], taken by the publisher's middleware
  when it wrote the message. Latencies of what the graph does are differences of source
  timestamps on the acting side ("the supervisor published the hold 0.05 s after the simulator
  published the first pose outside"): neither this process's GIL, its other threads nor a
  backlog it processes late can bend them;
- ``receipt``: ``time.monotonic()`` when this process got it, only for ending a wait or a flight;
- ``value``: what ``convert`` made of the message.

Faults are gated on the watcher being matched with the publishers it watches
(:meth:`wait_matched`) and on events it has seen (:meth:`wait_for`), never on a wall-clock moment.
"""
from __future__ import annotations

import threading
import time
from collections.abc import Callable
from typing import Any, NamedTuple


class Sample(NamedTuple):
    receipt: float   # [s, monotonic, this process]
    source: float    # [s, system clock, the publisher]
    value: Any


def source_seconds(info) -> float:
    """A message's DDS source timestamp [s, system clock] (rclpy message info)."""
    return info['source_timestamp'] * 1e-9


class SteadyWatcher:
    """Subscribe with :meth:`subscribe`, read with :meth:`samples`, wait with :meth:`wait_for`."""

    def __init__(self, domain_id: int, name: str = 'test_watcher'):
        import rclpy
        from rclpy.context import Context
        self._rclpy = rclpy
        self.context = Context()
        rclpy.init(context=self.context, domain_id=domain_id)
        self.node = rclpy.create_node(name, context=self.context)
        self.executor = rclpy.executors.SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.lock = threading.RLock()  # re-entrant: a test may hold it while reading
        self._series: dict[str, list[Sample]] = {}
        self._subscriptions: dict[str, Any] = {}
        self._running = True
        self._thread = threading.Thread(target=self._spin, daemon=True)
        self._thread.start()

    def subscribe(self, key: str, msg_type, topic: str, qos,
                  convert: Callable[[Any], Any] = lambda m: m, many: bool = False) -> None:
        """Record ``topic`` under ``key``; ``convert`` gives the value kept (``many``: it returns a
        list of values, each kept as one sample, e.g. the statuses of one DiagnosticArray)."""
        series = self._series.setdefault(key, [])

        def on_message(msg, info) -> None:
            receipt, source = time.monotonic(), source_seconds(info)
            values = convert(msg) if many else [convert(msg)]
            with self.lock:
                series.extend(Sample(receipt, source, v) for v in values if v is not None)
        self._subscriptions[key] = self.node.create_subscription(msg_type, topic, on_message, qos)

    def samples(self, key: str) -> list[Sample]:
        with self.lock:
            return list(self._series[key])

    def values(self, key: str) -> list:
        return [s.value for s in self.samples(key)]

    def first(self, key: str, predicate: Callable[[Sample], bool] = lambda s: True):
        with self.lock:
            return next((s for s in self._series[key] if predicate(s)), None)

    def wait_for(self, predicate: Callable[[], bool], timeout_s: float,
                 poll: Callable[[], None] | None = None) -> bool:
        """Wait until ``predicate()`` holds (``poll()``, e.g. ``graph.check``, is called between
        looks); False after ``timeout_s``, a give-up bound for a broken graph, not a criterion."""
        deadline = time.monotonic() + timeout_s
        while not predicate():
            if time.monotonic() > deadline:
                return False
            if poll is not None:
                poll()
            time.sleep(0.02)
        return True

    def matched(self, *keys: str) -> bool:
        """Every subscription of ``keys`` (all by default) is matched with a publisher."""
        subs = [self._subscriptions[k] for k in (keys or self._subscriptions)]
        return all(s.get_publisher_count() > 0 for s in subs)

    def wait_matched(self, *keys: str, timeout_s: float = 60.0, poll=None) -> bool:
        return self.wait_for(lambda: self.matched(*keys), timeout_s, poll)

    def node_names(self) -> list[str]:
        return self.node.get_node_names()

    def _spin(self) -> None:
        while self._running and self.context.ok():
            try:
                self.executor.spin_once(timeout_sec=0.01)
            except Exception:  # shutdown while spinning
                if self._running:
                    raise

    def close(self) -> None:
        self._running = False
        self._thread.join(timeout=2.0)
        self.executor.shutdown()
        self.node.destroy_node()
        self._rclpy.try_shutdown(context=self.context)

    def __enter__(self) -> SteadyWatcher:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
