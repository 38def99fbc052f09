"""``make bench``: the benchmark suite. Writes bench/results.json and bench/results.md.

Every figure is a median of repeated runs on this machine (described in the output), with the
command that measured it; where a peer exists (OpenCV's SQPnP and IPPE for RPnP), the ratio is
measured in the same run. Not part of ``make test``: speed is checked here, never in unit tests.

``results.json`` is a flat object of figures, each ``{"value": number, "unit": "..."}``.
"""
from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import subprocess
import sys
import tempfile
import threading
import time
from datetime import datetime, timezone
from pathlib import Path

import numpy as np


def _machine() -> dict[str, str]:
    cpu = ''
    try:
        for line in Path('/proc/cpuinfo').read_text().splitlines():
            if line.startswith('model name'):
                cpu = line.split(':', 1)[1].strip()
                break
    except OSError:
        pass
    mem = ''
    try:
        kb = int(Path('/proc/meminfo').read_text().split()[1])
        mem = f'{kb / 1024 / 1024:.0f} GiB'
    except (OSError, ValueError, IndexError):
        pass
    return {'cpu': cpu, 'cores': str(os.cpu_count()), 'memory': mem,
            'python': platform.python_version(), 'platform': platform.platform()}


def bench_pnp(trials: int = 300, seed: int = 5) -> dict[str, tuple[float, str]]:
    """RPnP against OpenCV's SQPnP and IPPE on the same planar 6-point problems (1 px noise)."""
    import cv2
    from collab_uav_estimation.rpnp import max_axis_error_deg, solve_rpnp
    rng = np.random.default_rng(seed)
    f = 800.0
    K = np.array([[f, 0, 320.0], [0, f, 240.0], [0, 0, 1]])
    times = {'rpnp': [], 'sqpnp': [], 'ippe': []}
    errors = {'rpnp': [], 'sqpnp': [], 'ippe': []}
    for _ in range(trials):
        obj = np.column_stack([rng.uniform(-2, 2, (6, 2)), np.zeros(6)])
        rvec = rng.normal(size=3)
        R, _ = cv2.Rodrigues(rvec)
        t = np.array([rng.uniform(-.5, .5), rng.uniform(-.5, .5), rng.uniform(4, 12)])
        cam = obj @ R.T + t
        px = cam[:, :2] / cam[:, 2:] * f + K[:2, 2] + rng.normal(0, 1.0, (6, 2))
        norm = (px - K[:2, 2]) / f
        start = time.perf_counter()
        try:
            sol = solve_rpnp(obj, norm, refine=False, check_flip=False)
            times['rpnp'].append(time.perf_counter() - start)
            errors['rpnp'].append(max_axis_error_deg(sol.R, R))
        except ValueError:
            pass
        for name, flag in (('sqpnp', cv2.SOLVEPNP_SQPNP), ('ippe', cv2.SOLVEPNP_IPPE)):
            start = time.perf_counter()
            ok, rv, tv = cv2.solvePnP(obj, px, K, None, flags=flag)
            times[name].append(time.perf_counter() - start)
            if ok:
                errors[name].append(max_axis_error_deg(cv2.Rodrigues(rv)[0], R))
    out: dict[str, tuple[float, str]] = {}
    for name in times:
        out[f'{name}_us'] = (statistics.median(times[name]) * 1e6, 'us')
        out[f'{name}_median_rotation_error_deg'] = (statistics.median(errors[name]), 'deg')
    out['rpnp_vs_sqpnp_time_ratio'] = (out['rpnp_us'][0] / out['sqpnp_us'][0], 'x')
    out['rpnp_vs_ippe_time_ratio'] = (out['rpnp_us'][0] / out['ippe_us'][0], 'x')
    return out


