"""The scenario fault schedule (collab_uav_sim.faults): validation and exact-time application."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from collab_uav_common.errors import ConfigError
from collab_uav_sim.faults import (COMMAND_WATCHDOG_S, FaultSchedule, kills, parse_faults)
from collab_uav_sim.scenario import load_scenario
from collab_uav_sim.sensors import SensorSample


def sonar(uav: str, t: float, r: float = 1.0) -> SensorSample:
    return SensorSample('sonar_height', uav, t, {'range': r, 'min_range': 0.2, 'max_range': 6.0,
                                                 'true_range': r, 'interfered': False})


@pytest.mark.parametrize('item, key', [
    ({'kind': 'camera_blur', 't_s': 1.0}, 'faults[0].kind'),
    ({'kind': 'camera_dropout', 't_s': 1.0}, 'faults[0].duration_s'),
    ({'kind': 'camera_dropout', 't_s': 1.0, 'duration_s': 1.0, 'vehicle': 'rear'},
     'faults[0].vehicle'),
    ({'kind': 'sonar_glitch', 'vehicle': 'middle', 't_s': 1, 'duration_s': 1, 'amplitude_m': 1},
     'faults[0].vehicle'),
    ({'kind': 'flow_bias_step', 'vehicle': 'front', 't_s': 1, 'bias_mps': [1.0]},
     'faults[0].bias_mps'),
    ({'kind': 'command_loss', 'vehicle': 'rear', 't_s': -1, 'duration_s': 1}, 'faults[0].t_s'),
    ({'kind': 'sonar_interference', 't_s': 1, 'duration_s': 1}, 'faults[0].vehicle'),
    ({'kind': 'kill_node', 't_s': 1, 'node': ''}, 'faults[0].node'),
    ({'kind': 'sensor_nan', 't_s': 1, 'duration_s': 1, 'sensors': ['lidar']},
     'faults[0].sensors'),
    ({'kind': 'sensor_nan', 't_s': 1, 'duration_s': 1, 'sensors': []}, 'faults[0].sensors'),
    ({'kind': 'sensor_nan', 't_s': 1, 'duration_s': 1, 'sensors': 'mocap'}, 'faults[0].sensors'),
    ({'kind': 'sensor_nan', 't_s': 1, 'duration_s': 1, 'sensors': ['mocap'], 'vehicle': 'front',
      'vehicles': ['rear']}, 'faults[0].vehicles'),
    ({'kind': 'sensor_nan', 't_s': 1, 'duration_s': 1, 'sensors': ['mocap'],
      'vehicles': ['front', 'middle']}, 'faults[0].vehicles'),
    ({'kind': 'sensor_nan', 't_s': 1, 'duration_s': 1, 'sensors': ['mocap'], 'value': 'zero'},
     'faults[0].value'),
    ({'kind': 'sensor_nan', 't_s': 1, 'duration_s': 1, 'sensors': ['imu'], 'probability': 1.5},
     'faults[0].probability'),
    ({'kind': 'sensor_nan', 't_s': 1, 'sensors': ['imu']}, 'faults[0].duration_s'),
    ({'kind': 'battery_drop', 't_s': 1, 'percent': 15.0}, 'faults[0].vehicle'),
    ({'kind': 'battery_drop', 'vehicle': 'rear', 't_s': 1, 'percent': 120.0},
     'faults[0].percent'),
    ({'kind': 'battery_drop', 'vehicle': 'rear', 't_s': 1, 'percent': float('nan')},
     'faults[0].percent'),
])
def test_bad_fault_is_a_config_error_naming_file_and_key(item, key):
    with pytest.raises(ConfigError) as err:
        parse_faults([item], 'scen.yaml')
    assert 'scen.yaml' in str(err.value) and key in str(err.value)


def test_scenario_loader_rejects_a_bad_fault_before_any_process_starts(tmp_path: Path):
    path = tmp_path / 'bad.yaml'
    path.write_text('references: [{t_s: 0.0, position_m: [0, 0, 1]}]\n'
                    'faults: [{kind: sonar_glitch, vehicle: front, t_s: 1, duration_s: 1}]\n')
    with pytest.raises(ConfigError) as err:
        load_scenario(str(path))
    assert str(path) in str(err.value) and 'faults[0].amplitude_m' in str(err.value)


def test_kills_lists_the_kill_node_faults_for_the_mission_runner(tmp_path: Path):
    path = tmp_path / 'kill.yaml'
    path.write_text('references: [{t_s: 0.0, position_m: [0, 0, 1]}]\n'
                    'faults: [{kind: kill_node, node: rear_controller, t_s: 3.0},\n'
                    '         {kind: kill_node, node: relative_estimator, t_s: 1.5}]\n')
    assert kills(load_scenario(str(path))) == [(1.5, 'relative_estimator'),
                                                (3.0, 'rear_controller')]


def test_faults_scenario_parses_and_exposes_its_kills():
    scenario = load_scenario('faults')
    kinds = {f.kind for f in parse_faults(list(scenario.faults), scenario.source)}
    assert {'camera_dropout', 'camera_outlier', 'flow_bias_step', 'command_loss',
            'navdata_loss'} <= kinds
    sonar = load_scenario('faults_sonar')
    assert {f.kind for f in parse_faults(list(sonar.faults), sonar.source)} == {
        'sonar_glitch', 'sonar_interference'}
    assert kills(scenario) == []  # no kill in the faults flight (see its header)


def test_camera_dropout_window_is_half_open_and_outlier_hits_one_frame():
    s = FaultSchedule(parse_faults([
        {'kind': 'camera_dropout', 't_s': 1.0, 'duration_s': 0.5},
        {'kind': 'camera_outlier', 't_s': 2.0, 'offset_m': [2.0, 0.0, 0.0]}]))
    assert s.camera_frame(0.99)[0] and not s.camera_frame(1.0)[0]
    assert not s.camera_frame(1.49)[0] and s.camera_frame(1.5)[0]
    assert not np.any(s.camera_frame(1.99)[1])
    np.testing.assert_allclose(s.camera_frame(2.01)[1], [2.0, 0.0, 0.0])
    assert not np.any(s.camera_frame(2.05)[1]), 'a single outlier frame'


def test_sonar_glitch_alternates_spikes_once_per_slot_and_only_on_its_vehicle():
    s = FaultSchedule(parse_faults([{'kind': 'sonar_glitch', 'vehicle': 'front', 't_s': 1.0,
                                     'duration_s': 0.5, 'amplitude_m': 1.0, 'rate_hz': 10.0}]))
    times = np.arange(0.96, 1.6, 0.04)  # 25 Hz
    out = s.apply([sonar('front', t) for t in times] + [sonar('rear', 1.0)])
    spiked = [(round(x.stamp, 2), x.data['range'] - 1.0) for x in out
              if x.uav == 'front' and x.data['range'] != 1.0]
    assert [d for _, d in spiked] == [1.0, -0.8, 1.0, -0.8, 1.0]  # -1 clamps at min_range 0.2
    assert all(1.0 <= t < 1.5 for t, _ in spiked)
    assert out[-1].data['range'] == 1.0


def test_interference_is_seeded_and_reads_short():
    spec = [{'kind': 'sonar_interference', 'same_frequency': True, 't_s': 0.0, 'duration_s': 10,
             'probability': 0.5}]
    runs = []
    for _ in range(2):
        s = FaultSchedule(parse_faults(spec), seed=3)
        runs.append([x.data['range'] for x in s.apply([sonar(u, 0.04 * k, 2.0) for k in range(50)
                                                       for u in ('front', 'rear')])])
    assert runs[0] == runs[1]
    short = [r for r in runs[0] if r != 2.0]
    assert 10 < len(short) < 90 and all(0.2 <= r < 2.0 for r in short)


def test_navdata_loss_drops_navdata_but_not_mocap_and_flow_bias_steps_at_t_s():
    s = FaultSchedule(parse_faults([
        {'kind': 'navdata_loss', 'vehicle': 'rear', 't_s': 1.0, 'duration_s': 1.0},
        {'kind': 'flow_bias_step', 'vehicle': 'front', 't_s': 2.0, 'bias_mps': [0.1, -0.2]}]))
    samples = [SensorSample(k, 'rear', 1.5, {}) for k in ('imu', 'battery', 'mocap')]
    assert [x.sensor for x in s.apply(samples)] == ['mocap']
    flow = [SensorSample('velocity', 'front', t, {'linear': np.zeros(3), 'valid': True})
            for t in (1.99, 2.0, 9.0)]
    out = s.apply(flow)
    np.testing.assert_allclose([x.data['linear'][:2] for x in out],
                               [[0, 0], [0.1, -0.2], [0.1, -0.2]])
    assert not np.any(flow[1].data['linear']), 'input samples are not modified'


def test_command_loss_flies_the_last_command_for_the_watchdog_then_hovers():
    s = FaultSchedule(parse_faults([{'kind': 'command_loss', 'vehicle': 'rear', 't_s': 1.0,
                                     'duration_s': 1.0}]))
    last = np.array([0.3, 0.0, 0.1, 0.0])
    np.testing.assert_allclose(s.command('rear', 0.935, last), last)
    other = np.array([-0.5, 0.5, 0.0, 0.0])
    np.testing.assert_allclose(s.command('rear', 1.0, other), last)
    np.testing.assert_allclose(s.command('rear', 1.0 + COMMAND_WATCHDOG_S - 0.01, other), last)
    np.testing.assert_allclose(s.command('rear', 1.0 + COMMAND_WATCHDOG_S, other), 0.0)
    np.testing.assert_allclose(s.command('front', 1.5, other), other)
    np.testing.assert_allclose(s.command('rear', 2.0, other), other)


# --------------------------------------------------------------------- sensor_nan (case 8)
def mocap(uav: str, t: float) -> SensorSample:
    return SensorSample('mocap', uav, t, {'position': np.array([1.0, 2.0, 1.0]),
                                          'orientation': np.array([0.0, 0.0, 0.0, 1.0]),
                                          'rpy': np.zeros(3)})


def test_sensor_nan_burst_corrupts_every_listed_sample_in_its_window_only():
    s = FaultSchedule(parse_faults([{'kind': 'sensor_nan', 'sensors': ['mocap', 'sonar_height'],
                                     'vehicle': 'rear', 't_s': 1.0, 'duration_s': 0.5}]))
    samples = ([mocap(u, t) for t in (0.99, 1.0, 1.3, 1.49, 1.5) for u in ('front', 'rear')]
               + [sonar('rear', 1.2), SensorSample('imu', 'rear', 1.2,
                                                   {'angular_velocity': np.zeros(3)})])
    out = s.apply(samples)
    hit = [(x.uav, x.stamp) for x in out if x.sensor == 'mocap'
           and not np.all(np.isfinite(x.data['position']))]
    assert hit == [('rear', 1.0), ('rear', 1.3), ('rear', 1.49)]
    for x in out:
        if (x.uav, x.stamp) in hit and x.sensor == 'mocap':
            assert all(np.all(np.isnan(x.data[k])) for k in ('position', 'orientation', 'rpy'))
    r = out[-2]
    assert np.isnan(r.data['range']) and r.data['min_range'] == 0.2, 'metadata is kept'
    assert np.all(out[-1].data['angular_velocity'] == 0.0), 'imu is not listed'
    assert np.all(np.isfinite(samples[3].data['position'])), 'input samples are not modified'
    assert s.corrupted == {0: 4}


def test_sensor_nan_hits_its_probability_reproducibly_and_on_its_own_stream():
    spec = {'kind': 'sensor_nan', 'sensors': ['mocap'], 't_s': 0.0, 'duration_s': 1e3,
            'probability': 0.01, 'value': 'mixed'}
    samples = []
    for k in range(5000):
        samples += [mocap('front', 0.065 * k), mocap('rear', 0.065 * k),
                    SensorSample('imu', 'front', 0.065 * k, {'angular_velocity': np.zeros(3)})]

    def hits(faults, seed):
        out = FaultSchedule(parse_faults(faults), seed=seed).apply(samples)
        return [(i, str(x.data['position'][0])) for i, x in enumerate(out)
                if x.sensor == 'mocap' and 'corrupted' in x.data]

    first = hits([spec], 8)
    assert hits([spec], 8) == first, 'seeded: the same run twice'
    assert 70 <= len(first) <= 130, len(first)  # 1 % of 10^4 samples
    assert {v for _, v in first} == {'nan', 'inf', '-inf'}
    assert {samples[i].uav for i, _ in first} == {'front', 'rear'}
    assert hits([spec], 9) != first
    # a second fault, drawing for other samples, does not move its hits (one stream per fault)
    other = {'kind': 'sensor_nan', 'sensors': ['imu'], 't_s': 0.0, 'duration_s': 1e3,
             'probability': 0.5}
    assert hits([spec, other], 8) == first


def test_sensor_nan_value_inf_and_active_label():
    s = FaultSchedule(parse_faults([{'kind': 'sensor_nan', 'sensors': ['battery', 'velocity'],
                                     'vehicles': ['front'], 't_s': 2.0, 'duration_s': 1.0,
                                     'value': '-inf'}]))
    out = s.apply([SensorSample('battery', 'front', 2.5, {'percent': 80.0, 'voltage': 12.0}),
                   SensorSample('velocity', 'front', 2.5, {'linear': np.zeros(3),
                                                           'valid': True})])
    assert out[0].data['percent'] == -np.inf and out[0].data['voltage'] == -np.inf
    assert np.all(out[1].data['linear'] == -np.inf) and out[1].data['valid'] is True
    assert [f.label() for f in s.active(2.5)] == ['sensor_nan(front)@2s']
    assert s.active(3.0) == []


# --------------------------------------------------------------------- battery_drop (case 21)
def battery(uav: str, t: float, pct: float = 80.0) -> SensorSample:
    return SensorSample('battery', uav, t, {'percent': pct, 'voltage': 12.0})


def test_battery_drop_caps_the_reading_from_t_s_on_for_its_vehicle_only():
    s = FaultSchedule(parse_faults([{'kind': 'battery_drop', 'vehicle': 'rear', 't_s': 2.0,
                                     'percent': 15.0}]))
    out = s.apply([battery('rear', 1.99), battery('rear', 2.0), battery('rear', 500.0),
                   battery('rear', 600.0, 9.0), battery('front', 3.0)])
    assert [x.data['percent'] for x in out] == [80.0, 15.0, 15.0, 9.0, 80.0]
    assert out[1].data['voltage'] == 12.0, 'only the percentage is reported low'
    assert [f.label() for f in s.active(1e4)] == ['battery_drop(rear)@2s']


def test_battery_drop_with_a_duration_ends():
    s = FaultSchedule(parse_faults([{'kind': 'battery_drop', 'vehicle': 'front', 't_s': 1.0,
                                     'duration_s': 2.0, 'percent': 5.0}]))
    out = s.apply([battery('front', t) for t in (0.5, 1.0, 2.9, 3.0)])
    assert [x.data['percent'] for x in out] == [80.0, 5.0, 5.0, 80.0]


def test_reliability_scenarios_parse():
    kinds = {}
    for name in ('reliability_nan', 'reliability_battery', 'reliability_geofence',
                 'reliability_geofence_back'):
        scenario = load_scenario(name)
        kinds[name] = {f.kind for f in parse_faults(list(scenario.faults), scenario.source)}
    assert kinds['reliability_nan'] == {'sensor_nan'}
    assert kinds['reliability_battery'] == {'battery_drop'}
    assert kinds['reliability_geofence'] == kinds['reliability_geofence_back'] == set()


def test_safety_specs_overrides_come_last_so_they_win():
    from collab_uav_tools.specs.safety import safety_specs
    scenario = load_scenario('reliability_battery')
    args = safety_specs(scenario, overrides={'battery_enabled': False,
                                             'geofence_max_m': [4.0, 4.0, 2.5],
                                             'startup_grace_s': 15.0})[0].ros_args
    assert args[-6:] == ['-p', 'battery_enabled:=false', '-p', 'geofence_max_m:=[4.0,4.0,2.5]',
                         '-p', 'startup_grace_s:=15.0']
    assert 'geofence_max_m:=[5.0,5.0,3.0]' in args  # the default, overridden by the later one
    assert safety_specs(scenario)[0].ros_args == args[:-6]
