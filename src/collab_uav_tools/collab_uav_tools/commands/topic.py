"""``collab-uav topic``: list / info / echo / hz, shaped like ``ros2 topic`` (no ros2 CLI needed).

::

    collab-uav topic list [-t] [--spin-time S]
    collab-uav topic info TOPIC [-v]      (a topic with no publisher takes --timeout to report)
    collab-uav topic echo TOPIC [TYPE] [--once] [--field a.b] [--no-arr] [--no-str] [--flow-style]
    collab-uav topic hz TOPIC [--window N]

Every subcommand takes ``--timeout S`` (discovery wait, default 5 s: there is no ros2 daemon that
already knows the graph) and ``--use-sim-time``. An unknown topic exits 1 with a one-line reason,
a bad command line exits 2, Ctrl-C exits 0 quietly.
"""
from __future__ import annotations

import argparse
import math
import os
import sys
import time
from collections import deque
from collections.abc import Sequence

from rclpy.qos import qos_profile_sensor_data

from collab_uav_tools.common import (
    OneLineParser,
    RosSession,
    ToolError,
    absolute_topic,
    adapted_qos,
    message_class,
    parse_or_report,
)
from collab_uav_tools.format import FieldPathError, get_field, value_to_yaml

__all__ = ['hz_stats', 'format_hz', 'run']

PROG = 'collab-uav topic'
# Fast DDS discovery over loopback takes 0.1-2.7 s on a loaded 2-core machine (measured: a new
# participant sometimes waits for the peers' periodic announcement), so 2 s would sometimes call a
# live topic unknown.
DISCOVERY_TIMEOUT_S = 5.0


def _parser() -> argparse.ArgumentParser:
    common = argparse.ArgumentParser(add_help=False)
    common.add_argument('--timeout', type=float, default=DISCOVERY_TIMEOUT_S, metavar='S',
                        help=f'wait at most S seconds for discovery '
                             f'(default {DISCOVERY_TIMEOUT_S:g})')
    common.add_argument('--use-sim-time', action='store_true', help='use /clock time')

    parser = OneLineParser(prog=PROG, description='Inspect the topics of the ROS graph.')
    sub = parser.add_subparsers(dest='command', metavar='{list,info,echo,hz}',
                                parser_class=OneLineParser)
    sub.required = True

    p = sub.add_parser('list', parents=[common], help='topic names')
    p.add_argument('-t', '--show-types', action='store_true', help='also print the types')
    p.add_argument('--spin-time', type=float, metavar='S',
                   help='discover for exactly S seconds (default: until the list has been '
                        'stable for 1 s after another node appeared, at most --timeout)')
    p.add_argument('--include-hidden-topics', action='store_true')

    p = sub.add_parser('info', parents=[common], help='type and endpoint counts of a topic')
    p.add_argument('topic')
    p.add_argument('-v', '--verbose', action='store_true', help='list every endpoint and QoS')

    p = sub.add_parser('echo', parents=[common], help='print the messages of a topic')
    p.add_argument('topic')
    p.add_argument('message_type', nargs='?',
                   help='type (pkg/msg/Type), to subscribe before a publisher exists')
    p.add_argument('--once', action='store_true', help='print one message and exit')
    p.add_argument('--field', help='print only this dotted field, e.g. pose.position')
    p.add_argument('--no-arr', action='store_true', help='do not print array contents')
    p.add_argument('--no-str', action='store_true', help='do not print string contents')
    p.add_argument('--flow-style', action='store_true', help='one line per message')
    p.add_argument('--truncate-length', '-l', type=int, default=128, metavar='N',
                   help='cut strings and arrays longer than N (default 128)')
    p.add_argument('--duration', type=float, metavar='S', help='stop after S seconds')

    p = sub.add_parser('hz', parents=[common], help='print the rate of a topic')
    p.add_argument('topic')
    p.add_argument('--window', '-w', type=int, default=10000, metavar='N',
                   help='statistics over the last N messages (default 10000)')
    p.add_argument('--duration', type=float, metavar='S', help='stop after S seconds')
    return parser


