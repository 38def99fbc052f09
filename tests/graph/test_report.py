"""`collab-uav report` on step_y mission bags: metrics.json shape, numbers beside the paper's,
plots, errors, and determinism (two lockstep runs with one seed: byte-identical metrics.json)."""
from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
from pathlib import Path

import pytest
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.typesys import Stores, get_typestore

pytestmark = pytest.mark.graph

CLI = str(Path(sys.executable).parent / 'collab-uav')
DURATION_S = '18'  # step_y: the front y step (at 5 s) settles ~11 s later in this simulator


def run_cli(*args: str, domain_id: int | None = None, timeout: float = 300.0):
    env = dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST')
    if domain_id is not None:
        env['ROS_DOMAIN_ID'] = str(domain_id)
    return subprocess.run([CLI, *args], capture_output=True, text=True, timeout=timeout, env=env)


@pytest.fixture(scope='module')
def two_runs(tmp_path_factory):
    """Two lockstep missions of step_y with one seed, run at the same time (lockstep makes the
    result independent of machine load, which is part of what the determinism test shows)."""
    from conftest import next_domain_id
    base = tmp_path_factory.mktemp('report_missions')
    env = dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST')
    procs = []
    for i in range(2):
        out = base / f'run{i}'
        domain = next_domain_id()
        procs.append((out, subprocess.Popen(
            [CLI, 'mission', '--scenario', 'step_y', '--duration', DURATION_S, '--seed', '1',
             '--out', str(out), '--domain-id', str(domain), '--quiet'],
            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
            env=dict(env, ROS_DOMAIN_ID=str(domain)))))
    outs = []
    for out, proc in procs:
        try:
            _, stderr = proc.communicate(timeout=300)
        finally:
            stop_mission(proc)
        assert proc.returncode == 0, stderr[-3000:]
        outs.append(out)
    return outs


def stop_mission(proc: subprocess.Popen) -> None:
    """SIGINT first, so the mission stops its own graph (a SIGKILL would orphan it)."""
    if proc.poll() is None:
        proc.send_signal(signal.SIGINT)
        try:
            proc.wait(timeout=30)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()


def is_number(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool)


def test_metrics_json_has_the_documented_shape(two_runs):
    metrics = json.loads((two_runs[0] / 'metrics.json').read_text())
    for axis in ('x', 'y', 'z'):
        rel = metrics['relative'][axis]
        assert rel['settling_time_s'] is None or is_number(rel['settling_time_s'])
        assert is_number(rel['max_error_m']) and is_number(rel['rms_error_m'])
        assert 0 <= rel['rms_error_m'] <= rel['max_error_m']
        front = metrics['front'][axis]
        assert 'settling_time_s' in front and 'overshoot_m' in front
    # step_y steps y only: y has a settling time and an overshoot, x and z have none.
    assert metrics['front']['y']['step_m'] == pytest.approx(1.0)
    assert is_number(metrics['front']['y']['settling_time_s'])
    assert is_number(metrics['front']['y']['overshoot_m'])
    assert metrics['front']['x']['settling_time_s'] is None
    assert metrics['front']['z']['overshoot_m'] is None
    assert metrics['t0_s'] == pytest.approx(5.0)
    assert metrics['scenario'] == 'step_y' and metrics['paper_table'] == 5
    assert metrics['sources'] == {'front': 'truth', 'relative': 'truth',
                                  'front_estimate': '/mocap/front/pose',
                                  'relative_estimate': 'motion capture'}
    # the same figures on what the controllers saw (here motion capture: within millimetres)
    est = metrics['relative_estimate']['y']
    assert est['max_error_m'] == pytest.approx(metrics['relative']['y']['max_error_m'], abs=0.02)
    assert metrics['front_estimate']['y']['settling_time_s'] == pytest.approx(
        metrics['front']['y']['settling_time_s'], abs=0.5)


