"""``collab-uav replay BAG``: republish a rosbag2 bag with its timing (``ros2 bag play``).

::

    collab-uav replay BAG [--topics T ...] [--rate R] [--loop] [--clock [HZ]] [--delay S]
                          [--wait-for-subscribers]

Messages are published as the stored CDR bytes (never deserialized), paced on the steady clock:
message k goes out ``(t_k - t_0) / R`` seconds after the first, whatever the wall or sim clock
does. ``--clock`` publishes ``rosgraph_msgs/Clock`` with the bag time being played (at HZ, default
40 Hz, as ``ros2 bag play --clock``), so nodes with ``use_sim_time`` follow the replay; the bag's
own ``/clock`` is then not replayed. Each topic is published with the reliability and durability
its recorded publishers offered.

Exit status: 0 after playing, 2 for a bad command line or a bag that cannot be read, 0 on Ctrl-C.
"""
from __future__ import annotations

import argparse
import sys
import time
from collections.abc import Sequence
from typing import Any

from collab_uav_common.ros.qos import OFFERED_DEADLINE_S
from rclpy.duration import Duration
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from collab_uav_tools.bag_reader import BagError, bag_info, iter_raw
from collab_uav_tools.common import (
    OneLineParser,
    RosSession,
    ToolError,
    absolute_topic,
    message_class,
    parse_or_report,
)

__all__ = ['playback_qos', 'run']

PROG = 'collab-uav replay'
CLOCK_TOPIC = '/clock'


def playback_qos(offered: Sequence[Any], depth: int = 100) -> QoSProfile:
    """The publisher QoS for a topic whose recorded publishers offered ``offered``.

    Args:
        offered: ``rosbags.interfaces.Qos`` profiles from the bag (may be empty).
        depth: history depth of the replay publisher.

    Returns:
        the recorded reliability (best effort if any recorded publisher was best effort: a
        best-effort stream replayed reliably would make slow subscribers throttle the replay,
        which the original never did) and durability (transient local only if all recorded
        publishers were, so latched topics such as a flight state stay latched). Lifespans are
        not copied. Every replayed stream offers ``qos.OFFERED_DEADLINE_S``, as the live
        publishers do, so a controller that requests a deadline (its ``input_deadline_s``)
        still matches the replay; a late replayed sample only makes the controller hover.
    """
    reliabilities = [getattr(q.reliability, 'name', '') for q in offered]
    durabilities = [getattr(q.durability, 'name', '') for q in offered]
    best_effort = 'BEST_EFFORT' in reliabilities
    latched = bool(durabilities) and all(d == 'TRANSIENT_LOCAL' for d in durabilities)
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=depth,
                      reliability=(ReliabilityPolicy.BEST_EFFORT if best_effort
                                   else ReliabilityPolicy.RELIABLE),
                      durability=(DurabilityPolicy.TRANSIENT_LOCAL if latched
                                  else DurabilityPolicy.VOLATILE),
                      deadline=Duration(seconds=OFFERED_DEADLINE_S))


def _parser() -> argparse.ArgumentParser:
    parser = OneLineParser(prog=PROG, description='Republish a rosbag2 bag with its timing.')
    parser.add_argument('bag', help='bag directory (or .mcap / .db3 file)')
    parser.add_argument('--topics', nargs='+', metavar='TOPIC', help='replay only these topics')
    parser.add_argument('--rate', '-r', type=float, default=1.0,
                        help='playback speed factor (default 1.0; 2 = twice as fast)')
    parser.add_argument('--loop', '-l', action='store_true', help='play again and again')
    parser.add_argument('--clock', nargs='?', type=float, const=40.0, default=None,
                        metavar='HZ', help='publish /clock from the bag time at HZ (default 40)')
    parser.add_argument('--delay', '-d', type=float, default=1.0, metavar='S',
                        help='wait S seconds before playing, for discovery (default 1.0)')
    parser.add_argument('--wait-for-subscribers', action='store_true',
                        help='before playing, wait until every replayed topic has a subscriber')
    return parser


def _clock_message(t_ns: int) -> Any:
    from rosgraph_msgs.msg import Clock
    msg = Clock()
    msg.clock.sec, msg.clock.nanosec = divmod(int(t_ns), 10**9)
    return msg


