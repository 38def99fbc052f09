"""The safety supervisor's pure state machine on a fake clock (PX4 failsafe_test.cpp style).

Every scenario steps the clock by 10 ms and records the action at each step; the assertions name
the reliability case (docs/reference/reliability_cases.md) they pin. Each check has a negative
control: the same inputs with the check disabled produce no action.
"""
from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable

import pytest

from collab_uav_common.errors import ConfigError
from collab_uav_control.safety import (EMERGENCY_BITS, HOLD, LAND_BOTH, NONE, DroneInputs,
                                       SafetyConfig, SafetyInputError, SafetyInputs,
                                       SafetySupervisor, separation_violations)

DT = 0.01
T0 = 100.0  # the supervisor's clock does not start at zero
CFG = SafetyConfig()


def healthy_drone(**changes) -> DroneInputs:
    base = DroneInputs(flight_state='flying', battery_percent=80.0, link='ok',
                       position_m=(0.0, 0.0, 1.0), position_age_s=0.02, tilt_rad=0.05,
                       tilt_error_rad=0.01)
    return dataclasses.replace(base, **changes)


def healthy(**changes) -> SafetyInputs:
    base = SafetyInputs(front=healthy_drone(), rear=healthy_drone(position_m=(-3.5, 0.0, 1.0)),
                        estimator_degraded=False, estimator_age_s=0.2,
                        partner_ages_s={'front_pose': 0.02, 'rear_pose': 0.02},
                        heartbeat_ages_s={n: 0.5 for n in CFG.required_nodes},
                        separation_m=3.5, separation_age_s=0.02)
    return dataclasses.replace(base, **changes)


def run(inputs_at: Callable[[float], SafetyInputs], duration_s: float,
        config: SafetyConfig = CFG, supervisor: SafetySupervisor | None = None):
    """Step the supervisor every 10 ms for ``duration_s``; return [(t − T0, action)] and it."""
    sup = supervisor or SafetySupervisor(config)
    trace = []
    for k in range(int(round(duration_s / DT)) + 1):
        t = k * DT
        trace.append((t, sup.update(T0 + t, inputs_at(t)).action))
    return trace, sup


def first_time(trace, action) -> float | None:
    return next((t for t, a in trace if a == action), None)


def actions(trace) -> set[str]:
    return {a for _, a in trace}


def disabled(check: str) -> SafetyConfig:
    return dataclasses.replace(CFG, **{f'{check}_enabled': False})


def step_times(trace) -> list[tuple[float, str]]:
    """(time, new action) of every change of action."""
    out, last = [], NONE
    for t, a in trace:
        if a != last:
            out.append((t, a))
            last = a
    return out


# ---------------------------------------------------------------------------------- baseline
def test_healthy_formation_gets_no_action_for_ten_seconds():
    trace, _ = run(lambda t: healthy(), 10.0)
    assert actions(trace) == {NONE}


def test_no_drone_airborne_commands_nothing_even_with_faults():
    landed = healthy_drone(flight_state='landed', battery_percent=5.0)
    trace, sup = run(lambda t: healthy(front=landed, rear=landed, estimator_degraded=True), 3.0)
    assert actions(trace) == {NONE}
    assert 'battery' in sup.status()['battery']  # still reported


# ---------------------------------------------------------------------- estimator (10b, 11)
def lost_target(start_s: float, end_s: float = math.inf):
    return lambda t: healthy(estimator_degraded=start_s <= t < end_s)


def test_case11_target_lost_long_holds_at_once_then_lands_after_t_lost():
    trace, sup = run(lost_target(1.0), 8.0)
    assert first_time(trace, HOLD) == pytest.approx(1.0, abs=0.1)
    assert first_time(trace, LAND_BOTH) == pytest.approx(1.0 + CFG.estimator_land_after_s,
                                                         abs=0.1)
    assert all(a == NONE for t, a in trace if t < 1.0 - 1e-9)
    assert 'estimator: DEGRADED' in sup.reasons
    times = [t for t, _ in step_times(trace)]
    assert all(b - a >= CFG.escalation_spacing_s - 1e-9 for a, b in zip(times, times[1:]))


