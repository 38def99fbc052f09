"""Comparing numbers that another machine wrote (stored bags, metrics.json, model files).

Another CPU's BLAS/LAPACK rounds differently, so stored digits are compared to what the
computation determines, never bit for bit. Numbers computed twice on this machine (two runs of
one lockstep mission) may still be compared exactly.
"""
from __future__ import annotations

import math


def assert_numbers_close(ours, theirs, rel: float = 1e-6, abs_: float = 0.0,
                         where: str = '') -> None:
    """Same structure (dict keys, list lengths, types of non-numbers, None/NaN) and every number
    within ``rel`` relative or ``abs_`` absolute; raises AssertionError naming the first path."""
    if isinstance(theirs, dict):
        assert isinstance(ours, dict) and set(ours) == set(theirs), (where, ours, theirs)
        for k in theirs:
            assert_numbers_close(ours[k], theirs[k], rel, abs_, f'{where}/{k}')
    elif isinstance(theirs, (list, tuple)):
        assert isinstance(ours, (list, tuple)) and len(ours) == len(theirs), (where, ours, theirs)
        for i, (a, b) in enumerate(zip(ours, theirs)):
            assert_numbers_close(a, b, rel, abs_, f'{where}[{i}]')
    elif isinstance(theirs, float) or (isinstance(theirs, int) and isinstance(ours, float)
                                       and not isinstance(theirs, bool)):
        assert isinstance(ours, (int, float)) and not isinstance(ours, bool), (where, ours)
        if math.isnan(theirs):
            assert math.isnan(ours), (where, ours, theirs)
        else:
            assert math.isclose(ours, theirs, rel_tol=rel, abs_tol=abs_), (where, ours, theirs)
    else:
        assert ours == theirs, (where, ours, theirs)
