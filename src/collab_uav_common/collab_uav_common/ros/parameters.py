"""Declare a node's parameters from its config dataclass and read them once, validated.

rclpy silently accepts parameter-file keys that no node declares and rejects ``2`` for a float
parameter; here an unknown key or a wrong type stops the node with a message naming the file and the
key, and YAML integers are accepted for float parameters.
"""
from __future__ import annotations

import sys
from typing import Any, TypeVar

from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor
from rclpy.node import Node
from rclpy.parameter import Parameter

from collab_uav_common.errors import ConfigError
from collab_uav_common.params import FieldInfo, build_config, fields_of

T = TypeVar('T')

# Parameters that rclpy or the ROS tooling may pass to any node.
_GLOBAL_PARAMETERS = frozenset({'use_sim_time', 'start_type_description_service'})

_PARAM_TYPES = {
    'bool': Parameter.Type.BOOL,
    'int': Parameter.Type.INTEGER,
    'float': Parameter.Type.DOUBLE,
    'str': Parameter.Type.STRING,
    'float_list': Parameter.Type.DOUBLE_ARRAY,
    'int_list': Parameter.Type.INTEGER_ARRAY,
    'str_list': Parameter.Type.STRING_ARRAY,
}


def parameter_source(argv: list[str] | None = None) -> str:
    """Human-readable origin of the parameter overrides: the params files named on the command line."""
    argv = sys.argv if argv is None else argv
    files = [argv[i + 1] for i, a in enumerate(argv[:-1]) if a == '--params-file']
    return 'params file ' + ', '.join(files) if files else 'parameters'


def declare_config(node: Node, config_cls: type[T], *, argv: list[str] | None = None) -> T:
    """Declare every field of ``config_cls`` on ``node`` and return the validated config.

    Raises
    ------
    ConfigError
        On an unknown key, a missing required value, a wrong type, a value out of range, or a
        failed cross-field check; the message names the parameter source and the key.
    """
    source = parameter_source(argv)
    infos = fields_of(config_cls)
    known = {i.name for i in infos}
    # rclpy keeps the overrides of this node (from --params-file, -p, or parameter_overrides=) here.
    overrides: dict[str, Parameter] = dict(getattr(node, '_parameter_overrides', {}))
    for name in overrides:
        if name in known or name in _GLOBAL_PARAMETERS or name.startswith('qos_overrides.'):
            continue
        raise ConfigError(
            f'unknown parameter for node {node.get_name()!r} (known: {", ".join(sorted(known))})',
            source=source, key=name)
    values = {name: p.value for name, p in overrides.items() if name in known}
    config = build_config(config_cls, values, source)
    for info in infos:
        value = getattr(config, info.name)
        node.declare_parameter(info.name, _as_parameter_value(info, value),
                               _descriptor(info), ignore_override=True)
    return config


def _as_parameter_value(info: FieldInfo, value: Any) -> Any:
    if info.kind == 'float_list':
        return [float(v) for v in value]
    return value


def _descriptor(info: FieldInfo) -> ParameterDescriptor:
    spec = info.spec
    text = spec.description + (f' [{spec.unit}]' if spec.unit else '')
    if spec.choices:
        text += f' (one of: {", ".join(spec.choices)})'
    descriptor = ParameterDescriptor(description=text, read_only=spec.read_only,
                                     type=int(_PARAM_TYPES[info.kind].value))
    if spec.low is not None or spec.high is not None:
        if info.kind == 'float':
            descriptor.floating_point_range = [FloatingPointRange(
                from_value=float(spec.low if spec.low is not None else -sys.float_info.max),
                to_value=float(spec.high if spec.high is not None else sys.float_info.max),
                step=0.0)]
        elif info.kind == 'int':
            descriptor.integer_range = [IntegerRange(
                from_value=int(spec.low if spec.low is not None else -(2 ** 63)),
                to_value=int(spec.high if spec.high is not None else 2 ** 63 - 1), step=1)]
    return descriptor
