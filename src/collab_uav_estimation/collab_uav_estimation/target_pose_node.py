"""Camera pipeline node (paper §6.1): ``front_camera/image_raw`` → ``target_pose``.

Runs in the rear namespace, as its own process beside ``relative_estimator``. Why a separate node:
image processing (segmentation + RPnP, a few ms per frame) then runs on its own core and never
delays the observer's period outputs, Python's GIL is not shared with the observer callbacks, and
``target_pose`` is an interface of its own (recorded, replayable, usable by another observer).

Each frame (bgr8) goes through :class:`~collab_uav_estimation.target_pose.VisionPipeline`, levelled
with the latest rear IMU roll/pitch into the rear body-yaw frame. An accepted measurement is
published as ``target_pose`` (PoseWithCovarianceStamped, stamped with the image time, frame
``rear/base_link``): x, y, z, yaw of the front UAV with the first-order covariance of RPnP (pixel
noise at least the reprojection RMS: the quality of the fix is in the covariance). Rejected frames
(too few markers, reprojection outlier, ...) are not published; they are counted by reason.
``camera_frames_done`` (std_msgs/Header) returns each frame's header once the node is done with it,
after its fix: the acknowledgement a lockstep simulator waits for. ``/diagnostics`` reports frames
received, measured and rejected, frames dropped (gaps in the image stamps), the per-frame processing
time (median, max), the frames' age on arrival (node clock minus image stamp: camera latency plus
transport) and the last fix's reprojection RMS, markers used and planar-flip ratio.
"""
from __future__ import annotations

import time
from collections import Counter, deque
from dataclasses import dataclass

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PoseWithCovarianceStamped
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from sensor_msgs.msg import Image, Imu
from std_msgs.msg import Header

from collab_uav_common.geometry import rpy_from_quaternion
from collab_uav_common.params import param
from collab_uav_common.ros import conversions, qos
from collab_uav_common.ros.entry import run_node
from collab_uav_common.ros.parameters import declare_config
from collab_uav_estimation import estimation_messages as em
from collab_uav_estimation.target_pose import VisionPipeline


@dataclass(frozen=True)
class TargetPoseConfig:
    """Parameters of the camera pipeline node (config/relative_estimator.yaml)."""

    target_file: str = param('target', 'target model (config name or YAML path)',
                             read_only=True)
    camera_file: str = param('camera_front', 'camera model (config name or YAML path)',
                             read_only=True)
    camera_hd: bool = param(False, '1280x720 intrinsics instead of 640x360', read_only=True)
    use_roi: bool = param(True, 'search a window around the last pose first', read_only=True)
    level_with_imu: bool = param(True, 'express fixes in the rear body-yaw frame with the IMU '
                                 'roll and pitch', read_only=True)
    pixel_sigma_px: float = param(0.0, 'centroid-noise floor of the fix covariance; 0 = the '
                                  "target file's pose.pixel_sigma_px (the real camera's). "
                                  "Simulated missions pass the simulator's measured value",
                                  unit='px', low=0.0, high=10.0, read_only=True)
    frame_period_s: float = param(1.0 / 30.0, 'nominal camera period (for dropped-frame '
                                  'counting)', unit='s', low=1e-3, high=1.0)
    diagnostics_period_s: float = param(1.0, 'diagnostics period (steady clock)', unit='s',
                                        low=0.05, high=60.0)


