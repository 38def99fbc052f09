"""Bag recorder: what ``ros2 bag record`` gives, on rclpy + rosbags (rosbag2 MCAP bags).

The recorder finds topics with the graph API, periodically, so topics that appear late are
recorded too; it subscribes with ``raw=True`` (the CDR bytes as they came off the wire, never
deserialized) and writes them with the ``rosbags`` writer into a standard rosbag2 bag: a directory
with ``metadata.yaml`` and one ``.mcap`` (or ``.db3``) file, each connection carrying its message
definition, type hash (RIHS01) and the publishers' offered QoS profiles, so ``ros2 bag info``/
``play`` of a ROS 2 Jazzy install, Foxglove and ``mcap_ros2`` all read it.

Log time = the receive time on the recorder node's clock (sim time under ``use_sim_time``), as
rosbag2 does.

In-process::

    recorder = BagRecorder(node, 'runs/bag1')      # the caller spins ``node``
    ...
    recorder.close()                               # metadata.yaml written; bag readable

Loses no reliable message: subscriptions keep every sample they receive until it is written
(images excepted, which keep ``qos_depth``), and on SIGINT/SIGTERM the process first writes what
it has already received (until 0.3 s pass without a message, at most 3 s), then closes the bag.

As a process (SIGINT/SIGTERM close the bag cleanly)::

    python -m collab_uav_tools.recorder --out runs/bag1 [--topics T ...] [--exclude REGEX]
        [--include-images] [--use-sim-time]
"""
from __future__ import annotations

import argparse
import datetime as _dt
import os
import re
import sys
import threading
import time
from collections.abc import Callable, Iterable, Sequence
from pathlib import Path
from typing import Any

from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.qos import QoSProfile

from collab_uav_tools.common import (
    OneLineParser,
    RosSession,
    ToolError,
    absolute_topic,
    adapted_qos,
    message_class,
    parse_or_report,
)

__all__ = ['BagRecorder', 'RecorderError', 'main', 'run', 'to_bag_qos']

# Camera streams are ~30 fps of 640×360×3 bytes each: left out unless asked for.
IMAGE_TOPIC = re.compile(r'/image_raw(/|$)')
# ROS "hidden" names: a component starting with an underscore.
HIDDEN_TOPIC = re.compile(r'(^|/)_')
_PRIMITIVES = {'bool', 'byte', 'char', 'float32', 'float64', 'int8', 'uint8', 'int16', 'uint16',
               'int32', 'uint32', 'int64', 'uint64', 'string', 'wstring'}


class RecorderError(ToolError):
    """The bag cannot be created, or a recorder setting is invalid."""


def _share_dirs(package: str) -> list[Path]:
    """Where ``<package>/msg/*.msg`` may live: the venv's share/, then every AMENT_PREFIX_PATH."""
    ament = os.environ.get('AMENT_PREFIX_PATH', '')
    prefixes = [Path(sys.prefix)] + [Path(p) for p in ament.split(os.pathsep) if p]
    return [prefix / 'share' / package for prefix in prefixes]


def _field_refs(desc: Any) -> Iterable[str]:
    """Message type names a rosbags field description refers to (through arrays too)."""
    kind, rest = desc
    if kind.name == 'NAME':
        yield rest
    elif kind.name in ('ARRAY', 'SEQUENCE'):
        yield from _field_refs(rest[0])


class _Definitions:
    """Message definitions and RIHS01 hashes, from rosbags' Jazzy store or the .msg files."""

    def __init__(self) -> None:
        from rosbags.typesys import Stores, get_typestore
        self.store = get_typestore(Stores.ROS2_JAZZY)

    def _load_from_share(self, msgtype: str) -> None:
        """Register ``msgtype`` and the types it uses from installed .msg files."""
        from rosbags.typesys import get_types_from_msg
        pending, found = [msgtype], {}
        while pending:
            name = pending.pop()
            if name in found or name in self.store.fielddefs:
                continue
            package, kind, typename = name.split('/')
            for share in _share_dirs(package):
                file = share / kind / f'{typename}.msg'
                if file.is_file():
                    break
            else:
                raise RecorderError(f'no definition of {name} (no {package}/{kind}/'
                                    f'{typename}.msg under {sys.prefix}/share or '
                                    'AMENT_PREFIX_PATH)')
            types = get_types_from_msg(file.read_text(), name)
            found.update(types)
            for _, fields in types.values():
                for _, desc in fields:
                    pending.extend(_field_refs(desc))
        self.store.register(found)

    def get(self, msgtype: str) -> tuple[str, str]:
        """(message definition text in ros2msg format, RIHS01 hash) of ``msgtype``."""
        if msgtype not in self.store.fielddefs:
            self._load_from_share(msgtype)
        msgdef, _ = self.store.generate_msgdef(msgtype, ros_version=2)
        return msgdef, self.store.hash_rihs01(msgtype)


