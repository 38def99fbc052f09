"""One mechanism from a YAML value to a typed, validated value: a small declarative schema.

Every configuration reader (node parameters, ``sim.yaml``, scenarios, fault schedules, the LQR
weights, the identified model) describes its file with these nodes and calls :func:`validate`;
every failure is a :class:`~collab_uav_common.errors.ConfigError` naming the file and the key path
(``front.x.R``, ``uavs[1].attachment``). Pure Python, no rclpy.

Example::

    AXIS = Mapping({'Q': Field(Sequence(Number(low=0.0), length=4)),
                    'R': Field(Number(above=0.0))})
    weights = validate(Mapping({'x': Field(AXIS)}), data, source='lqr.yaml')

Rules shared by every node: a boolean is never a number; YAML integers are accepted for numbers
(returned as ``float``); numbers are finite; a mapping rejects keys it does not declare unless it
has a ``rest`` schema; a declared field is required unless it has a default or is ``optional``.
"""
from __future__ import annotations

import dataclasses
import math
import os
import types
import typing
from collections.abc import Callable
from collections.abc import Mapping as AbcMapping
from dataclasses import dataclass
from typing import Any

from collab_uav_common.errors import ConfigError

__all__ = [
    'Schema', 'Number', 'Integer', 'Boolean', 'Text', 'Sequence', 'Mapping', 'Field', 'OneOf',
    'Anything', 'Record', 'REQUIRED', 'OPTIONAL', 'validate', 'record_of', 'build_record',
]


class _Marker:
    def __init__(self, name: str) -> None:
        self._name = name

    def __repr__(self) -> str:
        return self._name


#: A field with this default must be present.
REQUIRED: Any = _Marker('REQUIRED')
#: A field with this default may be absent; it is then absent from the validated mapping too.
OPTIONAL: Any = _Marker('OPTIONAL')


class _At:
    """Where a value is: the file and the key path inside it."""

    __slots__ = ('source', 'path')

    def __init__(self, source: str | None, path: str = '') -> None:
        self.source, self.path = source, path

    def key(self, name: Any) -> _At:
        return _At(self.source, f'{self.path}.{name}' if self.path else str(name))

    def index(self, i: int) -> _At:
        return _At(self.source, f'{self.path}[{i}]')

    def error(self, message: str) -> ConfigError:
        return ConfigError(message, source=self.source, key=self.path or None)


def _shown(value: Any) -> str:
    text = repr(value)
    return text if len(text) <= 60 else text[:57] + '...'


def _type_name(value: Any) -> str:
    if isinstance(value, bool):
        return 'a boolean'
    if value is None:
        return 'nothing (null)'
    return {int: 'an integer', float: 'a number', str: 'a string', list: 'a list',
            dict: 'a mapping'}.get(type(value), type(value).__name__)


class Schema:
    """A node of a schema: ``check`` returns the typed value or raises the located ConfigError."""

    #: what this node accepts, in the words of an error message
    expected = 'a value'

    def check(self, value: Any, at: _At) -> Any:  # pragma: no cover - abstract
        raise NotImplementedError


@dataclass(frozen=True)
class Anything(Schema):
    """Any value, unchanged (free-form blocks such as a scenario's ``paper:``)."""

    expected = 'a value'

    def check(self, value: Any, at: _At) -> Any:
        return value


@dataclass(frozen=True)
class Number(Schema):
    """A finite number, returned as ``float``; ``low``/``high`` inclusive, ``above`` exclusive."""

    low: float | None = None
    high: float | None = None
    above: float | None = None
    unit: str = ''
    expected = 'a number'

    def check(self, value: Any, at: _At) -> float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise at.error(f'expected a number, got {_type_name(value)} {_shown(value)}')
        number = float(value)
        if not math.isfinite(number):
            raise at.error(f'must be finite, got {number}')
        _check_bounds(self, number, at)
        return number


@dataclass(frozen=True)
class Integer(Schema):
    """An integer (not a boolean, not a float); ``low``/``high`` inclusive."""

    low: int | None = None
    high: int | None = None
    above: int | None = None
    unit: str = ''
    expected = 'an integer'

    def check(self, value: Any, at: _At) -> int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise at.error(f'expected an integer, got {_type_name(value)} {_shown(value)}')
        _check_bounds(self, value, at)
        return value


