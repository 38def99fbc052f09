"""`collab-uav graph` draws the live graph: the nodes on the domain and what they publish."""
from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

pytestmark = pytest.mark.graph
BIN = Path(sys.executable).parent


def test_graph_picture_of_a_running_simulator(tmp_path, domain_id):
    env = dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST', ROS_DOMAIN_ID=str(domain_id))
    sim = subprocess.Popen([str(BIN / 'simulator'), '--ros-args', '-p', 'scenario:=step_x'],
                           env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        out = tmp_path / 'graph.png'
        result = subprocess.run([str(BIN / 'collab-uav'), 'graph', '--out', str(out), '--wait',
                                 '4'], env=env, capture_output=True, text=True, timeout=60)
        assert result.returncode == 0, result.stderr
        assert out.stat().st_size > 10_000
        assert out.read_bytes()[:8] == b'\x89PNG\r\n\x1a\n'
        assert '1 nodes' in result.stdout  # the simulator, and not the tool's own node
        # without --out it writes under runs/ (git-ignored), not into the working folder
        here = tmp_path / 'cwd'
        here.mkdir()
        result = subprocess.run([str(BIN / 'collab-uav'), 'graph', '--wait', '2'], cwd=here,
                                env=env, capture_output=True, text=True, timeout=60)
        assert result.returncode == 0, result.stderr
        assert [p.name for p in here.iterdir()] == ['runs']
        assert (here / 'runs' / 'node_graph.png').is_file()
    finally:
        sim.terminate()
        sim.wait(timeout=10)


def test_graph_picture_of_an_empty_domain_fails_clearly(tmp_path, domain_id):
    env = dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST', ROS_DOMAIN_ID=str(domain_id))
    result = subprocess.run([str(BIN / 'collab-uav'), 'graph', '--out', str(tmp_path / 'g.png'),
                             '--wait', '1'], env=env, capture_output=True, text=True, timeout=60)
    assert result.returncode == 1
    assert 'no nodes found' in result.stderr
