"""The shared test helpers (tests/support) fail when they should: comparisons and exit statuses."""
from __future__ import annotations

import math
import signal
import warnings

import pytest

from collab_uav_common.ros.entry import TEARDOWN_OVERRUN_STATUS
from support.compare import assert_numbers_close
from support.graph import assert_clean_exits


def test_numbers_written_elsewhere_agree_to_their_tolerance_and_structure():
    stored = {'x': {'rms_error_m': 0.047877, 'settling_time_s': None, 'n': 3}, 'tag': 'step_x',
              'series': [1.0, float('nan')]}
    ours = {'x': {'rms_error_m': 0.0478775, 'settling_time_s': None, 'n': 3}, 'tag': 'step_x',
            'series': [1.0 + 1e-9, math.nan]}
    assert_numbers_close(ours, stored, rel=1e-6, abs_=1.5e-6)


@pytest.mark.parametrize('change', [
    lambda d: d['x'].update(rms_error_m=0.04791),        # a real change of a metric
    lambda d: d['x'].update(settling_time_s=2.0),        # None became a number
    lambda d: d.update(tag='step_y'),                    # a string
    lambda d: d['x'].pop('n'),                           # a key lost
    lambda d: d['series'].append(2.0),                   # a length
    lambda d: d['series'].__setitem__(1, 0.0),           # NaN became a number
])
def test_a_changed_number_or_structure_is_caught(change):
    stored = {'x': {'rms_error_m': 0.047877, 'settling_time_s': None, 'n': 3}, 'tag': 'step_x',
              'series': [1.0, float('nan')]}
    ours = {'x': dict(stored['x']), 'tag': 'step_x', 'series': list(stored['series'])}
    change(ours)
    with pytest.raises(AssertionError):
        assert_numbers_close(ours, stored, rel=1e-6, abs_=1.5e-6)


def test_clean_exits_accept_zero_and_the_expected_and_flag_an_overrun():
    assert_clean_exits({'a': 0, 'b': -signal.SIGKILL}, expect={'b': -signal.SIGKILL})
    with pytest.warns(UserWarning, match='teardown overrun.*supervisor'):
        assert_clean_exits({'a': 0, 'supervisor': TEARDOWN_OVERRUN_STATUS})
    with warnings.catch_warnings():
        warnings.simplefilter('error')
        assert_clean_exits({'a': 0})


@pytest.mark.parametrize('codes, expect', [
    ({'a': 1}, None),                                     # a crash
    ({'a': -signal.SIGKILL}, None),                       # killed by the graph's stop
    ({'a': 0, 'b': 0}, {'b': -signal.SIGKILL}),           # the expected crash did not happen
    ({}, None),                                           # nothing was stopped
])
def test_a_crash_a_kill_or_a_missing_crash_fails(codes, expect):
    with pytest.raises(AssertionError):
        assert_clean_exits(codes, expect)
