"""The one ``main()`` every node uses: init, spin, shut down; a bad configuration exits non-zero."""
from __future__ import annotations

import faulthandler
import os
import signal
import sys
import threading
from collections.abc import Callable

import rclpy
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.signals import SignalHandlerOptions
from rclpy.node import Node

from collab_uav_common.config import load_yaml
from collab_uav_common.errors import ConfigError

SAFE_DISCOVERY_RANGES = ('LOCALHOST', 'OFF')


def discovery_warning(environ: dict[str, str] | None = None) -> str | None:
    """A loud warning when DDS discovery may reach other machines, else None.

    Tests, CI and the demo run with ``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST``; a user flying real
    drones from several computers sets ``SUBNET`` on purpose and sees this warning once per node.
    """
    env = os.environ if environ is None else environ
    value = env.get('ROS_AUTOMATIC_DISCOVERY_RANGE', '')
    if value.upper() in SAFE_DISCOVERY_RANGES:
        return None
    shown = value or '(unset: SUBNET by default)'
    return (f'ROS_AUTOMATIC_DISCOVERY_RANGE={shown}: this node can talk to every ROS 2 machine on '
            'the network. Set ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST and a private '
            'ROS_DOMAIN_ID unless you mean to fly across machines.')


def security_error(environ: dict[str, str] | None = None) -> str | None:
    """Why the DDS security settings must stop a node, or None.

    With ``ROS_SECURITY_ENABLE=true`` and the default ``Permissive`` strategy, a missing or broken
    keystore silently runs unsecured; we only allow ``Enforce``, which fails closed (and fails
    with today's PyPI wheels, built without DDS security: node creation raises).
    """
    env = os.environ if environ is None else environ
    if env.get('ROS_SECURITY_ENABLE', '').lower() != 'true':
        return None
    if env.get('ROS_SECURITY_STRATEGY', '') != 'Enforce':
        return ('ROS_SECURITY_ENABLE=true without ROS_SECURITY_STRATEGY=Enforce: a Permissive '
                'node runs unsecured when its keystore is missing; set '
                'ROS_SECURITY_STRATEGY=Enforce (or unset ROS_SECURITY_ENABLE)')
    return None


#: How often the spin loop of :func:`run_node` looks for a stop request [s].
SPIN_POLL_S = 0.1
#: The longest the teardown (node destroyed, rclpy shut down) may take before the process ends
#: anyway [s].
TEARDOWN_LIMIT_S = 3.0
#: How much later the GIL-free backstop ends a teardown whose Python timer could not run [s].
TEARDOWN_BACKSTOP_S = 1.0
#: From a stop request to the process's end at the latest [s]: one spin poll, the teardown limit,
#: the backstop and the stack dump. A graph gives SIGINT at least this long before SIGTERM
#: (collab_uav_tools.bringup.Graph.stop), so an overrun is reported as one, never as a kill.
TEARDOWN_BUDGET_S = SPIN_POLL_S + TEARDOWN_LIMIT_S + TEARDOWN_BACKSTOP_S + 0.5
#: The status a parent sees when the teardown of a node that worked cleanly overran its limit in
#: the middleware: the process ends itself by SIGALRM (-14 from subprocess, 142 in a shell). Not a
#: crash (our work was over) and not a clean leave either; stderr says "teardown overrun".
TEARDOWN_OVERRUN_STATUS = -signal.SIGALRM


def describe_status(status: int) -> str:
    """A node process's exit status in words (for logs and test messages)."""
    if status == 0:
        return 'clean'
    if status == TEARDOWN_OVERRUN_STATUS:
        return 'teardown overrun in the middleware (work ended cleanly)'
    if status == 2:
        return 'configuration error'
    if status < 0:
        return f'killed by {signal.Signals(-status).name}'
    return f'error (status {status})'


def run_node(factory: Callable[[], Node], args: list[str] | None = None, *,
             end_process: bool = True) -> int:
    """Create the node with ``factory`` and spin it until Ctrl-C or shutdown.

    The exit status: 0 on a clean stop, 2 on a configuration error (the message, naming the file
    and key, goes to stderr); unexpected exceptions propagate (non-zero status). With
    ``end_process`` (what every node's ``main`` uses), the process then ends at once with that
    status, its output flushed, instead of returning: see :func:`end_process_now`.
    """
    status = _run_node(factory, args)
    if end_process:
        end_process_now(status)
    return status


