"""The ``faults`` scenario (issue 7): one vision flight through a sequence of injected faults.

Camera dropout (3 s) and a 2 m camera outlier, an optical-flow bias step, a command loss and a
navdata loss, all at exact sim times (collab_uav_sim.faults), flown through the whole process graph
of ``collab-uav mission`` with the safety supervisor (tools/safety_specs.py). Pass: the front UAV
reaches its final reference, the load arrives near its target and the UAVs never come closer than
d_min = 1.5 m (nor further than the load length + slack) at any sim step.
"""
from __future__ import annotations

import numpy as np
import pytest

from collab_uav_tools.bag_reader import diagnostic_statuses, pose_series, read_bag

from fault_flights import D_MIN_M, faults_flight, separation_violations
from support.bags import common_poses
from support.graph import assert_clean_exits

pytestmark = pytest.mark.graph

FRONT_FINAL_REFERENCE_X_M = 2.25
LOAD_TARGET_XY_M = (1.0, 0.0)  # front final reference minus its 1.25 m attachment offset


@pytest.fixture(scope='module')
def flight():
    bag, codes = faults_flight()
    return read_bag(bag), codes


def test_every_process_ran_to_the_end_and_exited_cleanly(flight):
    _, codes = flight
    assert_clean_exits(codes)


def test_load_arrives_and_front_reaches_its_final_reference(flight):
    bag, _ = flight
    t, odom, _ = pose_series(bag, '/front/odom', stamp='header')
    assert t[-1] > 17.9, 'the run did not reach its end'
    # the front flies on its own odometry: on it, it reaches the reference ...
    assert abs(odom[-1, 0] - FRONT_FINAL_REFERENCE_X_M) < 0.1, odom[-1]
    # ... and the load, judged on the truth, is near its target despite the odometry's drift
    # (paper §7.4; here also the injected 0.03 m/s flow bias for 5.5 s)
    _, load, _ = pose_series(bag, '/sim/load/pose', stamp='header')
    assert np.linalg.norm(load[-1, :2] - LOAD_TARGET_XY_M) < 0.5, load[-1]
    assert abs(load[-1, 2] - 0.5) < 0.1, 'the load hangs at its carrying height'


def test_uavs_never_closer_than_d_min_at_any_step(flight):
    bag, _ = flight
    common, front, rear = common_poses(bag, '/sim/front/pose', '/sim/rear/pose')
    assert len(common) >= 270, 'one pose per lockstep period'
    bad = separation_violations(front, rear)
    assert bad.size == 0, f'separation out of bounds at t = {common[bad][:5]}'


def test_separation_checker_flags_a_trajectory_that_violates_d_min():
    """Negative control: the same checker on a synthetic head-on approach reports it."""
    t = np.linspace(0.0, 4.0, 62)
    rear = np.zeros((t.size, 3))
    front = np.column_stack([2.5 - 0.5 * t, np.zeros_like(t), np.zeros_like(t)])  # 2.5 m -> 0.5 m
    bad = separation_violations(front, rear)
    assert bad.size > 0 and np.all(np.linalg.norm(front[bad] - rear[bad], axis=1) < D_MIN_M)
    assert separation_violations(front[:10], rear[:10]).size == 0
    stretched = front.copy()
    stretched[:, 0] = 5.0  # the rigid load would be over-stretched
    assert separation_violations(stretched, rear).size == t.size


def test_injected_faults_are_reported_in_diagnostics_at_their_sim_times(flight):
    bag, _ = flight
    windows = {'camera_dropout': (4.0, 7.0), 'command_loss(rear)': (14.0, 14.5),
               'navdata_loss(front)': (15.0, 15.3), 'flow_bias_step(front)': (12.5, 99.0)}
    seen = {k: [] for k in windows}
    for stamp, _, values in diagnostic_statuses(bag, 'simulator'):
        active = values.get('active_faults', '')
        for kind in windows:
            if kind in active:
                seen[kind].append(stamp)
    for kind, (start, end) in windows.items():
        assert seen[kind], f'{kind} never reported'
        assert start <= min(seen[kind]) < start + 0.07 and max(seen[kind]) < end + 0.07, (
            kind, seen[kind][:3])
    # the frames of the dropout were not published: no camera fix stamped inside it
    tt, _, _ = pose_series(bag, '/rear/target_pose', stamp='header')
    assert not np.any((tt >= 4.0 + 1e-6) & (tt < 7.0 - 1e-6))
