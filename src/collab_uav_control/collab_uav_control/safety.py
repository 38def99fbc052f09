"""The formation's safety supervisor: one pure state machine, one coordinated action.

Two UAVs carry one rigid load, so a fault of either vehicle is a fault of the formation: the
supervisor gathers the health of every input and decides ONE action for both UAVs,

- ``none``: fly normally;
- ``hold``: the front UAV stops following the operator and holds its position, the rear UAV keeps
  its relative reference (so the formation stands still); the front is told "partner degraded";
- ``land_both``: both UAVs land together (the node sends both ``land`` messages in one callback).

It is tested as PX4 tests its failsafe state machine (``failsafe_test.cpp``): a fake clock, steps
of 10 ms, the action asserted at each step. No rclpy here: :mod:`safety_supervisor_node` converts
messages into :class:`SafetyInputs` and calls :meth:`SafetySupervisor.update` on a steady clock.

Checks (each can be disabled; docs/safety.md has the table with the reliability cases):

=============  ==========================================  =============================  ========
check          condition                                   reaction                       critical
=============  ==========================================  =============================  ========
estimator      relative estimator DEGRADED (or silent)     hold; land after T_lost        no
partner        a partner stream older than 1 s or stamped  hold; land after               no
               more than 50 ms in the future               ``partner_land_after_s``
liveliness     a required node's heartbeat (diagnostics)   hold; land after 2 s           no
               older than ``heartbeat_timeout_s``, or the
               DDS liveliness lease of a watched command
               stream lost (its process is gone)
battery        below 20 % (warn) / below 10 % (critical)   land (via hold) / land now     no / yes
emergency      emergency, cut-out, angles-out-of-range or  hold, land 0.3 s later         yes
               motor-fault bit (or flight state
               ``emergency``) on either drone
link           bridge link degraded / lost                 hold / hold, land after 2 s    no
separation     centre distance < d_min or > d_max          hold; land after 1 s           yes
geofence       a UAV outside the room box                  hold; land after 3 s outside   no
tilt           measured tilt > 75 deg, or tilt error       as emergency                   yes
               > 20 deg for 0.5 s
security       the bridge's SECURITY alarm: a drone state  as emergency                   yes
               change nobody commanded (case 23)
=============  ==========================================  =============================  ========

Escalation: a hold is never delayed. An acting condition clears only after ``recovery_s`` of
health (hysteresis: a flapping input keeps its onset, so it still reaches its land timer). A land step comes at least ``escalation_spacing_s`` (2 s)
after the previous step (a non-critical land request with the formation flying normally first
holds), except for critical conditions, which land at once. ``land_both`` latches until both
drones report ``landed`` (then the formation is disarmed and the latch clears) or
:meth:`SafetySupervisor.reset` is called with both drones on the ground. While neither drone is
airborne the supervisor reports faults but commands nothing (like an autopilot's failsafes, which
only act when armed).

All times are seconds on the supervisor's steady clock; ages are ``now − sample time`` in seconds
(negative: the sample is stamped in the future); positions are metres in ``map`` (ENU).
"""
from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field

from collab_uav_common.errors import ConfigError
from collab_uav_common.params import param

NONE = 'none'
HOLD = 'hold'
LAND_BOTH = 'land_both'
ACTIONS = (NONE, HOLD, LAND_BOTH)
_RANK = {NONE: 0, HOLD: 1, LAND_BOTH: 2}

#: Navdata state bits that make a drone an emergency (case 20): AR.Drone state mask names.
EMERGENCY_BITS = ('emergency', 'cutout', 'angles_out_of_range', 'motors_fault')
#: Flight states (vehicle interface ``flight_state``) in which a drone is in the air.
AIRBORNE_STATES = frozenset({'taking_off', 'hovering', 'flying', 'landing'})
LINK_STATES = ('ok', 'degraded', 'lost', 'unknown')
VEHICLES = ('front', 'rear')

CHECKS = ('estimator', 'partner', 'liveliness', 'battery', 'emergency', 'link', 'separation',
          'geofence', 'tilt', 'security')


class SafetyInputError(ValueError):
    """A malformed input (not merely an unhealthy one: that is a fault the supervisor handles)."""


