"""`collab-uav mission` flies the paper's step experiment through the process graph (issue 3)."""
from __future__ import annotations

import os
import signal
import subprocess
from pathlib import Path

import numpy as np
import pytest

from collab_uav_tools.bag_reader import pose_series, read_bag
from support.missions import CLI, mission_command, mission_env

pytestmark = pytest.mark.graph



def run_mission(out: Path, domain_id: int, *extra: str, timeout: float = 300.0):
    return subprocess.run(mission_command(out, domain_id, *extra), capture_output=True,
                          text=True, timeout=timeout, env=mission_env())


# step_x_runs: tests/conftest.py (shared with test_bag_standard.py)


def test_default_mission_holds_the_relative_reference(step_x_runs):
    out, result = step_x_runs[0]
    bag = read_bag(out / 'bag')
    t, rel, _ = pose_series(bag, '/sim/relative_pose', stamp='header')
    assert t[-1] > 29.0, 'the run did not reach the end of the scenario'
    final = rel[t > t[-1] - 1.0].mean(axis=0)
    np.testing.assert_allclose(final, [3.5, 0.0, 0.0], atol=0.05)
    # The front UAV really made the unit step (so the rear really had to follow).
    tf, front, _ = pose_series(bag, '/sim/front/pose', stamp='header')
    assert front[0, 0] == pytest.approx(1.75, abs=0.02)
    assert front[-1, 0] == pytest.approx(2.75, abs=0.05)
    assert 'bag:' in result.stderr
    assert ' / 30.00 s (' not in result.stderr, '--quiet printed a progress line'


def test_mission_bag_has_every_topic_of_the_run_from_the_start(step_x_runs):
    out, _ = step_x_runs[0]
    bag = read_bag(out / 'bag')
    for topic in ('/clock', '/front/cmd_vel', '/rear/cmd_vel', '/mocap/front/pose',
                  '/mocap/rear/pose', '/sim/front/pose', '/sim/rear/pose', '/sim/load/pose',
                  '/sim/relative_pose', '/front/reference', '/front/imu', '/rear/velocity',
                  '/rear/sonar_height', '/front/battery', '/front/flight_state'):
        assert bag.get(topic), f'{topic} missing from the bag'
    t, _, _ = pose_series(bag, '/sim/relative_pose', stamp='header')
    assert t[0] == pytest.approx(0.0, abs=1e-9), 'the bag misses the start of the run'
    assert len(bag['/front/reference']) >= 2  # the initial reference and the step
    assert not any('image_raw' in topic for topic in bag)
    assert (out / 'logs' / 'simulator.log').is_file()


def test_two_lockstep_runs_with_one_seed_fly_identical_trajectories(step_x_runs):
    (a, _), (b, _) = step_x_runs
    for out in (a, b):  # first: no lockstep command timeout fired (a lost command stream)
        log = (out / 'logs' / 'simulator.log').read_text(errors='replace')
        assert 'no cmd_vel' not in log, f'a command timeout fired in {out}'
    bag_a, bag_b = read_bag(a / 'bag'), read_bag(b / 'bag')
    for topic in ('/sim/front/pose', '/sim/rear/pose', '/sim/load/pose'):
        ta, xa, qa = pose_series(bag_a, topic, stamp='header')
        tb, xb, qb = pose_series(bag_b, topic, stamp='header')
        assert len(np.unique(ta)) == len(ta), f'{topic}: a period published twice'
        n = min(len(ta), len(tb))
        assert n > 400
        np.testing.assert_array_equal(ta[:n], tb[:n])
        np.testing.assert_array_equal(xa[:n], xb[:n])
        np.testing.assert_array_equal(qa[:n], qb[:n])


def test_unknown_scenario_is_refused_before_anything_starts(tmp_path, domain_id):
    result = run_mission(tmp_path / 'x', domain_id, '--scenario', 'no_such_scenario',
                         timeout=60)
    assert result.returncode == 2
    assert "unknown scenario 'no_such_scenario'" in result.stderr
    assert 'step_x' in result.stderr  # it lists what exists
    assert not (tmp_path / 'x').exists()


def test_malformed_scenario_names_file_and_key(tmp_path, domain_id):
    bad = tmp_path / 'bad.yaml'
    bad.write_text('references:\n  - {t_s: 0.0, position_m: [0, 0, 1]}\nduraton_s: 3\n')
    result = run_mission(tmp_path / 'x', domain_id, '--scenario', str(bad), timeout=60)
    assert result.returncode == 2
    assert str(bad) in result.stderr and "'duraton_s'" in result.stderr


