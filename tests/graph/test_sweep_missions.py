"""`collab-uav sweep` flies real missions side by side (issue 15, "Sweeps", "Beyond one machine"):
run folders and summary, byte-identical metrics against the seed flown alone, resume, a failed run,
Ctrl-C, and a Dask LocalCluster on loopback giving the local pool's summary."""
from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from collab_uav_tools.commands.sweep import run_finished

pytestmark = pytest.mark.graph

CLI = str(Path(sys.executable).parent / 'collab-uav')
DURATION = '3'      # sim seconds per run: a few seconds of lockstep flight
POINT = f'duration_s={DURATION}'
SEEDS = ('1', '2')


def domains(n: int = 4) -> str:
    """Domain ids for the sweep from the suite's own allocator (conftest)."""
    from conftest import next_domain_id
    return ','.join(str(next_domain_id()) for _ in range(n))


def env() -> dict[str, str]:
    return dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST')


def sweep_command(out: Path, *extra: str, seeds: str = '1-2', jobs: str = '2') -> list[str]:
    return [CLI, 'sweep', '--scenario', 'step_x', '--seeds', seeds, '--set',
            f'duration_s={DURATION}', '--jobs', jobs, '--out', str(out), '--domains', domains(),
            '--no-plot', *extra]


def run_sweep(out: Path, *extra: str, timeout: float = 300.0, **kw):
    return subprocess.run(sweep_command(out, *extra, **kw), capture_output=True, text=True,
                          timeout=timeout, env=env())


def run_dir(out: Path, seed: str) -> Path:
    return out / POINT / f'seed-{int(seed):04d}'


@pytest.fixture(scope='module')
def local_sweep(tmp_path_factory):
    """Two seeds of a 3 s step_x, two at a time, on the local pool (with its summary plot)."""
    out = tmp_path_factory.mktemp('sweep') / 'local'
    command = [c for c in sweep_command(out) if c != '--no-plot']
    result = subprocess.run(command, capture_output=True, text=True, timeout=300, env=env())
    assert result.returncode == 0, result.stderr[-3000:]
    return out, result


def test_sweep_leaves_a_run_folder_per_seed_and_their_summary(local_sweep):
    out, result = local_sweep
    values = []
    for seed in SEEDS:
        run = run_dir(out, seed)
        mission = json.loads((run / 'mission.json').read_text())
        assert mission['status'] == 0 and mission['seed'] == int(seed)
        assert mission['duration_s'] == 3.0
        assert (run / 'bag' / 'metadata.yaml').is_file()
        assert (run / 'step_x.yaml').is_file()  # the derived scenario the run flew
        values.append(json.loads((run / 'metrics.json').read_text())['relative']['x']
                      ['max_error_m'])
    summary = json.loads((out / 'summary.json').read_text())
    assert (summary['runs'], summary['finished'], summary['failed']) == (2, 2, 0)
    (point,) = summary['points']
    assert point['parameters'] == {'duration_s': 3}
    fig = point['figures']['relative.x.max_error_m']
    assert fig['n'] == 2
    assert fig['median'] == pytest.approx(np.median(values), rel=1e-12)
    assert fig['p5'] == pytest.approx(np.percentile(values, 5), rel=1e-12)
    assert fig['p95'] == pytest.approx(np.percentile(values, 95), rel=1e-12)
    assert values[0] != values[1]  # two seeds, two flights: the interval is not a point
    md = (out / 'summary.md').read_text()
    assert '| relative.x.max_error_m |' in md and 'Table 5' in md
    assert (out / 'summary.png').stat().st_size > 10_000
    assert '2/2 done' in result.stderr and '0 failed' in result.stderr


def test_each_run_metrics_are_byte_identical_to_its_seed_flown_alone(local_sweep, tmp_path,
                                                                     domain_id):
    out, _ = local_sweep
    alone = tmp_path / 'alone'
    result = subprocess.run([CLI, 'mission', '--scenario', 'step_x', '--seed', '2', '--duration',
                             DURATION, '--out', str(alone), '--domain-id', str(domain_id),
                             '--quiet', '--no-plots'],
                            capture_output=True, text=True, timeout=300, env=env())
    assert result.returncode == 0, result.stderr[-3000:]
    assert (alone / 'metrics.json').read_bytes() == \
        (run_dir(out, '2') / 'metrics.json').read_bytes()


