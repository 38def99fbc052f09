"""Flights shared by several graph test modules (each flown once per session)."""
from __future__ import annotations

import pytest

from support.missions import fly_side_by_side


@pytest.fixture(scope='session')
def step_x_runs(tmp_path_factory):
    """Two full step_x missions with one seed (30 s, the paper's Table 5 step), flown side by side
    on two domains: the mission tests read the first bag and compare the two (determinism), the
    bag-standard tests read the first bag with the mcap libraries."""
    from conftest import next_domain_id
    base = tmp_path_factory.mktemp('missions')
    outs = [base / f'run{i}' for i in range(2)]
    results = fly_side_by_side(outs, [next_domain_id(), next_domain_id()],
                               '--scenario', 'step_x', '--seed', '3')
    for result in results:
        assert result.returncode == 0, result.stderr[-3000:]
    return list(zip(outs, results))