def end_process_now(status: int) -> None:
    """Flush stdout/stderr and end the process with ``status`` (``os._exit``).

    Why: everything the node owned is destroyed and rclpy is shut down by now; what remains is
    interpreter finalisation and the C++ static destructors of Fast DDS's process-wide singletons,
    where exit hangs are known (eProsima/Fast-DDS#1921, #6193; docs/decisions.md, "Nodes end with
    os._exit"). Nothing of ours runs at exit (no atexit handler; the bridge's video worker is stopped with
    the node), so skipping it loses nothing.
    """
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except (OSError, ValueError):
            pass
    os._exit(status)


def check_params_files(argv: list[str]) -> None:
    """Every ``--params-file`` of ``argv`` exists and holds a YAML mapping.

    Raises
    ------
    ConfigError
        Naming the file: missing, unreadable, not valid YAML or not a mapping.
    """
    for i, arg in enumerate(argv[:-1]):
        if arg == '--params-file':
            path = argv[i + 1]
            if not os.path.isfile(path):
                raise ConfigError('params file not found', source=path)
            load_yaml(path)


def _first_clause(rcl_message: str) -> str:
    """rcl's one-line reason, without its C source locations (``, at /project/src/...``)."""
    first = rcl_message.strip().splitlines()[0] if rcl_message.strip() else rcl_message
    return first.split(', at /')[0].removeprefix('failed to initialize rcl: ')


def _run_node(factory: Callable[[], Node], args: list[str] | None) -> int:
    refused = security_error()
    if refused:
        print(f'[FATAL] {refused}', file=sys.stderr, flush=True)
        return 2
    # SIGINT and SIGTERM only ask the spin loop below to stop; the node is then destroyed and
    # rclpy shut down from the main thread, between callbacks. rclpy's own handlers are off:
    # they shut the context down from inside the executor (which can deadlock: ros2/rclpy#944,
    # #1646; seen here once, a controller that ignored SIGINT and SIGTERM until SIGKILL), and
    # Python's default SIGINT raises KeyboardInterrupt wherever the main thread is, e.g. in a
    # Task finaliser, which prints a Traceback and is lost. A second signal stops at once.
    # A process that will not stop can be asked where it is: SIGUSR1 writes every thread's
    # stack to stderr (collab_uav_tools.bringup.Graph.stop sends it before its SIGKILL).
    faulthandler.register(signal.SIGUSR1, all_threads=True)
    stop = threading.Event()

    def request_stop(_signum, _frame) -> None:
        if stop.is_set():
            raise KeyboardInterrupt
        stop.set()
    signal.signal(signal.SIGINT, request_stop)
    signal.signal(signal.SIGTERM, request_stop)
    try:
        # rcl reports a missing or malformed --params-file as an RCLError traceback: say it first
        check_params_files(sys.argv if args is None else args)
    except ConfigError as err:
        print(f'[FATAL] configuration error: {err}', file=sys.stderr, flush=True)
        return 2
    try:
        rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    except RuntimeError as err:  # rclpy's RCLError; with Enforce and no security: fail closed
        text = str(err)
        if "Couldn't parse params file" in text:  # valid YAML that rcl's parser still refuses
            print(f'[FATAL] configuration error: {_first_clause(text)}', file=sys.stderr,
                  flush=True)
            return 2
        if os.environ.get('ROS_SECURITY_ENABLE', '').lower() == 'true':
            print('[FATAL] DDS security is enabled (ROS_SECURITY_STRATEGY=Enforce) but cannot '
                  f'be initialised (the PyPI ROS 2 wheels are built without it): {err}',
                  file=sys.stderr, flush=True)
            return 3
        raise
    node = None
    ending = 0  # the status if the teardown overruns
    try:
        try:
            node = factory()
        except ConfigError as err:
            print(f'[FATAL] configuration error: {err}', file=sys.stderr, flush=True)
            ending = 2
            return 2
        except RuntimeError as err:  # e.g. security enabled but unavailable: fail closed, clearly
            if os.environ.get('ROS_SECURITY_ENABLE', '').lower() == 'true':
                print(f'[FATAL] DDS security is enabled (Enforce) but the node cannot be '
                      f'created securely: {err}', file=sys.stderr, flush=True)
                ending = 3
                return 3
            raise
        warning = discovery_warning()
        if warning:
            node.get_logger().warning(warning)
        executor = SingleThreadedExecutor()
        executor.add_node(node)
        # the stop request is seen within SPIN_POLL_S: spin_once returns at least that often
        while not stop.is_set() and rclpy.ok():
            executor.spin_once(timeout_sec=SPIN_POLL_S)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except Exception:  # noqa: BLE001 - re-raised unless the context was shut down under us
        # If something else shut the context down while the executor was inside rclpy (an
        # RCLError "the given context is not valid", a pybind11 conversion error), that is a
        # stop, not a crash; while the context is still valid it is a real error.
        if rclpy.ok():
            ending = 1
            raise
    finally:
        with TeardownDeadline(TEARDOWN_LIMIT_S, ending):
            if node is not None:
                node.destroy_node()
            rclpy.try_shutdown()
    return 0


