"""`collab-uav sweep` without a graph: seed ranges, --set keys and values, the plan, the summary's
statistics and the domain allocator (issue 15, "Sweeps")."""
from __future__ import annotations

import json
import shutil
import socket
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml
from collab_uav_tools.commands import sweep
from collab_uav_tools.commands.sweep import SweepError

CLI = str(Path(sys.executable).parent / 'collab-uav')


@pytest.mark.parametrize('text, seeds', [
    ('1-5', [1, 2, 3, 4, 5]), ('7', [7]), ('1,3,5', [1, 3, 5]), ('0-2,10', [0, 1, 2, 10]),
    ('3,1-3', [3, 1, 2]),  # each seed once, in the given order
])
def test_seed_ranges(text, seeds):
    assert sweep.parse_seeds(text) == seeds


@pytest.mark.parametrize('text', ['', '5-1', '-3', 'a', '1,,2', '1-b', '1.5'])
def test_bad_seed_ranges_are_one_line_errors(text):
    with pytest.raises(SweepError, match='--seeds'):
        sweep.parse_seeds(text)


def test_set_values_are_yaml_and_a_list_makes_a_grid():
    assert sweep.parse_set('duration_s=3') == ('duration_s', [3])
    assert sweep.parse_set('sim.load.mass=0.1,0.2') == ('sim.load.mass', [0.1, 0.2])
    assert sweep.parse_set('mode=realtime') == ('mode', ['realtime'])
    assert sweep.parse_set('initial.airborne=true') == ('initial.airborne', [True])
    # commas inside brackets belong to one value
    assert sweep.parse_set('relative_reference_m=[3.0,0,0],[4,0,0]') == \
        ('relative_reference_m', [[3.0, 0, 0], [4, 0, 0]])


@pytest.mark.parametrize('text', ['duration_s', '=3', 'duration_s=', 'a..b=1', 'x=1,,2',
                                  'x=[1,2'])
def test_malformed_set_is_an_error(text):
    with pytest.raises(SweepError, match='--set'):
        sweep.parse_set(text)


STEP_X = {'references': [{'t_s': 0.0, 'position_m': [0, 0, 1]},
                         {'t_s': 5.0, 'position_m': [1, 0, 1]}]}


@pytest.mark.parametrize('key', ['duration_s', 'initial.height_m', 'sim.load.mass',
                                 'sim.physics.wind.gust_sigma', 'sim.uavs.rear.link_length',
                                 'references.1.position_m', 'relative_reference_m.0',
                                 'front_reference_filter_tau_s', 'paper.note', 'mode'])
def test_schema_keys_are_accepted(key):
    sweep.check_key(key, STEP_X)


@pytest.mark.parametrize('key, why', [
    ('durations', 'unknown scenario key'), ('seed', '--seeds'), ('initial.hight_m', 'initial'),
    ('sim.load.mas', 'not a sim.yaml key'), ('sim.physics.wind.enabled.x', 'a value'),
    ('sim.uavs.left.link_length', 'NAME'), ('sim.uavs.rear.colour', 'not a UAV key'),
    ('references.2.t_s', 'items 0-1'), ('references.1.speed', 'unknown key'),
    ('relative_reference_m.3', 'items 0-2'), ('duration_s.x', 'a value'), ('sim', 'inside sim'),
])
def test_unknown_keys_are_refused(key, why):
    with pytest.raises(SweepError, match=why):
        sweep.check_key(key, STEP_X)


def test_overrides_land_where_the_scenario_reads_them():
    data = json.loads(json.dumps(STEP_X))
    sweep.apply_override(data, 'sim.physics.wind.gust_sigma', 0.5)
    sweep.apply_override(data, 'references.1.position_m', [2, 0, 1])
    sweep.apply_override(data, 'relative_reference_m.0', 4.0)
    sweep.apply_override(data, 'sim.uavs.rear.link_length', 0.6)
    assert data['sim']['physics']['wind']['gust_sigma'] == 0.5
    assert data['references'][1]['position_m'] == [2, 0, 1]
    assert data['relative_reference_m'] == [4.0, 0.0, 0.0]
    assert data['sim']['uavs'] == [{'name': 'rear', 'link_length': 0.6}]


def test_plan_is_the_grid_times_the_seeds_with_derived_scenarios():
    plan = sweep.make_plan('step_x', [1, 2], [('duration_s', [3, 4]),
                                              ('initial.height_m', [1.2])])
    assert [r.name for r in plan] == [
        f'duration_s={d},initial.height_m=1.2/seed-000{s}' for d in (3, 4) for s in (1, 2)]
    derived = yaml.safe_load(plan[2].scenario_yaml)
    assert derived['duration_s'] == 4 and derived['initial']['height_m'] == 1.2
    assert derived['paper']['table'] == 5  # the rest of step_x as it was
    assert plan[0].stem == 'step_x'
    alone = sweep.make_plan('step_x', [1], [])
    assert alone[0].name == 'seed-0001' and alone[0].scenario_yaml is None


def test_derived_scenario_loads_as_the_mission_will(tmp_path):
    from collab_uav_sim.scenario import load_scenario
    spec = sweep.make_plan('step_x', [1], [('duration_s', [3.5])])[0]
    arg = sweep.prepare_run_dir(spec, tmp_path / 'run')
    scenario = load_scenario(arg)
    assert scenario.name == 'step_x' and scenario.duration_s == 3.5  # the bag's name unchanged


def test_unknown_key_exits_2_on_one_line(tmp_path):
    result = subprocess.run([CLI, 'sweep', '--set', 'durashun=3', '--out', str(tmp_path / 's')],
                            capture_output=True, text=True, timeout=60)
    assert result.returncode == 2
    assert result.stderr.count('\n') == 1 and 'durashun' in result.stderr
    assert not (tmp_path / 's').exists()  # refused before anything started