class TargetPoseNode(Node):
    """Thin adapter: Image → :class:`VisionPipeline` → target_pose."""

    def __init__(self, **kwargs):
        super().__init__('target_pose_estimator', **kwargs)
        self.config = c = declare_config(self, TargetPoseConfig)
        self.pipeline = VisionPipeline.from_config(
            c.target_file, c.camera_file, hd=c.camera_hd, use_roi=c.use_roi,
            pixel_sigma_px=c.pixel_sigma_px if c.pixel_sigma_px > 0.0 else None)
        self.frame_id = self.get_namespace().strip('/') + '/base_link'
        self.pose_pub = self.create_publisher(PoseWithCovarianceStamped, 'target_pose',
                                              qos.STATE)
        self.diag_pub = self.create_publisher(DiagnosticArray, '/diagnostics', qos.STATE)
        # Each frame's header once the pipeline is done with it (its fix published, or the frame
        # rejected): a lockstep simulator waits for it (camera_ack_topic), and a recording shows
        # which frames were processed when.
        self.done_pub = self.create_publisher(Header, 'camera_frames_done', qos.STATE)
        self.frames = 0
        self.measured = 0
        self.dropped = 0
        self.rejected: Counter[str] = Counter()
        self.times_ms: deque[float] = deque(maxlen=300)
        self.ages_ms: deque[float] = deque(maxlen=300)
        self.last_quality: dict[str, object] = {}
        self._last_stamp: float | None = None
        self._roll_pitch: tuple[float, float] | None = None
        self.create_subscription(Imu, 'imu', self._on_imu, qos.SENSOR_IN)
        # Reliable, a few frames deep: a frame is dropped here only if processing falls behind.
        self.create_subscription(Image, 'front_camera/image_raw', self._on_image, qos.STATE)
        self._steady = Clock(clock_type=ClockType.STEADY_TIME)
        self.create_timer(c.diagnostics_period_s, self.publish_diagnostics, clock=self._steady)

    def _on_imu(self, msg: Imu) -> None:
        _, _, q = em.imu_arrays(msg)
        try:
            roll, pitch, _ = rpy_from_quaternion(q)
        except ValueError:
            return
        if np.isfinite(roll) and np.isfinite(pitch):
            self._roll_pitch = (roll, pitch)

    def _on_image(self, msg: Image) -> None:
        try:
            self._process(msg)
        finally:
            self.done_pub.publish(msg.header)

    def _process(self, msg: Image) -> None:
        start = time.perf_counter()
        t = em.header_seconds(msg)
        # age of the frame on arrival, node clock minus image stamp: camera latency + transport
        self.ages_ms.append(1e3 * (self.get_clock().now().nanoseconds * 1e-9 - t))
        self.frames += 1
        if self._last_stamp is not None and t > self._last_stamp:
            gap = round((t - self._last_stamp) / self.config.frame_period_s) - 1
            self.dropped += max(0, int(gap))
        self._last_stamp = t
        try:
            image = em.image_bgr(msg)
            level = self._roll_pitch if self.config.level_with_imu else None
            result = self.pipeline.process(image, level)
        except ValueError as err:  # ImageFormatError, SegmentationError: a bad frame, not a crash
            self.rejected[type(err).__name__] += 1
            self.get_logger().warning(f'frame rejected: {err}', throttle_duration_sec=2.0)
            return
        finally:
            self.times_ms.append(1e3 * (time.perf_counter() - start))
        m = result.measurement
        if m is None:
            self.rejected[result.reason.split(':')[0][:40]] += 1
            return
        cov = m.covariance if m.covariance is not None else np.diag(
            [0.03 ** 2, 0.03 ** 2, 0.05 ** 2, np.radians(8.0) ** 2])
        self.pose_pub.publish(em.target_pose_msg(t, self.frame_id, np.array([m.x, m.y, m.z]),
                                                 m.yaw, cov))
        self.measured += 1
        self.last_quality = {'reprojection_rms_px': f'{m.reprojection_rms_px:.3f}',
                             'markers_used': len(m.markers_used),
                             'flip_ratio': f'{m.flip_ratio:.3f}',
                             'std_xy_m': f'{np.sqrt(max(cov[0, 0], cov[1, 1])):.4f}'}

    def diagnostic_values(self) -> dict[str, object]:
        """Counters, timing and the last fix's quality, as diagnostic key/values."""
        values: dict[str, object] = {'frames': self.frames, 'measured': self.measured,
                                     'dropped_frames': self.dropped,
                                     'rejected': sum(self.rejected.values())}
        for reason, n in sorted(self.rejected.items()):
            values[f'rejected: {reason}'] = n
        if self.times_ms:
            arr = np.asarray(self.times_ms)
            values['frame_time_median_ms'] = f'{np.median(arr):.2f}'
            values['frame_time_max_ms'] = f'{arr.max():.2f}'
        if self.ages_ms:
            values['frame_age_on_arrival_median_ms'] = f'{np.median(self.ages_ms):.2f}'
        values.update(self.last_quality)
        return values

    def publish_diagnostics(self) -> None:
        level = conversions.OK if self.measured else conversions.WARN
        message = 'measuring' if self.measured else 'no target measured yet'
        name = f'{self.get_fully_qualified_name()}: camera'
        self.diag_pub.publish(conversions.diagnostic_array(
            self.get_clock().now().to_msg(), [(name, level, message, self.diagnostic_values())]))


def main(args: list[str] | None = None) -> int:
    return run_node(TargetPoseNode, args)


if __name__ == '__main__':
    raise SystemExit(main())
