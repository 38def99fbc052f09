"""The relative observer with the simulator in the loop (no ROS): consistency and accuracy.

Each run flies the vision_x scenario's geometry (2.5 m apart, a unit step of the front UAV) with the
controller cores closing the loop on the truth, while the estimator runs on what the rear UAV's own
sensors give: optical flow and IMU samples from the simulator's sensor models, and camera frames
rendered at 30 fps through the AR.Drone front-camera model, segmented and solved by RPnP
(VisionPipeline). The estimate is compared with the truth in the rear heading frame.

The pipeline is built as simulated missions build it (collab_uav_tools.specs.estimation):
its centroid-noise floor is the simulator's measured one, sim.yaml
``sensors.camera.centroid_sigma_px``, not target.yaml's real-camera 0.5 px (which would make the
fix covariance ~70x too large).

A Monte-Carlo run is one flight, and real flights never repeat a pose. The simulated fix error is
mostly a deterministic function of the relative pose (marker rasterisation: 0.058 of the 0.06 px
centroid error remains with the pixel noise off), so five seeds flying the identical trajectory
share most of their fix error and their average NEES is one realisation, not five. Each seed
therefore draws its own geometry from its own generator (default_rng(1000 + seed)), as flights
would differ: the relative reference offset uniformly by +-5 cm in x and y and +-3 cm in z, and
the front UAV's heading reference by +-3 deg. +-5 cm is the paper's settling band (section 7.4,
Table 7; its camera flights hold the relative position only to 12.5 / 34.8 cm RMS in y / x), so
the spread is conservative; +-3 cm in z is the altimeters' disagreement over a real floor; the
AR.Drone's heading after take-off is referenced to nothing. The 2.5 m geometry is kept within 5 cm.
"""
from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.stats import chi2

from collab_uav_common.config import config_path
from collab_uav_common.geometry import rotation_from_quaternion, yaw_rotation
from collab_uav_control.controllers import (FrontAutopilot, RearController, VehicleState,
                                            relative_state_from_poses)
from collab_uav_control.gains import vehicle_gains
from collab_uav_estimation.filter_config import load_estimation_config
from collab_uav_estimation.relative_observer import RelativeObserver
from collab_uav_estimation.target_pose import VisionPipeline
from collab_uav_sim.camera_render import CameraRenderer
from collab_uav_sim.scenario import load_scenario
from collab_uav_sim.sim_setup import build_simulation

SEEDS = (1, 2, 3, 4, 5)
DURATION_S = 12.0
SETTLE_S = 2.0  # let the observer converge from its first fix
#: Per-seed spread of the geometry (uniform +- these): relative reference x, y, z [m] (rear
#: body-yaw frame) and the front UAV's heading reference [rad]. See the module docstring.
REFERENCE_SPREAD_M = np.array([0.05, 0.05, 0.03])
HEADING_SPREAD_RAD = math.radians(3.0)


def seed_geometry(seed: int) -> tuple[np.ndarray, float]:
    """This seed's relative reference [m] (x, y, z, rear body-yaw frame) and front heading offset
    [rad], drawn from the seed's own generator (reproducible, independent of the sensor noise)."""
    rng = np.random.default_rng(1000 + seed)
    offset = rng.uniform(-REFERENCE_SPREAD_M, REFERENCE_SPREAD_M)
    heading = float(rng.uniform(-HEADING_SPREAD_RAD, HEADING_SPREAD_RAD))
    return np.array(load_scenario('vision_x').relative_reference_m, dtype=float) + offset, heading