def test_report_puts_each_number_beside_the_papers(two_runs):
    metrics = json.loads((two_runs[0] / 'metrics.json').read_text())
    report = (two_runs[0] / 'report.md').read_text()
    assert 'Table 5' in report
    assert 'on-board estimates' not in report  # motion capture is not an on-board estimate
    rel_y, front_y = [line for line in report.splitlines() if line.startswith('| y |')]
    rel = metrics['relative']['y']
    # ours, then the paper's Table 5 row for y (6 s, 22 cm, 10.45 cm)
    settle = rel['settling_time_s']
    assert (f'| {settle:.1f} s | 6.0 s |' if settle is not None else '| — | 6.0 s |') in rel_y
    assert f'| {100 * rel["max_error_m"]:.1f} cm | 22.0 cm |' in rel_y
    assert f'| {100 * rel["rms_error_m"]:.2f} cm | 10.45 cm |' in rel_y
    # front y: settling beside 5.6 s, overshoot beside 3.6 cm (section 7.2 text)
    front = metrics['front']['y']
    assert f'| {front["settling_time_s"]:.1f} s | 5.6 s |' in front_y
    assert f'| {100 * front["overshoot_m"]:.1f} cm | 3.6 cm |' in front_y
    for axis in ('x', 'z'):  # every axis has its row in both tables
        assert sum(line.startswith(f'| {axis} |') for line in report.splitlines()) == 2


def test_report_writes_png_plots(two_runs):
    pngs = sorted(two_runs[0].glob('*.png'))
    assert {p.name for p in pngs} >= {'positions.png', 'axis_x.png', 'axis_y.png', 'axis_z.png'}
    for png in pngs:
        data = png.read_bytes()
        assert data[:8] == b'\x89PNG\r\n\x1a\n' and len(data) > 10_000


def test_two_lockstep_runs_with_one_seed_give_byte_identical_metrics(two_runs):
    # First: neither run lost a command stream (a lockstep command timeout would fly the last
    # command on, and the runs would agree only by chance or differ for a reason not tested here).
    for out in two_runs:
        log = (out / 'logs' / 'simulator.log').read_text(errors='replace')
        assert 'no cmd_vel' not in log, f'a command timeout fired in {out}'
    a, b = ((out / 'metrics.json').read_bytes() for out in two_runs)
    assert a == b


def test_report_from_the_bag_alone_equals_the_missions(two_runs, tmp_path):
    copy = tmp_path / 'elsewhere' / 'bag'
    shutil.copytree(two_runs[0] / 'bag', copy)
    result = run_cli('report', str(copy), '--out', str(tmp_path / 'rep'), '--no-plots')
    assert result.returncode == 0, result.stderr
    assert ((tmp_path / 'rep' / 'metrics.json').read_bytes()
            == (two_runs[0] / 'metrics.json').read_bytes())
    assert '| x |' in result.stdout


def write_bag_without_references(path: Path) -> None:
    """A valid rosbag2 MCAP bag that only holds /chatter strings."""
    ts = get_typestore(Stores.ROS2_JAZZY)
    string = ts.types['std_msgs/msg/String']
    with Writer(path, version=9, storage_plugin=StoragePlugin.MCAP) as writer:
        conn = writer.add_connection('/chatter', string.__msgtype__, typestore=ts)
        for i in range(3):
            writer.write(conn, i * 10**8, ts.serialize_cdr(string(data=f'hi {i}'),
                                                           string.__msgtype__))


def test_bag_without_the_needed_topics_is_a_one_line_error_exit_2(tmp_path):
    bag = tmp_path / 'chatter'
    write_bag_without_references(bag)
    result = run_cli('report', str(bag), timeout=60)
    assert result.returncode == 2
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and '/front/reference' in lines[0], result.stderr
    assert not (bag / 'metrics.json').exists() and not (tmp_path / 'metrics.json').exists()


def test_missing_bag_is_a_one_line_error_exit_2(tmp_path):
    result = run_cli('report', str(tmp_path / 'nothing'), timeout=60)
    assert result.returncode == 2
    assert len(result.stderr.strip().splitlines()) == 1 and 'no bag' in result.stderr
