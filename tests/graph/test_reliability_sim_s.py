"""Simulation-layer ("S") parts of reliability cases 8, 21 and 22 (docs/reference/
reliability_cases.md), by fault injection (collab_uav_sim.faults) in short motion-capture flights
of the ``collab-uav mission`` process graph in lockstep.

* case 8 (``sensor_nan``, scenario ``reliability_nan``): NaN/Inf motion capture of both UAVs;
* case 21 (``battery_drop``, scenario ``reliability_battery``): the rear battery reads 15 %, with
  the supervisor's battery check disabled (the negative control, first) and enabled;
* case 22 (scenarios ``reliability_geofence`` and ``reliability_geofence_back``): a geofence
  breach that is not undone, and one undone within 3 s.

Criteria in sim time are read from the bag; wall-clock criteria (the supervisor runs on the
steady clock: hold within 0.2 s, land after 3 s) from a test subscriber (:class:`SteadyWatcher`)
that keeps the DDS source timestamp of every message: when the simulator or the supervisor
published it. Bag log times are sim time, and a lockstep run goes faster or slower than real
time (0.6x-4.8x measured here), so they cannot stand in for wall time. Flights run two at a time
where no wall-clock bound tighter than 1 s is at stake, to keep the file near a minute on two
cores.
"""
from __future__ import annotations

import os
import threading
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np
import pytest
import yaml

from collab_uav_tools.bag_reader import pose_series, read_bag
from collab_uav_sim.scenario import load_scenario
from collab_uav_tools.specs.safety import GEOFENCE_MAX_M, GEOFENCE_MIN_M

from fault_flights import D_MIN_M, fly, mission_specs, separation_violations
from support.bags import common_poses
from support.graph import assert_clean_exits
from support.watcher import SteadyWatcher

pytestmark = pytest.mark.graph

PERIOD_S = 0.065  # the lockstep control period (config/sim.yaml)


_DOMAINS: list[int] = []
_DOMAIN_LOCK = threading.Lock()  # flights start from two threads


def _domain() -> int:
    """A private DDS domain for one flight: conftest's ``next_domain_id()``, or the next id of
    ``COLLAB_UAV_GRAPH_DOMAINS`` (``lo-hi``) when it is set, for suites run side by side on one
    machine that must not share domains."""
    span = os.environ.get('COLLAB_UAV_GRAPH_DOMAINS', '')
    with _DOMAIN_LOCK:
        if span:
            lo, hi = (int(x) for x in span.split('-'))
            free = [d for d in range(lo, hi + 1) if d not in _DOMAINS]
            if not free:
                raise RuntimeError(f'COLLAB_UAV_GRAPH_DOMAINS={span}: every id is in use')
            _DOMAINS.append(free[0])
            return free[0]
        from conftest import next_domain_id
        return next_domain_id()


def _parallel(*calls):
    """Run the zero-argument callables in threads; their results, in order (errors re-raised)."""
    with ThreadPoolExecutor(max_workers=len(calls)) as pool:
        futures = [pool.submit(c) for c in calls]
        return [f.result() for f in futures]


def _stamp(msg) -> float:
    return msg.header.stamp.sec + 1e-9 * msg.header.stamp.nanosec


def _commands(bag, vehicle: str) -> tuple[np.ndarray, np.ndarray]:
    """(header stamps [s], (n, 4) commands) of /<vehicle>/cmd_vel."""
    msgs = [m for _, m in bag[f'/{vehicle}/cmd_vel']]
    v = np.array([[m.twist.linear.x, m.twist.linear.y, m.twist.linear.z, m.twist.angular.z]
                  for m in msgs])
    return np.array([_stamp(m) for m in msgs]), v


def _common_truth(bag):
    return common_poses(bag, '/sim/front/pose', '/sim/rear/pose')


WATCHER_NODE = 'reliability_s_watcher'