def fly(seed: int):
    scenario = load_scenario('vision_x')
    sim, cfg = build_simulation(scenario, '', seed)
    ts = cfg.physics.control_period
    front = FrontAutopilot(vehicle_gains('front', 1.0), ts)
    rear = RearController(vehicle_gains('rear', 1.0), ts)
    renderer = CameraRenderer.from_config(rng=np.random.default_rng(seed))
    # the simulator's centroid noise, as estimation_specs gives it to target_pose_estimator
    pipeline = VisionPipeline.from_config(pixel_sigma_px=cfg.sensors.camera.centroid_sigma_px)
    relative_reference, heading_offset = seed_geometry(seed)
    est_cfg = load_estimation_config(config_path('estimation_sim'))  # as simulated missions
    observer = RelativeObserver(est_cfg.relative_position, est_cfg.relative_yaw,
                                est_cfg.relative_height)
    rng = np.random.default_rng(100 + seed)
    f, r = sim.names.index('front'), sim.names.index('rear')
    yaw_rate, roll_pitch = 0.0, (0.0, 0.0)
    next_frame = 0.0
    truth = sim.truth()
    errors, nees, fixes = [], [], 0
    for _ in range(int(DURATION_S / ts)):
        t = sim.time
        ref = scenario.front_reference_at(t)
        cmd_front = front.step(
            np.array([*ref.position_m, ref.yaw_rad + heading_offset]),
            VehicleState(truth.uav_position[f], truth.uav_velocity[f], truth.uav_rpy[f],
                         truth.uav_body_rates[f]))
        rel = relative_state_from_poses(
            truth.uav_position[f], truth.uav_rpy[f], truth.uav_velocity[f],
            truth.uav_body_rates[f], truth.uav_position[r], truth.uav_rpy[r],
            truth.uav_velocity[r], truth.uav_body_rates[r])
        cmd_rear = rear.step(relative_reference, rel)
        result = sim.step({'front': cmd_front, 'rear': cmd_rear})
        previous, truth = truth, result.truth
        for s in result.samples:  # the rear UAV's own sensors, in time order
            if s.uav != 'rear':
                continue
            if s.sensor == 'imu':
                yaw_rate = float(s.data['angular_velocity'][2])
                roll_pitch = (float(s.data['rpy'][0]), float(s.data['rpy'][1]))
            elif s.sensor == 'velocity' and s.data['valid']:
                observer.predict(s.stamp, np.asarray(s.data['linear'][:2]), yaw_rate)
        while next_frame <= result.time + 1e-9:  # camera frames of this period
            a = (next_frame - previous.time) / max(result.time - previous.time, 1e-9)
            a = min(max(a, 0.0), 1.0)
            p_rear = (1 - a) * previous.uav_position[r] + a * truth.uav_position[r]
            p_front = (1 - a) * previous.uav_position[f] + a * truth.uav_position[f]
            image = renderer.render_from_poses(
                p_rear, rotation_from_quaternion(truth.uav_quaternion[r]), p_front,
                rotation_from_quaternion(truth.uav_quaternion[f]), rng=rng).image
            m = pipeline.process(image, roll_pitch).measurement
            if m is not None:
                cov = m.covariance[:2, :2] if m.covariance is not None else None
                yaw_var = float(m.covariance[3, 3]) if m.covariance is not None else None
                outcome, _ = observer.update_camera(next_frame, np.array([m.x, m.y]), m.yaw,
                                                    cov, yaw_var)
                fixes += outcome == 'accepted'
            next_frame += 1.0 / 30.0
        est = observer.estimate()
        xy, cov = est.position[:2], est.position_cov[:2, :2]  # (height is not fused here)
        if result.time < SETTLE_S or not np.all(np.isfinite(xy)):
            continue
        yaw_r = float(truth.uav_rpy[r, 2])
        true_xy = yaw_rotation(yaw_r).T @ (truth.uav_position[f, :2] - truth.uav_position[r, :2])
        e = xy - true_xy
        errors.append(e)
        nees.append(float(e @ np.linalg.solve(cov, e)))
    return np.array(errors), np.array(nees), fixes


@pytest.fixture(scope='module')
def runs():
    return [fly(seed) for seed in SEEDS]


def test_relative_position_rms_error_below_5cm_at_2_5m(runs):
    errors = np.concatenate([e for e, _, _ in runs])
    rms = math.sqrt(float(np.mean(np.sum(errors ** 2, axis=1))))
    assert rms < 0.05, f'RMS error {100 * rms:.1f} cm'
    assert all(fixes > 200 for _, _, fixes in runs)  # the camera really drove the estimate