def bench_physics_camera(sim_seconds: float = 10.0, repeats: int = 3) -> float:
    """Real-time factor of the two-UAV physics with the rear camera rendered at 30 fps."""
    from collab_uav_common.geometry import rotation_from_quaternion
    from collab_uav_sim.camera_render import CameraRenderer
    from collab_uav_sim.sim_setup import build_simulation
    factors = []
    for r in range(repeats):
        sim, cfg = build_simulation(None, '', r)
        renderer = CameraRenderer.from_config()
        rng = np.random.default_rng(r)
        steps = int(sim_seconds / cfg.physics.control_period)
        next_frame = 0.0
        cmd = {'front': np.array([0.05, 0.0, 0.0, 0.0]), 'rear': np.array([0.05, 0, 0, 0])}
        for name in sim.names:
            sim.takeoff(name)
        start = time.perf_counter()
        for _ in range(steps):
            result = sim.step(cmd)
            truth = result.truth
            while next_frame <= result.time:
                renderer.render_from_poses(truth.uav_position[1],
                                           rotation_from_quaternion(truth.uav_quaternion[1]),
                                           truth.uav_position[0],
                                           rotation_from_quaternion(truth.uav_quaternion[0]),
                                           rng=rng)
                next_frame += 1.0 / 30.0
        factors.append(steps * cfg.physics.control_period / (time.perf_counter() - start))
    return statistics.median(factors)


def _rss_sampler(root_pid: int, stop: threading.Event, peak: list[float]) -> None:
    """Sum of the resident memory of a process tree, sampled every 50 ms; keeps the peak."""
    while not stop.is_set():
        total = 0
        for pid_dir in Path('/proc').iterdir():
            if not pid_dir.name.isdigit():
                continue
            try:
                status = (pid_dir / 'status').read_text()
                ppid = sid = None
                fields = dict(line.split(':', 1) for line in status.splitlines() if ':' in line)
                ppid = int(fields['PPid'])
                rss = int(fields.get('VmRSS', '0 kB').split()[0])
                stat = (pid_dir / 'stat').read_text().rsplit(')', 1)[1].split()
                sid = int(stat[3])
            except (OSError, KeyError, ValueError, IndexError):
                continue
            if int(pid_dir.name) == root_pid or ppid == root_pid or _descends(ppid, root_pid):
                total += rss
            del sid
        peak[0] = max(peak[0], total / 1024.0)
        stop.wait(0.05)


def _descends(pid: int, root: int, depth: int = 6) -> bool:
    for _ in range(depth):
        if pid in (0, 1):
            return False
        if pid == root:
            return True
        try:
            status = Path(f'/proc/{pid}/status').read_text()
            pid = int(next(line for line in status.splitlines()
                           if line.startswith('PPid')).split()[1])
        except (OSError, StopIteration, ValueError):
            return False
    return False


