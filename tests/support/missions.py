"""Launching ``collab-uav mission`` from a test (the CLI itself: its own graph, bag and report)."""
from __future__ import annotations

import os
import signal
import subprocess
import sys
from pathlib import Path

CLI = str(Path(sys.executable).parent / 'collab-uav')


def mission_command(out: Path, domain_id: int, *extra: str) -> list[str]:
    return [CLI, 'mission', '--out', str(out), '--domain-id', str(domain_id), '--quiet', *extra]


def mission_env() -> dict[str, str]:
    return dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST')


def fly_side_by_side(outs: list[Path], domains: list[int], *extra: str,
                     timeout_s: float = 300.0) -> list[subprocess.CompletedProcess]:
    """Missions with the same arguments on separate domains, at the same time (lockstep: each is
    independent of the load, so side by side they cost the time of one)."""
    procs = [subprocess.Popen(mission_command(out, d, *extra), stdout=subprocess.PIPE,
                              stderr=subprocess.PIPE, text=True, env=mission_env())
             for out, d in zip(outs, domains)]
    results = []
    try:
        for proc in procs:
            stdout, stderr = proc.communicate(timeout=timeout_s)
            results.append(subprocess.CompletedProcess(proc.args, proc.returncode, stdout,
                                                       stderr))
    finally:
        for proc in procs:  # a failure above: stop the others as Ctrl-C does
            stop_mission(proc)
    return results


def stop_mission(proc: subprocess.Popen) -> None:
    """SIGINT first, so the mission stops its own graph (a SIGKILL would orphan it)."""
    if proc.poll() is None:
        proc.send_signal(signal.SIGINT)
        try:
            proc.wait(timeout=60)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()
