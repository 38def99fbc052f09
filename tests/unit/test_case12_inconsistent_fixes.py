"""Reliability case 12, second half: a run of inconsistent camera fixes (each far from the
estimate and from each other, so neither the gate nor re-acquisition accepts them) leaves the
observer coasting: DEGRADED well within the case's 1 s, and the estimate stays where the
consistent fixes put it. (The supervisor's estimator check then holds the formation:
tests/unit/test_safety_state_machine.py, and in flight tests/graph/test_reliability_estimator.py.)
"""
from __future__ import annotations

import numpy as np

from collab_uav_estimation.filter_config import BiasObserverConfig
from collab_uav_estimation.relative_observer import FixOutcome, RelativePositionObserver


def test_a_second_of_inconsistent_fixes_is_rejected_and_degrades_the_estimate():
    obs = RelativePositionObserver(BiasObserverConfig(input_period=1 / 30, fix_period=1 / 30))
    rng = np.random.default_rng(12)
    target = np.array([2.5, 0.0])
    for k in range(90):  # 3 s of good fixes
        t = k / 30
        obs.predict(t, np.zeros(2), 0.0)
        assert obs.update(t, target + rng.normal(0.0, 0.01, 2)) == FixOutcome.ACCEPTED
    assert not obs.degraded
    degraded_at = None
    outcomes = []
    for k in range(90, 120):  # 1 s of fixes scattered 1-2 m around, in every direction
        t = k / 30
        obs.predict(t, np.zeros(2), 0.0)
        angle = rng.uniform(0.0, 2 * np.pi)
        bad = target + rng.uniform(1.0, 2.0) * np.array([np.cos(angle), np.sin(angle)])
        outcomes.append(obs.update(t, bad))
        if degraded_at is None and obs.degraded:
            degraded_at = t - 89 / 30
    assert set(outcomes) == {FixOutcome.REJECTED_OUTLIER}, outcomes
    assert obs.counters['reacquisitions'] == 0
    assert degraded_at is not None and degraded_at <= 1.0, degraded_at
    np.testing.assert_allclose(obs.position, target, atol=0.05)
