"""The workspace builds the way a ROS 2 Jazzy user builds it, and pip puts the same executables on PATH."""
from __future__ import annotations

import ast
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
SRC = ROOT / 'src'
PACKAGES = sorted(p.name for p in SRC.iterdir() if (p / 'package.xml').is_file())


def console_scripts(package: str) -> list[str]:
    tree = ast.parse((SRC / package / 'setup.py').read_text())
    for node in ast.walk(tree):
        if isinstance(node, ast.Call) and getattr(node.func, 'id', '') == 'setup':
            for kw in node.keywords:
                if kw.arg == 'entry_points':
                    eps = ast.literal_eval(kw.value)
                    return [e.split('=')[0].strip() for e in eps.get('console_scripts', [])]
    return []


@pytest.fixture(scope='module')
def colcon_install(tmp_path_factory) -> Path:
    colcon = Path(sys.executable).parent / 'colcon'
    if not colcon.exists():
        pytest.fail('colcon is not installed in the venv (requirements.txt installs it)')
    work = tmp_path_factory.mktemp('colcon_ws')
    env = dict(os.environ, COLCON_HOME=str(work / '.colcon'))
    result = subprocess.run(
        [str(colcon), 'build', '--base-paths', str(SRC), '--event-handlers', 'console_direct-'],
        cwd=work, capture_output=True, text=True, timeout=300, env=env)
    assert result.returncode == 0, result.stdout[-3000:] + result.stderr[-3000:]
    return work / 'install'


@pytest.mark.parametrize('package', PACKAGES)
def test_colcon_installs_executables_and_ament_marker(colcon_install, package):
    prefix = colcon_install / package
    marker = prefix / 'share' / 'ament_index' / 'resource_index' / 'packages' / package
    assert marker.is_file(), f'missing ament index marker {marker}'
    assert (prefix / 'share' / package / 'package.xml').is_file()
    for script in console_scripts(package):
        exe = prefix / 'lib' / package / script
        assert exe.is_file() and os.access(exe, os.X_OK), f'ros2 run {package} {script}: {exe}'


def test_colcon_installs_the_config_files(colcon_install):
    share = colcon_install / 'collab_uav_common' / 'share' / 'collab_uav_common' / 'config'
    packaged = sorted(p.name for p in (ROOT / 'config').iterdir() if p.suffix in ('.yaml', '.xml'))
    assert packaged, 'config/ has no YAML files'
    assert sorted(p.name for p in share.iterdir() if p.suffix in ('.yaml', '.xml')) == packaged


@pytest.mark.parametrize('package', PACKAGES)
def test_pip_install_puts_the_same_executables_on_path(package):
    bindir = Path(sys.executable).parent
    for script in console_scripts(package):
        assert (bindir / script).is_file(), f'{script} of {package} is not in {bindir}'
        assert shutil.which(script, path=str(bindir))
