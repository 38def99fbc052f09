"""Benchmark: camera frame arrival → the rear command it causes, through separate processes.

``run()`` starts three processes on a private DDS domain (loopback only): the camera pipeline
(``target_pose_node``), the relative estimator (``trigger: fix``: it publishes right after each
fused fix) and the rear controller (``state_source: camera``). This process plays the rear UAV:
it publishes frames rendered by the simulator's camera renderer at 30 fps (640×360 bgr8), the rear
optical flow, IMU and both altimeters, and records when each ``target_pose``,
``relative_pose`` and ``cmd_vel`` arrives. The latency of a frame is the arrival of the first
message after its publication and before the next frame's (unambiguous while every stage stays
below one frame period, 33 ms: the max is reported to check it); a frame that never reached the camera node (a gap
in the stamps it receives) is dropped, one it found no target in is counted apart.
The controller commands at most once per half control period by stamp, so some frames cause no
command: they are counted, not timed.

Run: ``.venv/bin/python -c "from collab_uav_estimation.bench_latency import run; print(run())"``

Pure at import (rclpy and the simulator's renderer are imported inside :func:`run`).
"""
from __future__ import annotations

import os
import signal
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import numpy as np


def _render_frames(n: int, hd: bool, seed: int = 0) -> list[np.ndarray]:
    """``n`` frames of the front UAV 2.5 m ahead, moving a little (simulator renderer)."""
    from collab_uav_sim import camera_render as render  # the sim's renderer
    renderer = render.CameraRenderer.from_config(hd=hd, rng=np.random.default_rng(seed))
    rng = np.random.default_rng(seed + 1)
    frames = []
    for i in range(n):
        p_r = np.array([-1.25, 0.0, 1.0])
        p_f = np.array([1.25 + 0.1 * np.sin(0.1 * i), 0.15 * np.sin(0.07 * i), 1.0])
        frames.append(renderer.render_from_poses(p_r, np.eye(3), p_f, np.eye(3), rng=rng).image)
    return frames


def _processes(domain_id: int, log_dir: Path) -> list[subprocess.Popen]:
    from collab_uav_common.config import config_dir
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain_id), ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST',
               PYTHONUNBUFFERED='1')
    profile = config_dir() / 'fastdds_shm.xml'
    if profile.is_file() and 'FASTRTPS_DEFAULT_PROFILES_FILE' not in env:
        env['FASTRTPS_DEFAULT_PROFILES_FILE'] = str(profile)
    py = [sys.executable, '-m']
    commands = {
        'target_pose': py + ['collab_uav_estimation.target_pose_node', '--ros-args', '-r',
                             '__ns:=/rear'],
        'relative_estimator': py + ['collab_uav_estimation.relative_estimator_node',
                                    '--ros-args', '-r', '__ns:=/rear', '-p', 'trigger:=fix'],
        'rear_controller': py + ['collab_uav_control.rear_controller_node', '--ros-args', '-r',
                                 '__ns:=/rear', '-p', 'state_source:=camera',
                                 '-p', 'relative_reference_m:=[2.5, 0.0, 0.0]'],
    }
    procs = []
    for name, cmd in commands.items():
        log = open(log_dir / f'{name}.log', 'w', encoding='utf-8')  # noqa: SIM115
        procs.append(subprocess.Popen(cmd, env=env, stdout=log, stderr=subprocess.STDOUT,
                                      stdin=subprocess.DEVNULL, start_new_session=True))
    return procs


def _stop(procs: list[subprocess.Popen]) -> None:
    for sig in (signal.SIGINT, signal.SIGTERM, signal.SIGKILL):
        for p in procs:
            if p.poll() is None:
                try:
                    os.killpg(p.pid, sig)
                except ProcessLookupError:
                    pass
        deadline = time.monotonic() + 3.0
        while time.monotonic() < deadline and any(p.poll() is None for p in procs):
            time.sleep(0.02)


def _stats(latencies_s: list[float]) -> dict[str, float]:
    if not latencies_s:
        return {'median_ms': float('nan'), 'p99_ms': float('nan'), 'max_ms': float('nan')}
    a = 1e3 * np.asarray(latencies_s)
    return {'median_ms': round(float(np.median(a)), 2),
            'p99_ms': round(float(np.percentile(a, 99)), 2), 'max_ms': round(float(a.max()), 2)}