@dataclass(frozen=True)
class SafetyConfig:
    """Thresholds of the safety supervisor (config/safety_supervisor.yaml). Seconds, metres, %."""

    # --- which checks act (a disabled check never changes the action: the negative controls)
    estimator_enabled: bool = param(True, 'act on the relative estimator health (camera mode)')
    partner_enabled: bool = param(True, 'act on stale or future-stamped partner data')
    liveliness_enabled: bool = param(True, 'act on missing heartbeats of required nodes')
    battery_enabled: bool = param(True, 'act on low battery of either drone')
    emergency_enabled: bool = param(True, 'act on emergency / cut-out / angle / motor bits')
    security_enabled: bool = param(True, 'act on a bridge SECURITY alarm (a drone state change '
                                   'nobody commanded, case 23)')
    link_enabled: bool = param(True, 'act on a degraded or lost drone link')
    separation_enabled: bool = param(True, 'act on an unsafe separation between the UAVs')
    geofence_enabled: bool = param(True, 'act on a UAV outside the room box')
    tilt_enabled: bool = param(True, 'act on excessive measured tilt or tilt error')
    # --- timing
    startup_grace_s: float = param(5.0, 'inputs never received count as missing only after this '
                                   'long since the first update', unit='s', low=0.0, high=120.0)
    recovery_s: float = param(0.5, 'an acting condition must stay healthy this long before it '
                              'clears (hysteresis: a flapping input keeps its escalation timer)',
                              unit='s', low=0.0, high=60.0)
    escalation_spacing_s: float = param(2.0, 'least time between two escalation steps, except '
                                        'a land on a critical condition', unit='s', low=0.0,
                                        high=60.0)
    # --- estimator (cases 10, 11, 12)
    estimator_land_after_s: float = param(5.0, 'T_lost: DEGRADED this long gives a coordinated '
                                          'land', unit='s', low=0.0, high=600.0)
    estimator_timeout_s: float = param(3.0, 'estimator diagnostics older than this count as '
                                       'DEGRADED', unit='s', low=0.05, high=60.0)
    # --- partner freshness (case 15)
    partner_timeout_s: float = param(1.0, 'partner data older than this is unknown', unit='s',
                                     low=0.01, high=60.0)
    future_tolerance_s: float = param(0.05, 'partner data stamped further in the future than '
                                      'this is unknown', unit='s', low=0.0, high=10.0)
    partner_land_after_s: float = param(5.0, 'partner data unknown this long gives a land',
                                        unit='s', low=0.0, high=600.0)
    # --- liveliness (case 17)
    required_nodes: list[str] = param(
        ['/front/front_autopilot', '/rear/rear_controller'],
        'diagnostic status-name prefixes of the nodes that must be alive')
    heartbeat_timeout_s: float = param(2.5, 'a required node silent this long is lost (its '
                                       'diagnostics period is 1 s)', unit='s', low=0.05,
                                       high=60.0)
    liveliness_topics: list[str] = param(
        ['/front/cmd_vel', '/rear/cmd_vel'],
        'command streams whose DDS liveliness lease is watched: every writer lost = its node '
        'crashed (reacts in about one 0.25 s lease, not a heartbeat timeout)')
    lease_confirm_s: float = param(0.05, 'a lost liveliness lease must stay lost this long before '
                                   'it acts (a starved writer can miss a lease briefly)',
                                   unit='s', low=0.0, high=5.0)
    node_lost_land_after_s: float = param(2.0, 'a required node lost this long gives a land',
                                          unit='s', low=0.0, high=600.0)
    # --- battery (case 21)
    battery_warn_percent: float = param(20.0, 'below this: coordinated land', unit='%',
                                        low=0.0, high=100.0)
    battery_critical_percent: float = param(10.0, 'below this: immediate land', unit='%',
                                            low=0.0, high=100.0)
    # --- emergency (case 20, and tilt of case 22)
    emergency_land_after_s: float = param(0.3, 'the partner holds this long, then both land '
                                          '(case 20: within 0.5 s)', unit='s', low=0.0,
                                          high=0.5)
    # --- link (case 19)
    link_lost_land_after_s: float = param(2.0, 'a link lost this long gives a land', unit='s',
                                          low=0.0, high=600.0)
    # --- separation (case 14)
    separation_min_m: float = param(1.5, 'd_min: least safe distance between the UAV centres',
                                    unit='m', low=0.0, high=50.0)
    separation_max_m: float = param(4.5, 'load length + slack: largest distance that does not '
                                    'over-stretch the rigid load', unit='m', low=0.0, high=100.0)
    separation_land_after_s: float = param(1.0, 'separation out of bounds this long gives a land',
                                           unit='s', low=0.0, high=60.0)
    # --- geofence (case 22)
    geofence_min_m: list[float] = param([-5.0, -5.0, -0.5], 'room box lower corner (x, y, z) in '
                                        'map', unit='m', low=-1000.0, high=1000.0)
    geofence_max_m: list[float] = param([5.0, 5.0, 3.0], 'room box upper corner (x, y, z) in '
                                        'map', unit='m', low=-1000.0, high=1000.0)
    geofence_land_after_s: float = param(3.0, 'outside the box this long gives a land',
                                         unit='s', low=0.0, high=600.0)
    # --- tilt (case 22)
    tilt_max_deg: float = param(75.0, 'measured tilt above this is an emergency', unit='deg',
                                low=1.0, high=180.0)
    tilt_error_max_deg: float = param(20.0, 'tilt error above this ...', unit='deg', low=0.1,
                                      high=180.0)
    tilt_error_confirm_s: float = param(0.5, '... for this long is an emergency', unit='s',
                                        low=0.0, high=10.0)
    # --- formation take-off
    takeoff_timeout_s: float = param(8.0, 'after a formation take-off both drones must report '
                                     'hovering or flying within this long, else both land',
                                     unit='s', low=0.5, high=60.0)

    def __post_init__(self) -> None:
        if self.battery_critical_percent > self.battery_warn_percent:
            raise ConfigError(f'{self.battery_critical_percent} % is above battery_warn_percent '
                              f'{self.battery_warn_percent} %', key='battery_critical_percent')
        if self.separation_max_m <= self.separation_min_m:
            raise ConfigError(f'{self.separation_max_m} m must exceed separation_min_m '
                              f'{self.separation_min_m} m', key='separation_max_m')
        for key in ('geofence_min_m', 'geofence_max_m'):
            if len(getattr(self, key)) != 3:
                raise ConfigError('needs 3 values (x, y, z)', key=key)
        if any(lo >= hi for lo, hi in zip(self.geofence_min_m, self.geofence_max_m)):
            raise ConfigError(f'{list(self.geofence_max_m)} must exceed geofence_min_m '
                              f'{list(self.geofence_min_m)} on every axis', key='geofence_max_m')
        if any(not name for name in self.required_nodes):
            raise ConfigError('an empty name would match every node', key='required_nodes')