def test_case11_land_latches_when_the_target_comes_back():
    trace, _ = run(lost_target(1.0, 6.5), 9.0)
    assert all(a == LAND_BOTH for t, a in trace if t >= 6.0 + 1e-9)


def test_case10b_short_target_loss_holds_and_recovers_without_landing():
    trace, _ = run(lost_target(1.0, 4.0), 8.0)
    assert actions(trace) == {NONE, HOLD}
    assert first_time(trace, HOLD) == pytest.approx(1.0, abs=0.1)
    # clears once the estimator has been healthy for recovery_s (hysteresis)
    assert all(a == HOLD for t, a in trace if 1.0 <= t < 4.0 + CFG.recovery_s - 0.011)
    assert all(a == NONE for t, a in trace if t >= 4.0 + CFG.recovery_s + 0.011)


def test_flapping_estimator_keeps_its_escalation_timer_and_lands():
    """DEGRADED 0.8 s, healthy 0.2 s, repeated: shorter than recovery_s, so T_lost still runs."""
    trace, _ = run(lambda t: healthy(estimator_degraded=t >= 1.0 and (t - 1.0) % 1.0 < 0.8), 8.0)
    assert first_time(trace, HOLD) == pytest.approx(1.0, abs=1e-6)
    assert first_time(trace, LAND_BOTH) == pytest.approx(1.0 + CFG.estimator_land_after_s,
                                                         abs=0.011)


def test_recovery_hysteresis_zero_clears_at_once():
    config = dataclasses.replace(CFG, recovery_s=0.0)
    trace, _ = run(lost_target(1.0, 4.0), 6.0, config)
    assert all(a == NONE for t, a in trace if t >= 4.0 + 1e-9)


def test_estimator_silent_counts_as_degraded():
    trace, _ = run(lambda t: healthy(estimator_age_s=0.2 + t), 4.0)
    assert first_time(trace, HOLD) == pytest.approx(CFG.estimator_timeout_s - 0.2, abs=0.02)


def test_an_estimator_waiting_for_its_first_fix_acts_only_after_the_startup_grace():
    def inputs(t):
        return healthy(estimator_degraded=True, estimator_ever_ok=False)
    trace, sup = run(inputs, CFG.startup_grace_s + 1.0)
    assert first_time(trace, HOLD) == pytest.approx(CFG.startup_grace_s, abs=0.011)
    assert 'estimator: no camera fix yet' in sup.reasons
    # once it has tracked, DEGRADED is a loss at once (the grace is only for the start)
    trace, _ = run(lambda t: healthy(estimator_degraded=t >= 1.0, estimator_ever_ok=True), 2.0)
    assert first_time(trace, HOLD) == pytest.approx(1.0, abs=1e-6)


def test_estimator_disabled_gives_no_action():
    trace, _ = run(lost_target(1.0), 8.0, disabled('estimator'))
    assert actions(trace) == {NONE}


# --------------------------------------------------------------------- escalation spacing
def test_land_request_soon_after_a_hold_waits_for_the_escalation_spacing():
    def inputs(t):
        front = healthy_drone(battery_percent=15.0 if t >= 1.5 else 80.0)
        return healthy(estimator_degraded=t >= 1.0, front=front)
    trace, _ = run(inputs, 5.0)
    assert first_time(trace, HOLD) == pytest.approx(1.0, abs=1e-6)
    # battery warn at 1.5 s asks to land; the next step may only come 2 s after the hold
    assert first_time(trace, LAND_BOTH) == pytest.approx(1.0 + CFG.escalation_spacing_s, abs=0.011)


