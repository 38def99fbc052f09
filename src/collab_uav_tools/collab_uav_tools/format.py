"""Message → YAML text, shaped like ``ros2 topic echo`` (rosidl_runtime_py.message_to_yaml).

Pure: no rclpy import. It accepts both kinds of message objects this project meets:

- rclpy (rosidl-generated) messages, which list their fields in ``get_fields_and_field_types()``;
- rosbags messages (dataclasses with a ``__msgtype__`` field), as read back by
  :mod:`collab_uav_tools.bag_reader`.

Arrays (``numpy.ndarray``, ``array.array``, ``bytes``) become lists; strings longer than
``truncate_length`` are cut and end with ``...``, as in ``ros2 topic echo``.
"""
from __future__ import annotations

import array
import dataclasses
import sys
from collections import OrderedDict
from typing import Any

import numpy as np
import yaml

__all__ = ['FieldPathError', 'field_names', 'get_field', 'message_to_dict', 'message_to_yaml',
           'value_to_yaml']

DEFAULT_TRUNCATE_LENGTH = 128


class FieldPathError(ValueError):
    """A ``--field a.b`` path names a field the message does not have."""


def is_message(value: object) -> bool:
    """Whether ``value`` is a ROS message object (rclpy or rosbags), not a primitive or array."""
    if hasattr(type(value), 'get_fields_and_field_types'):
        return True
    return dataclasses.is_dataclass(value) and not isinstance(value, type)


def field_names(message: object) -> list[str]:
    """The message's field names in definition order (rosbags' ``__msgtype__`` left out)."""
    getter = getattr(type(message), 'get_fields_and_field_types', None)
    if getter is not None:
        return list(getter())
    if dataclasses.is_dataclass(message):
        return [f.name for f in dataclasses.fields(message) if not f.name.startswith('__')]
    raise TypeError(f'{type(message).__name__} is not a ROS message')


def _convert(value: Any, truncate_length: int | None, no_arr: bool, no_str: bool) -> Any:
    """A message field value as plain Python data for the YAML dumper."""
    if is_message(value):
        return message_to_dict(value, truncate_length=truncate_length, no_arr=no_arr,
                               no_str=no_str)
    if isinstance(value, (bytes, bytearray)):
        value = list(value)
    if isinstance(value, (np.ndarray, array.array, list, tuple)):
        if no_arr:
            kind = value.dtype.name if isinstance(value, np.ndarray) else type(value).__name__
            return f'<array type: {kind}[{len(value)}]>'
        items = value.tolist() if isinstance(value, np.ndarray) else list(value)
        cut = truncate_length is not None and len(items) > truncate_length
        converted = [_convert(v, truncate_length, no_arr, no_str)
                     for v in (items[:truncate_length] if cut else items)]
        return converted + ['...'] if cut else converted
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, str):
        if no_str:
            return f'<string length: <{len(value)}>>'
        if truncate_length is not None and len(value) > truncate_length:
            return value[:truncate_length] + '...'
    return value


def message_to_dict(message: object, *, truncate_length: int | None = DEFAULT_TRUNCATE_LENGTH,
                    no_arr: bool = False, no_str: bool = False) -> OrderedDict[str, Any]:
    """A message as an ordered dict of plain Python values (nested messages → nested dicts).

    Args:
        message: an rclpy or rosbags message.
        truncate_length: strings and arrays longer than this are cut (None: never).
        no_arr: replace arrays by ``'<array type: T[N]>'``, as ``ros2 topic echo --no-arr``.
        no_str: replace strings by ``'<string length: <N>>'``, as ``--no-str``.
    """
    return OrderedDict(
        (name, _convert(getattr(message, name), truncate_length, no_arr, no_str))
        for name in field_names(message))


class _Dumper(yaml.SafeDumper):
    """SafeDumper that writes OrderedDicts as plain mappings in insertion order."""


_Dumper.add_representer(
    OrderedDict, lambda dumper, data: dumper.represent_mapping('tag:yaml.org,2002:map',
                                                               data.items()))


def _dump(data: Any, flow_style: bool) -> str:
    return yaml.dump(data, Dumper=_Dumper, allow_unicode=True, width=sys.maxsize,
                     default_flow_style=flow_style, sort_keys=False)


def message_to_yaml(message: object, *, truncate_length: int | None = DEFAULT_TRUNCATE_LENGTH,
                    no_arr: bool = False, no_str: bool = False, flow_style: bool = False) -> str:
    """A message as the YAML text ``ros2 topic echo`` prints (without the ``---`` separator).

    Args:
        message: an rclpy or rosbags message.
        truncate_length: strings and arrays longer than this are cut (None: never).
        no_arr: arrays as ``'<array type: T[N]>'``.
        no_str: strings as ``'<string length: <N>>'``.
        flow_style: one-line flow YAML (``{a: 1, b: {c: 2}}``) instead of block YAML.
    """
    return _dump(message_to_dict(message, truncate_length=truncate_length, no_arr=no_arr,
                                 no_str=no_str), flow_style)


def value_to_yaml(value: Any, *, truncate_length: int | None = DEFAULT_TRUNCATE_LENGTH,
                  no_arr: bool = False, no_str: bool = False, flow_style: bool = False) -> str:
    """Any field value (message, array or primitive) as YAML text; a primitive prints bare.

    ``value_to_yaml(1.5) == '1.5\\n'``, ``value_to_yaml('map') == 'map\\n'``.
    """
    if is_message(value):
        return message_to_yaml(value, truncate_length=truncate_length, no_arr=no_arr,
                               no_str=no_str, flow_style=flow_style)
    text = _dump(_convert(value, truncate_length, no_arr, no_str), flow_style)
    # A bare scalar document ends with an explicit end marker; ros2 prints the value alone.
    return text[:-len('...\n')] if text.endswith('\n...\n') else text


def get_field(message: object, path: str) -> Any:
    """The value at a dotted field path, e.g. ``get_field(pose_stamped, 'pose.position.x')``.

    Raises:
        FieldPathError: a component is not a field of the (sub)message, with the valid names.
    """
    value = message
    for part in [p for p in path.split('.') if p]:
        if not is_message(value):
            raise FieldPathError(f'field {path!r}: {part!r} follows a value that is not a message')
        names = field_names(value)
        if part not in names:
            raise FieldPathError(
                f'field {path!r}: {part!r} is not a field (fields: {", ".join(names)})')
        value = getattr(value, part)
    return value