@dataclass(frozen=True)
class DroneInputs:
    """What the supervisor knows about one drone at ``now``.

    flight_state: the vehicle interface's flight state (landed, taking_off, hovering, flying,
    landing, emergency), None if never received; battery_percent: charge in % (0–100), None if
    unknown; state_bits: which of :data:`EMERGENCY_BITS` are set; link: 'ok', 'degraded', 'lost' or
    'unknown' (no bridge, e.g. in simulation); position_m: centre position (x, y, z) in ``map``
    [m] and position_age_s its age [s], None if unknown; tilt_rad: measured tilt (angle between the
    body z axis and the world z axis) [rad]; tilt_error_rad: |commanded − measured| roll/pitch
    tilt [rad]; None when unknown; security_alarm: the bridge's SECURITY alarm (an uncommanded
    state change: what it saw, with the state bits), None when there is none.
    """

    flight_state: str | None = None
    battery_percent: float | None = None
    state_bits: frozenset[str] = frozenset()
    link: str = 'unknown'
    position_m: tuple[float, float, float] | None = None
    position_age_s: float | None = None
    tilt_rad: float | None = None
    tilt_error_rad: float | None = None
    security_alarm: str | None = None

    def __post_init__(self) -> None:
        if self.link not in LINK_STATES:
            raise SafetyInputError(f'link must be one of {LINK_STATES}, got {self.link!r}')
        unknown = set(self.state_bits) - set(EMERGENCY_BITS)
        if unknown:
            raise SafetyInputError(f'unknown state bits {sorted(unknown)} (known: '
                                   f'{EMERGENCY_BITS})')
        if self.position_m is not None and len(self.position_m) != 3:
            raise SafetyInputError('position_m needs 3 values (x, y, z)')


