"""Read rosbag2 bags (MCAP or sqlite3) into per-topic time series, without ROS.

Pure: uses the ``rosbags`` library only (no rclpy, no ``*_msgs``), so reports, notebooks and unit
tests can read the bags that ``collab-uav`` records. Messages come back as ``rosbags`` message
objects (dataclasses with the ROS field names, arrays as ``numpy.ndarray``).

Times are the bag's log time (for bags from :mod:`collab_uav_tools.recorder`: the ROS receive
time of the recorder's clock, i.e. sim time when it ran with ``use_sim_time``) in seconds since the
clock's epoch, unless a helper is asked for ``stamp='header'`` (the message's ``header.stamp``).

Typical use::

    bag = read_bag('runs/2026-12-14', topics=['/sim/front/pose'])
    t, xyz, q_xyzw = pose_series(bag, '/sim/front/pose')
"""
from __future__ import annotations

from collections.abc import Iterable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal, Union

import numpy as np

__all__ = ['BagError', 'BagInfo', 'BagNotFoundError', 'BagTopicError', 'BagTopicInfo',
           'RawMessage', 'bag_info', 'diagnostic_statuses', 'field_series', 'iter_raw',
           'pose_series', 'read_bag', 'resolve_bag_path', 'twist_series']

StampSource = Literal['log', 'header']
BagData = Mapping[str, Sequence[tuple[float, Any]]]
# What the series helpers accept: a bag path, or what read_bag returned.
BagLike = Union[str, Path, BagData]

_STORAGE_SUFFIXES = ('.mcap', '.db3')


class BagError(RuntimeError):
    """A bag cannot be read: not a rosbag2 bag, truncated, or inconsistent."""


class BagNotFoundError(BagError):
    """No file or directory at the bag path."""


class BagTopicError(BagError):
    """A requested topic is not in the bag, or its messages lack the fields a helper needs."""


@dataclass(frozen=True)
class BagTopicInfo:
    """One topic of a bag.

    Attributes:
        name: topic name, e.g. ``/front/imu``.
        msgtype: ROS 2 type string, e.g. ``sensor_msgs/msg/Imu``.
        count: number of messages recorded on the topic.
        offered_qos_profiles: ``rosbags.interfaces.Qos`` profiles offered by the recorded
            publishers (empty when the bag does not say).
    """

    name: str
    msgtype: str
    count: int
    offered_qos_profiles: tuple[Any, ...] = ()


@dataclass(frozen=True)
class BagInfo:
    """What ``ros2 bag info`` tells about a bag.

    Attributes:
        path: the path that was opened (bag directory, or storage file of a bag without
            metadata.yaml).
        start_ns: log time of the first message [ns] (0 for an empty bag).
        end_ns: log time of the last message [ns].
        message_count: messages over all topics.
        topics: topic name → :class:`BagTopicInfo`, sorted by name.
    """

    path: Path
    start_ns: int
    end_ns: int
    message_count: int
    topics: dict[str, BagTopicInfo] = field(default_factory=dict)

    @property
    def duration_s(self) -> float:
        """Time between the first and the last message [s]."""
        return max(0, self.end_ns - self.start_ns) * 1e-9


@dataclass(frozen=True)
class RawMessage:
    """One serialized message as stored: topic, type, log time [ns], CDR bytes."""

    topic: str
    msgtype: str
    log_time_ns: int
    data: bytes