SWEEP_FILES = ('summary.json', 'summary.md', 'summary.png', 'sweep.json')  # rewritten each call


def _snapshot(out: Path) -> dict[str, tuple[int, bytes]]:
    return {str(p.relative_to(out)): (p.stat().st_mtime_ns, p.read_bytes())
            for p in out.rglob('*') if p.is_file() and p.name not in SWEEP_FILES}


def test_a_second_call_flies_nothing_and_keeps_every_file(local_sweep):
    out, _ = local_sweep
    before = _snapshot(out)
    summary = (out / 'summary.json').read_text()
    result = run_sweep(out)
    assert result.returncode == 0, result.stderr[-3000:]
    assert '2 finished before), 0 to fly' in result.stderr
    assert _snapshot(out) == before
    assert (out / 'summary.json').read_text() == summary


def test_a_failed_run_is_reported_and_the_sweep_goes_on(local_sweep, tmp_path):
    out = tmp_path / 'with_bad'
    shutil.copytree(local_sweep[0], out)
    # duration_s=-1 passes the key check but not the mission's value check: those runs fail
    command = sweep_command(out)
    command[command.index(f'duration_s={DURATION}')] = f'duration_s=-1,{DURATION}'
    result = subprocess.run(command, capture_output=True, text=True, timeout=300, env=env())
    assert result.returncode == 1, result.stderr[-3000:]
    assert 'run duration_s=-1/seed-0001 failed' in result.stderr
    summary = json.loads((out / 'summary.json').read_text())
    assert (summary['runs'], summary['finished'], summary['failed']) == (4, 2, 2)
    bad, good = summary['points']
    assert bad['parameters'] == {'duration_s': -1} and bad['failed'] == 2
    assert all('duration_s' in f['error'] for f in summary['failures'])
    assert good['finished'] == 2 and good['figures']['relative.x.max_error_m']['n'] == 2
    assert 'Failed runs' in (out / 'summary.md').read_text()


def test_ctrl_c_keeps_finished_runs_and_exits_130(local_sweep, tmp_path):
    out = tmp_path / 'interrupted'
    proc = subprocess.Popen(sweep_command(out, jobs='1'), stdout=subprocess.DEVNULL,
                            stderr=subprocess.PIPE, text=True, env=env())
    try:
        deadline = time.monotonic() + 240
        while not run_finished(run_dir(out, '1')):  # wait for the first run's end
            assert proc.poll() is None, proc.stderr.read()[-3000:]
            assert time.monotonic() < deadline, 'the first run did not finish'
            time.sleep(0.2)
        while not (run_dir(out, '2') / 'sweep.log').exists():  # the second one started
            assert time.monotonic() < deadline
            time.sleep(0.1)
        proc.send_signal(signal.SIGINT)
        _, stderr = proc.communicate(timeout=120)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
    assert proc.returncode == 130, stderr[-3000:]
    assert 'interrupted' in stderr
    assert run_finished(run_dir(out, '1'))
    assert (run_dir(out, '1') / 'metrics.json').read_bytes() == \
        (run_dir(local_sweep[0], '1') / 'metrics.json').read_bytes()
    assert not run_finished(run_dir(out, '2'))  # flown again by the next call
    mission = run_dir(out, '2') / 'mission.json'
    if mission.exists():  # the interrupted mission stopped its graph and said so
        assert json.loads(mission.read_text())['status'] == 130


def test_dask_local_cluster_gives_the_local_pools_summary(local_sweep, tmp_path):
    distributed = pytest.importorskip('distributed')
    out = tmp_path / 'dask'
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  host='127.0.0.1', dashboard_address=None,
                                  worker_dashboard_address=None, protocol='tcp') as cluster:
        result = run_sweep(out, '--scheduler', cluster.scheduler_address, timeout=400)
    assert result.returncode == 0, result.stderr[-3000:]
    assert json.loads((out / 'summary.json').read_text()) == \
        json.loads((local_sweep[0] / 'summary.json').read_text())
    for seed in SEEDS:
        assert (run_dir(out, seed) / 'metrics.json').read_bytes() == \
            (run_dir(local_sweep[0], seed) / 'metrics.json').read_bytes()
        assert json.loads((run_dir(out, seed) / 'sweep-run.json').read_text())['host']
