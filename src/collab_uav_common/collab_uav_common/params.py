"""Declarative node parameters: a frozen dataclass per node, described once, validated once.

This module is pure (no rclpy): it describes parameters with :func:`param` metadata on dataclass
fields and validates values. :mod:`collab_uav_common.ros.parameters` declares them on a node.

Example::

    @dataclass(frozen=True)
    class MyConfig:
        rate_hz: float = param(15.0, 'publishing rate', unit='Hz', low=0.1, high=1000.0)

        def __post_init__(self):  # cross-field checks go here and raise ConfigError
            ...
"""
from __future__ import annotations

import dataclasses
import math
import typing
from dataclasses import MISSING, dataclass
from typing import Any

from collab_uav_common.errors import ConfigError

_META_KEY = 'collab_uav_param'


@dataclass(frozen=True)
class ParamSpec:
    """How one configuration field is exposed as a ROS parameter."""

    description: str
    unit: str = ''
    low: float | None = None
    high: float | None = None
    choices: tuple[str, ...] | None = None
    read_only: bool = False


def param(default: Any = MISSING, description: str = '', *, unit: str = '',
          low: float | None = None, high: float | None = None,
          choices: tuple[str, ...] | None = None, read_only: bool = False) -> Any:
    """A dataclass field that is also a documented, range-checked ROS parameter.

    ``default=MISSING`` makes the parameter required (no default: a missing value stops the node);
    a config class with required fields is declared ``@dataclass(frozen=True, kw_only=True)``.
    List defaults are copied per instance.
    """
    spec = ParamSpec(description, unit, low, high, choices, read_only)
    metadata = {_META_KEY: spec}
    if isinstance(default, list):
        frozen = tuple(default)
        return dataclasses.field(default_factory=lambda: list(frozen), metadata=metadata)
    return dataclasses.field(default=default, metadata=metadata)


@dataclass(frozen=True)
class FieldInfo:
    """A parameter field resolved from a config dataclass."""

    name: str
    kind: str  # 'bool', 'int', 'float', 'str', 'float_list', 'str_list', 'int_list'
    default: Any  # MISSING when required
    spec: ParamSpec


_KINDS = {bool: 'bool', int: 'int', float: 'float', str: 'str'}
_LIST_KINDS = {float: 'float_list', str: 'str_list', int: 'int_list'}


def fields_of(config_cls: type) -> list[FieldInfo]:
    """The parameter fields of a config dataclass, in declaration order."""
    hints = typing.get_type_hints(config_cls)
    infos = []
    for f in dataclasses.fields(config_cls):
        spec = f.metadata.get(_META_KEY)
        if spec is None:
            continue
        hint = hints[f.name]
        origin = typing.get_origin(hint)
        if origin in (list, tuple):
            (item,) = set(typing.get_args(hint)) - {Ellipsis}
            kind = _LIST_KINDS[item]
        else:
            kind = _KINDS[hint]
        if f.default is not MISSING:
            default = f.default
        elif f.default_factory is not MISSING:  # type: ignore[misc]
            default = f.default_factory()  # type: ignore[misc]
        else:
            default = MISSING
        infos.append(FieldInfo(f.name, kind, default, spec))
    return infos


def coerce_value(info: FieldInfo, value: Any, source: str) -> Any:
    """Check a raw value's type and range for a field; ints are accepted for floats.

    Raises
    ------
    ConfigError
        Naming ``source`` and the key, on a wrong type, a non-finite number, a value out of range or
        not among the allowed choices.
    """
    key = info.name

    def bad(msg: str) -> ConfigError:
        return ConfigError(msg, source=source, key=key)

    def as_float(v: Any) -> float:
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            raise bad(f'expected a number, got {type(v).__name__} {v!r}')
        v = float(v)
        if not math.isfinite(v):
            raise bad(f'must be finite, got {v}')
        return v

    if info.kind == 'bool':
        if not isinstance(value, bool):
            raise bad(f'expected true or false, got {type(value).__name__} {value!r}')
        out: Any = value
    elif info.kind == 'int':
        if isinstance(value, bool) or not isinstance(value, int):
            raise bad(f'expected an integer, got {type(value).__name__} {value!r}')
        out = value
    elif info.kind == 'float':
        out = as_float(value)
    elif info.kind == 'str':
        if not isinstance(value, str):
            raise bad(f'expected a string, got {type(value).__name__} {value!r}')
        out = value
    else:
        if not isinstance(value, (list, tuple)):
            raise bad(f'expected a list, got {type(value).__name__} {value!r}')
        if info.kind == 'float_list':
            out = [as_float(v) for v in value]
        elif info.kind == 'int_list':
            if any(isinstance(v, bool) or not isinstance(v, int) for v in value):
                raise bad('expected a list of integers')
            out = list(value)
        else:
            if any(not isinstance(v, str) for v in value):
                raise bad('expected a list of strings')
            out = list(value)
    spec = info.spec
    numbers = out if isinstance(out, list) else [out]
    for v in numbers:
        if isinstance(v, (int, float)) and not isinstance(v, bool):
            if spec.low is not None and v < spec.low:
                raise bad(f'{v} is below the minimum {spec.low}{_unit(spec)}')
            if spec.high is not None and v > spec.high:
                raise bad(f'{v} is above the maximum {spec.high}{_unit(spec)}')
    if spec.choices is not None and out not in spec.choices:
        raise bad(f'{out!r} is not one of {", ".join(spec.choices)}')
    return out


def build_config(config_cls: type, values: dict[str, Any], source: str) -> Any:
    """Validate ``values`` (name → raw value) and build the frozen config dataclass.

    Unknown names, missing required values, wrong types and out-of-range values raise ConfigError
    naming ``source`` and the key; so does the dataclass's own ``__post_init__`` validation.
    """
    infos = {i.name: i for i in fields_of(config_cls)}
    for name in values:
        if name not in infos:
            raise ConfigError(f'unknown parameter (known: {", ".join(sorted(infos))})',
                              source=source, key=name)
    kwargs = {}
    for name, info in infos.items():
        if name in values:
            kwargs[name] = coerce_value(info, values[name], source)
        elif info.default is MISSING:
            raise ConfigError('required parameter has no value (it has no default on purpose)',
                              source=source, key=name)
        else:
            kwargs[name] = info.default
    try:
        return config_cls(**kwargs)
    except ConfigError as err:
        if err.source is None:
            raise ConfigError(str(err), source=source) from None
        raise


def _unit(spec: ParamSpec) -> str:
    return f' {spec.unit}' if spec.unit else ''