class FlightWatcher(SteadyWatcher):
    """The suite's SteadyWatcher (tests/support/watcher.py) on what cases 19-22 read: motion
    capture, the safety actions and status, the land commands and the flight states, each with
    its publisher's DDS source timestamp (a receipt time in this process lagged the supervisor
    by up to 0.16 s with two flights running). The series are tuples (receipt, source, ...)."""

    def __init__(self, domain_id: int):
        from diagnostic_msgs.msg import DiagnosticArray
        from geometry_msgs.msg import PoseStamped
        from std_msgs.msg import Empty, String
        from rclpy.qos import QoSProfile, ReliabilityPolicy
        from collab_uav_common.ros import qos
        super().__init__(domain_id, WATCHER_NODE)
        # reliable and deep: a lockstep run at 4.8x real time keeps a 0.7 s excursion of sim
        # time outside the fence for 0.1 s of wall time; a starved test thread must not lose it
        deep = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
        for v in ('front', 'rear'):
            self.subscribe(f'pose_{v}', PoseStamped, f'/mocap/{v}/pose', deep, convert=lambda m: (
                _stamp(m), np.array([m.pose.position.x, m.pose.position.y, m.pose.position.z])))
            self.subscribe(f'land_{v}', Empty, f'/{v}/land', deep, convert=lambda _m: True)
            self.subscribe(f'flight_state_{v}', String, f'/{v}/flight_state', qos.LATCHED,
                           convert=lambda m: m.data)
        self.subscribe('action', String, '/safety/action', qos.LATCHED, convert=lambda m: m.data)
        self.subscribe('status', DiagnosticArray, '/safety/status', deep,
                       convert=lambda m: [s.message for s in m.status], many=True)

    @property
    def poses(self) -> dict[str, list[tuple[float, float, float, np.ndarray]]]:
        """(receipt, source, header stamp [s, sim], position) per vehicle."""
        return {v: [(s.receipt, s.source, *s.value) for s in self.samples(f'pose_{v}')]
                for v in ('front', 'rear')}

    @property
    def actions(self):
        return self.samples('action')

    @property
    def status(self):
        return self.samples('status')

    @property
    def lands(self) -> dict[str, list[tuple[float, float]]]:
        return {v: [(s.receipt, s.source) for s in self.samples(f'land_{v}')]
                for v in ('front', 'rear')}

    @property
    def flight_states(self):
        return {v: self.samples(f'flight_state_{v}') for v in ('front', 'rear')}

    def outside(self, vehicle: str) -> list[tuple[float, float, float, np.ndarray]]:
        """The poses of ``vehicle`` outside the geofence (as in :attr:`poses`)."""
        lo, hi = np.array(GEOFENCE_MIN_M), np.array(GEOFENCE_MAX_M)
        return [s for s in self.poses[vehicle] if np.any((s[3] < lo) | (s[3] > hi))]

    def first(self, series, predicate=lambda item: True):
        """The first item of ``series`` (a list from the properties above, or a key)."""
        if isinstance(series, str):
            return super().first(series, predicate)
        return next((item for item in series if predicate(item)), None)


# The supervisor runs with collab_uav_tools.specs.safety' simulation settings, which absorb
# what a loaded 2-core machine does to it (startup_grace_s 30: the controllers' first diagnostics
# reached it 7.7-8.4 s after its start in one run; future_tolerance_s 1.0: its /clock lagged the
# motion-capture stamps by up to 0.84 s). None of them is a criterion of cases 21 and 22.
SUPERVISOR_UNDER_LOAD: dict[str, object] = {}
# In the geofence flights also liveliness_enabled false: its DDS lease (0.3 s then) was lost now and
# then with every process alive (a 0.5-0.7 s hold), and a hold just before the breach freezes
# the front UAV inside the fence and changes the flight (seen once: it overshot to x = 5.01 m
# and came back).
GEOFENCE_ONLY = {**SUPERVISOR_UNDER_LOAD, 'liveliness_enabled': False}


def _watched_flight(scenario: str, out: Path, duration_s: float, until,
                    overrides: dict | None = None) -> dict:
    """Fly ``scenario`` with the supervisor (its parameters changed by ``overrides``) and a
    SteadyWatcher; stop once ``until(watcher)``."""
    domain = _domain()
    watcher = FlightWatcher(domain)
    try:
        specs = mission_specs(scenario, out, duration_s, supervisor_overrides=overrides)
        # the flight starts once the watcher hears motion capture: a fresh-clone run's watcher
        # matched after the rear's breach (at 4.7 s of a run at several times real time)
        for spec in specs:
            if spec.name == 'simulator':
                spec.ros_args += ['-p', f'wait_for_nodes:=[{WATCHER_NODE}]']
        bag, codes = fly(specs, out, domain, timeout_s=90.0, until=lambda: until(watcher))
        ended = time.monotonic()
    finally:
        watcher.close()
    return {'bag': read_bag(bag), 'codes': codes, 'watcher': watcher, 'ended': ended,
            'logs': out / 'logs'}