def _processes_on_domain(domain_id: int) -> list[int]:
    """PIDs of processes whose environment has ROS_DOMAIN_ID=domain_id (root can read them)."""
    found = []
    needle = f'ROS_DOMAIN_ID={domain_id}'.encode()
    for entry in Path('/proc').iterdir():
        if not entry.name.isdigit() or int(entry.name) == os.getpid():
            continue
        try:
            env = (entry / 'environ').read_bytes().split(b'\0')
        except OSError:
            continue
        if needle in env:
            found.append(int(entry.name))
    return found


def test_ctrl_c_stops_the_graph_and_leaves_a_readable_bag(tmp_path, domain_id):
    import signal
    import time

    out = tmp_path / 'interrupted'
    env = dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST',
               ROS_DOMAIN_ID=str(domain_id))
    from geometry_msgs.msg import PoseStamped
    from collab_uav_common.ros import qos
    from support.watcher import SteadyWatcher
    watcher = SteadyWatcher(domain_id, 'ctrl_c_watcher')
    watcher.subscribe('rel', PoseStamped, '/sim/relative_pose', qos.STATE)
    proc = subprocess.Popen([CLI, 'mission', '--scenario', 'step_x', '--out', str(out),
                             '--domain-id', str(domain_id), '--quiet', '--duration', '600'],
                            env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        # Ctrl-C once the flight is on: the watcher has 20 relative poses (the event, however
        # slowly a busy machine starts the graph), and the recorder is subscribed by then
        assert watcher.wait_for(lambda: len(watcher.samples('rel')) >= 20, 120.0,
                                poll=lambda: proc.poll() is None or pytest.fail(
                                    'the mission ended early'))
        watcher.close()
        proc.send_signal(signal.SIGINT)
        _, stderr = proc.communicate(timeout=60)
    finally:
        watcher.close() if watcher.context.ok() else None
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 130, stderr[-2000:]
    assert 'interrupted' in stderr
    bag = read_bag(out / 'bag')
    assert len(bag['/sim/relative_pose']) > 10
    deadline = time.monotonic() + 20.0  # the graph leaves (an event, bounded)
    while _processes_on_domain(domain_id) and time.monotonic() < deadline:
        time.sleep(0.2)
    assert _processes_on_domain(domain_id) == [], 'processes left behind'
    # The summary tells the sim time reached, not the 600 s asked for.
    import json
    import re
    summary = json.loads((out / 'mission.json').read_text())
    assert summary['interrupted'] is True
    t_bag, _, _ = pose_series(bag, '/sim/relative_pose', stamp='header')
    reached = summary['sim_time_s']
    assert 0.0 < reached <= t_bag[-1] + 0.1 and reached < 600.0
    line = re.search(r'bag: .*\(sim ([0-9.]+) s of 600 s in ([0-9.]+) s wall, ([0-9.]+)x', stderr)
    assert line, stderr[-2000:]
    assert float(line.group(1)) == pytest.approx(reached, abs=0.01)
    assert float(line.group(3)) == pytest.approx(reached / float(line.group(2)), rel=0.2,
                                                 abs=0.15)
    assert f'interrupted at sim time {reached:.2f} s of 600 s' in stderr
    assert f'collab-uav report {out}' in stderr
    # and what it says makes the report of what was flown
    report = subprocess.run([CLI, 'report', str(out)], capture_output=True, text=True,
                            timeout=120, env=env)
    assert report.returncode == 0, report.stderr[-2000:]
    assert (out / 'report.md').is_file()


def test_a_killed_mission_takes_its_graph_with_it(tmp_path, domain_id):
    """Even SIGKILL of the mission process (a test timeout, the OOM killer) leaves no process."""
    import signal
    import time
    out = tmp_path / 'killed'
    env = dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST',
               ROS_DOMAIN_ID=str(domain_id))
    proc = subprocess.Popen([CLI, 'mission', '--scenario', 'step_x', '--out', str(out),
                             '--domain-id', str(domain_id), '--quiet', '--duration', '600'],
                            env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline and len(_processes_on_domain(domain_id)) < 5:
            time.sleep(0.2)
        assert len(_processes_on_domain(domain_id)) >= 5  # the mission and its graph
        proc.send_signal(signal.SIGKILL)
        proc.wait(timeout=10)
        deadline = time.monotonic() + 20
        while time.monotonic() < deadline and _processes_on_domain(domain_id):
            time.sleep(0.2)
        assert _processes_on_domain(domain_id) == [], 'processes left behind'
    finally:
        for pid in _processes_on_domain(domain_id):
            os.kill(pid, signal.SIGKILL)
