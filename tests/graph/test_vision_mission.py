"""The vision scenario (paper §7.4) flown through the whole process graph (issue 4).

Simulator with the rear camera, front autopilot on its odometry, rear controller on the camera
relative state, the three estimator processes of ``estimation_specs`` and the bag recorder: the
processes of ``collab-uav mission`` (``fault_flights.mission_specs``: ``mission.graph_specs`` plus
``estimation_specs``), flown by the suite's one graph launcher (``fault_flights.fly``).
"""
from __future__ import annotations

import numpy as np
import pytest

from collab_uav_tools.bag_reader import diagnostic_statuses, pose_series, read_bag
from collab_uav_sim.scenario import load_scenario
from collab_uav_tools.specs.estimation import estimation_specs
from fault_flights import fly, mission_specs
from support.graph import assert_clean_exits

pytestmark = pytest.mark.graph

DURATION_S = 12.0  # the step is at 5 s; the full scenario is 30 s


@pytest.fixture(scope='module')
def vision_x_bag(tmp_path_factory):
    from conftest import next_domain_id
    out = tmp_path_factory.mktemp('vision')
    bag, codes = fly(mission_specs('vision_x', out, DURATION_S, supervisor=False), out,
                     next_domain_id(), timeout_s=150.0)
    assert_clean_exits(codes)
    return read_bag(bag)


def test_estimation_specs_start_the_estimators_only_when_the_scenario_needs_them():
    names = [s.name for s in estimation_specs(load_scenario('vision_x'))]
    assert names == ['front_state_estimator', 'target_pose_estimator', 'relative_estimator']
    assert estimation_specs(load_scenario('step_x')) == []
    front = estimation_specs(load_scenario('vision_x'))[0]
    assert 'initial_position_m:=[1.25, 0.0, 1.0]' in front.ros_args


def test_rear_uav_holds_the_2_5_m_relative_reference_on_the_camera(vision_x_bag):
    t, rel, _ = pose_series(vision_x_bag, '/sim/relative_pose', stamp='header')
    assert t[-1] > DURATION_S - 0.1, 'the run did not reach its end'
    final = rel[t > t[-1] - 1.0].mean(axis=0)
    assert abs(final[0] - 2.5) < 0.10 and abs(final[1]) < 0.10, final
    # The front UAV really moved (the step), on its own drifting odometry.
    _, front, _ = pose_series(vision_x_bag, '/sim/front/pose', stamp='header')
    assert front[-1, 0] - front[0, 0] > 0.5


def test_relative_estimate_tracks_the_truth_and_camera_fixes_flow(vision_x_bag):
    t, rel, _ = pose_series(vision_x_bag, '/sim/relative_pose', stamp='header')
    te, est, _ = pose_series(vision_x_bag, '/rear/relative_pose', stamp='header')
    tt, _, _ = pose_series(vision_x_bag, '/rear/target_pose', stamp='header')
    assert len(tt) > 0.9 * DURATION_S * 30, 'camera fixes missing'
    assert len(vision_x_bag['/rear/camera_frames_done']) >= len(tt)
    # one estimate per period, stamped with the period's time (repeats carry the same stamp)
    stamps = np.unique(te)
    np.testing.assert_allclose(np.diff(stamps), 0.065, atol=1e-6)
    truth = {round(x, 6): p for x, p in zip(t, rel)}
    pairs = [(truth[round(x, 6)], p) for x, p in zip(te, est)
             if x > 1.0 and round(x, 6) in truth]
    err = np.array([a[:2] - b[:2] for a, b in pairs])
    rms = np.sqrt(np.mean(err ** 2, axis=0))
    assert np.all(rms < 0.05), rms


def test_the_lockstep_waits_for_the_camera_so_the_observer_never_coasts(vision_x_bag):
    """Camera-synchronous lockstep: no period ran ahead of the camera pipeline's answer.

    Without the wait a loaded machine let the lockstep outrun the camera node by 3 s of sim time,
    and the observer coasted through the front UAV's step. Both measures below are taken inside
    the nodes: the bag's receive times are not, since a recorder that lags (it keeps every
    sample) stamps them late.
    """
    simulator = [values for _, _, values in diagnostic_statuses(vision_x_bag, 'simulator')]
    assert simulator, 'no simulator diagnostics in the bag'
    assert all(v.get('camera_lockstep') == 'waiting for frames' for v in simulator), simulator[-1]
    assert all(v['camera_ack_timeouts'] == '0' for v in simulator), simulator[-1]
    # the relative estimator's own age of its last fix, at its diagnostics (1 s of steady time,
    # and at every DEGRADED change): within about a period, as the fixes of the frames before
    # each period are in before it
    ages = [float(v['time_since_fix_s']) for t, _, v in
            diagnostic_statuses(vision_x_bag, '/rear/relative_estimator') if t > 1.0]
    assert len(ages) >= 5, ages
    assert max(ages) < 3 * 0.065, ages


def test_front_odometry_drifts_but_stays_near_the_truth(vision_x_bag):
    to, odom, _ = pose_series(vision_x_bag, '/front/odom', stamp='header')
    tf, truth, _ = pose_series(vision_x_bag, '/sim/front/pose', stamp='header')
    assert len(np.unique(to)) >= int(DURATION_S / 0.065) - 2
    final_error = np.linalg.norm(odom[-1, :2] - truth[-1, :2])
    assert final_error < 0.5