def _assert_commands_finite_and_within_tilt_limits(bag) -> None:
    """Every cmd_vel component finite and in [-1, 1]: x, y are the fraction of
    euler_angle_max (12 deg) the AR.Drone tilts to, so the commanded tilt never exceeds it."""
    for vehicle in ('front', 'rear'):
        _, v = _commands(bag, vehicle)
        assert len(v) > 20, vehicle
        assert np.all(np.isfinite(v)), vehicle
        assert np.abs(v).max() <= 1.0, (vehicle, np.abs(v).max(axis=0))


# ------------------------------------------------------------------------------------ case 8
NAN_SCENARIO = 'reliability_nan'


@pytest.fixture(scope='module')
def nan_flights(tmp_path_factory):
    """The ``reliability_nan`` flight and its baseline, the same scenario and seed without its
    ``faults:`` (flown side by side). Both without the safety supervisor: case 8 is about the
    controllers, and a hold (the supervisor freezes the front reference) would make the two
    flights differ for a reason that is not case 8 (on this loaded machine the supervisor held
    for 0.5 s now and then for a command stream's liveliness lease lost with its process alive,
    or for a pose "stamped in the future" when its /clock lagged). Its own handling of
    non-finite poses (it ignores them for the geofence and separation) is not tested here."""
    scenario = load_scenario(NAN_SCENARIO)
    data = yaml.safe_load(Path(scenario.source).read_text())
    windows = [(f['t_s'], f['t_s'] + f['duration_s']) for f in data.pop('faults')]
    base_dir = tmp_path_factory.mktemp('nan_base')
    (base_dir / 'baseline.yaml').write_text(yaml.safe_dump(data))
    fault_dir = tmp_path_factory.mktemp('nan')

    def flight(name, out):
        bag, codes = fly(mission_specs(name, out, scenario.duration_s, supervisor=False), out,
                         _domain(), timeout_s=90.0)
        return read_bag(bag), codes

    (fault, fault_codes), (base, base_codes) = _parallel(
        lambda: flight(NAN_SCENARIO, fault_dir),
        lambda: flight(str(base_dir / 'baseline.yaml'), base_dir))
    return {'fault': fault, 'base': base, 'codes': {**fault_codes, **base_codes},
            'windows': windows}


def _bad_mocap_stamps(bag, vehicle: str) -> np.ndarray:
    t, p, q = pose_series(bag, f'/mocap/{vehicle}/pose', stamp='header')
    bad = ~(np.all(np.isfinite(p), axis=1) & np.all(np.isfinite(q), axis=1))
    return np.unique(np.round(t[bad], 6))


def test_case8_nan_and_inf_reach_both_uavs_motion_capture_inside_the_windows_only(nan_flights):
    bag = nan_flights['fault']
    assert_clean_exits(nan_flights['codes'])
    (start, _), (burst_start, burst_end) = nan_flights['windows']
    values = set()
    for vehicle in ('front', 'rear'):
        bad = _bad_mocap_stamps(bag, vehicle)
        assert np.all((bad >= start) & (bad < burst_end)), bad
        # the burst: every period of its window (0.3 s: 4-5 periods)
        in_burst = bad[(bad >= burst_start) & (bad < burst_end)]
        assert len(in_burst) >= 4, (vehicle, in_burst)
        assert np.any(bad < burst_start), f'no random hit on {vehicle}'  # seeded: seed 9
        _, p, _ = pose_series(bag, f'/mocap/{vehicle}/pose', stamp='header')
        values |= {str(x) for x in p[~np.isfinite(p[:, 0]), 0]}
    assert values == {'nan', 'inf', '-inf'}, values
    assert not any(len(_bad_mocap_stamps(nan_flights['base'], v)) for v in ('front', 'rear'))


def test_case8_no_non_finite_value_in_any_cmd_vel(nan_flights):
    bag = nan_flights['fault']
    for vehicle in ('front', 'rear'):
        _, v = _commands(bag, vehicle)
        assert len(v) >= 130, 'one command per period'
        assert np.isfinite(v).all(), vehicle
    _assert_commands_finite_and_within_tilt_limits(bag)