# -- pure helpers -------------------------------------------------------------------------
def hz_stats(arrival_times_s: Sequence[float]) -> tuple[float, float, float, float, int] | None:
    """Rate statistics of message arrival times, computed as ``ros2 topic hz`` does.

    Args:
        arrival_times_s: receive times [s], increasing.

    Returns:
        (average rate [Hz], min period [s], max period [s], period std dev [s], window size =
        number of times) or None with fewer than two times.
    """
    if len(arrival_times_s) < 2:
        return None
    periods = [b - a for a, b in zip(arrival_times_s, arrival_times_s[1:])]
    mean = sum(periods) / len(periods)
    if mean <= 0:
        return None
    std = math.sqrt(sum((p - mean) ** 2 for p in periods) / len(periods))
    return 1.0 / mean, min(periods), max(periods), std, len(arrival_times_s)


def format_hz(stats: tuple[float, float, float, float, int]) -> str:
    """The two lines ``ros2 topic hz`` prints for one report."""
    rate, low, high, std, window = stats
    return (f'average rate: {rate:.3f}\n'
            f'\tmin: {low:.3f}s max: {high:.3f}s std dev: {std:.5f}s window: {window}')


# -- subcommands --------------------------------------------------------------------------
def _unknown(command: str, topic: str, timeout_s: float) -> int:
    print(f'{PROG} {command}: unknown topic {topic} (not on the graph after {timeout_s:g} s)',
          file=sys.stderr)
    return 1


def _list(session: RosSession, args: argparse.Namespace) -> int:
    # Without a daemon the graph must be discovered first, and each process is discovered on its
    # own schedule: stop once another node is known and the list has not changed for 1 s, or at
    # the timeout (or after exactly --spin-time).
    node = session.node
    start = time.monotonic()
    limit = args.timeout if args.spin_time is None else args.spin_time
    last, stable_since = None, start
    while not session.stop.is_set():
        now = time.monotonic()
        names = sorted(node.get_topic_names_and_types())
        if names != last:
            last, stable_since = names, now
        others = [n for n in node.get_node_names_and_namespaces()
                  if n != (node.get_name(), node.get_namespace())]
        if now - start >= limit or (args.spin_time is None and others
                                    and now - stable_since >= 1.0):
            break
        session.spin_once(0.05)
    if session.stop.is_set():
        return 0
    for topic, types in last or []:
        if not args.include_hidden_topics and any(p.startswith('_') for p in topic.split('/')):
            continue
        print(f'{topic} [{", ".join(types)}]' if args.show_types else topic)
    return 0


def _info(session: RosSession, args: argparse.Namespace) -> int:
    topic = absolute_topic(args.topic)
    types = session.wait_for_topic(topic, args.timeout)
    if session.stop.is_set():
        return 0
    if not types:
        return _unknown('info', topic, args.timeout)
    # The topic may have shown up through a subscriber first: give its publishers (discovered on
    # their own schedule) until the timeout, then let the other endpoints come in too.
    node = session.node
    session.spin_until(lambda: node.get_publishers_info_by_topic(topic), args.timeout)
    session.spin_for(0.3)
    publishers = node.get_publishers_info_by_topic(topic)
    subscriptions = node.get_subscriptions_info_by_topic(topic)
    print(f'Type: {", ".join(session.topic_types(topic) or types)}')
    if args.verbose:
        print()
    print(f'Publisher count: {len(publishers)}')
    if args.verbose:
        print()
        for info in publishers:
            print(f'{info}\n')
    print(f'Subscription count: {len(subscriptions)}')
    if args.verbose:
        print()
        for info in subscriptions:
            print(f'{info}\n')
    return 0


