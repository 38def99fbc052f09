"""Locate and load the YAML configuration files that ship with collab_uav.

The files live inside this Python package (``collab_uav_common/config/``) so that they are found the
same way in a pip install, an editable install and a colcon build (``importlib.resources``), and never
through the ament index at run time. The repository's top-level ``config/`` is a link to that folder,
so ``--params-file config/front_autopilot.yaml`` works from a checkout.

Set ``COLLAB_UAV_CONFIG_DIR`` to use a folder of your own instead (same file names).
"""
from __future__ import annotations

import os
from collections.abc import Mapping
from importlib import resources
from pathlib import Path
from typing import Any

import yaml

from collab_uav_common import schema
from collab_uav_common.errors import ConfigError

CONFIG_DIR_ENV = 'COLLAB_UAV_CONFIG_DIR'


def config_dir() -> Path:
    """Folder holding the configuration files (``$COLLAB_UAV_CONFIG_DIR`` or the packaged one)."""
    override = os.environ.get(CONFIG_DIR_ENV)
    if override:
        return Path(override)
    return Path(str(resources.files('collab_uav_common') / 'config'))


def config_path(name: str) -> Path:
    """Path of a configuration file by name (``'lqr'``, ``'lqr.yaml'`` or ``'scenarios/step_x'``).

    Raises
    ------
    ConfigError
        If the file does not exist.
    """
    rel = name if name.endswith(('.yaml', '.yml')) else name + '.yaml'
    path = config_dir() / rel
    if not path.is_file():
        raise ConfigError('configuration file not found', source=str(path))
    return path


def resolve_path(path_or_name: str | os.PathLike[str]) -> Path:
    """An existing file's path, or a configuration file's by name (``'lqr'``, ``'scenarios/x'``).

    Raises
    ------
    ConfigError
        If the file does not exist.
    """
    path = Path(path_or_name)
    if path.is_file():
        return path
    text = str(path_or_name)
    if os.sep in text.replace('scenarios/', '', 1) or path.is_absolute():
        raise ConfigError('configuration file not found', source=str(path))
    return config_path(text)


def load_yaml(path_or_name: str | os.PathLike[str]) -> dict[str, Any]:
    """Load a YAML mapping from a path, or from a packaged config file by name.

    Raises
    ------
    ConfigError
        If the file is missing, is not valid YAML, or its top level is not a mapping.
    """
    path = resolve_path(path_or_name)
    try:
        with open(path, encoding='utf-8') as stream:
            data = yaml.safe_load(stream)
    except yaml.YAMLError as err:
        raise ConfigError(f'not valid YAML: {_yaml_reason(err)}', source=str(path)) from None
    except OSError as err:
        raise ConfigError(f'cannot read: {err.strerror}', source=str(path)) from None
    if data is None:
        data = {}
    if not isinstance(data, dict):
        raise ConfigError('top level must be a mapping', source=str(path))
    return data


def require(mapping: Mapping[str, Any], key: str, source: str, kind: type | tuple[type, ...]
            | None = None) -> Any:
    """Fetch ``mapping[key]`` or raise a ConfigError that names the source file and key.

    ``kind`` (optional) checks the type by the schema's rules (:mod:`collab_uav_common.schema`):
    ``float`` accepts YAML integers too and rejects NaN/inf and booleans.
    """
    if key not in mapping:
        raise ConfigError('missing', source=source, key=key)
    if kind is None:
        return mapping[key]
    return schema.validate(_kind_schema(kind), mapping[key], source, key)


def reject_unknown_keys(mapping: Mapping[str, Any], allowed: set[str] | frozenset[str],
                        source: str, prefix: str = '') -> None:
    """Raise ConfigError naming the first key of ``mapping`` that is not in ``allowed``."""
    declared = {key: schema.Field(schema.Anything(), schema.OPTIONAL) for key in allowed}
    schema.validate(schema.Mapping(declared), mapping, source, prefix.rstrip('.'))


_KIND_SCHEMAS: dict[type, schema.Schema] = {
    float: schema.Number(), int: schema.Integer(), bool: schema.Boolean(), str: schema.Text(),
    dict: schema.Mapping({}, rest=schema.Anything()),
    list: schema.Sequence(schema.Anything(), as_list=True),
}


def _kind_schema(kind: type | tuple[type, ...]) -> schema.Schema:
    kinds = kind if isinstance(kind, tuple) else (kind,)
    nodes = tuple((_KIND_SCHEMAS[k], None) for k in kinds)
    return nodes[0][0] if len(nodes) == 1 else schema.OneOf(nodes)


def _yaml_reason(err: yaml.YAMLError) -> str:
    """PyYAML's multi-line message as one line: the problem and where it is."""
    problem = getattr(err, 'problem', None)
    mark = getattr(err, 'problem_mark', None)
    if problem and mark is not None:
        return f'{problem} at line {mark.line + 1}, column {mark.column + 1}'
    return ' '.join(str(err).split())


def load_validated(file_schema: schema.Schema, path_or_name: str | os.PathLike[str]
                   ) -> tuple[Any, str]:
    """Read a YAML file (a path, or a configuration file by name) and validate it by
    ``file_schema``; returns the validated value and the path it was read from."""
    path = resolve_path(path_or_name)
    return schema.validate(file_schema, load_yaml(path), path), str(path)