def end_teardown_overrun(status: int) -> None:
    """End a process whose teardown overran: with ``status`` if its work had failed, else by
    SIGALRM (:data:`TEARDOWN_OVERRUN_STATUS`), which the parent tells from a clean exit and from
    a crash."""
    if status != 0:
        end_process_now(status)
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except (OSError, ValueError):
            pass
    signal.setitimer(signal.ITIMER_REAL, 0.0)
    os.kill(os.getpid(), signal.SIGALRM)  # default action (set by TeardownDeadline): terminate
    os._exit(1)  # not reached


class TeardownDeadline:
    """Bounds a teardown that may hang in the middleware.

    Past ``limit_s`` a Python timer thread writes "teardown overrun" and every thread's stack to
    stderr and ends the process with ``end(status)``: by default :func:`end_teardown_overrun`
    (SIGALRM when the work was clean). That thread needs the GIL, and a C++ call that blocks
    without releasing it (rclpy's bindings of rcl calls do not all release it) would keep it
    from running; so, in a node process (default ``end``), two backstops that need no GIL follow
    ``backstop_s`` later: faulthandler's C watchdog thread dumps the stacks, and a real-time
    interval timer delivers SIGALRM with its default action, which the kernel carries out; the
    parent sees :data:`TEARDOWN_OVERRUN_STATUS` either way.

    Why: a safety supervisor hung in ``Node.destroy_node`` (rcl's node fini, i.e. Fast DDS's
    participant deletion) through SIGINT and SIGTERM until SIGKILL, on a loaded machine. Our own
    work is over at that point (the spin loop has stopped, nothing is pending), so ending the
    process loses nothing; the peers see the participant go by its lease (config/fastdds_shm.xml).
    """

    def __init__(self, limit_s: float, status: int,
                 end: Callable[[int], None] | None = None,
                 backstop_s: float = TEARDOWN_BACKSTOP_S) -> None:
        self.limit_s, self.status, self.backstop_s = limit_s, status, backstop_s
        self._process = end is None  # only a node process may arm SIGALRM (pytest-timeout uses it)
        self._end = end or end_teardown_overrun
        self._timer: threading.Timer | None = None
        self.overran = False

    def _overrun(self) -> None:
        self.overran = True
        faulthandler.cancel_dump_traceback_later()  # this thread runs: no need of the backstop
        ending = ('SIGALRM (teardown overrun)' if self.status == 0 and self._process
                  else f'status {self.status}')
        print(f'[WARN] teardown overrun: the teardown did not finish within {self.limit_s} s '
              f'(node destruction or rclpy shutdown hangs in the middleware; the node\'s work '
              f'had ended with status {self.status}); ending the process by {ending}. Where '
              f'each thread was:', file=sys.stderr, flush=True)
        faulthandler.dump_traceback(all_threads=True)
        self._end(self.status)

    def __enter__(self) -> TeardownDeadline:
        self._timer = threading.Timer(self.limit_s, self._overrun)
        self._timer.daemon = True
        self._timer.start()
        if self._process:
            backstop = self.limit_s + self.backstop_s
            signal.signal(signal.SIGALRM, signal.SIG_DFL)
            faulthandler.dump_traceback_later(backstop, exit=False)
            signal.setitimer(signal.ITIMER_REAL, backstop + 0.25)  # after the dump is written
        return self

    def __exit__(self, *exc: object) -> None:
        if self._process:
            signal.setitimer(signal.ITIMER_REAL, 0.0)
            faulthandler.cancel_dump_traceback_later()
        if self._timer is not None:
            self._timer.cancel()