def run(frames: int = 300, warmup: int = 30, fps: float = 30.0, hd: bool = False,
        domain_id: int | None = None) -> dict:
    """Measure frame → target_pose → relative_pose → cmd_vel latencies (see the module doc).

    Returns a dict: per stage median / p99 / max [ms], frames sent, dropped, commanded.
    """
    import rclpy
    from collab_uav_common.ros import qos
    from diagnostic_msgs.msg import DiagnosticArray
    from geometry_msgs.msg import PoseWithCovarianceStamped, TwistStamped
    from rclpy.context import Context
    from rclpy.executors import SingleThreadedExecutor
    from sensor_msgs.msg import Image, Imu, Range

    domain = domain_id if domain_id is not None else int(os.environ.get('ROS_DOMAIN_ID', '37'))
    images = _render_frames(min(frames, 60), hd)
    log_dir = Path(tempfile.mkdtemp(prefix='bench_latency_'))
    procs = _processes(domain, log_dir)
    # This process's participant needs the same large shared-memory segment as the children.
    from collab_uav_common.config import config_dir
    profile = config_dir() / 'fastdds_shm.xml'
    saved_profile = os.environ.get('FASTRTPS_DEFAULT_PROFILES_FILE')
    if profile.is_file() and saved_profile is None:
        os.environ['FASTRTPS_DEFAULT_PROFILES_FILE'] = str(profile)
    context = Context()
    rclpy.init(context=context, domain_id=domain)
    node = rclpy.create_node('bench_latency', context=context)  # the participant reads it here
    if saved_profile is None:
        os.environ.pop('FASTRTPS_DEFAULT_PROFILES_FILE', None)
    arrivals: dict[str, list[float]] = {'target_pose': [], 'relative_pose': [], 'cmd_vel': []}
    lock = threading.Lock()

    def recorder(key):
        def callback(_msg):
            now = time.perf_counter()
            with lock:
                arrivals[key].append(now)
        return callback

    node.create_subscription(PoseWithCovarianceStamped, '/rear/target_pose',
                             recorder('target_pose'), qos.STATE)
    node.create_subscription(PoseWithCovarianceStamped, '/rear/relative_pose',
                             recorder('relative_pose'), qos.STATE)
    node.create_subscription(TwistStamped, '/rear/cmd_vel', recorder('cmd_vel'), qos.COMMAND)
    camera_diag: dict[str, str] = {}

    def on_diagnostics(msg):
        for status in msg.status:
            if 'target_pose_estimator' in status.name:
                camera_diag.clear()
                camera_diag.update({kv.key: kv.value for kv in status.values})

    node.create_subscription(DiagnosticArray, '/diagnostics', on_diagnostics, qos.STATE)
    image_pub = node.create_publisher(Image, '/rear/front_camera/image_raw', qos.IMAGE_OUT)
    flow_pub = node.create_publisher(TwistStamped, '/rear/velocity', qos.SENSOR_OUT)
    imu_pub = node.create_publisher(Imu, '/rear/imu', qos.SENSOR_OUT)
    sonar_pubs = [node.create_publisher(Range, f'/{n}/sonar_height', qos.SENSOR_OUT)
                  for n in ('front', 'rear')]
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    spinner = threading.Thread(target=executor.spin, daemon=True)
    spinner.start()
    sent: list[float] = []
    try:
        deadline = time.monotonic() + 60.0
        while image_pub.get_subscription_count() < 1 or node.count_publishers(
                '/rear/cmd_vel') < 1:
            if time.monotonic() > deadline or any(p.poll() is not None for p in procs):
                raise RuntimeError(f'bench processes did not come up; logs in {log_dir}')
            time.sleep(0.1)
        time.sleep(1.0)  # let every data connection match
        template = Image(height=images[0].shape[0], width=images[0].shape[1], encoding='bgr8',
                         step=images[0].shape[1] * 3)
        period = 1.0 / fps
        start = time.perf_counter()
        for i in range(frames + warmup):
            target = start + i * period
            while time.perf_counter() < target:
                time.sleep(min(0.001, max(0.0, target - time.perf_counter())))
            stamp = node.get_clock().now().to_msg()
            flow = TwistStamped()  # rear at rest: zero optical flow, one sample per frame
            flow.header.stamp = stamp
            flow_pub.publish(flow)
            imu = Imu()
            imu.header.stamp = stamp
            imu.orientation.w = 1.0
            imu.linear_acceleration.z = 9.80665
            imu_pub.publish(imu)
            for pub in sonar_pubs:
                r = Range()
                r.header.stamp = stamp
                r.range = 1.0
                pub.publish(r)
            msg = Image(height=template.height, width=template.width, encoding='bgr8',
                        step=template.step)
            msg.header.stamp = stamp
            msg.data = images[i % len(images)].tobytes()
            t_pub = time.perf_counter()
            image_pub.publish(msg)
            if i >= warmup:
                sent.append(t_pub)
        time.sleep(1.5)  # the last fixes and one more diagnostics period of the camera node
    finally:
        executor.shutdown()
        node.destroy_node()
        rclpy.try_shutdown(context=context)
        _stop(procs)
    result: dict = {'resolution': f'{images[0].shape[1]}x{images[0].shape[0]}',
                    'frames': len(sent), 'fps': fps}
    bounds = sent + [sent[-1] + 1.0 / fps]
    for key, times in arrivals.items():
        times = sorted(times)
        latencies, missing = [], 0
        for k in range(len(sent)):
            after = [t for t in times if bounds[k] <= t < bounds[k + 1]]
            if after:
                latencies.append(after[0] - bounds[k])
            else:
                missing += 1
        result[key] = {**_stats(latencies), 'frames_without': missing}
    # Frames the camera node never received (stamp gaps) vs frames it measured no target in.
    result['dropped_frames'] = int(camera_diag.get('dropped_frames', -1))
    result['frames_without_fix'] = result['target_pose']['frames_without']
    result['camera_frame_time_median_ms'] = float(camera_diag.get('frame_time_median_ms', 'nan'))
    result['camera_frame_age_on_arrival_median_ms'] = float(
        camera_diag.get('frame_age_on_arrival_median_ms', 'nan'))
    result['camera_frame_time_max_ms'] = float(camera_diag.get('frame_time_max_ms', 'nan'))
    result['commanded_frames'] = len(sent) - result['cmd_vel']['frames_without']
    result['logs'] = str(log_dir)
    return result


if __name__ == '__main__':
    print(run())
