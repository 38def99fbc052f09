"""Guards of the architecture: pure cores, honest package metadata, valid config files."""
from __future__ import annotations

import ast
import json
import re
import subprocess
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
SRC = ROOT / 'src'
PACKAGES = sorted(p.name for p in SRC.iterdir() if (p / 'package.xml').is_file())

# Modules allowed to import rclpy and message packages: nodes (*_node.py), message conversions
# (*_messages.py), ROS adapters (ros/), the application's commands (commands/, cli.py) and its
# ROS-side helpers (the bag recorder, the tools' ROS session, message formatting).
ROS_MODULE = re.compile(r'(_node\.py$|_messages\.py$|/ros/|/commands/|/cli\.py$'
                        r'|collab_uav_tools/(recorder|common|format)\.py$)')
BLOCKED = ['rclpy', 'std_msgs', 'geometry_msgs', 'sensor_msgs', 'nav_msgs', 'diagnostic_msgs',
           'rosgraph_msgs', 'builtin_interfaces', 'rcl_interfaces']

# rosdep key → pip distribution, for the dependencies that exist in both worlds.
ROSDEP_TO_PIP = {
    'python3-numpy': 'numpy', 'python3-scipy': 'scipy', 'python3-control': 'control',
    'python3-yaml': 'pyyaml', 'python3-opencv': 'opencv-python-headless',
    'python3-matplotlib': 'matplotlib', 'python3-av': 'av', 'python3-distributed': 'distributed', 'python3-rosbags-pip': 'rosbags',
}
# import name → dependency key (rosdep key or ROS package) that provides it.
IMPORT_TO_DEP = {
    'numpy': 'python3-numpy', 'scipy': 'python3-scipy', 'control': 'python3-control',
    'yaml': 'python3-yaml', 'cv2': 'python3-opencv', 'matplotlib': 'python3-matplotlib',
    'av': 'python3-av', 'rosbags': 'python3-rosbags-pip', 'rclpy': 'rclpy',
    'distributed': 'python3-distributed',
}
STDLIB = set(sys.stdlib_module_names)


def python_modules(package: str) -> list[Path]:
    return sorted((SRC / package / package).rglob('*.py'))


def module_name(path: Path) -> str:
    rel = path.relative_to(path.parents[len(path.relative_to(SRC).parts) - 2])
    return '.'.join(rel.with_suffix('').parts).removesuffix('.__init__')


def core_modules() -> list[str]:
    names = []
    for package in PACKAGES:
        for path in python_modules(package):
            if not ROS_MODULE.search(path.as_posix()):
                names.append(module_name(path))
    return names


def test_every_core_module_imports_with_rclpy_blocked():
    modules = core_modules()
    assert len(modules) >= 5
    script = (
        'import importlib, sys\n'
        f'BLOCKED = {BLOCKED!r}\n'
        'class Block:\n'
        '    def find_spec(self, name, path=None, target=None):\n'
        '        if name.split(".")[0] in BLOCKED:\n'
        '            raise ImportError(f"{name} is blocked: core modules must not import ROS")\n'
        'sys.meta_path.insert(0, Block())\n'
        'failed = []\n'
        f'for m in {modules!r}:\n'
        '    try:\n'
        '        importlib.import_module(m)\n'
        '    except Exception as e:\n'
        '        failed.append(f"{m}: {type(e).__name__}: {e}")\n'
        'print("\\n".join(failed))\n'
        'sys.exit(1 if failed else 0)\n'
    )
    result = subprocess.run([sys.executable, '-c', script], capture_output=True, text=True,
                            timeout=120)
    assert result.returncode == 0, result.stdout + result.stderr


def test_the_block_catches_a_node_module():
    """Negative control: the same check reports a node module that imports rclpy."""
    script = (
        'import sys\n'
        'class Block:\n'
        '    def find_spec(self, name, path=None, target=None):\n'
        '        if name.split(".")[0] == "rclpy":\n'
        '            raise ImportError("blocked")\n'
        'sys.meta_path.insert(0, Block())\n'
        'import collab_uav_control.front_autopilot_node\n'
    )
    result = subprocess.run([sys.executable, '-c', script], capture_output=True, text=True,
                            timeout=120)
    assert result.returncode != 0 and 'blocked' in result.stderr


def package_xml(package: str) -> dict:
    root = ET.parse(SRC / package / 'package.xml').getroot()
    assert root.get('format') == '3'
    deps = {e.text.strip() for tag in ('depend', 'exec_depend') for e in root.findall(tag)}
    build_type = root.find('export/build_type')
    return {'name': root.findtext('name'), 'version': root.findtext('version'), 'deps': deps,
            'build_type': None if build_type is None else build_type.text}


def setup_py(package: str) -> dict:
    tree = ast.parse((SRC / package / 'setup.py').read_text())
    found: dict = {}
    for node in ast.walk(tree):
        if isinstance(node, ast.Assign) and getattr(node.targets[0], 'id', '') == 'package_name':
            found['name'] = ast.literal_eval(node.value)
        if isinstance(node, ast.Call) and getattr(node.func, 'id', '') == 'setup':
            for kw in node.keywords:
                if kw.arg in ('version', 'install_requires', 'entry_points'):
                    found[kw.arg] = ast.literal_eval(kw.value)
    return found


