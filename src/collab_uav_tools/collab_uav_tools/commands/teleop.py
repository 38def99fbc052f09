"""``collab-uav teleop``: fly the front UAV's reference from the keyboard, as the paper's operator.

::

    collab-uav teleop [--step M] [--yaw-step RAD] [--initial X Y Z [YAW]] [--pose-topic T]
                      [--no-load]

Keys: arrows move the reference forward/back/left/right by ``--step`` metres (in the reference's
heading frame: "forward" is along the reference yaw), page up / page down climb / descend,
``a``/``d`` turn left/right by ``--yaw-step``, space holds (publishes the current reference again,
so nothing moves on), ``t`` takes the formation off and ``l`` lands it (``/formation/takeoff``,
``/formation/land``: the safety supervisor sends both drones' take-off or landing in one
callback and lands both if either is not airborne within its bound; docs/safety.md), ``q``
quits. Only with ``--no-load`` (nothing attached between the drones) do ``f`` and ``r`` take off
the front or the rear drone alone (``/front/takeoff``, ``/rear/takeoff``).

The reference is published on ``/front/reference`` (geometry_msgs/PoseStamped, frame ``map``,
stamp zero = "apply at once", see ReferenceSchedule). It starts from ``--initial`` or, without it,
from the last ``/front/reference`` heard or else the front UAV's pose on ``--pose-topic``
(default ``/mocap/front/pose``), so taking over never makes the formation jump.

The terminal is put in cbreak mode (keys arrive one by one, not echoed; Ctrl-C still interrupts)
and restored on exit, Ctrl-C or any exception. stdin must be a terminal.

The key logic (:class:`KeyDecoder`, :class:`TeleopKeys`) is pure and imports no ROS package.
"""
from __future__ import annotations

import math
import sys
from collections.abc import Sequence
from dataclasses import dataclass

__all__ = ['Command', 'KeyDecoder', 'TeleopKeys', 'run']

PROG = 'collab-uav teleop'

# Terminal input → key names. Cursor keys come in both the normal (CSI) and the application
# (SS3) forms; which one a terminal sends depends on its mode.
ESCAPE_SEQUENCES: dict[str, str] = {
    '\x1b[A': 'up', '\x1b[B': 'down', '\x1b[C': 'right', '\x1b[D': 'left',
    '\x1bOA': 'up', '\x1bOB': 'down', '\x1bOC': 'right', '\x1bOD': 'left',
    '\x1b[5~': 'page_up', '\x1b[6~': 'page_down',
}
SINGLE_KEYS: dict[str, str] = {' ': 'space', 't': 'takeoff', 'T': 'takeoff', 'l': 'land',
                               'L': 'land', 'q': 'quit', 'Q': 'quit', '\x03': 'quit',
                               '\x04': 'quit', 'a': 'yaw_left', 'd': 'yaw_right',
                               'f': 'takeoff_front', 'r': 'takeoff_rear'}

HELP = ('arrows: move (forward/back/left/right)   PgUp/PgDn: climb/descend   a/d: yaw   '
        'space: hold   t: formation take-off   l: formation landing   q: quit')
HELP_NO_LOAD = '   f/r: take off the front/rear drone alone (--no-load)'
#: the per-drone keys and the drone each one takes off
SINGLE_DRONE_KEYS = {'takeoff_front': 'front', 'takeoff_rear': 'rear'}


class KeyDecoder:
    """Splits terminal input (possibly cut anywhere) into key names.

    Unknown bytes and unknown escape sequences become ``'unknown'``; an incomplete escape
    sequence is kept until the next :meth:`feed`.
    """

    def __init__(self) -> None:
        self._buffer = ''

    def feed(self, text: str) -> list[str]:
        """Add ``text`` (decoded terminal input) and return the complete keys in it."""
        self._buffer += text
        keys: list[str] = []
        while self._buffer:
            b = self._buffer
            if b[0] != '\x1b':
                keys.append(SINGLE_KEYS.get(b[0], 'unknown'))
                self._buffer = b[1:]
                continue
            match = next((s for s in ESCAPE_SEQUENCES if b.startswith(s)), None)
            if match is not None:
                keys.append(ESCAPE_SEQUENCES[match])
                self._buffer = b[len(match):]
                continue
            if any(s.startswith(b) for s in ESCAPE_SEQUENCES):
                break  # a prefix of a known sequence: wait for the rest
            # An unknown sequence: drop ESC and whatever CSI body follows up to its final byte.
            end = 1
            if len(b) > 1 and b[1] in '[O':
                end = 2
                while end < len(b) and not ('@' <= b[end] <= '~'):
                    end += 1
                end = min(end + 1, len(b))
            keys.append('unknown')
            self._buffer = b[end:]
        return keys


