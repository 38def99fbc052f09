"""Scenarios: the paper's experiments as ordinary YAML files of timed references and options.

A scenario is looked up by name in ``config/scenarios/`` or read from a path. Every key is checked
before any process starts: an unknown key, a wrong type or an unknown scenario name is a
:class:`~collab_uav_common.errors.ConfigError` naming the file and the key.

Schema (all keys but ``description`` and ``references`` have defaults)::

    description: text
    paper: {section: "7.2", table: 5, axis: x}     # what it reproduces (free-form mapping)
    duration_s: 30.0
    seed: 1
    mode: lockstep                                  # lockstep | realtime
    front_state: mocap                              # mocap | odom
    relative_state: mocap                           # mocap | camera
    relative_reference_m: [3.5, 0.0, 0.0]           # front UAV in the rear body-yaw frame
    front_reference_filter_tau_s: [0.0, 0.0, 0.0, 0.0]   # section 7.3 intermediary filters
    rear_reference_filter_tau_s: [0.0, 0.0, 0.0]
    initial: {airborne: true, height_m: 1.0, yaw_rad: 0.0}
    references:                                     # front UAV references in map (ENU)
      - {t_s: 0.0, position_m: [0.0, 0.0, 1.0], yaw_rad: 0.0}
      - {t_s: 5.0, position_m: [1.0, 0.0, 1.0]}
    relative_references:                            # optional timed changes of the relative one
      - {t_s: 0.0, position_m: [3.5, 0.0, 0.0]}
    sim: {}                                         # overrides of config/sim.yaml keys
    faults: []                                      # fault injections (collab_uav_sim.faults)
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from collab_uav_common.config import config_dir, load_yaml, reject_unknown_keys, require
from collab_uav_common.errors import ConfigError

TOP_KEYS = frozenset({
    'description', 'paper', 'duration_s', 'seed', 'mode', 'front_state', 'relative_state',
    'relative_reference_m', 'front_reference_filter_tau_s', 'rear_reference_filter_tau_s',
    'initial', 'references', 'relative_references', 'sim', 'faults', 'front_yaw_gain',
    'rear_yaw_gain'})
INITIAL_KEYS = frozenset({'airborne', 'height_m', 'yaw_rad'})
REFERENCE_KEYS = frozenset({'t_s', 'position_m', 'yaw_rad'})


@dataclass(frozen=True)
class TimedReference:
    """A reference that takes effect at sim time ``t_s``: position [m] and yaw [rad]."""

    t_s: float
    position_m: tuple[float, float, float]
    yaw_rad: float = 0.0


@dataclass(frozen=True)
class Scenario:
    """A validated scenario (see the module docstring for the file format)."""

    name: str
    source: str
    description: str
    duration_s: float
    seed: int
    mode: str
    front_state: str
    relative_state: str
    relative_reference_m: tuple[float, float, float]
    front_reference_filter_tau_s: tuple[float, float, float, float]
    rear_reference_filter_tau_s: tuple[float, float, float]
    initial_airborne: bool
    initial_height_m: float
    initial_yaw_rad: float
    references: tuple[TimedReference, ...]
    relative_references: tuple[TimedReference, ...]
    paper: dict[str, Any] = field(default_factory=dict)
    sim_overrides: dict[str, Any] = field(default_factory=dict)
    faults: tuple[dict[str, Any], ...] = ()
    front_yaw_gain: float = 1.0
    rear_yaw_gain: float = 1.0

    def front_reference_at(self, t_s: float) -> TimedReference:
        """The front reference in force at sim time ``t_s``."""
        current = self.references[0]
        for ref in self.references:
            if ref.t_s <= t_s + 1e-9:
                current = ref
        return current

    def first_reference_change_s(self) -> float | None:
        """Sim time of the first change of the front reference (where step metrics start)."""
        first = self.references[0]
        for ref in self.references[1:]:
            if ref.position_m != first.position_m or ref.yaw_rad != first.yaw_rad:
                return ref.t_s
        return None


def available_scenarios() -> list[str]:
    """Names of the scenarios that ship in config/scenarios/."""
    return sorted(p.stem for p in (config_dir() / 'scenarios').glob('*.yaml'))


def scenario_path(name_or_file: str) -> Path:
    """Resolve a scenario name or a YAML path; unknown names list the available ones."""
    path = Path(name_or_file)
    if path.suffix in ('.yaml', '.yml') or path.is_file():
        if not path.is_file():
            raise ConfigError(f'scenario file not found: {path}', source=str(path))
        return path
    candidate = config_dir() / 'scenarios' / f'{name_or_file}.yaml'
    if not candidate.is_file():
        raise ConfigError(f'unknown scenario {name_or_file!r}; available: '
                          f'{", ".join(available_scenarios()) or "(none)"}')
    return candidate


def _vector(value: Any, n: int, source: str, key: str) -> tuple[float, ...]:
    if not isinstance(value, (list, tuple)) or len(value) != n:
        raise ConfigError(f'expected a list of {n} numbers, got {value!r}', source=source, key=key)
    out = []
    for v in value:
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
            raise ConfigError(f'expected finite numbers, got {value!r}', source=source, key=key)
        out.append(float(v))
    return tuple(out)


def _choice(data: dict, key: str, default: str, choices: tuple[str, ...], source: str) -> str:
    value = data.get(key, default)
    if value not in choices:
        raise ConfigError(f'{value!r} is not one of {", ".join(choices)}', source=source, key=key)
    return value


def _number(data: dict, key: str, default: float, source: str, low: float = -math.inf,
            high: float = math.inf) -> float:
    value = require(data, key, source, float) if key in data else default
    if not low <= value <= high:
        raise ConfigError(f'{value} is outside [{low}, {high}]', source=source, key=key)
    return float(value)


def _references(items: Any, source: str, key: str, n: int) -> tuple[TimedReference, ...]:
    if not isinstance(items, list) or not items:
        raise ConfigError('expected a non-empty list of {t_s, position_m[, yaw_rad]}',
                          source=source, key=key)
    refs = []
    for i, item in enumerate(items):
        where = f'{key}[{i}]'
        if not isinstance(item, dict):
            raise ConfigError('expected a mapping', source=source, key=where)
        reject_unknown_keys(item, REFERENCE_KEYS, source, prefix=where + '.')
        t = require(item, 't_s', source, float)
        if t < 0:
            raise ConfigError('t_s must be >= 0', source=source, key=where + '.t_s')
        pos = _vector(require(item, 'position_m', source), n, source, where + '.position_m')
        yaw = float(require(item, 'yaw_rad', source, float)) if 'yaw_rad' in item else 0.0
        refs.append(TimedReference(float(t), pos, yaw))  # type: ignore[arg-type]
    if any(b.t_s < a.t_s for a, b in zip(refs, refs[1:])):
        raise ConfigError('times must not decrease', source=source, key=key)
    if refs[0].t_s != 0.0:
        raise ConfigError('the first reference must be at t_s: 0.0', source=source, key=key)
    return tuple(refs)


def load_scenario(name_or_file: str) -> Scenario:
    """Load and validate a scenario by name (config/scenarios/NAME.yaml) or path."""
    path = scenario_path(name_or_file)
    source = str(path)
    data = load_yaml(path)
    reject_unknown_keys(data, TOP_KEYS, source)
    description = data.get('description', '')
    if not isinstance(description, str):
        raise ConfigError('expected text', source=source, key='description')
    seed = data.get('seed', 1)
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise ConfigError(f'expected a non-negative integer, got {seed!r}', source=source,
                          key='seed')
    initial = data.get('initial', {})
    if not isinstance(initial, dict):
        raise ConfigError('expected a mapping', source=source, key='initial')
    reject_unknown_keys(initial, INITIAL_KEYS, source, prefix='initial.')
    airborne = initial.get('airborne', True)
    if not isinstance(airborne, bool):
        raise ConfigError('expected true or false', source=source, key='initial.airborne')
    relative_reference = _vector(data.get('relative_reference_m', [3.5, 0.0, 0.0]), 3, source,
                                 'relative_reference_m')
    rel_refs = (_references(data['relative_references'], source, 'relative_references', 3)
                if 'relative_references' in data else
                (TimedReference(0.0, relative_reference, 0.0),))  # type: ignore[arg-type]
    for key in ('sim', 'paper'):
        if not isinstance(data.get(key, {}), dict):
            raise ConfigError('expected a mapping', source=source, key=key)
    faults = data.get('faults', [])
    if not isinstance(faults, list) or any(not isinstance(f, dict) for f in faults):
        raise ConfigError('expected a list of mappings', source=source, key='faults')
    # Validate the fault schedule now (collab_uav_sim.faults), before any process starts.
    from collab_uav_sim.faults import parse_faults
    uavs = data.get('sim', {}).get('uavs')
    vehicles = (tuple(u['name'] for u in uavs if isinstance(u, dict) and 'name' in u)
                if isinstance(uavs, list) else ('front', 'rear'))
    parse_faults(faults, source, vehicles or ('front', 'rear'))
    if 'references' not in data:
        raise ConfigError('missing', source=source, key='references')
    return Scenario(
        name=path.stem, source=source, description=description,
        duration_s=_number(data, 'duration_s', 30.0, source, 0.065, 24 * 3600.0),
        seed=seed,
        mode=_choice(data, 'mode', 'lockstep', ('lockstep', 'realtime'), source),
        front_state=_choice(data, 'front_state', 'mocap', ('mocap', 'odom'), source),
        relative_state=_choice(data, 'relative_state', 'mocap', ('mocap', 'camera'), source),
        relative_reference_m=relative_reference,  # type: ignore[arg-type]
        front_reference_filter_tau_s=_vector(data.get('front_reference_filter_tau_s',
                                                      [0.0] * 4), 4, source,
                                             'front_reference_filter_tau_s'),  # type: ignore
        rear_reference_filter_tau_s=_vector(data.get('rear_reference_filter_tau_s', [0.0] * 3),
                                            3, source,
                                            'rear_reference_filter_tau_s'),  # type: ignore
        initial_airborne=airborne,
        initial_height_m=_number(initial, 'height_m', 1.0, source, 0.0, 5.0),
        initial_yaw_rad=_number(initial, 'yaw_rad', 0.0, source, -math.pi, math.pi),
        references=_references(data['references'], source, 'references', 3),
        relative_references=rel_refs,
        paper=dict(data.get('paper', {})),
        sim_overrides=dict(data.get('sim', {})),
        faults=tuple(faults),
        front_yaw_gain=_number(data, 'front_yaw_gain', 1.0, source, 0.0, 20.0),
        rear_yaw_gain=_number(data, 'rear_yaw_gain', 1.0, source, 0.0, 20.0),
    )