def bench_mission(repeats: int = 3, domain_id: int = 95) -> dict[str, tuple[float, str]]:
    """Lockstep mission real-time factor through the process graph, and its peak memory."""
    cli = str(Path(sys.executable).parent / 'collab-uav')
    rtfs, peaks = [], []
    for r in range(repeats):
        with tempfile.TemporaryDirectory() as tmp:
            env = dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST')
            proc = subprocess.Popen([cli, 'mission', '--scenario', 'step_x', '--out',
                                     f'{tmp}/run', '--domain-id', str(domain_id + r), '--quiet',
                                     '--no-report'], env=env, stdout=subprocess.DEVNULL,
                                    stderr=subprocess.DEVNULL)
            stop, peak = threading.Event(), [0.0]
            sampler = threading.Thread(target=_rss_sampler, args=(proc.pid, stop, peak),
                                       daemon=True)
            sampler.start()
            proc.wait(timeout=600)
            stop.set()
            sampler.join()
            summary = json.loads(Path(f'{tmp}/run/mission.json').read_text())
            rtfs.append(summary['real_time_factor'])
            peaks.append(peak[0])
    return {'mission_rtf': (statistics.median(rtfs), 'x real time'),
            'graph_peak_rss_mb': (statistics.median(peaks), 'MB')}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog='make bench', description=__doc__)
    parser.add_argument('--out', default='bench', help='folder for results.json / results.md')
    parser.add_argument('--quick', action='store_true', help='fewer repeats (a smoke run)')
    args = parser.parse_args(argv)
    repeats = 1 if args.quick else 3
    results: dict[str, dict[str, object]] = {}
    notes: dict[str, str] = {}

    def put(name: str, value: float, unit: str, how: str) -> None:
        results[name] = {'value': round(float(value), 4), 'unit': unit}
        notes[name] = how
        print(f'{name:36s} {value:10.3f} {unit}', flush=True)

    print('vision (segmentation + RPnP per frame) ...', flush=True)
    from bench import vision as bench_vision
    vision = bench_vision.run(repeats=60 if args.quick else 200)
    put('vision_640x360_ms', vision['pipeline_full_360p_ms'], 'ms',
        'bench.vision: full frame, median')
    put('vision_640x360_roi_ms', vision['pipeline_roi_360p_ms'], 'ms', 'tracked region')
    put('vision_1280x720_ms', vision['pipeline_full_720p_ms'], 'ms', 'full frame, median')
    put('vision_1280x720_roi_ms', vision['pipeline_roi_720p_ms'], 'ms', 'tracked region')
    print('PnP solvers ...', flush=True)
    for name, (value, unit) in bench_pnp(trials=100 if args.quick else 400).items():
        put(name, value, unit, 'planar n=6, sigma=1 px, f=800 px, same points for all')
    print('controller and filter steps ...', flush=True)
    for name, value in _step_timings().items():
        put(name, value, 'us', 'median of 2000 calls')
    print('physics ...', flush=True)
    from bench import physics as bench_physics
    phys = bench_physics.run(sim_seconds=10.0 if args.quick else 30.0, repeats=repeats + 2)
    put('physics_rtf', phys['real_time_factor'], 'x real time',
        'bench.physics: two UAVs + load, no sensors')
    put('physics_rtf_sensors', phys['real_time_factor_with_sensors'], 'x real time',
        'with every sensor model')
    put('physics_rtf_camera', bench_physics_camera(repeats=repeats), 'x real time',
        'physics + rear camera rendered at 30 fps')
    print('inter-process latency ...', flush=True)
    from collab_uav_common.config import config_dir

    from bench import ipc as bench_ipc
    ipc_default = bench_ipc.run(domain_id=96)
    ipc_shm = bench_ipc.run(domain_id=97, env_extra={
        'FASTRTPS_DEFAULT_PROFILES_FILE': str(config_dir() / 'fastdds_shm.xml')})
    put('small_msg_latency_median_ms', ipc_shm['small_msg_latency_median_ms'], 'ms',
        'PoseStamped one way (round trip / 2), config/fastdds_shm.xml')
    put('small_msg_latency_p99_ms', ipc_shm['small_msg_latency_p99_ms'], 'ms', 'same')
    put('image_latency_median_ms', ipc_shm['image_msg_latency_median_ms'], 'ms',
        '640x360 bgr8 one way, config/fastdds_shm.xml (16 MiB SHM segment)')
    put('image_latency_p99_ms', ipc_shm['image_msg_latency_p99_ms'], 'ms', 'same')
    put('image_latency_p99_default_profile_ms', ipc_default['image_msg_latency_p99_ms'], 'ms',
        'Fast DDS defaults (512 KiB SHM segment)')
    medians, p99s, dropped = [], [], []  # camera frame → rear command
    for r in range(repeats):
        lat = _latency_in_own_process(domain_id=80 + r)
        medians.append(lat['cmd_vel']['median_ms'])
        p99s.append(lat['cmd_vel']['p99_ms'])
        dropped.append(lat['dropped_frames'])
    put('frame_to_command_median_ms', statistics.median(medians), 'ms',
        'frame published → rear cmd_vel, camera node + relative estimator (trigger: fix) + '
        'rear controller as separate processes, 640x360 at 30 fps, 300 frames')
    put('frame_to_command_p99_ms', statistics.median(p99s), 'ms', 'same, p99')
    put('frame_to_command_dropped_frames', max(dropped), 'frames', 'worst run, of 300 at 30 fps')
    print('lockstep mission through the process graph ...', flush=True)
    for name, (value, unit) in bench_mission(repeats=repeats).items():
        put(name, value, unit, 'collab-uav mission --scenario step_x (30 s), from the first '
            '/clock to the end; peak = sum of RSS of the mission process tree')
    print('bridge keep-alive against the emulated drone ...', flush=True)
    from bench import keepalive as bench_keepalive  # reliability case 2, over 60 s
    keep = bench_keepalive.run(seconds=20.0 if args.quick else 60.0, domain_id=95)
    put('keepalive_gap_p99_ms', keep['gap_p99_ms'], 'ms',
        f'AT packet gaps of an idle bridge, {keep["seconds"]:.0f} s, {keep["packets"]} packets '
        '(case 2: <= 40 ms p99)')
    put('keepalive_gap_max_ms', keep['gap_max_ms'], 'ms', 'same, max (case 2: <= 100 ms)')
    print('codecs ...', flush=True)
    from bench import codecs as bench_codecs
    for cls, stats in bench_codecs.run(repeat=5 if args.quick else 20).items():
        put(f'codec_{cls}_worst_ms', stats['worst_input_ms'], 'ms',
            'bench.codecs: worst input (best of repeats)')
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    machine = _machine()
    stamp = datetime.now(timezone.utc).strftime('%Y-%m-%d %H:%M UTC')
    (out / 'results.json').write_text(json.dumps(results, indent=2, sort_keys=True) + '\n')
    lines = [f'# Benchmarks ({stamp})', '',
             f'Machine: {machine["cpu"]}, {machine["cores"]} cores, {machine["memory"]}, '
             f'Python {machine["python"]}. Command: `make bench`.', '',
             '| figure | value | unit | how |', '|---|---|---|---|']
    for name, entry in results.items():
        lines.append(f'| {name} | {entry["value"]} | {entry["unit"]} | {notes.get(name, "")} |')
    (out / 'results.md').write_text('\n'.join(lines) + '\n')
    print(f'wrote {out / "results.json"} and {out / "results.md"}')
    return 0