@dataclass(frozen=True)
class Command:
    """What a key asks for.

    Attributes:
        kind: ``'reference'`` (publish :attr:`reference`), ``'takeoff'``, ``'land'`` (of the
            formation), ``'takeoff_front'``, ``'takeoff_rear'`` (one drone), ``'quit'``,
            ``'wait'`` (a move before any reference is known) or ``'none'`` (an unbound key).
        reference: (x, y, z, yaw) in ``map`` [m, m, m, rad] for ``'reference'``, else None.
    """

    kind: str
    reference: tuple[float, float, float, float] | None = None


class TeleopKeys:
    """Key → command logic of the teleop, on a reference (x, y, z, yaw) in ``map`` (ENU).

    Args:
        step_m: how far one arrow or page key moves the reference [m] (> 0).
        yaw_step_rad: how far ``a``/``d`` turn it [rad] (> 0).
        initial: the starting reference (x, y, z [m], yaw [rad]) or None until one is known.
        min_height_m: the reference never goes below this height [m] (a descend key on the
            floor would otherwise command the UAV into the ground).
    """

    MOVES = {'up': (1.0, 0.0, 0.0), 'down': (-1.0, 0.0, 0.0), 'left': (0.0, 1.0, 0.0),
             'right': (0.0, -1.0, 0.0), 'page_up': (0.0, 0.0, 1.0),
             'page_down': (0.0, 0.0, -1.0)}

    def __init__(self, step_m: float = 0.25, yaw_step_rad: float = math.radians(10.0),
                 initial: Sequence[float] | None = None, min_height_m: float = 0.3) -> None:
        if not (math.isfinite(step_m) and step_m > 0):
            raise ValueError(f'step must be a finite number > 0 m, not {step_m!r}')
        if not (math.isfinite(yaw_step_rad) and yaw_step_rad > 0):
            raise ValueError(f'yaw step must be a finite number > 0 rad, not {yaw_step_rad!r}')
        self.step_m = float(step_m)
        self.yaw_step_rad = float(yaw_step_rad)
        self.min_height_m = float(min_height_m)
        self.reference: tuple[float, float, float, float] | None = None
        if initial is not None:
            self.set_reference(initial)

    def set_reference(self, reference: Sequence[float]) -> None:
        """Set the current reference: (x, y, z) [m] or (x, y, z, yaw) [m, rad] in ``map``."""
        values = [float(v) for v in reference]
        if len(values) == 3:
            values.append(0.0)
        if len(values) != 4 or not all(math.isfinite(v) for v in values):
            raise ValueError(f'a reference is 3 or 4 finite numbers, not {reference!r}')
        self.reference = (values[0], values[1], values[2], values[3])

    def handle(self, key: str) -> Command:
        """The command for one key name (from :class:`KeyDecoder`); updates the reference."""
        if key in ('takeoff', 'land', 'quit', *SINGLE_DRONE_KEYS):
            return Command(key)
        if key not in self.MOVES and key not in ('space', 'yaw_left', 'yaw_right'):
            return Command('none')
        if self.reference is None:
            return Command('wait')
        x, y, z, yaw = self.reference
        if key in self.MOVES:
            fwd, left, up = self.MOVES[key]
            # Forward/left in the reference's heading frame, rotated into map (ENU).
            c, s = math.cos(yaw), math.sin(yaw)
            x += self.step_m * (c * fwd - s * left)
            y += self.step_m * (s * fwd + c * left)
            z = max(self.min_height_m, z + self.step_m * up)
        elif key == 'yaw_left':
            yaw = math.remainder(yaw + self.yaw_step_rad, 2 * math.pi)
        elif key == 'yaw_right':
            yaw = math.remainder(yaw - self.yaw_step_rad, 2 * math.pi)
        # 'space' keeps the reference as it is: publishing it again holds the formation there.
        self.reference = (x, y, z, yaw)
        return Command('reference', self.reference)