@pytest.mark.parametrize('package', PACKAGES)
def test_package_xml_agrees_with_setup_py(package):
    xml = package_xml(package)
    setup = setup_py(package)
    assert xml['build_type'] == 'ament_python'
    assert xml['name'] == setup['name'] == package
    assert xml['version'] == setup['version']
    pip_from_xml = {ROSDEP_TO_PIP[d] for d in xml['deps'] if d in ROSDEP_TO_PIP}
    pip_from_xml |= {d for d in xml['deps'] if d in PACKAGES}
    assert pip_from_xml == set(setup['install_requires']), (
        f'{package}: package.xml gives {sorted(pip_from_xml)}, '
        f'setup.py install_requires {sorted(setup["install_requires"])}')
    assert (SRC / package / 'resource' / package).is_file()
    cfg = (SRC / package / 'setup.cfg').read_text()
    assert f'script_dir=$base/lib/{package}' in cfg
    assert f'install_scripts=$base/lib/{package}' in cfg


def imported_top_levels(package: str) -> set[str]:
    names = set()
    for path in python_modules(package):
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Import):
                names |= {a.name.split('.')[0] for a in node.names}
            elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                names.add(node.module.split('.')[0])
    return names - STDLIB - {package, '__future__'}


@pytest.mark.parametrize('package', PACKAGES)
def test_package_xml_declares_what_the_code_imports(package):
    declared = package_xml(package)['deps']
    missing = []
    for name in sorted(imported_top_levels(package)):
        dep = IMPORT_TO_DEP.get(name, name)
        if name.endswith('_msgs') or name in ('builtin_interfaces', 'rcl_interfaces'):
            dep = name
        if dep not in declared:
            missing.append(f'{name} (needs <exec_depend>{dep}</exec_depend>)')
    assert not missing, f'{package} imports undeclared dependencies: {missing}'


# The emulator's layers (docs/bridge.md): the packet faults and the drone's state machine are pure
# (time passed in); only the wire opens sockets, only the wire and the runner start threads.
EMULATOR_PURE = ['collab_uav_emulator.errors', 'collab_uav_emulator.faults',
                 'collab_uav_emulator.drone']
# Refused to every module on the way: nothing a pure layer pulls in may open a socket.
EMULATOR_BLOCKED_ANYWHERE = ['socket', 'select', 'selectors', *BLOCKED]
# Refused to the emulator's own modules only: ardrone_bridge's codecs keep a lock (threading).
EMULATOR_BLOCKED_DIRECT = ['socket', 'select', 'selectors', 'threading', 'time', 'rclpy']


def import_with_emulator_block(modules: list[str]) -> dict[str, str]:
    """Import each of ``modules`` in a fresh interpreter with the emulator's block: the module →
    its import error (absent when it imported)."""
    script = (
        'import builtins, importlib, json, sys\n'
        f'ANYWHERE = {EMULATOR_BLOCKED_ANYWHERE!r}\n'
        f'DIRECT = {EMULATOR_BLOCKED_DIRECT!r}\n'
        'class Block:\n'
        '    def find_spec(self, name, path=None, target=None):\n'
        '        if name.split(".")[0] in ANYWHERE:\n'
        '            raise ImportError(f"{name} is blocked")\n'
        'sys.meta_path.insert(0, Block())\n'
        'real_import = builtins.__import__\n'
        'def guarded(name, globals=None, locals=None, fromlist=(), level=0):\n'
        '    importer = (globals or {}).get("__name__") or ""\n'
        '    if importer.startswith("collab_uav_emulator") and level == 0 \\\n'
        '            and name.split(".")[0] in DIRECT:\n'
        '        raise ImportError(f"{name} is blocked in {importer}")\n'
        '    return real_import(name, globals, locals, fromlist, level)\n'
        'builtins.__import__ = guarded\n'
        'failed = {}\n'
        f'for m in {modules!r}:\n'
        '    try:\n'
        '        importlib.import_module(m)\n'
        '    except Exception as e:\n'
        '        failed[m] = f"{type(e).__name__}: {e}"\n'
        'print(json.dumps(failed))\n'
    )
    result = subprocess.run([sys.executable, '-c', script], capture_output=True, text=True,
                            timeout=120)
    assert result.returncode == 0, result.stdout + result.stderr
    return json.loads(result.stdout)


def test_the_emulators_pure_layers_import_with_socket_threading_and_rclpy_blocked():
    assert import_with_emulator_block(EMULATOR_PURE) == {}


def test_the_emulator_block_catches_the_wire_and_the_runner():
    """Negative control: the same block refuses the layers that open sockets and threads."""
    failed = import_with_emulator_block(['collab_uav_emulator.wire',
                                         'collab_uav_emulator.runner'])
    assert set(failed) == {'collab_uav_emulator.wire', 'collab_uav_emulator.runner'}
    assert all('is blocked' in error for error in failed.values()), failed