def test_critical_land_skips_the_escalation_spacing():
    def inputs(t):
        front = healthy_drone(battery_percent=5.0 if t >= 1.5 else 80.0)
        return healthy(estimator_degraded=t >= 1.0, front=front)
    trace, _ = run(inputs, 3.0)
    assert first_time(trace, HOLD) == pytest.approx(1.0, abs=1e-6)
    assert first_time(trace, LAND_BOTH) == pytest.approx(1.5, abs=0.011)


def test_non_critical_land_from_normal_flight_goes_through_a_hold_of_at_least_the_spacing():
    trace, _ = run(lambda t: healthy(front=healthy_drone(battery_percent=15.0 if t >= 1.0
                                                         else 80.0)), 5.0)
    steps = step_times(trace)
    assert [a for _, a in steps] == [HOLD, LAND_BOTH]
    assert steps[1][0] - steps[0][0] == pytest.approx(CFG.escalation_spacing_s, abs=0.011)


# ----------------------------------------------------------------------- partner (case 15)
def test_case15_stale_partner_holds_within_0_1_s_of_the_bound_and_recovers():
    def inputs(t):
        age = t - 1.0 if 1.0 <= t < 4.0 else 0.02  # front pose stops at 1 s, resumes at 4 s
        return healthy(partner_ages_s={'front_pose': age, 'rear_pose': 0.02})
    trace, sup = run(inputs, 6.0)
    bound = 1.0 + CFG.partner_timeout_s
    assert first_time(trace, HOLD) == pytest.approx(bound, abs=0.1)
    assert first_time(trace, HOLD) > bound
    assert all(a == NONE for t, a in trace if t >= 4.0 + CFG.recovery_s + 0.011)
    assert LAND_BOTH not in actions(trace)


def test_case15_future_stamp_beyond_50ms_is_unknown():
    trace, sup = run(lambda t: healthy(partner_ages_s={'front_pose': -0.06}), 0.5)
    assert actions(trace) == {HOLD}
    assert any('future' in r for r in sup.reasons)
    trace, _ = run(lambda t: healthy(partner_ages_s={'front_pose': -0.04}), 0.5)
    assert actions(trace) == {NONE}


def test_partner_never_received_acts_only_after_the_startup_grace():
    trace, _ = run(lambda t: healthy(partner_ages_s={'front_pose': None}), 7.0)
    assert first_time(trace, HOLD) == pytest.approx(CFG.startup_grace_s, abs=0.011)


def test_partner_stale_long_lands():
    trace, _ = run(lambda t: healthy(partner_ages_s={'front_pose': 2.0 + t}), 7.0)
    assert first_time(trace, LAND_BOTH) == pytest.approx(CFG.partner_land_after_s, abs=0.011)


def test_partner_disabled_gives_no_action():
    trace, _ = run(lambda t: healthy(partner_ages_s={'front_pose': -1.0, 'rear_pose': 9.0}), 7.0,
                   disabled('partner'))
    assert actions(trace) == {NONE}


# ---------------------------------------------------------------------- liveliness (17)
def test_case17_lost_node_holds_then_lands_2s_later_unless_back():
    name = CFG.required_nodes[1]

    def inputs(t):
        ages = {n: 0.5 for n in CFG.required_nodes}
        ages[name] = max(0.0, t - 1.0)  # last heartbeat at 1 s
        return healthy(heartbeat_ages_s=ages)
    trace, sup = run(inputs, 8.0)
    lost_at = 1.0 + CFG.heartbeat_timeout_s
    assert first_time(trace, HOLD) == pytest.approx(lost_at, abs=0.011)
    assert first_time(trace, LAND_BOTH) == pytest.approx(lost_at + CFG.node_lost_land_after_s,
                                                         abs=0.011)
    assert any(name in r for r in sup.reasons)


def test_node_back_before_the_land_clears_the_hold():
    name = CFG.required_nodes[0]

    def inputs(t):
        ages = {n: 0.5 for n in CFG.required_nodes}
        ages[name] = t - 1.0 if 1.0 <= t < 4.5 else 0.5
        return healthy(heartbeat_ages_s=ages)
    trace, _ = run(inputs, 8.0)
    assert actions(trace) == {NONE, HOLD}
    assert trace[-1][1] == NONE


