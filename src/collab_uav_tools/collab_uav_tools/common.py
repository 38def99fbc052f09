"""What the command-line tools share: message classes from type strings, QoS matching, a ROS
session with quiet Ctrl-C handling, and an argument parser whose errors fit on one line."""
from __future__ import annotations

import argparse
import importlib
import signal
import threading
import time
from collections.abc import Callable, Sequence
from types import TracebackType
from typing import Any

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

__all__ = ['RosSession', 'ToolError', 'UsageError', 'OneLineParser', 'absolute_topic',
           'adapted_qos', 'message_class']


class ToolError(RuntimeError):
    """A tool cannot do what was asked (unknown topic, type not installed): one-line reason."""


class UsageError(ValueError):
    """A bad command line: printed on one line, exit status 2."""


class OneLineParser(argparse.ArgumentParser):
    """ArgumentParser that raises :class:`UsageError` instead of printing usage and exiting."""

    def error(self, message: str) -> None:  # type: ignore[override]
        raise UsageError(message)


def parse_or_report(parser: argparse.ArgumentParser, argv: Sequence[str]
                    ) -> tuple[argparse.Namespace | None, int]:
    """Parse ``argv``; on error print ``prog: error: reason`` on one line.

    Returns:
        (namespace, 0) on success; (None, status) when the caller should return ``status``
        (2 for a usage error, 0 after --help).
    """
    import sys
    try:
        return parser.parse_args(list(argv)), 0
    except UsageError as exc:
        print(f'{parser.prog}: error: {exc}', file=sys.stderr)
        return None, 2
    except SystemExit as exc:  # --help printed its text
        return None, int(exc.code or 0)


def message_class(msgtype: str) -> type:
    """The rclpy message class of a ROS 2 type string such as ``geometry_msgs/msg/PoseStamped``.

    Raises:
        ToolError: malformed type string, or its Python package is not installed.
    """
    parts = msgtype.split('/')
    if len(parts) == 2:  # 'std_msgs/String' as ros2 accepts it
        parts = [parts[0], 'msg', parts[1]]
    if len(parts) != 3 or not all(parts):
        raise ToolError(f'malformed message type {msgtype!r} (expected pkg/msg/Type)')
    package, kind, name = parts
    try:
        return getattr(importlib.import_module(f'{package}.{kind}'), name)
    except (ImportError, AttributeError):
        raise ToolError(f'message type {msgtype} is not installed (no Python module '
                        f'{package}.{kind} with {name})') from None


def absolute_topic(topic: str) -> str:
    """``front/imu`` → ``/front/imu`` (the tools run in the root namespace)."""
    return topic if topic.startswith('/') else '/' + topic


def adapted_qos(offered: Sequence[QoSProfile], depth: int,
                keep_all: bool = False) -> QoSProfile:
    """The subscription QoS that matches every offered publisher profile (rosbag2's rule).

    Reliable only if all publishers are reliable (a reliable reader does not match a best-effort
    writer); transient-local only if all are (to receive their latched samples). ``keep_all``:
    the reader keeps every sample it has received until it is taken (``depth`` is then unused).
    """
    reliable = bool(offered) and all(p.reliability == ReliabilityPolicy.RELIABLE for p in offered)
    latched = bool(offered) and all(p.durability == DurabilityPolicy.TRANSIENT_LOCAL
                                    for p in offered)
    return QoSProfile(history=HistoryPolicy.KEEP_ALL if keep_all else HistoryPolicy.KEEP_LAST,
                      depth=depth,
                      reliability=(ReliabilityPolicy.RELIABLE if reliable
                                   else ReliabilityPolicy.BEST_EFFORT),
                      durability=(DurabilityPolicy.TRANSIENT_LOCAL if latched
                                  else DurabilityPolicy.VOLATILE))


class RosSession:
    """A private rclpy context + one node + an executor, for a command-line tool.

    SIGINT/SIGTERM (when entered in the main thread) only set :attr:`stop`, so the tool can
    finish cleanly and exit 0 without a traceback; rclpy's own signal handlers are not used.
    The domain comes from ``ROS_DOMAIN_ID`` as usual.
    """

    def __init__(self, name: str, *, use_sim_time: bool = False) -> None:
        """Args: name: node name; use_sim_time: the node's clock follows /clock."""
        self.name = name
        self.use_sim_time = use_sim_time
        self.stop = threading.Event()
        self.node: Any = None
        self.executor: Any = None
        self._context: Any = None
        self._previous: dict[int, Any] = {}

    def __enter__(self) -> RosSession:
        import rclpy
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.node import Node
        from rclpy.parameter import Parameter
        from rclpy.signals import SignalHandlerOptions

        if threading.current_thread() is threading.main_thread():
            for sig in (signal.SIGINT, signal.SIGTERM):
                self._previous[sig] = signal.signal(sig, lambda *_: self.stop.set())
        self._context = rclpy.Context()
        rclpy.init(context=self._context, signal_handler_options=SignalHandlerOptions.NO)
        overrides = [Parameter('use_sim_time', value=True)] if self.use_sim_time else []
        self.node = Node(self.name, context=self._context, parameter_overrides=overrides,
                         enable_rosout=False, start_parameter_services=False)
        self.executor = SingleThreadedExecutor(context=self._context)
        self.executor.add_node(self.node)
        return self

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None,
                 tb: TracebackType | None) -> None:
        import rclpy
        try:
            if self.executor is not None:
                self.executor.shutdown(timeout_sec=1.0)
            if self.node is not None:
                self.node.destroy_node()
        finally:
            rclpy.try_shutdown(context=self._context)
            for sig, handler in self._previous.items():
                signal.signal(sig, handler)

    def spin_once(self, timeout_s: float = 0.05) -> None:
        """Process ready callbacks, waiting at most ``timeout_s`` [s] (steady clock)."""
        self.executor.spin_once(timeout_sec=timeout_s)

    def spin_until(self, condition: Callable[[], Any], timeout_s: float | None,
                   step_s: float = 0.05) -> Any:
        """Spin until ``condition()`` is truthy (returned), ``timeout_s`` [s] passed or stop.

        Returns:
            the truthy value of ``condition()``, or None on timeout / stop.
        """
        end = None if timeout_s is None else time.monotonic() + timeout_s
        while not self.stop.is_set():
            value = condition()
            if value:
                return value
            if end is not None and time.monotonic() >= end:
                return None
            wait = step_s if end is None else max(0.0, min(step_s, end - time.monotonic()))
            self.spin_once(wait)
        return None

    def spin_for(self, duration_s: float) -> None:
        """Spin for ``duration_s`` [s] of steady time (or until stop)."""
        self.spin_until(lambda: False, duration_s)

    def topic_types(self, topic: str) -> list[str]:
        """The types of ``topic`` on the graph now (empty when unknown)."""
        return dict(self.node.get_topic_names_and_types()).get(topic, [])

    def wait_for_topic(self, topic: str, timeout_s: float) -> list[str]:
        """The types of ``topic`` once discovery shows it (empty after ``timeout_s`` [s])."""
        return self.spin_until(lambda: self.topic_types(topic), timeout_s) or []
