"""Benchmark: the idle bridge's AT keep-alive at the drone (reliability case #2).

Case #2: with no upstream traffic, the gap between AT packets reaching the drone is ≤ 40 ms at
p99 and ≤ 100 ms at max over 60 s. ``run()`` starts the emulated rear drone in this process
(:mod:`collab_uav_emulator.runner`: the simulator on the wall clock;
:mod:`collab_uav_emulator.wire`: the drone's sockets on a loopback address, kernel receive
timestamps on its AT socket) and the real ``ardrone_bridge``
executable against it (no video, no ``cmd_vel``, no take-off: idle on the ground, sending
REF + PCMD every 30 ms), waits for the configuration handshake, then measures the gaps between
the AT datagrams the drone receives for ``seconds``. A benchmark, not a test: the numbers depend
on the machine's load and on the tick thread's priority (``tick_nice``: root, ``CAP_SYS_NICE`` or
``ulimit -e``), which is reported.

Run: ``.venv/bin/python -c "from bench.keepalive import run; print(run())"``

Pure at import (the simulator and the emulator are imported inside :func:`run`; no rclpy in this
process).
"""
from __future__ import annotations

import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from collab_uav_emulator.rig import bridge_command, bridge_env, one_uav_sim, stop_process

#: case #2 bounds [ms]
P99_BOUND_MS = 40.0
MAX_BOUND_MS = 100.0


class KeepaliveBenchError(RuntimeError):
    """The bridge did not start or did not finish the handshake with the emulated drone."""


def _lowest_thread_nice(pid: int) -> int | None:
    """The lowest nice value among the threads of process ``pid`` (the bridge's tick thread
    asks for -10), from /proc; None where /proc is not readable."""
    values = []
    for stat in Path(f'/proc/{pid}/task').glob('*/stat'):
        try:
            fields = stat.read_text().rsplit(')', 1)[1].split()
            values.append(int(fields[16]))  # field 19 of proc_pid_stat(5): nice
        except (OSError, IndexError, ValueError):
            continue
    return min(values) if values else None


def gap_stats(times_s: np.ndarray) -> dict[str, float | int]:
    """Gaps between consecutive packet times.

    Args:
        times_s: receive times [s, steady clock], any order; duplicates (several commands of
            one datagram) count once.
    Returns:
        ``packets``, ``gap_p50_ms``, ``gap_p99_ms``, ``gap_max_ms``, ``gaps_over_40ms``,
        ``gaps_over_100ms`` (NaN statistics with fewer than two packets).
    """
    times = np.unique(np.asarray(times_s, dtype=float))
    gaps_ms = np.diff(times) * 1000.0
    if gaps_ms.size == 0:
        nan = float('nan')
        return {'packets': int(times.size), 'gap_p50_ms': nan, 'gap_p99_ms': nan,
                'gap_max_ms': nan, 'gaps_over_40ms': 0, 'gaps_over_100ms': 0}
    return {'packets': int(times.size),
            'gap_p50_ms': round(float(np.percentile(gaps_ms, 50)), 2),
            'gap_p99_ms': round(float(np.percentile(gaps_ms, 99)), 2),
            'gap_max_ms': round(float(gaps_ms.max()), 2),
            'gaps_over_40ms': int(np.count_nonzero(gaps_ms > P99_BOUND_MS)),
            'gaps_over_100ms': int(np.count_nonzero(gaps_ms > MAX_BOUND_MS))}


def run(seconds: float = 60.0, drone_ip: str = '127.0.0.63', domain_id: int | None = None,
        handshake_timeout_s: float = 30.0, seed: int = 3) -> dict[str, object]:
    """Measure the idle bridge's AT gaps at the emulated drone for ``seconds``.

    Args:
        seconds: measurement length [s] (case #2: 60), from the end of the handshake.
        drone_ip: loopback address of the emulated drone (its ports 5554-5556 must be free).
        domain_id: ROS_DOMAIN_ID of the bridge (None: the environment's, else 96); discovery is
            kept on localhost.
        handshake_timeout_s: give up when the handshake has not finished by then [s].
        seed: the simulator's seed.
    Returns:
        :func:`gap_stats` of the window, plus ``seconds`` (measured), ``comwdg`` (COMWDG
        commands the drone received in the window: each answers a watchdog bit 30, i.e. a
        silence > 50 ms), ``meets_case_2`` (p99 ≤ 40 ms and max ≤ 100 ms), ``tick_nice`` (the
        lowest nice value among the bridge's threads: -10 when the tick thread got its priority,
        0 when it was refused; None without /proc), ``load_average`` (1 min, at the end).
    Raises:
        KeepaliveBenchError: the bridge exited or the handshake did not finish in time.
    """
    from ardrone_bridge.at_commands import Comwdg
    from collab_uav_emulator.drone import EmulatedDrone, EmulatorDroneConfig
    from collab_uav_emulator.runner import EmulatorRunner
    from collab_uav_emulator.wire import EmulatorWire

    if domain_id is None:
        domain_id = int(os.environ.get('ROS_DOMAIN_ID', '96'))
    env = bridge_env(domain_id)
    drone = EmulatedDrone(EmulatorDroneConfig('rear', ip=drone_ip))
    runner = EmulatorRunner(one_uav_sim(seed), [drone], EmulatorWire([drone]))
    with tempfile.TemporaryDirectory(prefix='bench_keepalive_') as run_dir:
        log_path = Path(run_dir) / 'bridge.log'
        runner.start()
        proc = None
        try:
            with open(log_path, 'w') as log:
                proc = subprocess.Popen(
                    bridge_command('/bench_keepalive', f'drone_ip:={drone_ip}',
                                   f'run_dir:={run_dir}', 'video:=false',
                                   'diagnostics_period_s:=1.0'),
                    env=env, stdout=log, stderr=subprocess.STDOUT)
                deadline = time.monotonic() + handshake_timeout_s
                while True:
                    with runner.lock:
                        done = (drone.navdata_demo is not None and not drone.command_ack
                                and 'control:control_yaw' in drone.settings)
                    if done:
                        break
                    if proc.poll() is not None or time.monotonic() > deadline:
                        raise KeepaliveBenchError(
                            f'the bridge did not finish the handshake with {drone_ip} '
                            f'(exit {proc.poll()}): {log_path.read_text()[-2000:]}')
                    time.sleep(0.05)
                t_start = time.monotonic()
                time.sleep(seconds)
                t_end = time.monotonic()
                if proc.poll() is not None:
                    raise KeepaliveBenchError(f'the bridge exited with {proc.returncode}')
                with runner.lock:
                    window = [r for r in drone.record if t_start <= r.t <= t_end]
                tick_nice = _lowest_thread_nice(proc.pid)
        finally:
            if proc is not None:
                stop_process(proc)
            runner.stop()
    stats = gap_stats(np.array([r.t for r in window]))
    out: dict[str, object] = dict(stats)
    out['seconds'] = round(t_end - t_start, 3)
    out['comwdg'] = sum(isinstance(r.command, Comwdg) for r in window)
    out['meets_case_2'] = bool(stats['gap_p99_ms'] <= P99_BOUND_MS
                               and stats['gap_max_ms'] <= MAX_BOUND_MS)
    out['tick_nice'] = tick_nice
    out['load_average'] = round(os.getloadavg()[0], 2)
    return out


if __name__ == '__main__':
    print(run(float(sys.argv[1]) if len(sys.argv) > 1 else 60.0))