@dataclass(frozen=True)
class SafetyInputs:
    """Everything the supervisor looks at, at one instant.

    estimator_degraded: the relative estimator's DEGRADED flag (None: never heard);
    estimator_age_s: age of its last diagnostics [s]; estimator_ever_ok: whether it has ever
    reported a healthy estimate (False: it is still waiting for its first camera fix, which the
    startup grace covers like an input never received; None: unknown, taken as True); partner_ages_s: age [s] of each partner
    stream by name (None: never received; negative: stamped in the future);
    heartbeat_ages_s: age [s] of the last heartbeat of each required node by its configured name;
    writers_lost: the watched command streams (``liveliness_topics``) whose writers were alive
    and have all lost their liveliness lease;
    separation_m: 3-D distance between the UAV centres [m] and separation_age_s its age [s].
    """

    front: DroneInputs = DroneInputs()
    rear: DroneInputs = DroneInputs()
    estimator_degraded: bool | None = None
    estimator_age_s: float | None = None
    estimator_ever_ok: bool | None = None
    partner_ages_s: Mapping[str, float | None] = field(default_factory=dict)
    heartbeat_ages_s: Mapping[str, float | None] = field(default_factory=dict)
    writers_lost: frozenset[str] = frozenset()
    separation_m: float | None = None
    separation_age_s: float | None = None

    def drone(self, name: str) -> DroneInputs:
        return self.front if name == 'front' else self.rear


@dataclass(frozen=True)
class Decision:
    """The supervisor's answer at one instant.

    action: one of :data:`ACTIONS`; reasons: the active conditions that justify it (empty with
    ``none``); events: what changed at this update (conditions raised or cleared, transitions),
    for the log.
    """

    action: str
    reasons: tuple[str, ...] = ()
    events: tuple[str, ...] = ()


@dataclass(frozen=True)
class _Condition:
    """One unhealthy condition seen at this update.

    key: stable identity (its onset time is tracked under it); reason: text for the log;
    confirm_s: it must persist this long before it acts; land_after_s: after acting this long it
    asks for a land (None: hold only; 0: land at once); critical: its land skips the spacing.
    """

    key: str
    check: str
    reason: str
    land_after_s: float | None
    critical: bool = False
    confirm_s: float = 0.0
    hold: bool = True


