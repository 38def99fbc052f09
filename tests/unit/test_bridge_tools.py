"""`collab-uav emulate`, `collab-uav fly` and the over-the-wire mission graph: arguments and specs
(nothing is started here)."""
from __future__ import annotations

from pathlib import Path

import pytest
from collab_uav_tools.commands import emulate, fly
from collab_uav_tools.specs.emulator import emulator_spec
from collab_uav_tools.specs.flight import flight_specs
from collab_uav_tools.specs.mission import LOCKSTEP_INPUT_TIMEOUT_S, MissionOptions, graph_specs
from collab_uav_tools.specs.over_wire import over_wire_specs


def params(spec) -> dict[str, str]:
    args = spec.ros_args
    return dict(args[i + 1].split(':=', 1) for i, a in enumerate(args) if a == '-p')


@pytest.mark.parametrize('argv, message', [
    (['--front-ip', '192.168.1.1', '--rear-ip', '192.168.1.2'], 'allow-non-loopback'),
    (['--front-ip', '127.0.0.2', '--rear-ip', '127.0.0.2'], 'distinct addresses'),
    (['--front-ip', 'drone', '--rear-ip', '127.0.0.2'], 'not an IPv4 address'),
    (['--front-ip', '127.0.0.2'], 'required'),
])
def test_fly_refuses_unsafe_or_incomplete_addresses(argv, message, capsys):
    assert fly.run(argv) == 2
    assert message in capsys.readouterr().err


def test_fly_graph_has_two_bridges_on_different_ultrasound_frequencies(tmp_path):
    args = fly.build_parser().parse_args(['--front-ip', '10.0.0.11', '--rear-ip', '10.0.0.12',
                                          '--allow-non-loopback', '--relative-state', 'camera'])
    specs = {s.name: s for s in flight_specs(fly.flight_options(args))}
    assert set(specs) == {'front_bridge', 'rear_bridge', 'front_autopilot', 'rear_controller',
                          'safety_supervisor'}
    # the supervisor does the formation take-off and landing (issue 18); camera: its estimator
    assert params(specs['safety_supervisor'])['estimator_enabled'] == 'true'
    front, rear = params(specs['front_bridge']), params(specs['rear_bridge'])
    assert (front['drone_ip'], rear['drone_ip']) == ('10.0.0.11', '10.0.0.12')
    assert (front['ultrasound_freq'], rear['ultrasound_freq']) == ('8', '7')
    assert front['allow_non_loopback'] == rear['allow_non_loopback'] == 'true'
    assert (front['video'], rear['video']) == ('false', 'true')
    assert 'run_dir' not in front, 'real flights use the machine-wide locks'
    assert params(specs['rear_controller'])['state_source'] == 'camera'


def test_loopback_flight_does_not_opt_in_to_other_networks(tmp_path):
    args = fly.build_parser().parse_args(['--front-ip', '127.0.0.2', '--rear-ip', '127.0.0.3'])
    for spec in flight_specs(fly.flight_options(args))[:2]:
        assert 'allow_non_loopback' not in params(spec)


@pytest.mark.parametrize('argv, message', [
    (['--ip', '192.168.1.1'], 'not a loopback address'),
    (['--ip', '127.0.0.2', '--ip', '127.0.0.2'], 'distinct'),
    (['--ip', '127.0.0.2', '--ip', '127.0.0.3', '--ip', '127.0.0.4'], 'at most two'),
    (['--ip', '127.0.0.2', '--vehicles', 'front,rear'], 'one name per'),
    ([], 'required'),
])
def test_emulate_refuses_bad_addresses(argv, message, capsys):
    assert emulate.run(argv) == 2
    assert message in capsys.readouterr().err


def test_emulator_spec_maps_addresses_to_vehicles_and_faults():
    args = emulate.build_parser().parse_args(['--ip', '127.0.0.2', '--ip', '127.0.0.3',
                                              '--navdata-loss', '0.1', '--fault-seed', '4'])
    p = params(emulator_spec(['127.0.0.2', '127.0.0.3'], ['front', 'rear'],
                                emulate.emulator_options(args)))
    assert p['drone_ips'] == "['127.0.0.2','127.0.0.3']"
    assert p['vehicles'] == "['front','rear']"
    assert p['navdata_loss'] == '0.1' and p['fault_seed'] == '4'


def test_over_wire_replaces_the_simulator_by_the_emulator_and_two_bridges(tmp_path):
    from collab_uav_sim.scenario import load_scenario
    scenario = load_scenario('step_x')
    specs = over_wire_specs(scenario, Path(tmp_path), MissionOptions(over_wire=True), 10.0, 1)
    names = [s.name for s in specs]
    assert 'simulator' not in names
    assert names[:4] == ['recorder', 'emulator', 'front_bridge', 'rear_bridge']
    emulator = params(specs[1])
    assert emulator['clock'] == 'sim' and emulator['drone_ips'] == "['127.0.0.2','127.0.0.3']"
    assert emulator['wait_for_controllers'] == "['front','rear']"
    # airborne as the scenario says; with the formation take-off on the ground at the start and
    # simulated on past the scenario for the formation landing
    assert 'start_landed' not in emulator and 'run_on_s' not in emulator
    formation = params(over_wire_specs(scenario, Path(tmp_path), MissionOptions(
        over_wire=True, formation_takeoff=True), 10.0, 1)[1])
    assert formation['start_landed'] == 'true' and float(formation['run_on_s']) > 0
    for spec in specs[2:4]:
        p = params(spec)
        assert p['use_sim_time'] == 'true' and 'allow_non_loopback' not in p


def test_fly_controllers_on_motion_capture_request_no_dds_deadline(tmp_path):
    """A third-party motion-capture driver offers no deadline: requesting one would match
    nothing. Camera/odometry inputs come from our own publishers, which offer one."""
    mocap = fly.build_parser().parse_args(['--front-ip', '127.0.0.2', '--rear-ip', '127.0.0.3'])
    specs = {s.name: s for s in flight_specs(fly.flight_options(mocap))}
    assert params(specs['front_autopilot'])['input_deadline_s'] == '0.0'
    assert params(specs['rear_controller'])['input_deadline_s'] == '0.0'
    onboard = fly.build_parser().parse_args(['--front-ip', '127.0.0.2', '--rear-ip', '127.0.0.3',
                                             '--front-state', 'odom',
                                             '--relative-state', 'camera'])
    specs = {s.name: s for s in flight_specs(fly.flight_options(onboard))}
    assert 'input_deadline_s' not in params(specs['front_autopilot'])  # the params file's 0.4 s
    assert 'input_deadline_s' not in params(specs['rear_controller'])


@pytest.mark.parametrize('realtime', [False, True])
def test_lockstep_missions_give_the_controllers_the_simulators_patience(tmp_path, realtime):
    """In lockstep a period lasts as long as the slowest process: the controllers' wall-clock
    watchdog waits as long as the simulator does, with no DDS deadline; real-time missions keep
    the flight settings of the params files."""
    from collab_uav_sim.scenario import load_scenario
    options = MissionOptions(realtime=realtime)
    specs = {s.name: s for s in graph_specs(load_scenario('step_x'), tmp_path, options, 5.0, 1)}
    for name in ('front_autopilot', 'rear_controller'):
        p = params(specs[name])
        if realtime:
            assert 'input_timeout_s' not in p and 'input_deadline_s' not in p
        else:
            assert float(p['input_timeout_s']) == LOCKSTEP_INPUT_TIMEOUT_S
            assert p['input_deadline_s'] == '0.0'
