"""Latency of messages between two processes over DDS (small messages and camera images).

``python -m bench.ipc echo`` runs the echo side; :func:`run` starts it as a
separate process, sends timestamped messages and measures the round trip; the one-way latency is
half of it (both ends are on one machine, so the clocks agree anyway). Loopback only, private domain.
"""
from __future__ import annotations

import os
import statistics
import subprocess
import sys
import time

import numpy as np

SMALL_TOPIC_OUT, SMALL_TOPIC_BACK = '/bench/ping', '/bench/pong'
IMAGE_TOPIC_OUT, IMAGE_TOPIC_BACK = '/bench/image', '/bench/image_back'


def echo() -> int:
    import rclpy
    from collab_uav_common.ros import qos
    from geometry_msgs.msg import PoseStamped
    from rclpy.executors import ExternalShutdownException
    from sensor_msgs.msg import Image
    rclpy.init()
    node = rclpy.create_node('bench_echo')
    pose_back = node.create_publisher(PoseStamped, SMALL_TOPIC_BACK, qos.COMMAND)
    image_back = node.create_publisher(Image, IMAGE_TOPIC_BACK, qos.COMMAND)
    node.create_subscription(PoseStamped, SMALL_TOPIC_OUT, pose_back.publish, qos.COMMAND)
    node.create_subscription(Image, IMAGE_TOPIC_OUT, image_back.publish, qos.COMMAND)
    try:
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


def _percentile(values: list[float], q: float) -> float:
    return float(np.percentile(np.asarray(values), q))


def run(count: int = 300, width: int = 640, height: int = 360, domain_id: int = 91,
        env_extra: dict[str, str] | None = None) -> dict[str, float]:
    """Median and p99 one-way latency [ms] of a PoseStamped and of a bgr8 image."""
    import rclpy
    from collab_uav_common.ros import qos
    from geometry_msgs.msg import PoseStamped
    from rclpy.context import Context
    from rclpy.executors import SingleThreadedExecutor
    from sensor_msgs.msg import Image

    from bench import child_env
    env = child_env(ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST', ROS_DOMAIN_ID=str(domain_id),
                    **(env_extra or {}))
    proc = subprocess.Popen([sys.executable, '-m', 'bench.ipc', 'echo'],
                            env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    saved = {k: os.environ.get(k) for k in env}
    os.environ.update({k: v for k, v in env.items() if k.startswith(('ROS_', 'FASTRTPS',
                                                                       'FASTDDS'))})
    context = Context()
    rclpy.init(context=context, domain_id=domain_id)
    node = rclpy.create_node('bench_ping', context=context)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    results: dict[str, float] = {}
    try:
        for kind, msg_type, out_topic, back_topic in (
                ('small', PoseStamped, SMALL_TOPIC_OUT, SMALL_TOPIC_BACK),
                ('image', Image, IMAGE_TOPIC_OUT, IMAGE_TOPIC_BACK)):
            received: list[float] = []
            node.create_subscription(msg_type, back_topic,
                                     lambda m: received.append(time.perf_counter()), qos.COMMAND)
            pub = node.create_publisher(msg_type, out_topic, qos.COMMAND)
            deadline = time.monotonic() + 30.0
            while (pub.get_subscription_count() == 0 or
                   node.count_publishers(back_topic) == 0) and time.monotonic() < deadline:
                executor.spin_once(timeout_sec=0.05)
            msg = msg_type()
            if kind == 'image':
                msg.height, msg.width, msg.encoding, msg.step = height, width, 'bgr8', width * 3
                msg.data = np.random.default_rng(1).integers(0, 255, width * height * 3,
                                                             dtype=np.uint8).tobytes()
            latencies = []
            for i in range(count + 10):
                received.clear()
                start = time.perf_counter()
                pub.publish(msg)
                limit = start + 2.0
                while not received and time.perf_counter() < limit:
                    executor.spin_once(timeout_sec=0.002)
                if received and i >= 10:  # the first messages warm the connections up
                    latencies.append((received[0] - start) / 2.0 * 1e3)
            results[f'{kind}_msg_latency_median_ms'] = statistics.median(latencies)
            results[f'{kind}_msg_latency_p99_ms'] = _percentile(latencies, 99)
            results[f'{kind}_msg_lost'] = float(count - len(latencies))
    finally:
        executor.shutdown()
        node.destroy_node()
        rclpy.try_shutdown(context=context)
        proc.terminate()
        try:
            proc.wait(timeout=5)
        except subprocess.TimeoutExpired:
            proc.kill()
        for k, v in saved.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v
    return results


if __name__ == '__main__':
    if sys.argv[1:] == ['echo']:
        raise SystemExit(echo())
    for key, value in run().items():
        print(f'{key:32s} {value:9.3f}')