class SafetySupervisor:
    """Pure safety state machine: :meth:`update` ``(now, inputs)`` → :class:`Decision`.

    Call it periodically (the node does at 50 Hz on a steady clock) with non-decreasing ``now``
    [s]. A time step backwards is treated as no time passing (the onsets are kept).
    """

    def __init__(self, config: SafetyConfig | None = None):
        self.config = config or SafetyConfig()
        self.action = NONE
        self.reasons: tuple[str, ...] = ()
        self._start_s: float | None = None
        self._now_s = 0.0
        self._onsets: dict[str, float] = {}
        self._healthy_since: dict[str, float] = {}
        self._battery_low: dict[str, float] = {}  # lowest charge [%] seen while armed
        self._active: dict[str, _Condition] = {}
        self._last_step_s: float | None = None
        self.transitions = 0
        self.last_transition: str = ''

    # ------------------------------------------------------------------ public
    def update(self, now_s: float, inputs: SafetyInputs) -> Decision:
        """Evaluate every enabled check at ``now_s`` [s, steady clock] and decide the action."""
        if not math.isfinite(now_s):
            raise SafetyInputError(f'now_s must be finite, got {now_s}')
        if self._start_s is None:
            self._start_s = now_s
        now_s = max(now_s, self._now_s)
        self._now_s = now_s
        events: list[str] = []
        airborne = self._armed(inputs)
        if not airborne:
            self._battery_low.clear()  # a new flight (or a fresh battery) starts over
        seen = {c.key: c for c in self._conditions(now_s, inputs)}
        for key in list(self._onsets):
            if key in seen:
                self._healthy_since.pop(key, None)
                continue
            if key in self._active:
                # Hysteresis: an acting condition clears only after recovery_s of health, and
                # keeps its onset meanwhile, so a flapping input still reaches its land timer.
                healthy_since = self._healthy_since.setdefault(key, now_s)
                if now_s - healthy_since < self.config.recovery_s - 1e-9:
                    seen[key] = self._active[key]
                    continue
                events.append(f'cleared: {self._active.pop(key).reason}')
            del self._onsets[key]
            self._healthy_since.pop(key, None)
        acting: list[_Condition] = []
        hold_wanted = False
        land_wanted = False
        critical_land = False
        for key, cond in seen.items():
            onset = self._onsets.setdefault(key, now_s)
            since = now_s - onset - cond.confirm_s
            if since < -1e-9:
                continue  # not confirmed yet (e.g. tilt error must persist 0.5 s)
            if key not in self._active:
                events.append(f'raised: {cond.reason}')
            self._active[key] = cond
            acting.append(cond)
            hold_wanted = hold_wanted or cond.hold
            if cond.land_after_s is not None and since >= cond.land_after_s - 1e-9:
                land_wanted = True
                critical_land = critical_land or cond.critical

        previous = self.action
        if not airborne:
            action = NONE
        elif previous == LAND_BOTH:
            action = LAND_BOTH
        elif land_wanted and (critical_land or self._spacing_ok(now_s)) and previous == HOLD:
            action = LAND_BOTH
        elif land_wanted and critical_land:
            action = LAND_BOTH
        elif land_wanted or hold_wanted:
            action = HOLD
        else:
            action = NONE
        reasons = tuple(sorted(c.reason for c in acting))
        if action != previous:
            if _RANK[action] > _RANK[previous]:
                self._last_step_s = now_s
            why = ', '.join(reasons) if reasons else ('no drone airborne' if not airborne
                                                      else 'all checks healthy')
            text = f'{previous} -> {action}: {why}'
            events.append(text)
            self.transitions += 1
            self.last_transition = text
        self.action = action
        self.reasons = reasons
        return Decision(action, reasons if action != NONE else (), tuple(events))

    def reset(self, inputs: SafetyInputs) -> bool:
        """Clear a latched ``land_both`` (operator command); only with both drones on the ground.

        Returns True when the latch was cleared (or there was none).
        """
        if self.action != LAND_BOTH:
            return True
        if self._armed(inputs):
            return False
        self.action = NONE
        return True

    def status(self) -> dict[str, object]:
        """Per-check state for diagnostics: the reasons of the acting conditions of each check."""
        out: dict[str, object] = {'action': self.action, 'transitions': self.transitions,
                                  'last_transition': self.last_transition}
        for check in CHECKS:
            enabled = getattr(self.config, f'{check}_enabled')
            reasons = [c.reason for c in self._active.values() if c.check == check]
            out[check] = ('disabled' if not enabled else '; '.join(sorted(reasons)) or 'ok')
        return out

    # ------------------------------------------------------------------ internals
    def _spacing_ok(self, now_s: float) -> bool:
        last = self._last_step_s
        return last is None or now_s - last >= self.config.escalation_spacing_s - 1e-9

    def _in_grace(self, now_s: float) -> bool:
        return now_s - (self._start_s or now_s) < self.config.startup_grace_s

    @staticmethod
    def _armed(inputs: SafetyInputs) -> bool:
        """True while a drone may be in the air: airborne, in emergency, or state unknown."""
        states = [inputs.front.flight_state, inputs.rear.flight_state]
        return any(s is None or s in AIRBORNE_STATES or s == 'emergency' for s in states)

    def _conditions(self, now_s: float, inputs: SafetyInputs) -> list[_Condition]:
        c = self.config
        out: list[_Condition] = []
        grace = self._in_grace(now_s)
        if c.estimator_enabled:
            out += self._estimator(inputs, grace)
        if c.partner_enabled:
            out += self._partner(inputs, grace)
        if c.liveliness_enabled:
            out += self._liveliness(inputs, grace)
        for name in VEHICLES:
            drone = inputs.drone(name)
            if c.battery_enabled:
                out += self._battery(name, drone)
            if c.emergency_enabled:
                out += self._emergency(name, drone)
            if c.security_enabled and drone.security_alarm:
                # Someone else commands this drone (case 23): the partner holds at once and both
                # land, as for an emergency; the carried load makes one drone's fate both's.
                out.append(_Condition(f'security:{name}', 'security',
                                      f'security: {name} {drone.security_alarm}',
                                      c.emergency_land_after_s, critical=True))
            if c.link_enabled:
                out += self._link(name, drone)
            if c.geofence_enabled:
                out += self._geofence(name, drone)
            if c.tilt_enabled:
                out += self._tilt(name, drone)
        if c.separation_enabled:
            out += self._separation(inputs)
        return out

    def _estimator(self, inputs: SafetyInputs, grace: bool) -> list[_Condition]:
        c = self.config
        age = inputs.estimator_age_s
        if inputs.estimator_degraded is None or age is None:
            if grace:
                return []
            reason = 'estimator: no diagnostics'
        elif age > c.estimator_timeout_s:
            reason = f'estimator: diagnostics {age:.2f} s old'
        elif inputs.estimator_degraded and inputs.estimator_ever_ok is False:
            if grace:
                return []  # not lost: it has not found the target yet
            reason = 'estimator: no camera fix yet'
        elif inputs.estimator_degraded:
            reason = 'estimator: DEGRADED'
        else:
            return []
        return [_Condition('estimator', 'estimator', reason, c.estimator_land_after_s)]

    def _partner(self, inputs: SafetyInputs, grace: bool) -> list[_Condition]:
        c = self.config
        out = []
        for name, age in sorted(inputs.partner_ages_s.items()):
            if age is None:
                if grace:
                    continue
                reason = f'partner: {name} never received'
            elif not math.isfinite(age):
                reason = f'partner: {name} has an invalid stamp'
            elif age < -c.future_tolerance_s:
                reason = f'partner: {name} stamped {-age:.3f} s in the future'
            elif age > c.partner_timeout_s:
                reason = f'partner: {name} {age:.2f} s old'
            else:
                continue
            out.append(_Condition(f'partner:{name}', 'partner', reason, c.partner_land_after_s))
        return out

    def _liveliness(self, inputs: SafetyInputs, grace: bool) -> list[_Condition]:
        c = self.config
        out = []
        for name in c.required_nodes:
            age = inputs.heartbeat_ages_s.get(name)
            if age is None:
                if grace:
                    continue
                reason = f'liveliness: {name} never heard'
            elif age > c.heartbeat_timeout_s:
                reason = f'liveliness: {name} silent for {age:.2f} s'
            else:
                continue
            out.append(_Condition(f'liveliness:{name}', 'liveliness', reason,
                                  c.node_lost_land_after_s))
        for topic in c.liveliness_topics:
            if topic in inputs.writers_lost:
                out.append(_Condition(f'liveliness:{topic}', 'liveliness',
                                      f'liveliness: the writer of {topic} lost its lease '
                                      f'(its process is gone)', c.node_lost_land_after_s,
                                      confirm_s=c.lease_confirm_s))
        return out

    def _battery(self, name: str, drone: DroneInputs) -> list[_Condition]:
        c = self.config
        pct = drone.battery_percent
        if pct is None or not math.isfinite(pct):
            return []  # unknown charge: no action (a stale sensor is not a low battery)
        # A LiPo's reading rises again when the load drops: act on the lowest charge of the flight.
        pct = min(pct, self._battery_low.get(name, math.inf))
        self._battery_low[name] = pct
        if pct < c.battery_critical_percent:
            return [_Condition(f'battery_critical:{name}', 'battery',
                               f'battery: {name} {pct:.0f} % below critical '
                               f'{c.battery_critical_percent:.0f} %', 0.0, critical=True)]
        if pct < c.battery_warn_percent:
            return [_Condition(f'battery_warn:{name}', 'battery',
                               f'battery: {name} {pct:.0f} % below '
                               f'{c.battery_warn_percent:.0f} %', 0.0)]
        return []

    def _emergency(self, name: str, drone: DroneInputs) -> list[_Condition]:
        bits = sorted(drone.state_bits)
        if drone.flight_state == 'emergency' and 'emergency' not in bits:
            bits = ['emergency'] + bits
        if not bits:
            return []
        return [_Condition(f'emergency:{name}', 'emergency',
                           f'emergency: {name} state bits {"+".join(bits)}',
                           self.config.emergency_land_after_s, critical=True)]

    def _link(self, name: str, drone: DroneInputs) -> list[_Condition]:
        if drone.link == 'lost':
            return [_Condition(f'link_lost:{name}', 'link', f'link: {name} lost',
                               self.config.link_lost_land_after_s)]
        if drone.link == 'degraded':
            return [_Condition(f'link_degraded:{name}', 'link', f'link: {name} degraded', None)]
        return []

    def _geofence(self, name: str, drone: DroneInputs) -> list[_Condition]:
        c = self.config
        p, age = drone.position_m, drone.position_age_s
        if p is None or age is None or age > c.partner_timeout_s or age < -c.future_tolerance_s:
            return []  # an unknown position is the partner check's business
        if not all(math.isfinite(v) for v in p):
            return []
        outside = [axis for axis, v, lo, hi in zip('xyz', p, c.geofence_min_m, c.geofence_max_m)
                   if not lo <= v <= hi]
        if not outside:
            return []
        where = ', '.join(f'{a}={p["xyz".index(a)]:.2f}' for a in outside)
        return [_Condition(f'geofence:{name}', 'geofence',
                           f'geofence: {name} outside the room box ({where} m)',
                           c.geofence_land_after_s)]

    def _tilt(self, name: str, drone: DroneInputs) -> list[_Condition]:
        c = self.config
        out = []
        if drone.tilt_rad is not None and math.isfinite(drone.tilt_rad) and \
                math.degrees(drone.tilt_rad) > c.tilt_max_deg:
            out.append(_Condition(f'tilt:{name}', 'tilt',
                                  f'tilt: {name} tilted {math.degrees(drone.tilt_rad):.0f} deg '
                                  f'> {c.tilt_max_deg:.0f} deg', c.emergency_land_after_s,
                                  critical=True))
        err = drone.tilt_error_rad
        if err is not None and math.isfinite(err) and math.degrees(err) > c.tilt_error_max_deg:
            out.append(_Condition(f'tilt_error:{name}', 'tilt',
                                  f'tilt: {name} tilt error {math.degrees(err):.0f} deg > '
                                  f'{c.tilt_error_max_deg:.0f} deg for '
                                  f'{c.tilt_error_confirm_s:.1f} s', c.emergency_land_after_s,
                                  critical=True, confirm_s=c.tilt_error_confirm_s))
        return out

    def _separation(self, inputs: SafetyInputs) -> list[_Condition]:
        c = self.config
        d, age = inputs.separation_m, inputs.separation_age_s
        if d is None or age is None or not math.isfinite(d) or age > c.partner_timeout_s:
            return []
        if d < c.separation_min_m:
            reason = f'separation: {d:.2f} m below d_min {c.separation_min_m:.2f} m'
        elif d > c.separation_max_m:
            reason = f'separation: {d:.2f} m above {c.separation_max_m:.2f} m (load stretched)'
        else:
            return []
        return [_Condition('separation', 'separation', reason, c.separation_land_after_s,
                           critical=True)]