def test_liveliness_disabled_gives_no_action():
    trace, _ = run(lambda t: healthy(heartbeat_ages_s={}), 8.0, disabled('liveliness'))
    assert actions(trace) == {NONE}


def test_case17_lost_writer_lease_holds_at_once_and_lands_2s_later_while_heartbeats_are_fresh():
    topic = CFG.liveliness_topics[1]
    crash = 1.0  # the lease of the rear command stream is reported lost at 1 s

    def inputs(t):
        return healthy(writers_lost=frozenset({topic}) if t >= crash else frozenset())
    trace, sup = run(inputs, 5.0)
    # the heartbeats are still fresh: only the lease says the node is gone (once it has stayed
    # lost for lease_confirm_s)
    acts = crash + CFG.lease_confirm_s
    assert first_time(trace, HOLD) == pytest.approx(acts, abs=0.011)
    assert first_time(trace, LAND_BOTH) == pytest.approx(acts + CFG.node_lost_land_after_s,
                                                         abs=0.011)
    assert any(topic in r for r in sup.reasons)


def test_a_lease_lost_for_less_than_the_confirmation_time_gives_no_action():
    topic = CFG.liveliness_topics[0]
    blip = (1.0, 1.0 + 0.5 * CFG.lease_confirm_s)

    def inputs(t):
        return healthy(writers_lost=frozenset({topic}) if blip[0] <= t < blip[1] else frozenset())
    trace, _ = run(inputs, 3.0)
    assert actions(trace) == {NONE}


def test_a_lost_lease_of_an_unwatched_topic_or_with_liveliness_disabled_gives_no_action():
    lost = frozenset({CFG.liveliness_topics[0]})
    trace, _ = run(lambda t: healthy(writers_lost=lost), 5.0, disabled('liveliness'))
    assert actions(trace) == {NONE}
    unwatched = dataclasses.replace(CFG, liveliness_topics=[CFG.liveliness_topics[1]])
    trace, _ = run(lambda t: healthy(writers_lost=lost), 5.0, unwatched)
    assert actions(trace) == {NONE}


# ------------------------------------------------------------------------ security (23)
@pytest.mark.parametrize('vehicle', ['front', 'rear'])
def test_case23_security_alarm_of_one_drone_holds_at_once_and_lands_both(vehicle):
    alarm = 'uncommanded takeoff: fly bit set, commanded landed (bits 0x00000001)'

    def inputs(t):
        return healthy(**{vehicle: healthy_drone(security_alarm=alarm if t >= 1.0 else None)})
    trace, sup = run(inputs, 2.0)
    assert first_time(trace, HOLD) == pytest.approx(1.0, abs=1e-6)
    assert first_time(trace, LAND_BOTH) == pytest.approx(1.0 + CFG.emergency_land_after_s,
                                                         abs=0.011)
    assert any(vehicle in r and '0x00000001' in r for r in sup.reasons)  # the bits are logged


def test_case23_security_disabled_gives_no_action():
    def inputs(t):
        return healthy(rear=healthy_drone(security_alarm='uncommanded land'))
    trace, _ = run(inputs, 2.0, disabled('security'))
    assert actions(trace) == {NONE}


# ------------------------------------------------------------------------ emergency (20)
@pytest.mark.parametrize('bit', EMERGENCY_BITS)
@pytest.mark.parametrize('vehicle', ['front', 'rear'])
def test_case20_emergency_of_one_drone_partner_holds_then_both_land_within_0_5s(bit, vehicle):
    def inputs(t):
        bits = frozenset({bit}) if t >= 1.0 else frozenset()
        return healthy(**{vehicle: healthy_drone(state_bits=bits)})
    trace, sup = run(inputs, 2.0)
    assert first_time(trace, HOLD) == pytest.approx(1.0, abs=1e-6)  # at the first step
    land = first_time(trace, LAND_BOTH)
    assert land is not None and land - 1.0 <= 0.5
    assert any(bit in r and vehicle in r for r in sup.reasons)  # logged with the state bits