def resolve_bag_path(path: str | Path) -> Path:
    """The path rosbags should open for ``path``: a bag directory, or its storage file.

    A directory without ``metadata.yaml`` but with exactly one ``.mcap``/``.db3`` file (a
    recording that was killed before it could write its metadata) resolves to that file.

    Raises:
        BagNotFoundError: nothing exists at ``path``.
        BagError: ``path`` is neither a rosbag2 directory nor a ``.mcap``/``.db3`` file.
    """
    p = Path(path).expanduser()
    if not p.exists():
        raise BagNotFoundError(f'no bag at {str(p)!r}: no such file or directory')
    if p.is_dir():
        if (p / 'metadata.yaml').is_file():
            return p
        storage = sorted(f for f in p.iterdir() if f.suffix in _STORAGE_SUFFIXES)
        if len(storage) == 1:
            return storage[0]
        raise BagError(f'{str(p)!r} is not a rosbag2 bag: no metadata.yaml'
                       + (f' and {len(storage)} storage files' if storage else
                          ' and no .mcap or .db3 file'))
    if p.name == 'metadata.yaml':
        return p.parent
    if p.suffix in _STORAGE_SUFFIXES:
        return p
    raise BagError(f'{str(p)!r} is not a rosbag2 bag (expected a bag directory, '
                   'a .mcap or a .db3 file)')


class _OpenBag:
    """Context manager around rosbags' AnyReader that turns its errors into BagError."""

    def __init__(self, path: str | Path) -> None:
        self.path = resolve_bag_path(path)
        self.reader: Any = None

    def __enter__(self) -> Any:
        from rosbags.highlevel import AnyReader
        from rosbags.typesys import Stores, get_typestore
        try:
            # The Jazzy store only serves bags that carry no message definitions.
            self.reader = AnyReader([self.path],
                                    default_typestore=get_typestore(Stores.ROS2_JAZZY))
            self.reader.open()
        except Exception as exc:  # rosbags raises several unrelated types (AnyReaderError, ...)
            raise BagError(f'cannot read bag {str(self.path)!r}: {exc}') from None
        return self.reader

    def __exit__(self, *exc: object) -> None:
        if self.reader is not None and self.reader.stack is not None:
            self.reader.close()


def bag_info(path: str | Path) -> BagInfo:
    """Topics, types, message counts and time span of the bag at ``path``.

    Raises:
        BagNotFoundError, BagError: see :func:`resolve_bag_path`; unreadable bag.
    """
    with _OpenBag(path) as reader:
        topics: dict[str, BagTopicInfo] = {}
        for conn in sorted(reader.connections, key=lambda c: c.topic):
            qos = tuple(getattr(conn.ext, 'offered_qos_profiles', ()) or ())
            old = topics.get(conn.topic)
            count = conn.msgcount + (old.count if old else 0)
            topics[conn.topic] = BagTopicInfo(conn.topic, conn.msgtype, count,
                                              (old.offered_qos_profiles if old else ()) + qos)
        count = sum(t.count for t in topics.values())
        start = reader.start_time if count else 0
        end = reader.end_time if count else 0
        # rosbags' end_time is one past the last message.
        return BagInfo(resolve_bag_path(path), start, max(start, end - 1), count, topics)


def _check_topics(reader: Any, topics: Iterable[str] | None) -> list[Any]:
    """The connections of the requested topics; BagTopicError names missing ones."""
    if topics is None:
        return list(reader.connections)
    wanted = list(topics)
    present = {c.topic for c in reader.connections}
    missing = [t for t in wanted if t not in present]
    if missing:
        raise BagTopicError(f'topic(s) {", ".join(missing)} not in the bag '
                            f'(topics: {", ".join(sorted(present)) or "none"})')
    return [c for c in reader.connections if c.topic in wanted]


def iter_raw(path: str | Path, topics: Iterable[str] | None = None) -> Iterator[RawMessage]:
    """Serialized messages of the bag in log-time order, without deserializing them.

    Args:
        path: bag directory (or ``.mcap``/``.db3`` file).
        topics: topics to read; None reads all.

    Raises:
        BagNotFoundError, BagError, BagTopicError.
    """
    with _OpenBag(path) as reader:
        connections = _check_topics(reader, topics)
        if not connections:  # an empty filter would mean "all" to rosbags
            return
        try:
            for conn, t_ns, data in reader.messages(connections=connections):
                yield RawMessage(conn.topic, conn.msgtype, int(t_ns), bytes(data))
        except BagError:
            raise
        except Exception as exc:
            raise BagError(f'cannot read bag {str(path)!r}: {exc}') from None


