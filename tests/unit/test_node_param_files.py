"""Every node parameter file in config/ is valid for the node it names: no unknown key, no bad type."""
from __future__ import annotations

import importlib

import pytest

from collab_uav_common.config import config_dir, load_yaml
from collab_uav_common.params import build_config

# node name → (module, config class). A parameter file for a node not listed here fails the test.
NODE_CONFIGS = {
    'front_autopilot': ('collab_uav_control.front_autopilot_node', 'FrontAutopilotConfig'),
    'rear_controller': ('collab_uav_control.rear_controller_node', 'RearControllerConfig'),
    'state_estimator': ('collab_uav_estimation.state_estimator_node', 'StateEstimatorConfig'),
    'relative_estimator': ('collab_uav_estimation.relative_estimator_node',
                           'RelativeEstimatorConfig'),
    'target_pose_estimator': ('collab_uav_estimation.target_pose_node', 'TargetPoseConfig'),
    'safety_supervisor': ('collab_uav_control.safety_supervisor_node',
                          'SafetySupervisorNodeConfig'),
}


def param_files():
    files = []
    for path in sorted(config_dir().glob('*.yaml')):
        data = load_yaml(path)
        if any(isinstance(v, dict) and 'ros__parameters' in v for v in data.values()):
            files.append(path)
    return files


def test_node_parameter_files_exist():
    names = {p.stem for p in param_files()}
    assert {'front_autopilot', 'rear_controller'} <= names


@pytest.mark.parametrize('path', param_files(), ids=lambda p: p.name)
def test_parameter_file_matches_its_node(path):
    data = load_yaml(path)
    for key, section in data.items():
        node_name = key.rsplit('/', 1)[-1]
        assert node_name in NODE_CONFIGS, f'{path.name}: no node called {node_name!r}'
        module, cls = NODE_CONFIGS[node_name]
        config_cls = getattr(importlib.import_module(module), cls)
        build_config(config_cls, section['ros__parameters'], str(path))
