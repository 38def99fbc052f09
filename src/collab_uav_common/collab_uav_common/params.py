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
import typing
from dataclasses import MISSING, dataclass
from typing import Any

from collab_uav_common import schema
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


def field_schema(info: FieldInfo) -> schema.Schema:
    """The :mod:`collab_uav_common.schema` node of a parameter field (type, range, choices)."""
    spec = info.spec
    bounds = {'low': spec.low, 'high': spec.high, 'unit': spec.unit}
    scalar: schema.Schema
    kind = info.kind.removesuffix('_list')
    if kind == 'bool':
        scalar = schema.Boolean()
    elif kind == 'int':
        scalar = schema.Integer(**bounds)  # type: ignore[arg-type]
    elif kind == 'float':
        scalar = schema.Number(**bounds)  # type: ignore[arg-type]
    else:
        scalar = schema.Text(choices=spec.choices)
    if info.kind.endswith('_list'):
        return schema.Sequence(scalar, as_list=True)
    return scalar


def coerce_value(info: FieldInfo, value: Any, source: str) -> Any:
    """Check a raw value's type and range for a field; ints are accepted for floats.

    Raises
    ------
    ConfigError
        Naming ``source`` and the key, on a wrong type, a non-finite number, a value out of range or
        not among the allowed choices.
    """
    try:
        return schema.validate(field_schema(info), value, source, key=info.name)
    except ConfigError as err:  # a list entry: the key is the ROS parameter, not 'gains[1]'
        raise ConfigError(err.detail, source=source, key=info.name) from None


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