def _check_bounds(node: Number | Integer, value: float, at: _At) -> None:
    unit = f' {node.unit}' if node.unit else ''
    if node.low is not None and value < node.low:
        raise at.error(f'{value} is below the minimum {node.low}{unit}')
    if node.high is not None and value > node.high:
        raise at.error(f'{value} is above the maximum {node.high}{unit}')
    if node.above is not None and not value > node.above:
        raise at.error(f'must be > {node.above}{unit}, got {value}')


@dataclass(frozen=True)
class Boolean(Schema):
    """``true`` or ``false`` (not 0/1, not a string)."""

    expected = 'true or false'

    def check(self, value: Any, at: _At) -> bool:
        if not isinstance(value, bool):
            raise at.error(f'expected true or false, got {_type_name(value)} {_shown(value)}')
        return value


@dataclass(frozen=True)
class Text(Schema):
    """A string, optionally one of ``choices``; ``null_as_empty`` reads YAML ``null`` as ``''``."""

    choices: tuple[str, ...] | None = None
    null_as_empty: bool = False
    expected = 'a string'

    def check(self, value: Any, at: _At) -> str:
        if value is None and self.null_as_empty:
            value = ''
        if not isinstance(value, str):
            raise at.error(f'expected a string, got {_type_name(value)} {_shown(value)}')
        if self.choices is not None and value not in self.choices:
            raise at.error(f'{value!r} is not one of {", ".join(self.choices)}')
        return value


@dataclass(frozen=True)
class Sequence(Schema):
    """A YAML list of ``item``; ``length`` exact or ``min_length``; a tuple unless ``as_list``."""

    item: Schema
    length: int | None = None
    min_length: int = 0
    as_list: bool = False

    @property
    def expected(self) -> str:  # type: ignore[override]
        count = f'{self.length} ' if self.length is not None else ''
        return f'a list of {count}{_plural(self.item.expected)}'

    def check(self, value: Any, at: _At) -> tuple[Any, ...] | list[Any]:
        if not isinstance(value, (list, tuple)):
            raise at.error(f'expected {self.expected}, got {_type_name(value)} {_shown(value)}')
        if self.length is not None and len(value) != self.length:
            raise at.error(f'expected {self.expected}, got {len(value)}: {_shown(value)}')
        if len(value) < self.min_length:
            raise at.error(f'expected at least {self.min_length} entries, got {len(value)}')
        out = [self.item.check(v, at.index(i)) for i, v in enumerate(value)]
        return out if self.as_list else tuple(out)


def _plural(expected: str) -> str:
    for article in ('an ', 'a '):
        if expected.startswith(article):
            rest = expected[len(article):]
            if rest.startswith('list'):
                return 'lists' + rest[len('list'):]
            return rest + 's'
    return expected


@dataclass(frozen=True)
class Field:
    """One key of a :class:`Mapping`: its schema and its default (REQUIRED, OPTIONAL or a value)."""

    schema: Schema
    default: Any = REQUIRED


@dataclass(frozen=True)
class Mapping(Schema):
    """A mapping with declared keys; an undeclared key is an error unless ``rest`` validates it.

    Returns a ``dict`` with every declared key present in the input or with a default value.
    ``null_as_empty`` reads a YAML ``null`` (an empty section) as ``{}``.
    """

    fields: AbcMapping[str, Field]
    rest: Schema | None = None
    null_as_empty: bool = False
    expected = 'a mapping'

    def check(self, value: Any, at: _At) -> dict[str, Any]:
        if value is None and self.null_as_empty:
            value = {}
        if not isinstance(value, AbcMapping):
            raise at.error(f'expected a mapping, got {_type_name(value)} {_shown(value)}')
        for key in value:
            if key not in self.fields and self.rest is None:
                raise at.key(key).error(
                    f'unknown key (allowed: {", ".join(sorted(self.fields))})')
        out: dict[str, Any] = {}
        for key, spec in self.fields.items():
            if key in value:
                out[key] = spec.schema.check(value[key], at.key(key))
            elif spec.default is REQUIRED:
                raise at.key(key).error('missing')
            elif spec.default is not OPTIONAL:
                out[key] = spec.default
        if self.rest is not None:
            for key, item in value.items():
                if key not in self.fields:
                    out[key] = self.rest.check(item, at.key(key))
        return out


