"""The relative observer with the simulator in the loop (no ROS): consistency and accuracy.

Each run flies the vision_x scenario's geometry (2.5 m apart, a unit step of the front UAV) with the
controller cores closing the loop on the truth, while the estimator runs on what the rear UAV's own
sensors give: optical flow and IMU samples from the simulator's sensor models, and camera frames
rendered at 30 fps through the AR.Drone front-camera model, segmented and solved by RPnP
(VisionPipeline). The estimate is compared with the truth in the rear heading frame.
"""
from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.stats import chi2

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


def fly(seed: int):
    scenario = load_scenario('vision_x')
    sim, cfg = build_simulation(scenario, '', seed)
    ts = cfg.physics.control_period
    front = FrontAutopilot(vehicle_gains('front', 1.0), ts)
    rear = RearController(vehicle_gains('rear', 1.0), ts)
    renderer = CameraRenderer.from_config(rng=np.random.default_rng(seed))
    pipeline = VisionPipeline.from_config()
    est_cfg = load_estimation_config()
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
        cmd_front = front.step(np.array([*ref.position_m, ref.yaw_rad]), VehicleState(
            truth.uav_position[f], truth.uav_velocity[f], truth.uav_rpy[f],
            truth.uav_body_rates[f]))
        rel = relative_state_from_poses(
            truth.uav_position[f], truth.uav_rpy[f], truth.uav_velocity[f],
            truth.uav_body_rates[f], truth.uav_position[r], truth.uav_rpy[r],
            truth.uav_velocity[r], truth.uav_body_rates[r])
        cmd_rear = rear.step(np.array(scenario.relative_reference_m), rel)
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


@pytest.mark.xfail(strict=True, reason=(
    'not met yet: with the default tuning (config/estimation.yaml) the observer is pessimistic '
    'in simulation, mean NEES 0.49 for 2 dof (RMS error 0.5 cm); tuning the flow and bias noise '
    'to the simulator gives mean NEES 1.2-3 but only 37-73 % (48 % at input 0.03 m/s, bias walk 0.02) of steps inside the band, because '
    'the error is dominated by the leader\'s accelerations that a random-walk bias models '
    'poorly. See the issue 4 note.'))
def test_filter_is_consistent_over_seeds(runs):
    """Average NEES over the runs, step by step, inside its 95 % chi-square band (2 dof)."""
    n = min(len(nees) for _, nees, _ in runs)
    stacked = np.array([nees[:n] for _, nees, _ in runs])
    average = stacked.mean(axis=0)
    m = len(runs)
    low, high = chi2.ppf([0.025, 0.975], 2 * m) / m
    inside = np.mean((average >= low) & (average <= high))
    assert inside >= 0.9, (f'{100 * inside:.0f} % of steps inside [{low:.2f}, {high:.2f}], '
                           f'mean NEES {average.mean():.2f}')