def _subscribe_type(session: RosSession, command: str, topic: str, timeout_s: float,
                    given: str | None = None) -> type | int:
    """The message class to subscribe with, or an exit status to return."""
    if given is None:
        types = session.wait_for_topic(topic, timeout_s)
        if session.stop.is_set():
            return 0
        if not types:
            return _unknown(command, topic, timeout_s)
        if len(types) > 1:
            print(f'{PROG} {command}: {topic} has several types ({", ".join(types)}); '
                  'give one', file=sys.stderr)
            return 1
        given = types[0]
    try:
        return message_class(given)
    except ToolError as exc:
        print(f'{PROG} {command}: {exc}', file=sys.stderr)
        return 1


def _echo(session: RosSession, args: argparse.Namespace) -> int:
    topic = absolute_topic(args.topic)
    cls = _subscribe_type(session, 'echo', topic, args.timeout, args.message_type)
    if isinstance(cls, int):
        return cls
    offered = [p.qos_profile for p in session.node.get_publishers_info_by_topic(topic)]
    qos = adapted_qos(offered, depth=10) if offered else qos_profile_sensor_data
    status: list[int] = []
    printed = [0]

    def show(msg: object) -> None:
        if status or (args.once and printed[0]):
            return
        try:
            value = get_field(msg, args.field) if args.field else msg
        except FieldPathError as exc:
            print(f'{PROG} echo: {exc}', file=sys.stderr)
            status.append(1)
            return
        text = value_to_yaml(value, truncate_length=args.truncate_length, no_arr=args.no_arr,
                             no_str=args.no_str, flow_style=args.flow_style)
        sys.stdout.write(text if text.endswith('\n') else text + '\n')
        sys.stdout.write('---\n')
        sys.stdout.flush()
        printed[0] += 1

    session.node.create_subscription(cls, topic, show, qos)
    session.spin_until(lambda: status or (args.once and printed[0]), args.duration)
    return status[0] if status else 0


def _hz(session: RosSession, args: argparse.Namespace) -> int:
    if args.window < 2:
        print(f'{PROG} hz: error: --window must be at least 2', file=sys.stderr)
        return 2
    topic = absolute_topic(args.topic)
    cls = _subscribe_type(session, 'hz', topic, args.timeout)
    if isinstance(cls, int):
        return cls
    clock = session.node.get_clock()
    times: deque[float] = deque(maxlen=args.window)
    new = [0]

    def arrived(_: bytes) -> None:
        times.append(clock.now().nanoseconds * 1e-9)  # ROS time: sim time with --use-sim-time
        new[0] += 1

    # Best effort matches reliable and best-effort publishers alike; raw: nothing to decode.
    session.node.create_subscription(cls, topic, arrived, qos_profile_sensor_data, raw=True)
    end = None if args.duration is None else time.monotonic() + args.duration
    next_report = time.monotonic() + 1.0
    while not session.stop.is_set():
        now = time.monotonic()
        if end is not None and now >= end:
            break
        if now >= next_report:
            next_report += 1.0
            stats = hz_stats(list(times))
            if not new[0]:
                print('no new messages', flush=True)
            elif stats is not None:
                print(format_hz(stats), flush=True)
            new[0] = 0
        session.spin_once(max(0.0, min(0.05, next_report - time.monotonic())))
    return 0


COMMANDS = {'list': _list, 'info': _info, 'echo': _echo, 'hz': _hz}


def run(argv: Sequence[str] | None = None) -> int:
    """``collab-uav topic ...``; returns the exit status (0 ok, 1 unknown topic, 2 usage)."""
    parser = _parser()
    args, status = parse_or_report(parser, sys.argv[1:] if argv is None else argv)
    if args is None:
        return status
    if args.timeout < 0:
        print(f'{PROG}: error: --timeout must be >= 0', file=sys.stderr)
        return 2
    try:
        with RosSession(f'_collab_uav_topic_{os.getpid()}',
                        use_sim_time=args.use_sim_time) as session:
            return COMMANDS[args.command](session, args)
    except BrokenPipeError:
        # `topic echo ... | head`: the reader left; stop quietly, and keep Python from
        # complaining again when it flushes stdout at exit.
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        return 0
    except KeyboardInterrupt:  # Ctrl-C outside the main thread's handler window
        return 0


if __name__ == '__main__':
    raise SystemExit(run(sys.argv[1:]))