def separation_violations(distances_m: list[float], config: SafetyConfig) -> list[int]:
    """Indices of the samples whose UAV separation [m] is outside [d_min, d_max] (case 14 checker).

    Pure and independent of the supervisor's timing, so a simulation scenario can assert "always"
    over a run and a negative control can show that it flags a violating run.
    """
    return [i for i, d in enumerate(distances_m)
            if not (math.isfinite(d) and config.separation_min_m <= d <= config.separation_max_m)]


#: Flight states in which a drone has finished its take-off.
UP_STATES = frozenset({'hovering', 'flying'})
#: Phases of :class:`FormationFlight`.
FORMATION_PHASES = ('idle', 'taking_off', 'airborne', 'landing')


@dataclass(frozen=True)
class FormationCommand:
    """What :class:`FormationFlight` asks the node to send: ``takeoff`` or ``land`` to BOTH
    drones in one callback, or ``none``; ``reason`` says why (for the log)."""

    action: str
    reason: str = ''


def takeoff_blocker(action: str, reasons: tuple[str, ...], unheard: list[str]) -> str | None:
    """Why a formation take-off must not start now (None: it may), from the supervisor's
    action, its active conditions and the inputs it has never received: the formation leaves
    the ground only with every check healthy and every check able to see it."""
    if action == LAND_BOTH:
        return 'safety action land_both'
    if reasons:
        return 'safety conditions active: ' + '; '.join(reasons)
    if unheard:
        return 'not heard yet: ' + ', '.join(unheard)
    return None