def test_emergency_flight_state_is_an_emergency():
    trace, _ = run(lambda t: healthy(rear=healthy_drone(flight_state='emergency')), 1.0)
    assert first_time(trace, LAND_BOTH) <= 0.5


def test_emergency_disabled_gives_no_action():
    trace, _ = run(lambda t: healthy(front=healthy_drone(state_bits=frozenset(EMERGENCY_BITS))),
                   2.0, disabled('emergency'))
    assert actions(trace) == {NONE}


def test_unknown_state_bit_is_a_typed_error():
    with pytest.raises(SafetyInputError, match='unknown state bits'):
        DroneInputs(state_bits=frozenset({'bogus'}))


# --------------------------------------------------------------------------- battery (21)
def low_battery(percent: float, vehicle: str = 'rear'):
    return lambda t: healthy(**{vehicle: healthy_drone(
        battery_percent=percent if t >= 1.0 else 80.0)})


@pytest.mark.parametrize('percent', [15.0, 5.0])
def test_case21_battery_disabled_gives_no_action(percent):
    trace, _ = run(low_battery(percent), 5.0, disabled('battery'))
    assert actions(trace) == {NONE}


def test_case21_battery_warn_gives_a_coordinated_land():
    trace, sup = run(low_battery(15.0), 5.0)
    assert first_time(trace, HOLD) == pytest.approx(1.0, abs=1e-6)
    assert first_time(trace, LAND_BOTH) == pytest.approx(3.0, abs=0.011)
    assert any('rear 15 %' in r for r in sup.reasons)


def test_case21_battery_critical_lands_immediately():
    trace, _ = run(low_battery(5.0, 'front'), 2.0)
    assert first_time(trace, LAND_BOTH) == pytest.approx(1.0, abs=1e-6)
    assert HOLD not in actions(trace)


def test_battery_reading_that_rises_again_still_lands():
    """A LiPo's charge reading bounces around the threshold; the lowest value of the flight acts."""
    def inputs(t):
        pct = 80.0 if t < 1.0 else (19.0 if int(t / 0.3) % 2 else 21.0)
        return healthy(front=healthy_drone(battery_percent=pct))
    trace, _ = run(inputs, 5.0)
    hold = first_time(trace, HOLD)
    assert first_time(trace, LAND_BOTH) == pytest.approx(hold + CFG.escalation_spacing_s,
                                                         abs=0.011)


def test_unknown_battery_is_not_low():
    trace, _ = run(low_battery(math.nan), 3.0)
    assert actions(trace) == {NONE}


# ------------------------------------------------------------------------------- link (19)
def test_case19_degraded_link_holds_and_never_lands():
    trace, _ = run(lambda t: healthy(front=healthy_drone(link='degraded' if 1.0 <= t < 6.0
                                                         else 'ok')), 8.0)
    assert first_time(trace, HOLD) == pytest.approx(1.0, abs=1e-6)
    assert LAND_BOTH not in actions(trace)
    assert trace[-1][1] == NONE


def test_lost_link_holds_then_lands():
    trace, _ = run(lambda t: healthy(rear=healthy_drone(link='lost' if t >= 1.0 else 'ok')), 4.0)
    assert first_time(trace, HOLD) == pytest.approx(1.0, abs=1e-6)
    assert first_time(trace, LAND_BOTH) == pytest.approx(1.0 + CFG.link_lost_land_after_s,
                                                         abs=0.011)


def test_link_disabled_gives_no_action():
    trace, _ = run(lambda t: healthy(rear=healthy_drone(link='lost')), 4.0, disabled('link'))
    assert actions(trace) == {NONE}