@dataclass(frozen=True)
class OneOf(Schema):
    """The first alternative that accepts the value; ``convert`` maps each one's result."""

    alternatives: tuple[tuple[Schema, Callable[[Any], Any] | None], ...]
    description: str = ''

    @property
    def expected(self) -> str:  # type: ignore[override]
        return self.description or ' or '.join(s.expected for s, _ in self.alternatives)

    def check(self, value: Any, at: _At) -> Any:
        for schema, convert in self.alternatives:
            try:
                got = schema.check(value, at)
            except ConfigError:
                continue
            return convert(got) if convert is not None else got
        raise at.error(f'expected {self.expected}, got {_type_name(value)} {_shown(value)}')


@dataclass(frozen=True)
class Record(Schema):
    """A mapping built into a frozen dataclass ``cls`` (absent keys keep the class's defaults)."""

    cls: type
    mapping: Mapping

    expected = 'a mapping'

    def check(self, value: Any, at: _At) -> Any:
        kwargs = self.mapping.check(value, at)
        try:
            return self.cls(**kwargs)
        except ConfigError as err:  # a cross-field check in __post_init__
            if err.source is None and at.source is not None:
                raise type(err).from_error(ConfigError(err.detail, source=at.source,
                                                       key=err.key)) from None
            raise


def record_of(cls: type, overrides: AbcMapping[str, Schema] | None = None, *,
              exclude: tuple[str, ...] = (), null_as_empty: bool = True) -> Record:
    """The :class:`Record` schema of a frozen dataclass, from its type hints and defaults.

    ``bool``, ``int``, ``float`` and ``str`` map to :class:`Boolean`, :class:`Integer`,
    :class:`Number` and :class:`Text`; ``tuple[float, float]`` to a two-number
    :class:`Sequence`, ``tuple[X, ...]`` to a list of X; a nested dataclass to its own Record.
    Fields without a default are required; ``overrides`` gives a field's schema explicitly.
    """
    hints = typing.get_type_hints(cls)
    fields: dict[str, Field] = {}
    for f in dataclasses.fields(cls):
        if f.name in exclude or not f.init:
            continue
        schema = (overrides or {}).get(f.name) or _schema_of_hint(hints[f.name], f.name, cls)
        has_default = (f.default is not dataclasses.MISSING
                       or f.default_factory is not dataclasses.MISSING)  # type: ignore[misc]
        fields[f.name] = Field(schema, OPTIONAL if has_default else REQUIRED)
    return Record(cls, Mapping(fields, null_as_empty=null_as_empty))


_SCALARS: dict[Any, Callable[[], Schema]] = {bool: Boolean, int: Integer, float: Number, str: Text}


def _schema_of_hint(hint: Any, name: str, owner: type) -> Schema:
    if hint in _SCALARS:
        return _SCALARS[hint]()
    if dataclasses.is_dataclass(hint):
        return record_of(hint)  # type: ignore[arg-type]
    origin = typing.get_origin(hint)
    args = typing.get_args(hint)
    if origin in (tuple, list):
        if origin is tuple and len(args) == 2 and args[1] is Ellipsis:
            return Sequence(_schema_of_hint(args[0], name, owner))
        if origin is list:
            return Sequence(_schema_of_hint(args[0], name, owner), as_list=True)
        if len(set(args)) == 1:
            return Sequence(_schema_of_hint(args[0], name, owner), length=len(args))
    if origin in (typing.Union, types.UnionType):
        return OneOf(tuple((_schema_of_hint(a, name, owner), None) for a in args))
    raise TypeError(f'{owner.__name__}.{name}: no schema for {hint!r}; give one in overrides')


def validate(schema: Schema, value: Any, source: str | os.PathLike[str] | None = None,
             key: str = '') -> Any:
    """``value`` checked against ``schema``; ConfigErrors name ``source`` and the key path.

    ``key`` is the path of ``value`` inside ``source`` when it is not the whole file.
    """
    return schema.check(value, _At(None if source is None else str(source), key))


def build_record(cls: type, value: Any, source: str | os.PathLike[str] | None = None,
                 key: str = '', **record_options: Any) -> Any:
    """Build the frozen dataclass ``cls`` from ``value`` by :func:`record_of` (no overrides)."""
    return validate(record_of(cls, **record_options), value, source, key)
