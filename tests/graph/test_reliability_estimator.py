"""Reliability case 11 in simulation: the camera target lost for longer than T_lost.

The ``reliability_target_lost`` scenario flies the section 7.4 set-up (relative state from the
rear camera and optical flow) and loses the target from 3 s to the end. The safety supervisor runs
with its estimator check on. Its timers are on the steady clock, so the escalation is measured in
wall time, on a test subscriber that notes when each message arrives; separation and landing are
read from the bag.
"""
from __future__ import annotations

import time

import numpy as np
import pytest

from collab_uav_tools.bag_reader import read_bag
from collab_uav_sim.scenario import load_scenario
from collab_uav_tools.specs.safety import safety_specs
from fault_flights import D_MIN_M, fly, mission_specs
from support.graph import assert_clean_exits
from support.bags import common_poses
from support.watcher import SteadyWatcher

pytestmark = pytest.mark.graph

SCENARIO = 'reliability_target_lost'
LOSS_AT_S = 3.0         # its camera_dropout (sim time)
T_LOST_S = 5.0          # estimator_land_after_s (config/safety_supervisor.yaml)
SPACING_S = 2.0         # escalation_spacing_s


def _degraded_stamps(msg) -> list[float]:
    """Header stamps [s, sim] of the relative estimator's DEGRADED reports in one array."""
    stamp = msg.header.stamp.sec + 1e-9 * msg.header.stamp.nanosec
    return [stamp for s in msg.status if s.name.startswith('/rear/relative_estimator')
            and {kv.key: kv.value for kv in s.values}.get('degraded') == 'True']


def _watcher(domain: int) -> SteadyWatcher:
    from diagnostic_msgs.msg import DiagnosticArray
    from std_msgs.msg import Empty, String
    from collab_uav_common.ros import qos
    w = SteadyWatcher(domain, 'reliability_watcher')
    w.subscribe('action', String, '/safety/action', qos.LATCHED, convert=lambda m: m.data)
    w.subscribe('degraded', DiagnosticArray, '/diagnostics', qos.STATE,
                convert=_degraded_stamps, many=True)
    for v in ('front', 'rear'):
        w.subscribe(f'land_{v}', Empty, f'/{v}/land', qos.COMMAND, convert=lambda _m: True)
        w.subscribe(f'flight_state_{v}', String, f'/{v}/flight_state', qos.LATCHED,
                    convert=lambda m: m.data)
    return w


@pytest.fixture(scope='module')
def target_lost(tmp_path_factory):
    from conftest import next_domain_id
    out = tmp_path_factory.mktemp('target_lost')
    domain = next_domain_id()
    watcher = _watcher(domain)
    scenario = load_scenario(SCENARIO)
    specs = mission_specs(SCENARIO, out, scenario.duration_s, supervisor=False)
    specs += safety_specs(scenario, estimator=True)
    try:
        def both_landed() -> bool:  # the flight ends once both report landed (an event)
            done = [watcher.first(f'flight_state_{v}', lambda s: s.value == 'landed')
                    for v in ('front', 'rear')]
            return all(done) and time.monotonic() - max(d.receipt for d in done) > 0.5
        bag_dir, codes = fly(specs, out, domain, timeout_s=150.0, until=both_landed)
        seen = {k: watcher.samples(k) for k in ('action', 'degraded', 'land_front', 'land_rear')}
    finally:
        watcher.close()
    logs = {p.stem: p.read_text(errors='replace') for p in (out / 'logs').glob('*.log')}
    return {'bag': read_bag(bag_dir), 'codes': codes, 'seen': seen, 'logs': logs}


def _first(actions, name, after=-1e18):
    return next((t for t, a in actions if a == name and t >= after), None)


def test_case11_flight_runs_to_the_end_with_every_process_clean(target_lost):
    assert_clean_exits(target_lost['codes'])
    assert 'safety action none -> hold' in target_lost['logs']['safety_supervisor']


def test_case11_hold_within_0_2s_then_a_coordinated_land_after_t_lost(target_lost):
    w = target_lost['seen']
    # The first DEGRADED report stamped (sim time) after the camera went blind; the estimator is
    # DEGRADED before its first fix too, and lockstep camera runs can flag it briefly when fixes
    # come late (a hold that clears after recovery_s). Times are the publishers' DDS source
    # timestamps (one system clock here), free of this subscriber's receipt delays.
    onset = min(s.source for s in w['degraded'] if s.value >= LOSS_AT_S - 1e-9)
    # The hold in force 0.2 s after the onset: a new one, or one the loss found already there
    # (a brief flag just before it; the supervisor then keeps that onset, by design).
    actions = [(s.source, s.value) for s in w['action']]
    transitions = [(t, a) for t, a in actions if t <= onset + 0.2]
    assert transitions and transitions[-1][1] == 'hold', (transitions[-3:], onset)   # (a)
    hold = transitions[-1][0]
    land = next((t for t, a in actions if a == 'land_both' and t > hold), None)
    assert land is not None, (actions, onset)
    lands = {v: [s.source for s in w[f'land_{v}']] for v in ('front', 'rear')}
    assert lands['front'] and lands['rear'], lands
    print(f'case 11: hold {hold - onset:+.3f} s from DEGRADED, land {land - hold:.3f} s after '
          f'the hold, lands {abs(lands["front"][0] - lands["rear"][0]) * 1e3:.1f} ms apart')
    assert abs((land - hold) - T_LOST_S) <= 0.1, land - hold      # (b) land after T_lost, ±0.1 s
    assert land - hold >= SPACING_S - 1e-3                          # (c) steps >= 2 s apart
    assert abs(lands['front'][0] - lands['rear'][0]) <= 0.5         # (b) within 0.5 s


def test_case11_the_front_is_told_and_stops_following_the_operator(target_lost):
    text = target_lost['logs']['front_autopilot']
    assert 'safety action: hold' in text and 'safety action: land_both' in text


def test_case11_both_land_with_the_separation_above_d_min_throughout(target_lost):
    bag = target_lost['bag']
    _, pf, pr = common_poses(bag, '/sim/front/pose', '/sim/rear/pose')
    d = np.linalg.norm(pf - pr, axis=1)
    assert d.min() > D_MIN_M, d.min()
    for v in ('front', 'rear'):
        states = [m.data for _, m in bag[f'/{v}/flight_state']]
        assert states and states[-1] == 'landed', (v, states[-5:])
    assert pf[-1, 2] < 0.3 and pr[-1, 2] < 0.3, (pf[-1], pr[-1])  # on the ground