# --------------------------------------------------------------------------- geofence (22)
def outside_box(start_s: float, back_s: float = math.inf):
    def inputs(t):
        x = 5.5 if start_s <= t < back_s else 4.0
        return healthy(front=healthy_drone(position_m=(x, 0.0, 1.0)))
    return inputs


def test_case22_geofence_holds_within_0_2s_and_lands_after_3s_outside():
    trace, sup = run(outside_box(1.0), 5.0)
    assert 1.0 <= first_time(trace, HOLD) <= 1.2
    assert first_time(trace, LAND_BOTH) == pytest.approx(1.0 + CFG.geofence_land_after_s,
                                                         abs=0.1)
    assert any('geofence: front' in r for r in sup.reasons)


def test_case22_geofence_back_inside_within_3s_does_not_land():
    trace, _ = run(outside_box(1.0, 3.5), 6.0)
    assert actions(trace) == {NONE, HOLD}
    assert trace[-1][1] == NONE


def test_geofence_disabled_gives_no_action():
    trace, _ = run(outside_box(1.0), 5.0, disabled('geofence'))
    assert actions(trace) == {NONE}


# ------------------------------------------------------------------------------- tilt (22)
def test_case22_measured_tilt_above_75deg_is_handled_as_an_emergency():
    trace, _ = run(lambda t: healthy(rear=healthy_drone(
        tilt_rad=math.radians(80.0) if t >= 1.0 else 0.05)), 2.0)
    assert first_time(trace, HOLD) == pytest.approx(1.0, abs=1e-6)
    assert first_time(trace, LAND_BOTH) - 1.0 <= 0.5


def test_case22_tilt_error_must_persist_0_5s():
    def error_for(duration_s):
        return lambda t: healthy(front=healthy_drone(
            tilt_error_rad=math.radians(25.0) if 1.0 <= t < 1.0 + duration_s else 0.01))
    short, _ = run(error_for(0.4), 3.0)
    assert actions(short) == {NONE}
    long, _ = run(error_for(5.0), 3.0)
    assert first_time(long, HOLD) == pytest.approx(1.0 + CFG.tilt_error_confirm_s, abs=0.011)
    assert first_time(long, LAND_BOTH) - first_time(long, HOLD) <= 0.5


def test_tilt_disabled_gives_no_action():
    trace, _ = run(lambda t: healthy(rear=healthy_drone(tilt_rad=math.radians(80.0),
                                                        tilt_error_rad=math.radians(30.0))),
                   2.0, disabled('tilt'))
    assert actions(trace) == {NONE}


# ------------------------------------------------------------------------- separation (14)
@pytest.mark.parametrize('distance', [1.2, 5.0])
def test_case14_separation_out_of_bounds_holds_then_lands(distance):
    trace, sup = run(lambda t: healthy(separation_m=distance if t >= 1.0 else 3.5), 3.0)
    assert first_time(trace, HOLD) == pytest.approx(1.0, abs=1e-6)
    assert first_time(trace, LAND_BOTH) == pytest.approx(1.0 + CFG.separation_land_after_s,
                                                         abs=0.011)
    assert any('separation' in r for r in sup.reasons)


def test_case14_separation_disabled_gives_no_action():
    trace, _ = run(lambda t: healthy(separation_m=1.0), 3.0, disabled('separation'))
    assert actions(trace) == {NONE}


def test_case14_separation_checker_flags_a_violating_run_and_passes_a_safe_one():
    """Negative control of the checker a sim scenario asserts with: it does report violations."""
    head_on = [3.5 - 0.05 * k for k in range(60)]  # front driven into the rear, no guard
    safe = [3.5 + 0.5 * math.sin(0.1 * k) for k in range(200)]
    bad = separation_violations(head_on, CFG)
    assert bad and head_on[bad[0]] < CFG.separation_min_m
    assert separation_violations(safe, CFG) == []
    assert separation_violations([math.nan], CFG) == [0]