def test_filter_is_consistent_over_seeds(runs):
    """Average NEES over the runs, step by step, inside its 95 % chi-square band (2 dof).

    Met with the per-seed geometry and the simulator's centroid noise: 94 % of the steps inside,
    mean NEES 2.07. It is not met on one shared trajectory (81 %, mean NEES 2.78) nor with
    target.yaml's 0.5 px (mean NEES 0.07, 0 %). The margin is small: ten independent draws of
    the five geometries (other generator bases, or seeds 6-10) give 86-94 %, six of ten >= 90 %,
    mean NEES 1.9-2.5 (docs/estimation.md, sim-in-the-loop consistency): a failure after a
    change to the simulator's random streams is to be read against that spread first.
    """
    n = min(len(nees) for _, nees, _ in runs)
    stacked = np.array([nees[:n] for _, nees, _ in runs])
    average = stacked.mean(axis=0)
    m = len(runs)
    low, high = chi2.ppf([0.025, 0.975], 2 * m) / m
    inside = np.mean((average >= low) & (average <= high))
    assert inside >= 0.9, (f'{100 * inside:.0f} % of steps inside [{low:.2f}, {high:.2f}], '
                           f'mean NEES {average.mean():.2f}')


def test_pipeline_centroid_noise_override_replaces_the_target_file_floor_only_when_given():
    from collab_uav_common.errors import ConfigError
    assert VisionPipeline.from_config().estimator.params.pixel_sigma_px == 0.5  # target.yaml
    assert VisionPipeline.from_config(
        pixel_sigma_px=0.06).estimator.params.pixel_sigma_px == 0.06
    for bad in (0.0, -0.1, float('nan'), float('inf')):
        with pytest.raises(ConfigError, match='pixel_sigma_px'):
            VisionPipeline.from_config(pixel_sigma_px=bad)


def test_configured_sim_centroid_noise_is_what_the_renderer_gives_the_segmentation():
    """sim.yaml sensors.camera.centroid_sigma_px against a fresh measurement: RMS per axis of
    (segmented blob centroid - projected marker centre) on frames rendered at random poses
    around the 2.5 m geometry (the full measurement, 1000 frames, is in sim.yaml's comment)."""
    from collab_uav_common.geometry import quaternion_from_rpy
    from collab_uav_sim.sim_config import load_sim_config
    configured = load_sim_config().sensors.camera.centroid_sigma_px
    rng = np.random.default_rng(11)
    renderer = CameraRenderer.from_config(rng=np.random.default_rng(11))
    pipeline = VisionPipeline.from_config(use_roi=False)
    errors = []
    for _ in range(40):
        rel = np.array([2.5, 0.0, 0.0]) + rng.uniform([-0.15, -0.15, -0.05], [0.15, 0.15, 0.05])
        rpy_rear, rpy_front = rng.uniform(-0.05, 0.05, 3), rng.uniform(-0.05, 0.05, 3)
        p_rear = np.array([0.0, 0.0, 1.0])
        frame = renderer.render_from_poses(
            p_rear, rotation_from_quaternion(quaternion_from_rpy(*rpy_rear)), p_rear + rel,
            rotation_from_quaternion(quaternion_from_rpy(*rpy_front)), rng=rng)
        pipeline.process(frame.image, tuple(rpy_rear[:2]))
        for blob in pipeline.last_blobs:
            distance = np.linalg.norm(frame.centroids_px - np.array(blob.centroid), axis=1)
            k = int(np.argmin(distance))
            if distance[k] < 3.0 and frame.visible[k]:
                errors.append(np.array(blob.centroid) - frame.centroids_px[k])
    assert len(errors) >= 200
    measured = np.sqrt(np.mean(np.square(errors), axis=0))
    assert np.all(np.abs(measured / configured - 1.0) < 0.25), (measured, configured)