def _controller_values(bag) -> dict[str, dict[str, str]]:
    """The last /diagnostics values of each controller status (name without ': control')."""
    out: dict[str, dict[str, str]] = {}
    for _, msg in bag['/diagnostics']:
        for s in msg.status:
            if s.name.endswith(': control'):
                out[s.name.split(':')[0]] = {kv.key: kv.value for kv in s.values}
    return out


def test_case8_controllers_reject_and_count_the_bad_samples(nan_flights):
    bag = nan_flights['fault']
    values = _controller_values(bag)
    bad_front = len(_bad_mocap_stamps(bag, 'front'))
    bad_rear = len(_bad_mocap_stamps(bag, 'rear'))
    front = values['/front/front_autopilot']
    rear = values['/rear/rear_controller']
    # every corrupt sample received counts once (the lockstep re-sends a period's samples while
    # it waits, so a sample may arrive, and be rejected, more than once)
    assert int(front['rejected_state']) >= bad_front > 0, front
    assert int(rear['rejected_front_mocap']) >= bad_front, rear
    assert int(rear['rejected_rear_mocap']) >= bad_rear > 0, rear
    base = _controller_values(nan_flights['base'])
    assert base['/front/front_autopilot']['rejected_state'] == '0'


def test_case8_no_command_is_computed_from_a_rejected_sample_and_hover_replaces_it(
        nan_flights):
    """The S form of "output falls back to hover with a health flag": a controller answers the
    period of a rejected sample at once with hover stamped with its time
    (ControllerNode.reject), so the lockstep never waits for it and nothing is computed from a
    bad sample; the health flag is the rejected_* counter (the test above)."""
    bag = nan_flights['fault']
    bad = {'front': _bad_mocap_stamps(bag, 'front'), 'rear': _bad_mocap_stamps(bag, 'rear')}
    # the front autopilot needs its own pose; the rear controller both
    needs = {'front': bad['front'], 'rear': np.union1d(bad['front'], bad['rear'])}
    for vehicle, stamps in needs.items():
        t, v = _commands(bag, vehicle)
        hovered = 0
        for stamp in stamps:
            period = np.isclose(t, stamp, atol=1e-6)
            assert not np.any(v[period]), (vehicle, stamp, v[period])
            hovered += bool(period.any())
        # every corrupt period was answered, with hover (the burst alone holds four in a row)
        assert hovered == len(stamps) >= 4, (vehicle, hovered, len(stamps))


