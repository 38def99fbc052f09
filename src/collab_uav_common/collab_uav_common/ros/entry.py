"""The one ``main()`` every node uses: init, spin, shut down; a bad configuration exits non-zero."""
from __future__ import annotations

import os
import signal
import sys
from collections.abc import Callable

import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node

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


def run_node(factory: Callable[[], Node], args: list[str] | None = None) -> int:
    """Create the node with ``factory`` and spin it until Ctrl-C or shutdown.

    Returns the process exit status: 0 on a clean stop, 2 on a configuration error (the message,
    naming the file and key, goes to stderr), and unexpected exceptions propagate (non-zero status).
    """
    refused = security_error()
    if refused:
        print(f'[FATAL] {refused}', file=sys.stderr, flush=True)
        return 2
    # rclpy's own SIGINT handler shuts the context down (spin then raises
    # ExternalShutdownException) and chains to Python's, which raises KeyboardInterrupt wherever
    # the main thread happens to be: inside a Task finaliser that prints a Traceback and is lost,
    # or inside rclpy's take, which then fails half-way. Let rclpy's handler alone stop us.
    signal.signal(signal.SIGINT, lambda _signum, _frame: None)
    try:
        rclpy.init(args=args)
    except RuntimeError as err:  # rclpy's RCLError; with Enforce and no security: fail closed
        if os.environ.get('ROS_SECURITY_ENABLE', '').lower() == 'true':
            print('[FATAL] DDS security is enabled (ROS_SECURITY_STRATEGY=Enforce) but cannot '
                  f'be initialised (the PyPI ROS 2 wheels are built without it): {err}',
                  file=sys.stderr, flush=True)
            return 3
        raise
    node = None
    try:
        try:
            node = factory()
        except ConfigError as err:
            print(f'[FATAL] configuration error: {err}', file=sys.stderr, flush=True)
            return 2
        except RuntimeError as err:  # e.g. security enabled but unavailable: fail closed, clearly
            if os.environ.get('ROS_SECURITY_ENABLE', '').lower() == 'true':
                print(f'[FATAL] DDS security is enabled (Enforce) but the node cannot be '
                      f'created securely: {err}', file=sys.stderr, flush=True)
                return 3
            raise
        warning = discovery_warning()
        if warning:
            node.get_logger().warning(warning)
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except Exception:  # noqa: BLE001 - re-raised unless it is the shutdown race below
        # A SIGINT that lands inside rclpy's own machinery (a Task finaliser, a take in
        # progress) shuts the context down under the executor, which then raises an RCLError
        # ("the given context is not valid") or a pybind11 conversion RuntimeError instead of
        # ExternalShutdownException. After a requested shutdown that is a clean stop, not a
        # crash; while the context is still valid it is a real error and propagates.
        if rclpy.ok():
            raise
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
    return 0
