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

from collab_uav_common import schema as s
from collab_uav_common.config import config_dir, load_yaml
from collab_uav_common.errors import ConfigError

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


_VECTOR3 = s.Sequence(s.Number(), length=3)
_REFERENCE = s.Mapping({'t_s': s.Field(s.Number(low=0.0)), 'position_m': s.Field(_VECTOR3),
                        'yaw_rad': s.Field(s.Number(), 0.0)})
_FREE = s.Mapping({}, rest=s.Anything())
_DEFAULT_INITIAL = {'airborne': True, 'height_m': 1.0, 'yaw_rad': 0.0}

#: A scenario file (module docstring); ``faults`` entries are checked by collab_uav_sim.faults.
SCENARIO_SCHEMA = s.Mapping({
    'description': s.Field(s.Text(), ''),
    'paper': s.Field(_FREE, {}),
    'duration_s': s.Field(s.Number(low=0.065, high=24 * 3600.0), 30.0),
    'seed': s.Field(s.Integer(low=0), 1),
    'mode': s.Field(s.Text(choices=('lockstep', 'realtime')), 'lockstep'),
    'front_state': s.Field(s.Text(choices=('mocap', 'odom')), 'mocap'),
    'relative_state': s.Field(s.Text(choices=('mocap', 'camera')), 'mocap'),
    'relative_reference_m': s.Field(_VECTOR3, (3.5, 0.0, 0.0)),
    'front_reference_filter_tau_s': s.Field(s.Sequence(s.Number(), length=4), (0.0,) * 4),
    'rear_reference_filter_tau_s': s.Field(s.Sequence(s.Number(), length=3), (0.0,) * 3),
    'initial': s.Field(s.Mapping({
        'airborne': s.Field(s.Boolean(), True),
        'height_m': s.Field(s.Number(low=0.0, high=5.0), 1.0),
        'yaw_rad': s.Field(s.Number(low=-math.pi, high=math.pi), 0.0)}), _DEFAULT_INITIAL),
    'references': s.Field(s.Sequence(_REFERENCE, min_length=1)),
    'relative_references': s.Field(s.Sequence(_REFERENCE, min_length=1), s.OPTIONAL),
    'sim': s.Field(_FREE, {}),
    'faults': s.Field(s.Sequence(_FREE, as_list=True), []),
    'front_yaw_gain': s.Field(s.Number(low=0.0, high=20.0), 1.0),
    'rear_yaw_gain': s.Field(s.Number(low=0.0, high=20.0), 1.0),
})


def _references(items: tuple[dict[str, Any], ...], source: str,
                key: str) -> tuple[TimedReference, ...]:
    refs = tuple(TimedReference(i['t_s'], i['position_m'], i['yaw_rad']) for i in items)
    if any(b.t_s < a.t_s for a, b in zip(refs, refs[1:])):
        raise ConfigError('times must not decrease', source=source, key=key)
    if refs[0].t_s != 0.0:
        raise ConfigError('the first reference must be at t_s: 0.0', source=source, key=key)
    return refs


def load_scenario(name_or_file: str) -> Scenario:
    """Load and validate a scenario by name (config/scenarios/NAME.yaml) or path.

    Its ``faults:`` and its ``sim:`` overrides (merged into the configuration folder's sim.yaml)
    are validated too, so a bad key stops a command before any process starts.
    """
    path = scenario_path(name_or_file)
    source = str(path)
    data = s.validate(SCENARIO_SCHEMA, load_yaml(path), source)
    # Validate the fault schedule now (collab_uav_sim.faults), before any process starts.
    from collab_uav_sim.faults import parse_faults
    uavs = data['sim'].get('uavs')
    vehicles = (tuple(u['name'] for u in uavs if isinstance(u, dict) and 'name' in u)
                if isinstance(uavs, list) else ('front', 'rear'))
    parse_faults(data['faults'], source, vehicles or ('front', 'rear'))
    initial = data['initial']
    relative_reference = data['relative_reference_m']
    rel_refs = (_references(data['relative_references'], source, 'relative_references')
                if 'relative_references' in data else
                (TimedReference(0.0, relative_reference, 0.0),))
    scenario = Scenario(
        name=path.stem, source=source, description=data['description'],
        duration_s=data['duration_s'], seed=data['seed'], mode=data['mode'],
        front_state=data['front_state'], relative_state=data['relative_state'],
        relative_reference_m=relative_reference,
        front_reference_filter_tau_s=data['front_reference_filter_tau_s'],
        rear_reference_filter_tau_s=data['rear_reference_filter_tau_s'],
        initial_airborne=initial['airborne'],
        initial_height_m=initial['height_m'],
        initial_yaw_rad=initial['yaw_rad'],
        references=_references(data['references'], source, 'references'),
        relative_references=rel_refs,
        paper=dict(data['paper']),
        sim_overrides=dict(data['sim']),
        faults=tuple(data['faults']),
        front_yaw_gain=data['front_yaw_gain'],
        rear_yaw_gain=data['rear_yaw_gain'],
    )
    from collab_uav_sim.sim_config import sim_config_with_overrides
    # its sim: overrides on sim.yaml: a bad key is named now
    sim_config_with_overrides(scenario.sim_overrides, scenario.initial_airborne,
                              scenario.initial_height_m, scenario.source)
    return scenario