def run(argv: Sequence[str] | None = None) -> int:
    """``collab-uav replay ...``; returns the exit status."""
    parser = _parser()
    args, status = parse_or_report(parser, sys.argv[1:] if argv is None else argv)
    if args is None:
        return status
    if not args.rate > 0:
        print(f'{PROG}: error: --rate must be > 0, not {args.rate:g}', file=sys.stderr)
        return 2
    if args.clock is not None and not args.clock > 0:
        print(f'{PROG}: error: --clock rate must be > 0 Hz, not {args.clock:g}', file=sys.stderr)
        return 2
    if args.delay < 0:
        print(f'{PROG}: error: --delay must be >= 0', file=sys.stderr)
        return 2
    try:
        info = bag_info(args.bag)
    except BagError as exc:
        print(f'{PROG}: error: {exc}', file=sys.stderr)
        return 2
    topics = [absolute_topic(t) for t in args.topics] if args.topics else sorted(info.topics)
    missing = [t for t in topics if t not in info.topics]
    if missing:
        print(f'{PROG}: error: topic(s) {", ".join(missing)} not in the bag (topics: '
              f'{", ".join(sorted(info.topics)) or "none"})', file=sys.stderr)
        return 2
    if args.clock is not None and CLOCK_TOPIC in topics:
        topics.remove(CLOCK_TOPIC)
        print(f'{PROG}: --clock given: the bag\'s own {CLOCK_TOPIC} is not replayed',
              file=sys.stderr)
    classes = {}
    for topic in topics:
        try:
            classes[topic] = message_class(info.topics[topic].msgtype)
        except ToolError as exc:
            print(f'{PROG}: skipping {topic}: {exc}', file=sys.stderr)
    if not classes and args.clock is None:
        print(f'{PROG}: error: nothing to replay', file=sys.stderr)
        return 2

    with RosSession('collab_uav_replay') as session:
        node = session.node
        publishers = {t: node.create_publisher(cls, t, playback_qos(
            info.topics[t].offered_qos_profiles)) for t, cls in classes.items()}
        clock_pub = None
        if args.clock is not None:
            from rosgraph_msgs.msg import Clock
            clock_pub = node.create_publisher(Clock, CLOCK_TOPIC, 10)
        session.spin_for(args.delay)
        if args.wait_for_subscribers:
            waiting = list(publishers.values()) + ([clock_pub] if clock_pub else [])
            session.spin_until(lambda: all(p.get_subscription_count() > 0 for p in waiting),
                               None)
            session.spin_for(0.2)  # the subscribers' side of the match
        if session.stop.is_set():
            return 0
        try:
            count, elapsed = _play(session, args, publishers, clock_pub, info.start_ns)
        except BagError as exc:
            print(f'{PROG}: error: {exc}', file=sys.stderr)
            return 2
        if not session.stop.is_set():
            print(f'replayed {count} messages on {len(publishers)} topics in {elapsed:.2f} s',
                  flush=True)
    return 0


def _play(session: RosSession, args: argparse.Namespace, publishers: dict[str, Any],
          clock_pub: Any, bag_start_ns: int) -> tuple[int, float]:
    """Publish the bag (again and again with --loop); returns (messages, seconds of playing)."""
    clock_period_s = None if clock_pub is None else 1.0 / args.clock
    count = 0
    started = time.monotonic()
    while True:
        loop_start = time.monotonic()
        next_clock = loop_start

        def wait_until(target: float, bag_t0_ns: int) -> None:
            """Sleep to the steady-clock ``target``, publishing /clock on the way."""
            nonlocal next_clock
            while not session.stop.is_set():
                now = time.monotonic()
                if clock_pub is not None and now >= next_clock:
                    played_ns = bag_t0_ns + int((now - loop_start) * args.rate * 1e9)
                    clock_pub.publish(_clock_message(played_ns))
                    next_clock += clock_period_s
                    if next_clock < now:  # fell behind (suspended?): do not burst
                        next_clock = now + clock_period_s
                if now >= target:
                    return
                wake = target if clock_pub is None else min(target, next_clock)
                time.sleep(min(0.05, max(0.0, wake - now)))

        t0_ns = None
        for raw in iter_raw(args.bag, list(publishers) or None):
            if raw.topic not in publishers:
                continue  # only /clock was asked for: messages just give the timing
            if t0_ns is None:
                t0_ns = bag_start_ns if clock_pub is not None else raw.log_time_ns
            wait_until(loop_start + (raw.log_time_ns - t0_ns) * 1e-9 / args.rate, t0_ns)
            if session.stop.is_set():
                return count, time.monotonic() - started
            publishers[raw.topic].publish(raw.data)
            count += 1
        if not publishers and clock_pub is not None:  # --clock alone: play the time span
            info = bag_info(args.bag)
            wait_until(loop_start + (info.end_ns - info.start_ns) * 1e-9 / args.rate,
                       info.start_ns)
        if not args.loop or session.stop.is_set():
            return count, time.monotonic() - started


if __name__ == '__main__':
    raise SystemExit(run(sys.argv[1:]))