def _latency_in_own_process(domain_id: int) -> dict:
    """bench.latency.run in a fresh interpreter.

    Fast DDS reads its XML profile (config/fastdds_shm.xml: the 16 MiB shared-memory segment
    images need) once per process, at the first participant: in this process the inter-process
    benchmark has already created participants with the default profile, so the frame publisher
    would send 640x360 images through the 512 KiB default segment and the figure would measure
    that (19 ms median here, against 12 ms in a process of its own)."""
    code = ('import json; from bench.latency import run; '
            f'print("RESULT " + json.dumps(run(domain_id={domain_id}), default=str))')
    from bench import child_env
    out = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True,
                         timeout=300, check=True, env=child_env()).stdout
    line = next(x for x in reversed(out.splitlines()) if x.startswith('RESULT '))
    return json.loads(line[len('RESULT '):])


def _step_timings() -> dict[str, float]:
    from collab_uav_control.controllers import FrontAutopilot, VehicleState
    from collab_uav_control.gains import vehicle_gains
    from collab_uav_estimation.filter_config import load_estimation_config
    from collab_uav_estimation.relative_observer import RelativeObserver

    def median_us(fn, n=2000):
        samples = []
        for _ in range(n):
            start = time.perf_counter()
            fn()
            samples.append(time.perf_counter() - start)
        return statistics.median(samples) * 1e6

    ap = FrontAutopilot(vehicle_gains('front', 1.0), 0.065)
    state = VehicleState(np.array([0.0, 0.0, 1.0]), np.zeros(3), np.zeros(3), np.zeros(3))
    ref = np.array([1.0, 0.0, 1.0, 0.0])
    cfg = load_estimation_config()
    obs = RelativeObserver(cfg.relative_position, cfg.relative_yaw, cfg.relative_height)
    t = [0.0]

    def observer_step():
        t[0] += 1 / 60
        obs.predict(t[0], np.array([0.01, 0.0]), 0.0)

    return {'front_autopilot_step_us': median_us(lambda: ap.step(ref, state)),
            'relative_observer_predict_us': median_us(observer_step)}


if __name__ == '__main__':
    raise SystemExit(main())
