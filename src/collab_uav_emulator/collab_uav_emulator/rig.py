"""A real ``ardrone_bridge`` process against an emulated drone on loopback: the pieces that the
bridge's graph tests and the keep-alive benchmark share.

The emulated drone (collab_uav_emulator.drone, on collab_uav_emulator.wire, driven by
collab_uav_emulator.runner) runs in the caller's process and records every AT command with its
steady-clock time, so timing criteria become assertions on its records; the
bridge is the executable a user runs, started as a separate process on a private DDS domain.
No rclpy here.
"""
from __future__ import annotations

import os
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path


def one_uav_sim(seed: int = 3, emergency_tilt: float | None = None):
    """A simulation of the rear UAV alone, the load hanging under its centre (so its motion is
    its own commands'); ``emergency_tilt`` [rad] overrides the crash tilt of config/sim.yaml."""
    from collab_uav_common.config import config_path, load_yaml
    from collab_uav_sim.sim_config import sim_config_from_mapping
    from collab_uav_sim.simulation import Simulation
    data = load_yaml(config_path('sim'))
    if emergency_tilt is not None:
        data['vehicle']['emergency_tilt'] = emergency_tilt
    rear = dict(next(u for u in data['uavs'] if u['name'] == 'rear'))
    rear['attachment'] = [0.0, 0.0, 0.0]
    data['uavs'] = [rear]
    data['load']['mass'] = 0.01
    return Simulation(sim_config_from_mapping(data), seed=seed)


def bridge_command(namespace: str, *params: str) -> list[str]:
    """Command line of the bridge beside this interpreter, in ``namespace``, with ``-p`` params
    (``'name:=value'`` strings)."""
    args = [str(Path(sys.executable).parent / 'ardrone_bridge'), '--ros-args', '-r',
            f'__ns:={namespace}']
    for p in params:
        args += ['-p', p]
    return args


def bridge_env(domain_id: int) -> dict[str, str]:
    """The environment of a bridge process: loopback discovery on a private domain."""
    return dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST',
                ROS_DOMAIN_ID=str(domain_id), PYTHONUNBUFFERED='1')


def stop_process(proc: subprocess.Popen, timeout_s: float = 5.0) -> None:
    """SIGINT (a clean stop), then SIGKILL after ``timeout_s``."""
    if proc.poll() is None:
        proc.send_signal(2)
        try:
            proc.wait(timeout=timeout_s)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait(timeout=timeout_s)


def wait_for(predicate: Callable[[], object], timeout_s: float, what: str) -> None:
    """Poll ``predicate`` every 20 ms; AssertionError naming ``what`` after ``timeout_s``."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if predicate():
            return
        time.sleep(0.02)
    raise AssertionError(f'timed out waiting for {what}')
