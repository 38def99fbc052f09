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

from collab_uav_sim.bag_reader import read_bag
from collab_uav_sim.scenario import load_scenario
from collab_uav_sim.tools.safety_specs import safety_specs
from fault_flights import D_MIN_M, fly, mission_specs
from test_reliability_sim import common_poses

pytestmark = pytest.mark.graph

SCENARIO = 'reliability_target_lost'
LOSS_AT_S = 3.0         # its camera_dropout (sim time)
T_LOST_S = 5.0          # estimator_land_after_s (config/safety_supervisor.yaml)
SPACING_S = 2.0         # escalation_spacing_s


class Watcher:
    """Steady receipt times of the estimator's DEGRADED flag, the safety action and the lands."""

    def __init__(self, context):
        import rclpy
        from diagnostic_msgs.msg import DiagnosticArray
        from rosgraph_msgs.msg import Clock
        from std_msgs.msg import Empty, String
        from collab_uav_common.ros import qos
        self.node = rclpy.create_node('case11_watcher', context=context)
        self.executor = rclpy.executors.SingleThreadedExecutor(context=context)
        self.executor.add_node(self.node)
        self.degraded: list[float] = []
        self.actions: list[tuple[float, str]] = []
        self.lands: dict[str, list[float]] = {'front': [], 'rear': []}
        self.loss_wall: float | None = None  # when /clock reached the camera loss
        self.node.create_subscription(Clock, '/clock', self._on_clock, qos.CLOCK)
        self.node.create_subscription(DiagnosticArray, '/diagnostics', self._on_diag, qos.STATE)
        self.node.create_subscription(String, '/safety/action', lambda m: self.actions.append(
            (time.monotonic(), m.data)), qos.LATCHED)
        for v in self.lands:
            self.node.create_subscription(Empty, f'/{v}/land', lambda _m, v=v: self.lands[v].append(
                time.monotonic()), qos.COMMAND)

    def _on_clock(self, msg) -> None:
        if self.loss_wall is None and msg.clock.sec + 1e-9 * msg.clock.nanosec >= LOSS_AT_S:
            self.loss_wall = time.monotonic()

    def _on_diag(self, msg) -> None:
        for s in msg.status:
            if s.name.startswith('/rear/relative_estimator'):
                values = {kv.key: kv.value for kv in s.values}
                if values.get('degraded') == 'True':
                    self.degraded.append(time.monotonic())

    def spin(self, seconds: float) -> None:
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            self.executor.spin_once(timeout_sec=0.01)

    def close(self) -> None:
        self.executor.shutdown()
        self.node.destroy_node()


@pytest.fixture(scope='module')
def target_lost(tmp_path_factory):
    import rclpy
    from rclpy.context import Context
    from conftest import next_domain_id
    out = tmp_path_factory.mktemp('target_lost')
    domain = next_domain_id()
    context = Context()
    rclpy.init(context=context, domain_id=domain)
    watcher = Watcher(context)
    scenario = load_scenario(SCENARIO)
    specs = mission_specs(SCENARIO, out, scenario.duration_s, supervisor=False)
    specs += safety_specs(scenario, estimator=True)
    try:
        bag_dir, codes = fly(specs, out, domain, timeout_s=150.0,
                             during=lambda graph, _t: (watcher.spin(0.05), graph.check()))
        watcher.spin(0.2)
    finally:
        watcher.close()
        rclpy.try_shutdown(context=context)
    logs = {p.stem: p.read_text(errors='replace') for p in (out / 'logs').glob('*.log')}
    return {'bag': read_bag(bag_dir), 'codes': codes, 'watcher': watcher, 'logs': logs}


def _first(actions, name, after=-1e18):
    return next((t for t, a in actions if a == name and t >= after), None)


def test_case11_flight_runs_to_the_end_with_every_process_clean(target_lost):
    assert all(c == 0 for c in target_lost['codes'].values()), target_lost['codes']
    assert 'safety action none -> hold' in target_lost['logs']['safety_supervisor']


def test_case11_hold_within_0_2s_then_a_coordinated_land_after_t_lost(target_lost):
    w = target_lost['watcher']
    assert w.loss_wall is not None
    # The first DEGRADED once the camera sees nothing (the estimator is DEGRADED before its first
    # fix too, and lockstep camera runs can flag it briefly when fixes come late: that hold
    # clears after recovery_s and is not what this case measures).
    onset = min(t for t in w.degraded if t >= w.loss_wall - 0.05)
    hold = _first(w.actions, 'hold', after=onset - 1e-3)
    land = _first(w.actions, 'land_both', after=onset)
    assert hold is not None and land is not None, (w.actions, onset)
    print(f'case 11: hold {hold - onset:.3f} s after DEGRADED, land {land - hold:.3f} s after '
          f'the hold, lands {abs(w.lands["front"][0] - w.lands["rear"][0]) * 1e3:.1f} ms apart')
    assert hold - onset <= 0.2, hold - onset                      # (a)
    assert abs((land - hold) - T_LOST_S) <= 0.1, land - hold      # (b) land after T_lost, ±0.1 s
    assert land - hold >= SPACING_S - 1e-3                          # (c) steps >= 2 s apart
    assert w.lands['front'] and w.lands['rear']
    assert abs(w.lands['front'][0] - w.lands['rear'][0]) <= 0.5     # (b) within 0.5 s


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