def read_bag(path: str | Path, topics: Iterable[str] | None = None
             ) -> dict[str, list[tuple[float, Any]]]:
    """Deserialized messages per topic: ``{topic: [(t_s, msg), ...]}`` in log-time order.

    Args:
        path: bag directory (or ``.mcap``/``.db3`` file).
        topics: topics to read; None reads all. Requested topics that have no messages map to
            an empty list.

    Returns:
        topic → list of (log time [s], rosbags message).

    Raises:
        BagNotFoundError, BagError, BagTopicError (a requested topic is not in the bag).
    """
    with _OpenBag(path) as reader:
        connections = _check_topics(reader, topics)
        series: dict[str, list[tuple[float, Any]]] = {c.topic: [] for c in connections}
        if not connections:  # an empty filter would mean "all" to rosbags
            return series
        try:
            for conn, t_ns, data in reader.messages(connections=connections):
                series[conn.topic].append((t_ns * 1e-9, reader.deserialize(data, conn.msgtype)))
        except Exception as exc:
            raise BagError(f'cannot read bag {str(path)!r}: {exc}') from None
        return series


def _topic_messages(bag: BagLike, topic: str) -> Sequence[tuple[float, Any]]:
    if isinstance(bag, (str, Path)):
        return read_bag(bag, [topic])[topic]
    if topic not in bag:
        raise BagTopicError(f'topic {topic} not read from the bag '
                            f'(have: {", ".join(sorted(bag)) or "none"})')
    return bag[topic]


def _header_seconds(message: Any) -> float:
    return message.header.stamp.sec + 1e-9 * message.header.stamp.nanosec


def _times(messages: Sequence[tuple[float, Any]], stamp: StampSource, topic: str) -> np.ndarray:
    if stamp == 'log':
        return np.array([t for t, _ in messages], dtype=float)
    if stamp == 'header':
        try:
            return np.array([_header_seconds(m) for _, m in messages], dtype=float)
        except AttributeError:
            raise BagTopicError(f'{topic}: messages have no header.stamp') from None
    raise ValueError(f"stamp must be 'log' or 'header', not {stamp!r}")


def _vec(v: Any, names: str) -> list[float]:
    return [float(getattr(v, n)) for n in names]