# ------------------------------------------------------------------------- latch and reset
def test_land_latch_clears_once_both_drones_have_landed():
    def inputs(t):
        state = 'landed' if t >= 3.0 else 'flying'
        pct = 5.0
        return healthy(front=healthy_drone(flight_state=state, battery_percent=pct),
                       rear=healthy_drone(flight_state=state))
    trace, _ = run(inputs, 4.0)
    assert first_time(trace, LAND_BOTH) == 0.0
    assert all(a == NONE for t, a in trace if t >= 3.0)


def test_reset_is_refused_while_airborne():
    sup = SafetySupervisor(CFG)
    sup.update(T0, healthy(front=healthy_drone(battery_percent=5.0)))
    assert sup.action == LAND_BOTH
    assert not sup.reset(healthy())
    landed = healthy_drone(flight_state='landed')
    assert sup.reset(healthy(front=landed, rear=landed))
    assert sup.action == NONE


def test_every_transition_is_logged_once_with_its_reasons():
    sup = SafetySupervisor(CFG)
    transitions = []
    for k in range(300):
        t = k * DT
        d = sup.update(T0 + t, lost_target(1.0)(t))
        transitions += [e for e in d.events if '->' in e]
    assert transitions == ['none -> hold: estimator: DEGRADED']


def test_non_finite_time_is_a_typed_error():
    with pytest.raises(SafetyInputError):
        SafetySupervisor(CFG).update(math.nan, healthy())


# ----------------------------------------------------------------------------------- config
@pytest.mark.parametrize('changes, key', [
    ({'battery_critical_percent': 30.0}, 'battery_critical_percent'),
    ({'separation_max_m': 1.0}, 'separation_max_m'),
    ({'geofence_min_m': [0.0, 0.0]}, 'geofence_min_m'),
    ({'geofence_max_m': [5.0, -6.0, 3.0]}, 'geofence_max_m'),
    ({'required_nodes': ['']}, 'required_nodes'),
])
def test_bad_config_names_the_key(changes, key):
    with pytest.raises(ConfigError, match=key):
        dataclasses.replace(CFG, **changes)


def test_packaged_config_builds():
    from collab_uav_common.config import config_path, load_yaml
    from collab_uav_common.params import build_config
    section = load_yaml(config_path('safety_supervisor'))['/**/safety_supervisor']
    values = {k: v for k, v in section['ros__parameters'].items()
              if k in {f.name for f in dataclasses.fields(SafetyConfig)}}
    assert build_config(SafetyConfig, values, 'safety_supervisor.yaml') == CFG


# ---------------------------------------------------------------- formation take-off (issue 18)
from collab_uav_control.safety import FormationFlight  # noqa: E402

LANDED = {'front': 'landed', 'rear': 'landed'}


def fly_takeoff(states_at: Callable[[float], dict], duration_s: float,
                timeout_s: float = CFG.takeoff_timeout_s):
    """Command a formation take-off at T0, then update every 10 ms; [(t − T0, action)], it."""
    formation = FormationFlight(timeout_s)
    first = formation.takeoff(T0, states_at(0.0))
    trace = [(0.0, first.action)]
    for k in range(1, int(round(duration_s / DT)) + 1):
        t = k * DT
        trace.append((t, formation.update(T0 + t, states_at(t)).action))
    return trace, formation


def climbing(front_up_s: float | None, rear_up_s: float | None):
    """Both drones taking off from 0.1 s, each hovering from its time (None: never)."""
    def states(t: float) -> dict:
        def one(up_s):
            if t < 0.1:
                return 'landed'
            return 'hovering' if up_s is not None and t >= up_s else 'taking_off'
        return {'front': one(front_up_s), 'rear': one(rear_up_s)}
    return states


def test_formation_takeoff_commands_both_drones_at_once_and_only_once():
    trace, formation = fly_takeoff(climbing(2.0, 2.3), 5.0)
    assert trace[0] == (0.0, 'takeoff')
    assert [a for _, a in trace[1:]] == ['none'] * (len(trace) - 1)
    assert formation.phase == 'airborne'


