"""Every bad configuration file ends a node or command with status 2 and one line naming the file
and the key; ``COLLAB_UAV_CONFIG_DIR`` changes what every node loads.

The real executables of the venv are run; each stops at start-up, before it would spin.
"""
from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from collab_uav_common.config import config_dir

BIN = Path(sys.executable).parent
CONFIG = config_dir()
START_TIMEOUT_S = 90.0  # a start-up on a loaded 2-core machine; the configuration fails first


def _run(cmd: list[str], domain_id: int, extra_env: dict[str, str] | None = None,
         cwd: Path | None = None) -> tuple[int, str]:
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain_id), ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST')
    env.pop('COLLAB_UAV_CONFIG_DIR', None)
    env.update(extra_env or {})
    proc = subprocess.Popen(cmd, env=env, cwd=cwd, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    try:
        _, err = proc.communicate(timeout=START_TIMEOUT_S)
    finally:
        proc.kill()
        proc.wait()
    return proc.returncode, err


def _assert_config_error(code: int, err: str, path: Path | str, key: str | None) -> None:
    assert code == 2, err
    assert 'Traceback' not in err, err
    lines = [line for line in err.splitlines() if 'configuration error' in line]
    assert len(lines) == 1, err
    assert str(path) in lines[0], err
    if key is not None:
        assert f"key '{key}'" in lines[0], err


def _lqr(tmp_path: Path, old: str, new: str) -> Path:
    text = (CONFIG / 'lqr.yaml').read_text()
    assert old in text
    bad = tmp_path / 'weights.yaml'
    bad.write_text(text.replace(old, new, 1))
    return bad


def _model(tmp_path: Path, old: str, new: str) -> Path:
    text = (CONFIG / 'ardrone_model.yaml').read_text()
    assert old in text
    bad = tmp_path / 'model.yaml'
    bad.write_text(text.replace(old, new, 1))
    return bad


def _sim(tmp_path: Path, old: str, new: str) -> Path:
    text = (CONFIG / 'sim.yaml').read_text()
    assert old in text, old
    bad = tmp_path / 'sim.yaml'
    bad.write_text(text.replace(old, new, 1))
    return bad


# ------------------------------------------------------------------------------ params files
def test_a_missing_params_file_is_status_2_not_an_rcl_traceback(tmp_path, domain_id):
    missing = tmp_path / 'absent.yaml'
    for exe in ('front_autopilot', 'rear_controller', 'simulator'):
        code, err = _run([str(BIN / exe), '--ros-args', '--params-file', str(missing)], domain_id)
        _assert_config_error(code, err, missing, None)


def test_a_misspelled_params_file_key_is_status_2(tmp_path, domain_id):
    bad = tmp_path / 'front.yaml'
    bad.write_text((CONFIG / 'front_autopilot.yaml').read_text().replace(
        'yaw_gain:', 'yaw_gian:', 1))
    code, err = _run([str(BIN / 'front_autopilot'), '--ros-args', '--params-file', str(bad)],
                     domain_id)
    _assert_config_error(code, err, bad, 'yaw_gian')


# ------------------------------------------------------------------------------ LQR weights
@pytest.mark.parametrize('exe, old, new, key', [
    ('front_autopilot', 'R: 520.0', 'R: -520.0', 'front.x.R'),
    ('rear_controller', 'R: 180.0', 'Rr: 180.0', 'rear.y.Rr'),
    ('front_autopilot', 'R: 25.0', 'R: heavy', 'front.z.R'),
])
def test_a_bad_lqr_file_is_status_2_naming_the_file_and_key(tmp_path, domain_id, exe, old, new,
                                                           key):
    bad = _lqr(tmp_path, old, new)
    code, err = _run([str(BIN / exe), '--ros-args', '-p', f'lqr_file:={bad}'], domain_id)
    _assert_config_error(code, err, bad, key)


def test_a_missing_lqr_file_is_status_2(tmp_path, domain_id):
    missing = tmp_path / 'weights.yaml'
    code, err = _run([str(BIN / 'front_autopilot'), '--ros-args', '-p', f'lqr_file:={missing}'],
                     domain_id)
    _assert_config_error(code, err, missing, None)


def test_gains_command_with_a_bad_lqr_file_is_status_2(tmp_path, domain_id):
    bad = _lqr(tmp_path, 'R: 430.0', 'R: -430.0')
    code, err = _run([str(BIN / 'collab-uav'), 'gains', '--weights', str(bad)], domain_id)
    _assert_config_error(code, err, bad, 'rear.x.R')


# ------------------------------------------------------------------------------ model
@pytest.mark.parametrize('exe, old, new, key', [
    ('front_autopilot', 'ts: 0.065', 'ts: fast', 'ts'),
    ('rear_controller', '      c: 0.3908463141', '      cc: 0.3908463141', 'axes.y.tf.cc'),
])
def test_a_bad_model_file_is_status_2_naming_the_file_and_key(tmp_path, domain_id, exe, old, new,
                                                             key):
    bad = _model(tmp_path, old, new)
    code, err = _run([str(BIN / exe), '--ros-args', '-p', f'model_file:={bad}'], domain_id)
    _assert_config_error(code, err, bad, key)


def test_gains_command_with_a_bad_model_file_is_status_2(tmp_path, domain_id):
    bad = _model(tmp_path, 'ts: 0.065', 'ts: -0.065')
    code, err = _run([str(BIN / 'collab-uav'), 'gains', '--model', str(bad)], domain_id)
    _assert_config_error(code, err, bad, 'ts')


# ------------------------------------------------------------------------------ sim.yaml
@pytest.mark.parametrize('old, new, key', [
    ('  mass: 0.42', '  masss: 0.42', 'vehicle.masss'),
    ('  substeps: 4', '  substeps: four', 'physics.substeps'),
])
def test_a_bad_sim_file_is_status_2_naming_the_file_and_key(tmp_path, domain_id, old, new, key):
    bad = _sim(tmp_path, old, new)
    code, err = _run([str(BIN / 'simulator'), '--ros-args', '-p', f'sim_config_file:={bad}'],
                     domain_id)
    _assert_config_error(code, err, bad, key)


# ------------------------------------------------------------------------------ scenarios
@pytest.mark.parametrize('old, new, key', [
    ('duration_s: 30.0', 'duraton_s: 30.0', 'duraton_s'),
    ('seed: 1', 'seed: one', 'seed'),
    ('height_m: 1.0', 'height_m: -1.0', 'initial.height_m'),
    ('seed: 1', 'seed: 1\nsim: {vehicle: {masss: 1.0}}', 'vehicle.masss'),  # on sim.yaml
])
def test_a_bad_scenario_is_status_2_for_the_mission_and_the_simulator(tmp_path, domain_id, old,
                                                                      new, key):
    text = (CONFIG / 'scenarios' / 'step_x.yaml').read_text()
    assert old in text
    bad = tmp_path / 'BAD.yaml'
    bad.write_text(text.replace(old, new, 1))
    code, err = _run([str(BIN / 'collab-uav'), 'mission', '--scenario', str(bad), '--no-report',
                      '--out', str(tmp_path / 'run')], domain_id, cwd=tmp_path)
    _assert_config_error_or_mission(code, err, bad, key)
    code, err = _run([str(BIN / 'simulator'), '--ros-args', '-p', f'scenario:={bad}'], domain_id)
    _assert_config_error(code, err, bad, key)


def _assert_config_error_or_mission(code: int, err: str, path: Path, key: str) -> None:
    # collab-uav mission words it 'collab-uav mission: error: FILE: key ...' (its own module)
    assert code == 2, err
    assert 'Traceback' not in err, err
    assert len(err.strip().splitlines()) == 1, err
    assert str(path) in err and f"key '{key}'" in err, err


# ------------------------------------------------------------------------------ COLLAB_UAV_CONFIG_DIR
@pytest.mark.parametrize('name, old, new, exe, key', [
    ('lqr.yaml', 'R: 520.0', 'R: -520.0', 'front_autopilot', 'front.x.R'),
    ('ardrone_model.yaml', 'ts: 0.065', 'ts: -0.065', 'rear_controller', 'ts'),
    ('ardrone_model.yaml', 'ts: 0.065', 'ts: -0.065', 'state_estimator', 'ts'),
    ('sim.yaml', '  mass: 0.42', '  mass: heavy', 'simulator', 'vehicle.mass'),
])
def test_the_config_dir_variable_changes_what_every_node_loads(tmp_path, domain_id, name, old, new,
                                                              exe, key):
    folder = tmp_path / 'config'
    shutil.copytree(CONFIG, folder, symlinks=False)
    text = (folder / name).read_text()
    assert old in text
    (folder / name).write_text(text.replace(old, new, 1))
    code, err = _run([str(BIN / exe)], domain_id, {'COLLAB_UAV_CONFIG_DIR': str(folder)})
    _assert_config_error(code, err, folder / name, key)