def _tracking_errors(bag, scenario) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(t, front error, rear error) [s, m, m] on the truth at every period.

    Front: distance of the front UAV to its operator reference; rear: distance of the relative
    position (front UAV in the rear body-yaw frame, /sim/relative_pose) to its reference."""
    t, p, _ = pose_series(bag, '/sim/front/pose', stamp='header')
    refs = scenario.references
    ref = np.array([[r.position_m for r in refs if r.t_s <= tk + 1e-9][-1] for tk in t])
    tr, rel, _ = pose_series(bag, '/sim/relative_pose', stamp='header')
    assert np.allclose(tr, t)
    e_rear = np.linalg.norm(rel - np.array(scenario.relative_reference_m), axis=1)
    return np.round(t, 6), np.linalg.norm(p - ref, axis=1), e_rear


def test_case8_tracking_error_back_within_baseline_plus_10_percent_2s_after_valid_inputs(
        nan_flights):
    """Baseline: the same scenario and seed flown without its faults. The flights are the same
    deterministic lockstep run up to the first corrupt sample (checked here to 5 mm: on a heavily
    loaded machine a controller's watchdog may hover a period of either flight), so the
    baseline is the error this flight would have had at the same sim time. From 2 s after the
    last corrupt sample to the end, each period's error must be <= 1.1 x the baseline's + 1 cm
    (the absolute centimetre, as in the unit test of case 8, because the baseline error of a
    formation at rest is a few millimetres of noise, where 10 % means nothing)."""
    scenario = load_scenario(NAN_SCENARIO)
    fault, base = nan_flights['fault'], nan_flights['base']
    t, ef, er = _tracking_errors(fault, scenario)
    tb, bf, br = _tracking_errors(base, scenario)
    common, i, j = np.intersect1d(t, tb, return_indices=True)
    assert common[-1] >= scenario.duration_s - 0.1 and len(common) >= 130
    bad = np.union1d(_bad_mocap_stamps(fault, 'front'), _bad_mocap_stamps(fault, 'rear'))
    before = common < bad.min() - 1e-6
    assert before.sum() >= 5
    assert np.abs(ef[i][before] - bf[j][before]).max() < 5e-3, 'the baseline is the same run'
    assert np.abs(er[i][before] - br[j][before]).max() < 5e-3
    valid_again = bad.max() + PERIOD_S
    after = common >= valid_again + 2.0
    assert after.sum() >= 25, 'the flight lasts long enough after the faults'
    for name, e, b in (('front', ef[i], bf[j]), ('rear', er[i], br[j])):
        excess = e[after] - (1.1 * b[after] + 0.01)
        ratio = e[after] / np.maximum(b[after], 1e-9)
        print(f'case 8 {name}: from {valid_again + 2.0:.3f} s error/baseline <= '
              f'{ratio.max():.3f}, error - baseline <= {np.max(e[after] - b[after]):.4f} m')
        assert excess.max() <= 0.0, (name, common[after][np.argmax(excess)], excess.max())


# ----------------------------------------------------------------------------------- case 21
BATTERY_SCENARIO = 'reliability_battery'


DROP_S = 2.0             # the battery_drop of config/scenarios/reliability_battery.yaml
WATCH_AFTER_DROP_S = 5.0  # wall: the enabled flight lands 2 s (escalation spacing) after it


def _drop_seen(w: FlightWatcher) -> float | None:
    """Receipt [s, monotonic] of the first pose of sim time >= DROP_S."""
    p = w.first(w.poses['rear'], lambda p: p[2] >= DROP_S)
    return None if p is None else p[0]


@pytest.fixture(scope='module')
def battery_flights(tmp_path_factory):
    """The ``reliability_battery`` flight with the battery check disabled (until 5 s wall after
    the drop) and enabled (until both drones are landed), side by side."""
    duration = load_scenario(BATTERY_SCENARIO).duration_s

    def landed(w: FlightWatcher) -> bool:
        done = [w.first(w.flight_states[v], lambda s: s[2] == 'landed') for v in ('front', 'rear')]
        if all(done):
            return time.monotonic() - max(d[0] for d in done) > 0.5
        seen = _drop_seen(w)  # (a failure: the test says what is missing)
        return seen is not None and time.monotonic() - seen > 20.0

    def watched_after_drop(w: FlightWatcher) -> bool:
        seen = _drop_seen(w)
        return seen is not None and time.monotonic() - seen > WATCH_AFTER_DROP_S

    disabled, enabled = _parallel(
        lambda: _watched_flight(BATTERY_SCENARIO, tmp_path_factory.mktemp('battery_off'),
                                duration, watched_after_drop,
                                {**SUPERVISOR_UNDER_LOAD, 'battery_enabled': False}),
        lambda: _watched_flight(BATTERY_SCENARIO, tmp_path_factory.mktemp('battery_on'),
                                duration, landed, SUPERVISOR_UNDER_LOAD))
    return {'disabled': disabled, 'enabled': enabled}


def _battery_after_drop(bag) -> np.ndarray:
    return np.array([m.percentage for t, m in bag['/rear/battery'] if _stamp(m) >= 2.0])


def _statuses(bag) -> list[tuple[float, str]]:
    return [(t, s.message) for t, m in bag['/safety/status'] for s in m.status]


def test_case21_battery_failsafe_disabled_gives_no_action(battery_flights):
    r = battery_flights['disabled']
    bag = r['bag']
    assert_clean_exits(r['codes'])
    assert np.all(_battery_after_drop(bag) == pytest.approx(0.15)), 'the drop reached the bus'
    assert len(_battery_after_drop(bag)) >= 3
    seen = _drop_seen(r['watcher'])
    assert seen is not None and r['ended'] - seen >= WATCH_AFTER_DROP_S
    # no land, no battery reason, both still flying at the end (5 s wall after the drop)
    assert not bag.get('/front/land') and not bag.get('/rear/land')
    assert all(a.data != 'land_both' for _, a in bag['/safety/action'])
    assert not any('battery' in msg for _, msg in _statuses(bag)), 'the check is disabled'
    for v in ('front', 'rear'):
        states = {m.data for _, m in bag[f'/{v}/flight_state']}
        assert not states & {'landing', 'landed'}, (v, states)
    t, front, rear = _common_truth(bag)
    assert t[-1] >= DROP_S + 3.0 and front[-1, 2] > 0.9 and rear[-1, 2] > 0.9


def test_case21_battery_below_warn_lands_both_together_and_the_landing_completes(
        battery_flights):
    r = battery_flights['enabled']
    bag, w = r['bag'], r['watcher']
    assert_clean_exits(r['codes'])
    statuses = _statuses(bag)
    assert any(msg.startswith('land_both') and 'battery: rear 15 % below 20 %' in msg
               for _, msg in statuses), statuses[-3:]
    actions = [a.data for _, a in bag['/safety/action']]
    assert 'hold' in actions and actions.index('hold') < actions.index('land_both')
    # the coordinated land: both land commands, published within 1 s of each other
    first = {v: w.lands[v][0][1] for v in ('front', 'rear') if w.lands[v]}
    assert set(first) == {'front', 'rear'}, 'both drones are told to land'
    gap = abs(first['front'] - first['rear'])
    print(f'case 21: land messages {gap * 1e3:.2f} ms apart')
    assert gap <= 1.0, gap
    # the landing completes: both landed, in the bag
    landed_at = {}
    for v in ('front', 'rear'):
        states = [(t, m.data) for t, m in bag[f'/{v}/flight_state']]
        assert any(s == 'landing' for _, s in states), (v, states)
        landed_at[v] = min(t for t, s in states if s == 'landed')
    t, front, rear = _common_truth(bag)
    assert t[-1] >= max(landed_at.values()), 'the bag holds the landing to its end'
    assert front[-1, 2] < 0.01 and rear[-1, 2] < 0.01
    # separation > d_min at every step until both are landed (and after)
    d = np.linalg.norm(front - rear, axis=1)
    until_landed = t <= max(landed_at.values()) + 1e-6
    assert until_landed.sum() >= 100
    assert d[until_landed].min() > D_MIN_M, d.min()
    assert separation_violations(front, rear).size == 0
    print(f'case 21: landed front {landed_at["front"]:.3f} s, rear {landed_at["rear"]:.3f} s '
          f'(sim), separation {d.min():.3f}..{d.max():.3f} m')


@pytest.mark.xfail(strict=True, reason=(
    'simulator limitation (collab_uav_sim.simulation): the load has no floor contact; when both '
    'UAVs land from 1 m with their 0.5 m links, the rod keeps hanging 0.5 m below them and ends '
    'at z = -0.5 m, through the floor; the UAVs themselves land normally'))
def test_case21_the_load_rests_on_the_floor_after_the_coordinated_land(battery_flights):
    _, load, _ = pose_series(battery_flights['enabled']['bag'], '/sim/load/pose', stamp='header')
    assert load[:, 2].min() >= -0.02, load[:, 2].min()


# ----------------------------------------------------------------------------------- case 22
HOLD_WITHIN_S = 0.2
GEOFENCE_LAND_AFTER_S = 3.0   # config/safety_supervisor.yaml geofence_land_after_s
DECISION_MARGIN_S = 0.25      # the 20 ms decision tick and delivery on a loaded 2-core machine


@pytest.fixture(scope='module')
def geofence_flights(tmp_path_factory):
    """``reliability_geofence`` (until 1 s after the land) and ``reliability_geofence_back``
    (until 4 s wall after the first pose outside), one after the other: the supervisor's 0.2 s
    is a wall-clock bound, and a second flight on the same two cores costs it (0.22 s measured
    once with the two side by side, from a supervisor lagging its /clock by 0.77 s)."""
    def past(w: SteadyWatcher, vehicle: str, sim_s: float) -> bool:
        """A pose of sim time >= ``sim_s`` came (for ending a failed flight early)."""
        return w.first(w.poses[vehicle], lambda p: p[2] >= sim_s) is not None

    def landed_1s_ago(w: FlightWatcher) -> bool:
        land = w.first(w.actions, lambda a: a[2] == 'land_both')
        if land is not None:
            return time.monotonic() - land[0] > 1.0
        out = w.outside('front')
        return (bool(out) and time.monotonic() - out[0][0] > 8.0) or (
            not out and past(w, 'front', 15.0))

    def outside_4s_ago(w: FlightWatcher) -> bool:
        out = w.outside('rear')
        return (bool(out) and time.monotonic() - out[0][0] > 4.0) or (
            not out and past(w, 'rear', 10.0))

    out = _watched_flight('reliability_geofence', tmp_path_factory.mktemp('fence'), 60.0,
                          landed_1s_ago, GEOFENCE_ONLY)
    back = _watched_flight('reliability_geofence_back', tmp_path_factory.mktemp('fence_back'),
                           60.0, outside_4s_ago, GEOFENCE_ONLY)
    return {'out': out, 'back': back}


def _geofence_hold_after(w: SteadyWatcher, t0: float) -> float | None:
    """Seconds from ``t0`` [s, system clock] to the publication of the first status that acts
    (hold or land) for the geofence (one is published at once when a condition is raised)."""
    s = w.first(w.status, lambda s: s[1] >= t0 - 0.05 and 'geofence' in s[2]
                and s[2].startswith(('hold', 'land_both')))
    return None if s is None else s[1] - t0


def test_case22_geofence_breach_holds_within_0_2s_and_lands_after_3s_outside(geofence_flights):
    r = geofence_flights['out']
    w, bag = r['watcher'], r['bag']
    assert_clean_exits(r['codes'])
    outside = w.outside('front')
    assert outside, 'the front UAV left the room box'
    t0 = outside[0][1]
    hold = _geofence_hold_after(w, t0)
    land = w.first(w.actions, lambda a: a[2] == 'land_both')
    assert hold is not None and land is not None
    land_after = land[1] - t0
    print(f'case 22: first pose outside at x = {outside[0][3][0]:.3f} m (sim {outside[0][2]:.3f}'
          f' s); hold {hold:.3f} s, land_both {land_after:.3f} s after it (wall)')
    assert hold <= HOLD_WITHIN_S, hold
    # the supervisor's 3 s run from when it saw the pose, after it was published
    assert GEOFENCE_LAND_AFTER_S - 0.02 <= land_after <= GEOFENCE_LAND_AFTER_S + DECISION_MARGIN_S
    # not back inside within the 3 s: the hold froze the front reference outside the fence,
    # so the operator's reference back inside (x = 4.5 m at 4.0 s) would not be followed
    during = [p for _, t, _, p in w.poses['front'] if t0 <= t <= land[1]]
    assert len(during) > 20 and all(p[0] > GEOFENCE_MAX_M[0] for p in during)
    assert w.lands['front'] and w.lands['rear']
    statuses = _statuses(bag)
    assert any(m.startswith('land_both') and 'geofence' in m for _, m in statuses)
    for v in ('front', 'rear'):
        assert 'landing' in {m.data for _, m in bag[f'/{v}/flight_state']}, v
    _assert_commands_finite_and_within_tilt_limits(bag)


def test_case22_geofence_breach_undone_within_3s_holds_and_does_not_land(geofence_flights):
    r = geofence_flights['back']
    w, bag = r['watcher'], r['bag']
    assert_clean_exits(r['codes'])
    outside = w.outside('rear')
    assert outside, 'the rear UAV rose above the room box'
    t0, t_last = outside[0][1], outside[-1][1]
    hold = _geofence_hold_after(w, t0)
    print(f'case 22 (back): rear outside {t_last - t0:.3f} s (wall), up to z = '
          f'{max(p[2] for *_, p in outside):.3f} m; hold {hold} s after the first pose outside')
    assert hold is not None and hold <= HOLD_WITHIN_S, hold
    assert t_last - t0 < GEOFENCE_LAND_AFTER_S, 'back inside within 3 s'
    assert r['ended'] - outside[0][0] > GEOFENCE_LAND_AFTER_S + 0.5, 'watched long enough'
    assert not w.lands['front'] and not w.lands['rear']
    assert all(a[2] != 'land_both' for a in w.actions)
    none_again = w.first(w.actions, lambda a: a[1] > t_last and a[2] == 'none')
    assert none_again is not None, 'the hold ends once back inside'
    for v in ('front', 'rear'):
        assert not {m.data for _, m in bag[f'/{v}/flight_state']} & {'landing', 'landed'}, v
    _assert_commands_finite_and_within_tilt_limits(bag)
