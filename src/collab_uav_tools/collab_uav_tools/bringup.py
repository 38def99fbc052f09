"""Start, watch and stop a graph of node processes: the project's replacement for launch files.

Pure Python (subprocess, signals): no rclpy. Every child gets the DDS isolation of its parent
(``ROS_AUTOMATIC_DISCOVERY_RANGE``, ``ROS_DOMAIN_ID``) unless told otherwise, its own process group
(so Ctrl-C in a terminal reaches the graph once, through us), and a log file. Stopping sends SIGINT
(rclpy shuts down cleanly and the recorder closes its bag), then SIGTERM, then SIGKILL, so no process
is ever left behind.
"""
from __future__ import annotations

import os
import shutil
import signal
import subprocess
import sys
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

#: SIGINT to SIGTERM [s]: longer than a node's own teardown budget (TEARDOWN_BUDGET_S of
#: collab_uav_common.ros.entry, 4.6 s; tests/node/test_entry.py checks), so a teardown that
#: overruns ends with its own status (TEARDOWN_OVERRUN_STATUS), never by our SIGTERM/SIGKILL.
SIGINT_GRACE_S = 6.0


@dataclass
class ProcessSpec:
    """One process of a graph: a console script (or ``-m module``) and its ROS arguments."""

    name: str
    command: list[str]
    ros_args: list[str] = field(default_factory=list)
    env: dict[str, str] = field(default_factory=dict)
    required: bool = True  # the graph fails when a required process exits early


class GraphError(RuntimeError):
    """A process of the graph could not start or died."""


def executable(name: str) -> list[str]:
    """Command line of one of our console scripts, preferring the one beside this interpreter."""
    beside = Path(sys.executable).parent / name
    if beside.exists():
        return [str(beside)]
    found = shutil.which(name)
    if found:
        return [found]
    raise GraphError(f'executable {name!r} not found: is the workspace installed (make install) '
                     'or sourced (source install/setup.bash)?')


def python_module(module: str) -> list[str]:
    return [sys.executable, '-m', module]


def _die_with_parent() -> None:
    """In the child before exec: get SIGTERM when the graph's parent dies, even by SIGKILL.

    The children run in sessions of their own (so a terminal's Ctrl-C reaches the graph once,
    through us); without this, a parent killed outright (a test timeout, the OOM killer) would
    leave them running. Linux only (prctl PR_SET_PDEATHSIG); elsewhere a no-op.
    """
    try:
        import ctypes
        libc = ctypes.CDLL(None, use_errno=True)
        PR_SET_PDEATHSIG = 1
        libc.prctl(PR_SET_PDEATHSIG, signal.SIGTERM)
    except (OSError, AttributeError):
        pass


class Graph:
    """A running set of processes; use as a context manager so they are always stopped."""

    def __init__(self, specs: Sequence[ProcessSpec], log_dir: Path,
                 base_env: dict[str, str] | None = None):
        self.specs = list(specs)
        self.log_dir = Path(log_dir)
        self.base_env = dict(os.environ if base_env is None else base_env)
        self.procs: dict[str, subprocess.Popen] = {}
        self._logs: dict[str, object] = {}

    def __enter__(self) -> Graph:
        self.start()
        return self

    def __exit__(self, *exc) -> None:
        self.stop()

    def start(self) -> None:
        self.log_dir.mkdir(parents=True, exist_ok=True)
        for spec in self.specs:
            env = dict(self.base_env)
            env.update(spec.env)
            env.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
            env['PYTHONUNBUFFERED'] = '1'
            cmd = list(spec.command)
            if spec.ros_args:
                cmd += ['--ros-args', *spec.ros_args]
            log = open(self.log_dir / f'{spec.name}.log', 'w', encoding='utf-8')  # noqa: SIM115
            self._logs[spec.name] = log
            try:
                self.procs[spec.name] = subprocess.Popen(
                    cmd, env=env, stdout=log, stderr=subprocess.STDOUT,
                    stdin=subprocess.DEVNULL, start_new_session=True,
                    preexec_fn=_die_with_parent)
            except OSError as err:
                self.stop()
                raise GraphError(f'cannot start {spec.name}: {err}') from None

    def check(self) -> None:
        """Raise GraphError if a required process has exited."""
        for spec in self.specs:
            proc = self.procs.get(spec.name)
            if proc is not None and spec.required and proc.poll() is not None:
                raise GraphError(f'{spec.name} exited with status {proc.returncode}; '
                                 f'last lines of {self.log_dir / (spec.name + ".log")}:\n'
                                 + self.tail(spec.name))

    def kill(self, name: str) -> None:
        """SIGKILL one process (fault injection: a crashed node); the graph goes on without it."""
        for spec in self.specs:
            if spec.name == name:
                spec.required = False
        proc = self.procs.get(name)
        if proc is None:
            raise GraphError(f'no process {name!r} in this graph')
        try:
            os.killpg(proc.pid, signal.SIGKILL)
        except ProcessLookupError:
            pass

    def tail(self, name: str, lines: int = 15) -> str:
        path = self.log_dir / f'{name}.log'
        try:
            return '\n'.join(path.read_text(errors='replace').splitlines()[-lines:])
        except OSError:
            return '(no log)'

    def stop(self, names: Sequence[str] | None = None,
             grace_s: float = SIGINT_GRACE_S) -> dict[str, int]:
        """Stop processes (all by default) one at a time, in reverse start order: SIGINT, then
        SIGTERM and SIGKILL to one that is still there after ``grace_s``.

        One at a time so that each leaves while its peers still run and answer (its participant
        is deleted with nobody else deleting theirs on the same two cores), and the ones started
        first (the simulator) stop last. ``grace_s``: see SIGINT_GRACE_S.
        """
        order = [n for n in reversed(list(self.procs)) if names is None or n in names]
        for n in order:
            self._stop_one(n, grace_s)
        codes = {}
        for n in order:
            proc = self.procs.pop(n)
            codes[n] = proc.wait()
            log = self._logs.pop(n, None)
            if log is not None:
                log.close()
        return codes

    def _stop_one(self, name: str, grace_s: float) -> None:
        proc = self.procs[name]
        for sig, wait_s in ((signal.SIGINT, grace_s), (signal.SIGTERM, 2.0),
                            (signal.SIGKILL, 2.0)):
            if proc.poll() is not None:
                return
            if sig == signal.SIGKILL:  # a process that would not stop: its stacks to its log
                try:
                    os.kill(proc.pid, signal.SIGUSR1)
                except ProcessLookupError:
                    pass
                time.sleep(0.3)
            try:
                os.killpg(proc.pid, sig)
            except ProcessLookupError:
                pass
            deadline = time.monotonic() + wait_s
            while time.monotonic() < deadline and proc.poll() is None:
                time.sleep(0.02)