class FormationFlight:
    """Take-off and landing of the two drones as one formation action.

    With a rigid load between them, the drones leave and reach the ground together:

    - :meth:`takeoff` commands both, and only when both report ``landed`` and nothing blocks
      it (the supervisor's ``land_both``); otherwise it commands nothing and says why;
    - :meth:`update` then checks that both report ``hovering`` or ``flying`` within
      ``takeoff_timeout_s``; a drone in ``emergency`` during the take-off, or the bound passed
      with either not up, lands both (one command);
    - :meth:`land` lands both, in any phase; the phase returns to ``idle`` once both report
      ``landed``.

    Pure: the caller passes its steady clock (seconds) and the drones' reported flight states
    (``{'front': 'landed', 'rear': None, ...}``, None = never heard).
    """

    def __init__(self, takeoff_timeout_s: float, vehicles: tuple[str, ...] = VEHICLES) -> None:
        if not (math.isfinite(takeoff_timeout_s) and takeoff_timeout_s > 0):
            raise ConfigError(f'{takeoff_timeout_s!r} is not a time > 0 s',
                              key='takeoff_timeout_s')
        self.takeoff_timeout_s = float(takeoff_timeout_s)
        self.vehicles = tuple(vehicles)
        self.phase = 'idle'
        self.takeoff_at: float | None = None

    def _states(self, states: Mapping[str, str | None]) -> dict[str, str | None]:
        return {v: states.get(v) for v in self.vehicles}

    def takeoff(self, now: float, states: Mapping[str, str | None],
                blocked: str | None = None) -> FormationCommand:
        """The operator's take-off: both drones, or neither (``blocked``: why not now)."""
        st = self._states(states)
        if blocked:
            return FormationCommand('none', f'take-off refused: {blocked}')
        if self.phase == 'taking_off':
            return FormationCommand('none', 'take-off already under way')
        not_landed = [f'{v} {s or "unknown"}' for v, s in st.items() if s != 'landed']
        if not_landed:
            return FormationCommand('none', 'take-off refused: both drones must be landed ('
                                    + ', '.join(not_landed) + ')')
        self.phase, self.takeoff_at = 'taking_off', now
        return FormationCommand('takeoff', 'formation take-off')

    def land(self, now: float, states: Mapping[str, str | None]) -> FormationCommand:
        """The operator's landing: both drones, whatever the phase."""
        self.phase, self.takeoff_at = 'landing', None
        return FormationCommand('land', 'formation landing')

    def update(self, now: float, states: Mapping[str, str | None]) -> FormationCommand:
        """One decision: the take-off check, and the end of a landing."""
        st = self._states(states)
        if self.phase == 'taking_off':
            down = [v for v, s in st.items() if s == 'emergency']
            if down:
                return self._abort(f'{", ".join(down)} in emergency during the take-off')
            if all(s in UP_STATES for s in st.values()):
                took = now - (self.takeoff_at if self.takeoff_at is not None else now)
                self.phase, self.takeoff_at = 'airborne', None
                return FormationCommand('none', f'formation airborne after {took:.2f} s')
            if self.takeoff_at is not None and now - self.takeoff_at > self.takeoff_timeout_s:
                late = ', '.join(f'{v} {s or "unknown"}' for v, s in st.items()
                                 if s not in UP_STATES)
                return self._abort(f'not airborne {self.takeoff_timeout_s:g} s after the '
                                   f'take-off ({late})')
        elif self.phase == 'landing' and all(s == 'landed' for s in st.values()):
            self.phase = 'idle'
        return FormationCommand('none')

    def _abort(self, why: str) -> FormationCommand:
        self.phase, self.takeoff_at = 'landing', None
        return FormationCommand('land', f'take-off aborted, both land: {why}')