def _parser():
    from collab_uav_tools.common import OneLineParser
    parser = OneLineParser(prog=PROG, description='Keyboard control of the front UAV reference. '
                           + HELP)
    parser.add_argument('--step', type=float, default=0.25, metavar='M',
                        help='metres per arrow / page key (default 0.25)')
    parser.add_argument('--yaw-step', type=float, default=math.radians(10.0), metavar='RAD',
                        help='radians per a/d key (default 0.1745 = 10 deg)')
    parser.add_argument('--initial', type=float, nargs='+', metavar='V',
                        help='starting reference X Y Z [YAW] in map (default: the last '
                        '/front/reference heard, else the pose on --pose-topic)')
    parser.add_argument('--pose-topic', default='/mocap/front/pose', metavar='TOPIC',
                        help='PoseStamped of the front UAV to start from (default '
                        '/mocap/front/pose)')
    parser.add_argument('--namespace', default='/front', metavar='NS',
                        help='the front UAV namespace (default /front)')
    parser.add_argument('--no-load', action='store_true',
                        help='no load between the drones: f/r take off one drone alone')
    return parser


def _pose_message(reference: tuple[float, float, float, float]):
    from geometry_msgs.msg import PoseStamped
    msg = PoseStamped()
    msg.header.frame_id = 'map'  # stamp stays zero: apply at once
    msg.pose.position.x, msg.pose.position.y, msg.pose.position.z = reference[:3]
    msg.pose.orientation.z = math.sin(0.5 * reference[3])
    msg.pose.orientation.w = math.cos(0.5 * reference[3])
    return msg


def _yaw_of(q) -> float:
    return math.atan2(2 * (q.w * q.z + q.x * q.y), 1 - 2 * (q.y * q.y + q.z * q.z))


