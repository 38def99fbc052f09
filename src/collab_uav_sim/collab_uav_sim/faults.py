"""Fault injection in simulation: the scenario's ``faults:`` list as a pure, timed schedule.

Every fault takes effect at an exact sim time ``t_s`` [s] and, where it lasts, over the half-open
window ``[t_s, t_s + duration_s)``; a run with faults is still a pure function of the scenario and
the seed (the randomness, sonar interference and which samples ``sensor_nan`` corrupts, comes
from seeded streams of its own: one per ``sensor_nan`` fault, seeded with the run seed and the
fault's place in the list, so one fault's draws do not depend on what another one hits).

Kinds (``vehicle`` is a simulated UAV name, e.g. ``front`` or ``rear``)::

    - {kind: camera_dropout, t_s: 8.0, duration_s: 3.0}        # no camera frames published
    - {kind: camera_outlier, t_s: 12.0, offset_m: [2, 0, 0]}   # one frame (or duration_s of
                                                               #   frames) renders the target
                                                               #   displaced by offset_m (map)
    - {kind: sonar_glitch, vehicle: front, t_s: 5, duration_s: 2, amplitude_m: 1.0, rate_hz: 10}
    - {kind: sonar_interference, vehicle: rear, t_s: 5, duration_s: 2, probability: 0.15}
    - {kind: sonar_interference, same_frequency: true, t_s: 5, duration_s: 2}   # both UAVs
    - {kind: flow_bias_step, vehicle: front, t_s: 6.0, bias_mps: [0.05, 0.0]}  # body x, y
    - {kind: command_loss, vehicle: rear, t_s: 9.0, duration_s: 1.0}
    - {kind: navdata_loss, vehicle: front, t_s: 9.0, duration_s: 0.5}
    - {kind: kill_node, node: rear_controller, t_s: 20.0}    # done by the mission runner
    - {kind: sensor_nan, sensors: [mocap], t_s: 1.0, duration_s: 4.0, probability: 0.01,
       value: mixed}                                         # both UAVs (or vehicle: / vehicles:)
    - {kind: battery_drop, vehicle: rear, t_s: 2.0, percent: 15.0}   # from t_s on

Faithfulness notes:

* ``camera_outlier`` moves the *rendered* target (the camera really sees the markers where they are
  not, as with a reflection or a mismatched blob), so the whole vision pipeline meets it.
* ``sonar_glitch`` adds +amplitude, -amplitude, +amplitude, ... to the first sonar sample of each
  ``1 / rate_hz`` slot of the window (spikes in bursts at ``rate_hz``), clamped to the sonar range.
* ``sonar_interference`` applies the simulator's cross-talk model (sensors.py): with probability
  ``probability`` per sample the echo of the partner's burst reads as a short range, uniform in
  [min_range, true range].
* ``flow_bias_step`` adds a constant bias [m/s] (body x, y) to the optical-flow velocity from t_s
  on.
* ``command_loss``: the link drops that vehicle's ``cmd_vel``. The drone keeps flying its last
  command until the bridge's command watchdog (``COMMAND_WATCHDOG_S`` = 0.25 s, reliability case 1)
  sends hover; from then on it hovers (the AR.Drone inner loop holds zero tilt and zero vertical
  speed) until commands come through again. In lockstep the simulator still advances.
* ``navdata_loss``: the vehicle's navdata sensors (imu, velocity, sonar_height, battery) are not
  published; motion capture and video are other streams and keep coming.
* ``sensor_nan`` (reliability case 8): with probability ``probability`` per sample (1.0: every
  sample, a burst), a sample of one of ``sensors`` (imu, velocity, sonar_height, battery, mocap)
  of one of the vehicles (``vehicle``, ``vehicles``, or every UAV when neither is given) inside the
  window has every measured value replaced by ``value``: ``nan``, ``inf``, ``-inf``, or ``mixed``
  (one of the three, drawn per sample), as a corrupt packet or a diverged upstream filter would
  deliver it. The draws come from a stream seeded by the run seed and the fault's index, one draw
  per sample of the listed sensors and vehicles inside the window, in the simulator's sample order,
  so a run is reproducible. Metadata (sonar range limits, the truth values of the sample) is kept.
* ``battery_drop`` (reliability case 21): from ``t_s`` on (or over ``duration_s`` when given) the
  vehicle's battery reads at most ``percent`` [%], like ArduPilot's ``SIM_BATT_VOLTAGE``: only the
  reported percentage changes (what navdata's ``vbat_flying_percentage`` gives and the safety
  supervisor reads), not the simulated charge, so the drone keeps flying until something lands it.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import Any, Iterable, Sequence

import numpy as np

from collab_uav_common import schema
from collab_uav_common.errors import ConfigError

#: The bridge's command watchdog (reliability case 1): hover this long after the last command.
COMMAND_WATCHDOG_S = 0.25

NAVDATA_SENSORS = frozenset({'imu', 'velocity', 'sonar_height', 'battery'})
#: Sensors whose samples ``sensor_nan`` can corrupt (collab_uav_sim.sensors.SensorSuite.KINDS).
SENSOR_KINDS = ('imu', 'velocity', 'sonar_height', 'battery', 'mocap')
#: The measured fields of each sensor's sample data that ``sensor_nan`` replaces.
_MEASURED_FIELDS = {
    'imu': ('orientation', 'rpy', 'angular_velocity', 'linear_acceleration'),
    'velocity': ('linear',),
    'sonar_height': ('range',),
    'battery': ('percent', 'voltage'),
    'mocap': ('position', 'orientation', 'rpy'),
}
NAN_VALUES = ('nan', 'inf', '-inf', 'mixed')
_NON_FINITE = {'nan': math.nan, 'inf': math.inf, '-inf': -math.inf}

# kind -> (required keys, optional keys with defaults)
_SCHEMA: dict[str, tuple[tuple[str, ...], dict[str, Any]]] = {
    'camera_dropout': (('t_s', 'duration_s'), {}),
    'camera_outlier': (('t_s', 'offset_m'), {'duration_s': 0.0}),
    'sonar_glitch': (('vehicle', 't_s', 'duration_s', 'amplitude_m'), {'rate_hz': 10.0}),
    'sonar_interference': (('t_s', 'duration_s'), {'vehicle': None, 'same_frequency': False,
                                                    'probability': 0.15}),
    'flow_bias_step': (('vehicle', 't_s', 'bias_mps'), {}),
    'command_loss': (('vehicle', 't_s', 'duration_s'), {}),
    'navdata_loss': (('vehicle', 't_s', 'duration_s'), {}),
    'kill_node': (('node', 't_s'), {}),
    'sensor_nan': (('sensors', 't_s', 'duration_s'), {'vehicle': None, 'vehicles': None,
                                                      'probability': 1.0, 'value': 'nan'}),
    'battery_drop': (('vehicle', 't_s', 'percent'), {'duration_s': 0.0}),
}
KINDS = tuple(_SCHEMA)


@dataclass(frozen=True)
class Fault:
    """One validated fault.

    Attributes: ``kind`` (one of :data:`KINDS`); ``t_s`` onset [s, sim time]; ``duration_s`` [s]
    (0: instantaneous or, for ``flow_bias_step``, permanent); ``vehicles`` the UAVs it acts on;
    ``offset_m`` target displacement [m, map]; ``amplitude_m`` sonar spike [m]; ``rate_hz`` spike
    rate [Hz]; ``probability`` interference probability per sample; ``bias_mps`` optical-flow bias
    step [m/s, body x and y]; ``node`` the process name for ``kill_node``; ``sensors`` the sensor
    kinds ``sensor_nan`` corrupts and ``value`` what it writes (``nan``, ``inf``, ``-inf``,
    ``mixed``); ``percent`` the battery reading [%] of ``battery_drop``.
    """

    kind: str
    t_s: float
    duration_s: float = 0.0
    vehicles: tuple[str, ...] = ()
    offset_m: tuple[float, float, float] = (0.0, 0.0, 0.0)
    amplitude_m: float = 0.0
    rate_hz: float = 10.0
    probability: float = 0.15
    bias_mps: tuple[float, float] = (0.0, 0.0)
    node: str = ''
    sensors: tuple[str, ...] = ()
    value: str = 'nan'
    percent: float = 100.0

    @property
    def end_s(self) -> float:
        """End of the window [s] (exclusive)."""
        return self.t_s + self.duration_s

    def active(self, t: float) -> bool:
        """True when the window ``[t_s, t_s + duration_s)`` covers sim time ``t`` [s]; a
        ``flow_bias_step`` and a ``battery_drop`` without ``duration_s`` stay active from ``t_s``
        on (a single-frame ``camera_outlier``, with ``duration_s`` 0, is never listed: see
        :meth:`FaultSchedule.camera_frame`)."""
        if self.kind == 'flow_bias_step' or (self.kind == 'battery_drop' and
                                              self.duration_s <= 0.0):
            return t >= self.t_s - 1e-9
        return self.t_s - 1e-9 <= t < self.end_s - 1e-9

    def label(self) -> str:
        """Short text for diagnostics, e.g. ``sonar_glitch(front)@5.0s``."""
        who = ','.join(self.vehicles) or self.node
        return f'{self.kind}({who})@{self.t_s:g}s' if who else f'{self.kind}@{self.t_s:g}s'


def _num(item: dict, key: str, source: str, where: str, low: float = -math.inf,
         high: float = math.inf) -> float:
    return schema.validate(schema.Number(low=low, high=high), item[key], source, f'{where}.{key}')


def _vec(item: dict, key: str, n: int, source: str, where: str) -> tuple[float, ...]:
    return schema.validate(schema.Sequence(schema.Number(), length=n), item[key], source,
                           f'{where}.{key}')


def _keys_schema(kind: str) -> schema.Mapping:
    """The keys a fault of ``kind`` takes (its values are checked by kind in parse_faults)."""
    required, optional = _SCHEMA[kind]
    fields = {'kind': schema.Field(schema.Text())}
    fields.update({k: schema.Field(schema.Anything()) for k in required})
    fields.update({k: schema.Field(schema.Anything(), v) for k, v in optional.items()})
    return schema.Mapping(fields)


def parse_faults(items: Any, source: str = '<scenario>',
                 vehicles: Sequence[str] = ('front', 'rear')) -> tuple[Fault, ...]:
    """Validate a scenario's ``faults:`` list.

    ``items``: the YAML value (a list of mappings); ``source``: the file, for messages;
    ``vehicles``: the simulated UAV names. Raises :class:`ConfigError` naming the file and the key
    (``faults[i].field``) for an unknown kind, an unknown or missing field or a bad value.
    """
    if items is None:
        return ()
    if not isinstance(items, list):
        raise ConfigError('expected a list of mappings', source=source, key='faults')
    out = []
    for i, item in enumerate(items):
        where = f'faults[{i}]'
        if not isinstance(item, dict):
            raise ConfigError('expected a mapping', source=source, key=where)
        kind = item.get('kind')
        if kind not in _SCHEMA:
            raise ConfigError(f'unknown fault kind {kind!r}; known: {", ".join(KINDS)}',
                              source=source, key=f'{where}.kind')
        try:
            full = schema.validate(_keys_schema(kind), item, source, where)
        except ConfigError as err:
            raise ConfigError(f'{err.detail} (a {kind} fault)', source=source,
                              key=err.key) from None
        t_s = _num(full, 't_s', source, where, 0.0, 24 * 3600.0)
        kw: dict[str, Any] = {'kind': kind, 't_s': t_s}
        if 'duration_s' in full:
            low = 0.0 if kind in ('camera_outlier', 'kill_node', 'battery_drop') else 1e-6
            kw['duration_s'] = _num(full, 'duration_s', source, where, low, 24 * 3600.0)
        if full.get('vehicle') is not None:
            v = full['vehicle']
            if v not in vehicles:
                raise ConfigError(f'{v!r} is not a simulated vehicle ({", ".join(vehicles)})',
                                  source=source, key=f'{where}.vehicle')
            kw['vehicles'] = (v,)
        if kind == 'sonar_interference':
            same = full['same_frequency']
            if not isinstance(same, bool):
                raise ConfigError('expected true or false', source=source,
                                  key=f'{where}.same_frequency')
            if same:
                kw['vehicles'] = tuple(vehicles)
            elif not kw.get('vehicles'):
                raise ConfigError('give a vehicle, or same_frequency: true', source=source,
                                  key=f'{where}.vehicle')
            kw['probability'] = _num(full, 'probability', source, where, 0.0, 1.0)
        if kind == 'camera_outlier':
            kw['offset_m'] = _vec(full, 'offset_m', 3, source, where)
        if kind == 'sonar_glitch':
            kw['amplitude_m'] = _num(full, 'amplitude_m', source, where, 0.0, 10.0)
            kw['rate_hz'] = _num(full, 'rate_hz', source, where, 0.01, 1000.0)
        if kind == 'flow_bias_step':
            kw['bias_mps'] = _vec(full, 'bias_mps', 2, source, where)
        if kind == 'sensor_nan':
            kw.update(_sensor_nan_fields(full, source, where, vehicles))
        if kind == 'battery_drop':
            kw['percent'] = _num(full, 'percent', source, where, 0.0, 100.0)
        if kind == 'kill_node':
            node = full['node']
            if not isinstance(node, str) or not node:
                raise ConfigError('expected a process name', source=source, key=f'{where}.node')
            kw['node'] = node
        out.append(Fault(**kw))
    return tuple(out)


def _sensor_nan_fields(full: dict, source: str, where: str,
                       vehicles: Sequence[str]) -> dict[str, Any]:
    """The ``sensors``, ``vehicles``, ``probability`` and ``value`` of a ``sensor_nan`` item."""
    sensors = full['sensors']
    if (not isinstance(sensors, list) or not sensors
            or any(k not in SENSOR_KINDS for k in sensors) or len(set(sensors)) != len(sensors)):
        raise ConfigError(f'expected a list of distinct sensor kinds from '
                          f'{", ".join(SENSOR_KINDS)}, got {sensors!r}', source=source,
                          key=f'{where}.sensors')
    if full['vehicle'] is not None and full['vehicles'] is not None:
        raise ConfigError('give vehicle or vehicles, not both', source=source,
                          key=f'{where}.vehicles')
    who = full['vehicles']
    if who is None:
        who = [full['vehicle']] if full['vehicle'] is not None else list(vehicles)
    if (not isinstance(who, list) or not who or any(v not in vehicles for v in who)
            or len(set(who)) != len(who)):
        raise ConfigError(f'expected distinct simulated vehicles ({", ".join(vehicles)}), got '
                          f'{who!r}', source=source, key=f'{where}.vehicles')
    value = full['value']
    if value not in NAN_VALUES:
        raise ConfigError(f'expected one of {", ".join(NAN_VALUES)}, got {value!r}',
                          source=source, key=f'{where}.value')
    return {'sensors': tuple(sensors), 'vehicles': tuple(who), 'value': value,
            'probability': _num(full, 'probability', source, where, 0.0, 1.0)}


def kills(scenario) -> list[tuple[float, str]]:
    """``(t_s, process_name)`` of the scenario's ``kill_node`` faults, in time order.

    For the mission runner: send SIGKILL to that process when sim time reaches ``t_s`` [s].
    ``scenario``: a :class:`collab_uav_sim.scenario.Scenario` (its ``faults`` are parsed here).
    """
    faults = parse_faults(list(scenario.faults), scenario.source)
    return sorted((f.t_s, f.node) for f in faults if f.kind == 'kill_node')


@dataclass
class FaultSchedule:
    """The faults of a run, applied by the simulator node at exact sim times.

    ``faults``: the parsed list; ``seed``: the run's seed (the interference stream).
    """

    faults: tuple[Fault, ...]
    seed: int = 0
    _rng: np.random.Generator = field(init=False, repr=False)
    _glitch_slot: dict[int, int] = field(init=False, default_factory=dict)
    _loss_command: dict[str, np.ndarray] = field(init=False, default_factory=dict)
    _nan_rng: dict[int, np.random.Generator] = field(init=False, default_factory=dict)
    #: Samples each ``sensor_nan`` fault (by index in ``faults``) replaced so far.
    corrupted: dict[int, int] = field(init=False, default_factory=dict)

    def __post_init__(self) -> None:
        seed = int(self.seed) & 0xFFFFFFFF
        self._rng = np.random.default_rng([seed, 0xFA17])
        for i, f in self._of('sensor_nan'):
            # its own stream: its draws do not depend on what the other faults draw
            self._nan_rng[i] = np.random.default_rng([seed, 0x4A4E, i])
            self.corrupted[i] = 0

    @classmethod
    def from_scenario(cls, scenario, vehicles: Sequence[str], seed: int) -> FaultSchedule:
        """Parse ``scenario.faults`` (raises ConfigError naming the scenario file and key)."""
        return cls(parse_faults(list(scenario.faults), scenario.source, vehicles), seed)

    def __bool__(self) -> bool:
        return bool(self.faults)

    def _of(self, kind: str) -> Iterable[tuple[int, Fault]]:
        return ((i, f) for i, f in enumerate(self.faults) if f.kind == kind)

    def active(self, t: float) -> list[Fault]:
        """Faults acting at sim time ``t`` [s] (``kill_node`` is the runner's, never listed)."""
        return [f for f in self.faults if f.kind != 'kill_node' and f.active(t)]

    # --------------------------------------------------------------------------- camera
    def camera_frame(self, t: float) -> tuple[bool, np.ndarray]:
        """For a frame exposed at ``t`` [s]: (publish it?, target displacement [m, map]).

        A ``camera_outlier`` with ``duration_s`` 0 displaces the first frame at or after t_s.
        """
        for _, f in self._of('camera_dropout'):
            if f.active(t):
                return False, np.zeros(3)
        offset = np.zeros(3)
        for i, f in self._of('camera_outlier'):
            if f.duration_s > 0.0:
                hit = f.active(t)
            else:
                hit = t >= f.t_s - 1e-9 and self._glitch_slot.get(i) is None
                if hit:
                    self._glitch_slot[i] = 0  # one frame only
            if hit:
                offset = offset + np.asarray(f.offset_m)
        return True, offset

    # --------------------------------------------------------------------------- commands
    def command(self, vehicle: str, t: float, received: np.ndarray) -> np.ndarray:
        """The command [-1, 1]^4 that reaches ``vehicle`` for the period starting at ``t`` [s].

        ``received``: what its controller sent. During a ``command_loss`` the last command before
        the loss is flown for :data:`COMMAND_WATCHDOG_S`, then hover (zeros).
        """
        for _, f in self._of('command_loss'):
            if vehicle in f.vehicles and f.active(t):
                held = self._loss_command.setdefault(vehicle, np.asarray(received, float).copy())
                return held.copy() if t - f.t_s < COMMAND_WATCHDOG_S - 1e-9 else np.zeros(4)
        self._loss_command[vehicle] = np.asarray(received, float).copy()
        return np.asarray(received, float)

    # --------------------------------------------------------------------------- sensors
    def apply(self, samples: Sequence) -> list:
        """Sensor samples (collab_uav_sim.sensors.SensorSample) after the faults: navdata losses
        dropped, sonar spikes and interference, optical-flow bias steps, battery drops, then
        non-finite values (``sensor_nan``). Samples are not modified in place (new data dicts)."""
        out = []
        for s in samples:
            s = self._apply_one(s)
            if s is not None:
                s = self._apply_nan(s)
                out.append(s)
        return out

    def _apply_nan(self, s):
        """``s`` with its measured values replaced by a non-finite value if a ``sensor_nan``
        fault hits it (one seeded draw per matching sample inside the window)."""
        for i, f in self._of('sensor_nan'):
            if s.sensor not in f.sensors or s.uav not in f.vehicles or not f.active(s.stamp):
                continue
            rng = self._nan_rng[i]
            if rng.random() >= f.probability:
                continue
            value = (_NON_FINITE[f.value] if f.value != 'mixed' else
                     (math.nan, math.inf, -math.inf)[int(rng.integers(3))])
            data = dict(s.data)
            for key in _MEASURED_FIELDS[s.sensor]:
                if key in data:
                    old = data[key]
                    data[key] = (np.full(np.shape(old), value) if np.ndim(old) else value)
            data['corrupted'] = f.value if f.value != 'mixed' else repr(value)
            self.corrupted[i] += 1
            s = replace(s, data=data)
        return s

    def _apply_one(self, s):
        t, who = s.stamp, s.uav
        if s.sensor in NAVDATA_SENSORS:
            for _, f in self._of('navdata_loss'):
                if who in f.vehicles and f.active(t):
                    return None
        if s.sensor == 'sonar_height':
            data = dict(s.data)
            changed = False
            for i, f in self._of('sonar_glitch'):
                if who in f.vehicles and f.active(t):
                    slot = int(math.floor((t - f.t_s) * f.rate_hz + 1e-9))
                    if self._glitch_slot.get(-1 - i) != slot:  # first sample of the slot
                        self._glitch_slot[-1 - i] = slot
                        sign = 1.0 if slot % 2 == 0 else -1.0
                        data['range'] = data['range'] + sign * f.amplitude_m
                        data['glitched'] = True
                        changed = True
            for _, f in self._of('sonar_interference'):
                if who in f.vehicles and f.active(t):
                    if self._rng.random() < f.probability:
                        lo = float(data.get('min_range', 0.0))
                        true_range = float(data.get('true_range', data['range']))
                        data['range'] = float(self._rng.uniform(lo, max(true_range, lo)))
                        data['interfered'] = True
                        changed = True
            if changed:
                lo, hi = data.get('min_range', -math.inf), data.get('max_range', math.inf)
                data['range'] = float(min(max(data['range'], lo), hi))
                return replace(s, data=data)
            return s
        if s.sensor == 'battery':
            drops = [f.percent for _, f in self._of('battery_drop')
                     if who in f.vehicles and f.active(t)]
            if drops and min(drops) < s.data['percent']:
                return replace(s, data={**s.data, 'percent': float(min(drops))})
            return s
        if s.sensor == 'velocity':
            bias = np.zeros(2)
            for _, f in self._of('flow_bias_step'):
                if who in f.vehicles and f.active(t):
                    bias += np.asarray(f.bias_mps)
            if np.any(bias) and s.data.get('valid', True):
                data = dict(s.data)
                v = np.array(data['linear'], dtype=float)
                v[:2] += bias
                data['linear'] = v
                return replace(s, data=data)
        return s