def _ns_to_qostime(nanoseconds: int) -> Any:
    from rosbags.interfaces import QosTime
    return QosTime(int(nanoseconds) // 10**9, int(nanoseconds) % 10**9)


def to_bag_qos(profile: QoSProfile) -> Any:
    """An rclpy QoS profile as a rosbags ``Qos`` (the metadata.yaml offered_qos_profiles item).

    Infinite durations stay RMW_DURATION_INFINITE split in sec/nsec (9223372036 s 854775807 ns),
    which is what rosbag2 writes and reads back as infinite.
    """
    from rosbags.interfaces import Qos, QosDurability, QosHistory, QosLiveliness, QosReliability

    def enum(cls: Any, policy: Any) -> Any:
        return cls.__members__.get(getattr(policy, 'name', str(policy)), cls.UNKNOWN)

    return Qos(enum(QosHistory, profile.history), int(profile.depth),
               enum(QosReliability, profile.reliability), enum(QosDurability, profile.durability),
               _ns_to_qostime(profile.deadline.nanoseconds),
               _ns_to_qostime(profile.lifespan.nanoseconds),
               enum(QosLiveliness, profile.liveliness),
               _ns_to_qostime(profile.liveliness_lease_duration.nanoseconds),
               bool(profile.avoid_ros_namespace_conventions))


class BagRecorder:
    """Records topics of the node's graph into a rosbag2 bag (MCAP by default).

    The caller owns and spins ``node``; the recorder adds a discovery timer and one raw
    subscription per recorded topic to it. Thread-safe: the node may be spun by a
    multi-threaded executor.

    A topic is subscribed once it has a publisher (its QoS is matched to the publishers': best
    effort if any is, transient local if all are). With ``use_sim_time``, messages that arrive
    before the first /clock are stamped 0, as rosbag2 does.
    """

    def __init__(self, node: Node, path: str | Path, *, topics: Sequence[str] | None = None,
                 exclude: str | None = None, include_images: bool = False,
                 include_hidden: bool = False, storage: str = 'mcap', version: int = 9,
                 discovery_period_s: float = 0.5, qos_depth: int = 100) -> None:
        """Create the bag at ``path`` and start recording.

        Args:
            node: the node that subscribes; its clock stamps the messages (sim time when the
                node has ``use_sim_time``).
            path: bag directory to create; it must not exist.
            topics: absolute topic names to record (recorded once they appear); None: all.
            exclude: regular expression; topics it matches (``re.search``) are not recorded.
            include_images: record ``*/image_raw`` topics even when not named in ``topics``.
            include_hidden: record hidden topics (a name component starting with ``_``).
            storage: ``'mcap'`` or ``'sqlite3'``.
            version: rosbag2 metadata version, 8 or 9 (Jazzy writes 9).
            discovery_period_s: how often the graph is searched for new topics [s].
            qos_depth: history depth of the image subscriptions (frames queued while
                writing); every other subscription keeps all it receives until written.

        Raises:
            RecorderError: the bag cannot be created or an argument is invalid.
        """
        from rosbags.rosbag2 import StoragePlugin, Writer, WriterError

        plugins = {'mcap': StoragePlugin.MCAP, 'sqlite3': StoragePlugin.SQLITE3}
        if storage not in plugins:
            raise RecorderError(f'storage must be one of {sorted(plugins)}, not {storage!r}')
        if version not in (8, 9):
            raise RecorderError(f'rosbag2 version must be 8 or 9, not {version!r}')
        if not discovery_period_s > 0 or qos_depth < 1:
            raise RecorderError('discovery_period_s must be > 0 and qos_depth >= 1')
        try:
            self._exclude = re.compile(exclude) if exclude else None
        except re.error as exc:
            raise RecorderError(f'bad --exclude regular expression {exclude!r}: {exc}') from None
        self.path = Path(path)
        self.node = node
        self._topics = None if topics is None else {absolute_topic(t) for t in topics}
        self._include_images = include_images
        self._include_hidden = include_hidden
        self._qos_depth = int(qos_depth)
        self._lock = threading.Lock()
        self._definitions = _Definitions()
        self._connections: dict[str, Any] = {}
        self._subscriptions: dict[str, Any] = {}
        self._counts: dict[str, int] = {}
        self._skipped: set[str] = set()  # topics refused once, with a logged reason
        self._closed = False
        self.write_errors = 0  # messages that could not be written (the first one is logged)
        try:
            self._writer = Writer(self.path, version=version, storage_plugin=plugins[storage])
            self._writer.open()
        except (WriterError, OSError) as exc:
            raise RecorderError(f'cannot create bag {str(self.path)!r}: {exc}') from None
        # Discovery runs on the steady clock: with use_sim_time the node clock stands still until
        # /clock arrives, and the topics of a simulator that waits for us must be found first.
        self._steady = Clock(clock_type=ClockType.STEADY_TIME)
        self._timer = node.create_timer(discovery_period_s, self.discover, clock=self._steady)
        self.discover()

    # -- what is recorded -----------------------------------------------------------------
    def wants(self, topic: str) -> bool:
        """Whether ``topic`` passes the include/exclude rules."""
        if self._exclude and self._exclude.search(topic):
            return False
        if self._topics is not None:
            return topic in self._topics  # named topics are recorded whatever their kind
        if not self._include_hidden and HIDDEN_TOPIC.search(topic):
            return False
        if not self._include_images and IMAGE_TOPIC.search(topic):
            return False
        return True

    def _skip(self, topic: str, reason: str) -> None:
        if topic not in self._skipped:
            self._skipped.add(topic)
            self.node.get_logger().warning(f'not recording {topic}: {reason}')

    def discover(self) -> None:
        """Subscribe to every wanted topic that has appeared (with publishers) since last time."""
        if self._closed:
            return
        for topic, types in self.node.get_topic_names_and_types():
            if topic in self._subscriptions or topic in self._skipped or not self.wants(topic):
                continue
            if len(types) != 1:
                self._skip(topic, f'it has several types {types}')
                continue
            publishers = self.node.get_publishers_info_by_topic(topic)
            if not publishers:
                continue  # only subscribers so far: no QoS to match, look again later
            self._subscribe(topic, types[0], [p.qos_profile for p in publishers],
                            publishers[0].topic_type_hash)

    def _subscribe(self, topic: str, msgtype: str, offered: list[QoSProfile],
                   graph_hash: str) -> None:
        try:
            cls = message_class(msgtype)
            msgdef, rihs01 = self._definitions.get(msgtype)
        except Exception as exc:  # noqa: BLE001 - any failure to describe the type skips it
            self._skip(topic, str(exc))
            return
        if graph_hash and str(graph_hash) != rihs01:
            self.node.get_logger().warning(
                f'{topic}: type hash on the graph {graph_hash} differs from the definition '
                f'recorded ({rihs01}); the publisher uses another version of {msgtype}')
        with self._lock:
            if self._closed:
                return
            self._connections[topic] = self._writer.add_connection(
                topic, msgtype, msgdef=msgdef, rihs01=rihs01,
                offered_qos_profiles=[to_bag_qos(p) for p in offered])
            self._counts[topic] = 0
        # Every sample received is kept until it is written: the callbacks can lag a lockstep
        # graph by seconds (docs/decisions.md, "The recorder keeps every sample"). Images keep
        # qos_depth: a backlog of 0.7 MB frames would grow without bound.
        keep_all = msgtype != 'sensor_msgs/msg/Image'
        self._subscriptions[topic] = self.node.create_subscription(
            cls, topic, self._callback(topic),
            adapted_qos(offered, self._qos_depth, keep_all=keep_all), raw=True)
        self.node.get_logger().info(f'recording {topic} [{msgtype}]')

    def _callback(self, topic: str) -> Callable[[bytes], None]:
        clock = self.node.get_clock()

        def write(data: bytes) -> None:
            t_ns = clock.now().nanoseconds  # receive time on the node's (possibly sim) clock
            with self._lock:
                if self._closed:
                    return
                try:
                    self._writer.write(self._connections[topic], t_ns, data)
                except Exception as exc:  # noqa: BLE001 - e.g. disk full: keep the bag closable
                    self.write_errors += 1
                    if self.write_errors == 1:
                        self.node.get_logger().error(f'cannot write {topic} to the bag: {exc}')
                    return
                self._counts[topic] += 1
        return write

    # -- results and shutdown -------------------------------------------------------------
    @property
    def counts(self) -> dict[str, int]:
        """Messages written so far, per recorded topic."""
        with self._lock:
            return dict(self._counts)

    @property
    def topics(self) -> list[str]:
        """The topics subscribed so far (sorted)."""
        return sorted(self._subscriptions)

    @property
    def closed(self) -> bool:
        """Whether :meth:`close` ran."""
        return self._closed

    def close(self) -> dict[str, int]:
        """Stop recording, finish the storage file and write metadata.yaml; idempotent.

        Returns:
            messages written per topic.
        """
        with self._lock:
            if self._closed:
                return dict(self._counts)
            self._closed = True
            if not any(self._counts.values()):
                # rosbags would write the "no message yet" sentinel 2**63-1 as the start time.
                self._writer.min_timestamp = self._writer.max_timestamp = 0
            self._writer.close()
        destroy: list[Callable[[], Any]] = [lambda: self.node.destroy_timer(self._timer)]
        destroy += [lambda s=sub: self.node.destroy_subscription(s)
                    for sub in self._subscriptions.values()]
        for call in destroy:
            try:
                call()
            except Exception:  # noqa: BLE001 - the node or its context may be gone already
                pass
        return dict(self._counts)

    def __enter__(self) -> BagRecorder:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


# -- process entry point ------------------------------------------------------------------
def _parser() -> argparse.ArgumentParser:
    parser = OneLineParser(prog='collab-uav record',
                           description='Record topics into a rosbag2 bag (MCAP) until Ctrl-C.')
    parser.add_argument('--out', '-o', help='bag directory to create (default: '
                        'runs/rosbag2_YYYY_MM_DD-HH_MM_SS; runs/ is git-ignored)')
    parser.add_argument('--topics', nargs='+', metavar='TOPIC',
                        help='record only these topics (default: all)')
    parser.add_argument('--exclude', '-x', metavar='REGEX', help='do not record matching topics')
    parser.add_argument('--include-images', action='store_true',
                        help='also record */image_raw topics')
    parser.add_argument('--include-hidden-topics', action='store_true')
    parser.add_argument('--use-sim-time', action='store_true',
                        help='stamp messages with /clock time')
    parser.add_argument('--storage', '-s', choices=['mcap', 'sqlite3'], default='mcap')
    parser.add_argument('--discovery-period', type=float, default=0.5, metavar='S',
                        help='search the graph for new topics every S seconds (default 0.5)')
    parser.add_argument('--duration', '-d', type=float, metavar='S',
                        help='stop after S seconds (default: until SIGINT/SIGTERM)')
    return parser


#: On stop, go on writing what the subscriptions still hold until none has come for DRAIN_QUIET_S,
#: at most DRAIN_LIMIT_S [s] (a live graph never goes quiet; a stopped one does at once).
DRAIN_QUIET_S = 0.3
DRAIN_LIMIT_S = 3.0


def drain(session: RosSession, recorder: BagRecorder) -> int:
    """Write the messages already received when the stop came (the subscriptions keep every
    sample until it is written, and a recorder starved of CPU can be seconds behind the graph).
    Returns how many were written while draining."""
    start = last_change = time.monotonic()
    first = last = sum(recorder.counts.values())
    while (time.monotonic() - last_change < DRAIN_QUIET_S
           and time.monotonic() - start < DRAIN_LIMIT_S):
        session.spin_once(0.05)
        total = sum(recorder.counts.values())
        if total != last:
            last, last_change = total, time.monotonic()
    return last - first


def run(argv: Sequence[str] | None = None) -> int:
    """``collab-uav record``: record until SIGINT/SIGTERM (or --duration); 0 on a clean close."""
    parser = _parser()
    args, status = parse_or_report(parser, sys.argv[1:] if argv is None else argv)
    if args is None:
        return status
    out = args.out or str(Path('runs') / _dt.datetime.now().strftime('rosbag2_%Y_%m_%d-%H_%M_%S'))
    if Path(out).exists():
        print(f'{parser.prog}: error: {out} exists already; give a new --out', file=sys.stderr)
        return 2
    try:
        Path(out).parent.mkdir(parents=True, exist_ok=True)
    except OSError as err:
        print(f'{parser.prog}: error: cannot create the folder of {out}: {err}', file=sys.stderr)
        return 2

    with RosSession('collab_uav_recorder', use_sim_time=args.use_sim_time) as session:
        try:
            recorder = BagRecorder(session.node, out, topics=args.topics, exclude=args.exclude,
                                   include_images=args.include_images,
                                   include_hidden=args.include_hidden_topics,
                                   storage=args.storage,
                                   discovery_period_s=args.discovery_period)
        except RecorderError as exc:
            print(f'{parser.prog}: error: {exc}', file=sys.stderr)
            return 2
        try:
            # Returns on SIGINT/SIGTERM (RosSession.stop) or after --duration.
            session.spin_until(lambda: False, args.duration, step_s=0.1)
            drain(session, recorder)
        finally:
            counts = recorder.close()
            print(f'recorded {sum(counts.values())} messages on {len(counts)} topics into {out}',
                  flush=True)
    return 0


def main() -> None:
    """Console entry point."""
    raise SystemExit(run(sys.argv[1:]))


if __name__ == '__main__':
    main()