def pose_series(bag: BagLike, topic: str, *, stamp: StampSource = 'log'
                ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Positions and orientations of a pose-carrying topic.

    Accepts geometry_msgs/PoseStamped, PoseWithCovarianceStamped, Pose, TransformStamped and
    nav_msgs/Odometry messages.

    Args:
        bag: a bag path, or the dict returned by :func:`read_bag`.
        topic: topic name.
        stamp: ``'log'`` (bag log time) or ``'header'`` (``header.stamp``).

    Returns:
        t: (N,) times [s]; xyz: (N, 3) positions [m] in the message's frame (``header.frame_id``);
        quat: (N, 4) orientations as unit quaternions in ROS order (x, y, z, w).

    Raises:
        BagTopicError: topic missing, or its messages carry no pose.
    """
    messages = _topic_messages(bag, topic)
    xyz, quat = [], []
    for _, m in messages:
        pose = _find_pose(m)
        if pose is None:
            raise BagTopicError(f'{topic}: {getattr(m, "__msgtype__", type(m).__name__)} '
                                'carries no pose')
        position, orientation = pose
        xyz.append(_vec(position, 'xyz'))
        quat.append(_vec(orientation, 'xyzw'))
    return (_times(messages, stamp, topic), np.array(xyz, dtype=float).reshape(-1, 3),
            np.array(quat, dtype=float).reshape(-1, 4))


def _find_pose(m: Any) -> tuple[Any, Any] | None:
    """(position, orientation) of a message with a pose, wherever the type keeps it."""
    inner = getattr(m, 'pose', None)
    for candidate in (m, inner, getattr(inner, 'pose', None)):
        if candidate is not None and hasattr(candidate, 'position') and hasattr(
                candidate, 'orientation'):
            return candidate.position, candidate.orientation
    transform = getattr(m, 'transform', None)
    if transform is not None and hasattr(transform, 'translation'):
        return transform.translation, transform.rotation
    return None


def twist_series(bag: BagLike, topic: str, *, stamp: StampSource = 'log'
                 ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Linear and angular velocities of a twist-carrying topic.

    Accepts geometry_msgs/TwistStamped, TwistWithCovarianceStamped, Twist and
    nav_msgs/Odometry messages.

    Args:
        bag: a bag path, or the dict returned by :func:`read_bag`.
        topic: topic name.
        stamp: ``'log'`` (bag log time) or ``'header'`` (``header.stamp``).

    Returns:
        t: (N,) times [s]; linear: (N, 3) [m/s]; angular: (N, 3) [rad/s], both in the frame the
        message type defines (``header.frame_id``; Odometry: ``child_frame_id``).

    Raises:
        BagTopicError: topic missing, or its messages carry no twist.
    """
    messages = _topic_messages(bag, topic)
    linear, angular = [], []
    for _, m in messages:
        twist = None
        for candidate in (m, getattr(m, 'twist', None),
                          getattr(getattr(m, 'twist', None), 'twist', None)):
            if candidate is not None and hasattr(candidate, 'linear') and hasattr(
                    candidate, 'angular'):
                twist = candidate
                break
        if twist is None:
            raise BagTopicError(f'{topic}: {getattr(m, "__msgtype__", type(m).__name__)} '
                                'carries no twist')
        linear.append(_vec(twist.linear, 'xyz'))
        angular.append(_vec(twist.angular, 'xyz'))
    return (_times(messages, stamp, topic), np.array(linear, dtype=float).reshape(-1, 3),
            np.array(angular, dtype=float).reshape(-1, 3))


def field_series(bag: BagLike, topic: str, field_path: str, *, stamp: StampSource = 'log'
                 ) -> tuple[np.ndarray, np.ndarray]:
    """A numeric field over time, e.g. ``field_series(bag, '/front/sonar_height', 'range')``.

    Args:
        bag: a bag path, or the dict returned by :func:`read_bag`.
        topic: topic name.
        field_path: dotted field path (``'clock.sec'``, ``'linear_acceleration.z'``); array
            fields give one row per message.
        stamp: ``'log'`` or ``'header'``.

    Returns:
        t: (N,) times [s]; values: (N,) or (N, K) float array.

    Raises:
        BagTopicError: topic missing, or the field is missing or not numeric.
    """
    messages = _topic_messages(bag, topic)
    values = []
    for _, m in messages:
        value = m
        for part in [p for p in field_path.split('.') if p]:
            if not hasattr(value, part):
                raise BagTopicError(f'{topic}: no field {field_path!r}')
            value = getattr(value, part)
        values.append(value)
    try:
        array = np.array(values, dtype=float)
    except (TypeError, ValueError):
        raise BagTopicError(f'{topic}: field {field_path!r} is not numeric') from None
    return _times(messages, stamp, topic), array


def diagnostic_statuses(bag: BagLike, name_prefix: str = '', *, topic: str = '/diagnostics'
                        ) -> list[tuple[float, Any, dict[str, str]]]:
    """Every DiagnosticStatus whose name starts with ``name_prefix``, in bag order.

    The simulator's status is named ``simulator``; the other nodes name theirs
    ``<fully qualified node name>: <what>`` (``/rear/relative_estimator: relative estimate``).

    Returns:
        (header stamp [s], status, its key/value pairs as a dict) per status.

    Raises:
        BagTopicError: the bag has no ``topic``.
    """
    out = []
    for _, msg in _topic_messages(bag, topic):
        out += [(_header_seconds(msg), s, {kv.key: kv.value for kv in s.values})
                for s in msg.status if s.name.startswith(name_prefix)]
    return out