def _write_run(out: Path, name: str, metrics: dict, status: int = 0) -> None:
    run = out / name
    run.mkdir(parents=True)
    (run / 'mission.json').write_text(json.dumps({'status': status}))
    if metrics is not None:
        (run / 'metrics.json').write_text(json.dumps(metrics))


def test_summary_is_median_and_5_95_interval_per_point(tmp_path):
    plan = sweep.make_plan('step_x', [1, 2, 3, 4, 5], [('duration_s', [3, 4])])
    values = [0.10, 0.30, 0.20, 0.50, None]
    for spec, v in zip(plan[:5], values, strict=True):
        _write_run(tmp_path, spec.name, {'relative': {'x': {'max_error_m': v, 'ok': True}},
                                         'paper_table': 5, 'scenario': 'step_x'})
    for spec in plan[5:]:
        _write_run(tmp_path, spec.name, {'relative': {'x': {'max_error_m': 1.0}}})
    (tmp_path / plan[9].name / 'metrics.json').unlink()  # an unfinished run, never recorded
    (tmp_path / plan[8].name / 'mission.json').write_text(json.dumps({'status': 1}))
    (tmp_path / plan[8].name / 'sweep-run.json').write_text(json.dumps({'status': 1,
                                                                        'error': 'boom'}))
    summary = sweep.summarize(plan, tmp_path, 'step_x', [1, 2, 3, 4, 5])
    first, second = summary['points']
    fig = first['figures']['relative.x.max_error_m']
    numbers = [0.10, 0.30, 0.20, 0.50]
    assert fig['median'] == pytest.approx(np.median(numbers))
    assert fig['p5'] == pytest.approx(np.percentile(numbers, 5))
    assert fig['p95'] == pytest.approx(np.percentile(numbers, 95))
    assert (fig['n'], fig['missing']) == (4, 1)
    assert 'relative.x.ok' not in first['figures'] and 'paper_table' not in first['figures']
    assert first['parameters'] == {'duration_s': 3} and first['paper_table'] == 5
    assert (second['finished'], second['failed']) == (3, 1)
    assert summary['failures'] == [{'run': plan[8].name, 'seed': 4,
                                    'parameters': {'duration_s': 4}, 'status': 1,
                                    'error': 'boom'}]
    md = sweep.summary_markdown(summary)
    assert '| relative.x.max_error_m | 0.25 |' in md and '| 0.422 |' in md  # Table 5's x max
    assert 'boom' in md


def test_distribution_of_nothing_is_none():
    assert sweep.distribution([]) == {'median': None, 'p5': None, 'p95': None}
    assert sweep.distribution([2.0]) == {'median': 2.0, 'p5': 2.0, 'p95': 2.0}


def test_finished_means_metrics_and_status_0(tmp_path):
    _write_run(tmp_path, 'a', {'x': 1})
    _write_run(tmp_path, 'b', {'x': 1}, status=130)
    _write_run(tmp_path, 'c', None)
    assert sweep.run_finished(tmp_path / 'a')
    assert not sweep.run_finished(tmp_path / 'b')
    assert not sweep.run_finished(tmp_path / 'c')
    (tmp_path / 'a' / 'mission.json').write_text('{not json')
    assert not sweep.run_finished(tmp_path / 'a')


def test_allocator_never_hands_out_an_id_in_use(tmp_path):
    first = sweep.DomainAllocator([91, 92, 93], lock_dir=tmp_path)
    second = sweep.DomainAllocator([91, 92, 93], lock_dir=tmp_path)  # another sweep
    a = first.acquire()
    b = second.acquire()
    c = first.acquire()
    assert len({a, b, c}) == 3
    assert second.acquire() is None and first.acquire() is None
    first.release(a)
    assert second.acquire() == a
    first.release_all()
    second.release_all()


def test_allocator_skips_a_domain_whose_dds_ports_are_bound(tmp_path):
    domain = 97
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
        sock.bind(('127.0.0.1', sweep.RTPS_PORT_BASE + sweep.RTPS_DOMAIN_GAIN * domain + 10))
    except OSError:
        sock.close()
        pytest.skip('the port is taken by someone else')
    try:
        assert sweep.domain_in_use(domain)
        allocator = sweep.DomainAllocator([domain, 98], lock_dir=tmp_path)
        assert allocator.acquire() == 98
        assert allocator.acquire() is None
        allocator.release_all()
    finally:
        sock.close()


def test_run_files_travel_without_the_bag(tmp_path):
    run = tmp_path / 'worker' / 'seed-0001'
    (run / 'bag').mkdir(parents=True)
    (run / 'bag' / 'x.mcap').write_bytes(b'\0' * 10)
    (run / 'logs').mkdir()
    (run / 'logs' / 'simulator.log').write_text('log')
    (run / 'metrics.json').write_bytes(b'{"a": 1}\n')
    files = sweep.collect_run_files(run)
    assert sorted(files) == ['logs/simulator.log', 'metrics.json']
    sweep.write_run_files(tmp_path / 'client' / 'seed-0001', files)
    assert (tmp_path / 'client' / 'seed-0001' / 'metrics.json').read_bytes() == b'{"a": 1}\n'


def test_a_scenario_file_travels_with_each_run(tmp_path):
    own = tmp_path / 'my_step.yaml'
    from collab_uav_sim.scenario import scenario_path
    shutil.copy(scenario_path('step_x'), own)
    (spec,) = sweep.make_plan(str(own), [4], [])
    assert spec.scenario_yaml == own.read_text() and spec.stem == 'my_step'
    arg = sweep.prepare_run_dir(spec, tmp_path / 'run')
    assert Path(arg) == tmp_path / 'run' / 'my_step.yaml'