def run(argv: Sequence[str] | None = None) -> int:
    """``collab-uav teleop ...``; returns the exit status (2: bad arguments or no terminal)."""
    import os
    import select
    import termios
    import tty

    from collab_uav_tools.common import parse_or_report
    parser = _parser()
    args, status = parse_or_report(parser, sys.argv[1:] if argv is None else argv)
    if args is None:
        return status
    if args.initial is not None and len(args.initial) not in (3, 4):
        print(f'{PROG}: error: --initial takes X Y Z [YAW]', file=sys.stderr)
        return 2
    try:
        keys = TeleopKeys(args.step, args.yaw_step, args.initial)
    except ValueError as exc:
        print(f'{PROG}: error: {exc}', file=sys.stderr)
        return 2
    if not sys.stdin.isatty():
        print(f'{PROG}: error: stdin is not a terminal: teleop reads single key presses; run '
              'it in an interactive terminal (not from a pipe or a file)', file=sys.stderr)
        return 2

    from collab_uav_common.ros import qos
    from geometry_msgs.msg import PoseStamped
    from std_msgs.msg import Empty

    from collab_uav_tools.common import RosSession, absolute_topic

    ns = absolute_topic(args.namespace).rstrip('/')
    reference_topic = f'{ns}/reference'
    fd = sys.stdin.fileno()
    with RosSession('collab_uav_teleop') as session:
        node = session.node
        ref_pub = node.create_publisher(PoseStamped, reference_topic, qos.COMMAND)
        # Take-off and landing are formation actions (a rigid load between the drones).
        takeoff_pub = node.create_publisher(Empty, '/formation/takeoff', qos.COMMAND)
        land_pub = node.create_publisher(Empty, '/formation/land', qos.COMMAND)
        single_pubs = ({k: node.create_publisher(Empty, f'/{v}/takeoff', qos.COMMAND)
                        for k, v in SINGLE_DRONE_KEYS.items()} if args.no_load else {})
        published: list[tuple[float, float, float, float]] = []

        def adopt(msg, source: str) -> None:
            if keys.reference is None:
                p, q = msg.pose.position, msg.pose.orientation
                keys.set_reference((p.x, p.y, p.z, _yaw_of(q)))
                print(f'starting from {source}: x={p.x:.2f} y={p.y:.2f} z={p.z:.2f} m\r')

        def on_reference(msg) -> None:
            here = (msg.pose.position.x, msg.pose.position.y, msg.pose.position.z)
            if published and here == published[-1][:3]:
                return  # our own message
            if keys.reference is not None:
                # Someone else (a scenario, another operator) moved the reference: follow it,
                # so the next key moves on from where the formation is being sent.
                keys.set_reference((*here, _yaw_of(msg.pose.orientation)))
            else:
                adopt(msg, reference_topic)

        node.create_subscription(PoseStamped, reference_topic, on_reference, qos.COMMAND)
        notes = ['']

        def on_safety_status(msg) -> None:
            # the supervisor's answer to a formation take-off or landing (refused, aborted ...)
            for status in msg.status:
                note = next((kv.value for kv in status.values if kv.key == 'formation_note'),
                            None)
                if status.name == 'safety_supervisor' and note and note != notes[0]:
                    notes[0] = note
                    print(f'safety supervisor: {note}\r')

        from diagnostic_msgs.msg import DiagnosticArray
        node.create_subscription(DiagnosticArray, '/safety/status', on_safety_status, qos.STATE)
        node.create_subscription(PoseStamped, absolute_topic(args.pose_topic),
                                 lambda m: adopt(m, args.pose_topic), qos.SENSOR_IN)
        decoder = KeyDecoder()
        saved = termios.tcgetattr(fd)
        print(f'{PROG}: {HELP}' + (HELP_NO_LOAD if args.no_load else ''))
        if keys.reference is None:
            print(f'waiting for {reference_topic} or {args.pose_topic} to know where to start '
                  '(or give --initial)')
        try:
            tty.setcbreak(fd)
            while not session.stop.is_set():
                ready, _, _ = select.select([fd], [], [], 0.05)
                session.spin_once(0.0)
                if not ready:
                    continue
                data = os.read(fd, 64)
                if not data:
                    break  # the terminal went away
                for key in decoder.feed(data.decode('utf-8', errors='replace')):
                    command = keys.handle(key)
                    if command.kind == 'quit':
                        return 0
                    if command.kind in ('takeoff', 'land'):
                        pub = takeoff_pub if command.kind == 'takeoff' else land_pub
                        pub.publish(Empty())
                        print(f'formation {"take-off" if command.kind == "takeoff" else "landing"}'
                              '\r')
                        if pub.get_subscription_count() == 0:
                            print(f'warning: nobody subscribes to {pub.topic_name}: run the '
                                  'safety supervisor (collab-uav fly does)\r')
                    elif command.kind in SINGLE_DRONE_KEYS:
                        if not args.no_load:
                            print(f'{SINGLE_DRONE_KEYS[command.kind]} alone: refused, the '
                                  'drones carry a load (t takes both off; --no-load if '
                                  'nothing is attached)\r')
                        else:
                            single_pubs[command.kind].publish(Empty())
                            print(f'take off {SINGLE_DRONE_KEYS[command.kind]} alone\r')
                    elif command.kind == 'wait':
                        print('no reference yet: waiting for a pose (or give --initial)\r')
                    elif command.kind == 'reference' and command.reference is not None:
                        published.append(command.reference)
                        ref_pub.publish(_pose_message(command.reference))
                        x, y, z, yaw = command.reference
                        print(f'reference x={x:.2f} y={y:.2f} z={z:.2f} m '
                              f'yaw={math.degrees(yaw):.0f} deg\r')
                session.spin_once(0.0)
        except KeyboardInterrupt:
            return 0
        finally:
            termios.tcsetattr(fd, termios.TCSADRAIN, saved)
            session.spin_for(0.2)  # let the last reliable messages go out
    return 0


def main() -> None:
    raise SystemExit(run())


if __name__ == '__main__':
    main()