def test_formation_takeoff_is_refused_unless_both_drones_are_landed():
    for states in ({'front': 'landed', 'rear': None}, {'front': 'landed', 'rear': 'emergency'},
                   {'front': 'hovering', 'rear': 'landed'}):
        formation = FormationFlight(CFG.takeoff_timeout_s)
        command = formation.takeoff(T0, states)
        assert command.action == 'none' and 'refused' in command.reason, states
        assert formation.phase == 'idle'
    formation = FormationFlight(CFG.takeoff_timeout_s)
    blocked = formation.takeoff(T0, LANDED, blocked='safety action land_both')
    assert blocked.action == 'none' and 'land_both' in blocked.reason


def test_a_second_takeoff_during_the_takeoff_commands_nothing():
    formation = FormationFlight(CFG.takeoff_timeout_s)
    assert formation.takeoff(T0, LANDED).action == 'takeoff'
    assert formation.takeoff(T0 + 0.5, LANDED).action == 'none'


def test_a_drone_not_airborne_within_the_bound_lands_both_at_the_bound():
    trace, formation = fly_takeoff(climbing(2.0, None), 12.0)
    lands = [t for t, a in trace if a == 'land']
    assert len(lands) == 1
    assert lands[0] == pytest.approx(CFG.takeoff_timeout_s, abs=DT + 1e-9)
    assert formation.phase == 'landing'


def test_the_bound_is_the_configured_one():
    trace, _ = fly_takeoff(climbing(None, 1.0), 5.0, timeout_s=3.0)
    assert first_time(trace, 'land') == pytest.approx(3.0, abs=DT + 1e-9)
    # and a formation up just inside the bound is not landed
    trace, formation = fly_takeoff(climbing(2.9, 2.95), 5.0, timeout_s=3.0)
    assert 'land' not in actions(trace) and formation.phase == 'airborne'


def test_an_emergency_during_the_takeoff_lands_both_at_once():
    def states(t: float) -> dict:
        return {'front': 'taking_off' if t < 1.0 else 'emergency', 'rear': 'taking_off'}
    trace, _ = fly_takeoff(lambda t: LANDED if t == 0.0 else states(t), 3.0)
    assert first_time(trace, 'land') == pytest.approx(1.0, abs=DT + 1e-9)


def test_formation_land_lands_both_from_any_phase_and_ends_when_both_are_landed():
    for phase_states in (LANDED, {'front': 'taking_off', 'rear': 'taking_off'}):
        formation = FormationFlight(CFG.takeoff_timeout_s)
        formation.takeoff(T0, LANDED)
        formation.update(T0 + 0.5, phase_states)
        assert formation.land(T0 + 1.0, phase_states).action == 'land'
        assert formation.phase == 'landing'
        formation.update(T0 + 1.1, {'front': 'landed', 'rear': 'landing'})
        assert formation.phase == 'landing'  # one still in the air
        formation.update(T0 + 1.2, LANDED)
        assert formation.phase == 'idle'
        # no take-off check is left behind by the landing: nothing is commanded later
        assert formation.update(T0 + 60.0, LANDED).action == 'none'


def test_the_takeoff_bound_must_be_positive():
    for bad in (0.0, -1.0, math.nan):
        with pytest.raises(ConfigError):
            FormationFlight(bad)


def test_takeoff_is_blocked_by_land_both_by_any_active_condition_and_by_unheard_inputs():
    from collab_uav_control.safety import takeoff_blocker
    assert takeoff_blocker(NONE, (), []) is None
    assert 'land_both' in takeoff_blocker(LAND_BOTH, (), [])
    assert 'link: rear lost' in takeoff_blocker(HOLD, ('link: rear lost',), [])
    # an active condition on the ground (the supervisor commands nothing there) blocks too
    assert 'battery' in takeoff_blocker(NONE, ('battery: front 5 %',), [])
    assert '/rear/rear_controller' in takeoff_blocker(NONE, (), ['/rear/rear_controller'])
