"""Configuration files and node parameters: clear errors naming file and key."""
from __future__ import annotations

from dataclasses import dataclass

import pytest

from collab_uav_common.config import config_dir, load_yaml, require
from collab_uav_common.errors import ConfigError
from collab_uav_common.params import build_config, fields_of, param


@dataclass(frozen=True, kw_only=True)
class ExampleConfig:
    rate_hz: float = param(15.0, 'rate', unit='Hz', low=0.1, high=100.0)
    count: int = param(3, 'count', low=0, high=10)
    mode: str = param('a', 'mode', choices=('a', 'b'))
    enabled: bool = param(True, 'on')
    gains: list[float] = param([1.0, 2.0], 'gains')
    address: str = param(description='required, no default')

    def __post_init__(self):
        if len(self.gains) != 2:
            raise ConfigError('needs 2 values', key='gains')


def test_defaults_and_int_accepted_for_float():
    config = build_config(ExampleConfig, {'address': 'x', 'rate_hz': 20}, 'test.yaml')
    assert config.rate_hz == 20.0 and isinstance(config.rate_hz, float)
    assert config.gains == [1.0, 2.0] and config.count == 3


@pytest.mark.parametrize('values, key, words', [
    ({'address': 'x', 'rat_hz': 1.0}, 'rat_hz', 'unknown parameter'),
    ({'address': 'x', 'rate_hz': 'fast'}, 'rate_hz', 'expected a number'),
    ({'address': 'x', 'rate_hz': 1000.0}, 'rate_hz', 'above the maximum'),
    ({'address': 'x', 'count': 2.5}, 'count', 'expected an integer'),
    ({'address': 'x', 'enabled': 1}, 'enabled', 'expected true or false'),
    ({'address': 'x', 'mode': 'c'}, 'mode', 'not one of'),
    ({'address': 'x', 'gains': [1.0, float('nan')]}, 'gains', 'finite'),
    ({'address': 'x', 'gains': [1.0]}, 'gains', 'needs 2 values'),
    ({}, 'address', 'no default'),
])
def test_bad_values_name_the_file_and_key(values, key, words):
    with pytest.raises(ConfigError) as err:
        build_config(ExampleConfig, values, 'params file my.yaml')
    assert f"'{key}'" in str(err.value) and words in str(err.value)
    assert 'my.yaml' in str(err.value)


def test_fields_are_introspectable():
    names = [f.name for f in fields_of(ExampleConfig)]
    assert names == ['rate_hz', 'count', 'mode', 'enabled', 'gains', 'address']


def test_missing_config_file_is_a_clear_error(tmp_path):
    with pytest.raises(ConfigError, match='not found'):
        load_yaml(tmp_path / 'nope.yaml')
    with pytest.raises(ConfigError, match='not found'):
        load_yaml('no_such_config_file')


def test_malformed_yaml_is_a_clear_error(tmp_path):
    bad = tmp_path / 'bad.yaml'
    bad.write_text('a: [1, 2\n')
    with pytest.raises(ConfigError, match='not valid YAML'):
        load_yaml(bad)
    listing = tmp_path / 'list.yaml'
    listing.write_text('- 1\n- 2\n')
    with pytest.raises(ConfigError, match='mapping'):
        load_yaml(listing)


def test_require_checks_type_and_finiteness():
    assert require({'a': 2}, 'a', 'f.yaml', float) == 2.0
    with pytest.raises(ConfigError, match="f.yaml: key 'b': missing"):
        require({'a': 2}, 'b', 'f.yaml', float)
    with pytest.raises(ConfigError, match='finite'):
        require({'a': float('inf')}, 'a', 'f.yaml', float)
    with pytest.raises(ConfigError, match='boolean'):
        require({'a': True}, 'a', 'f.yaml', float)


def test_config_dir_can_be_overridden(monkeypatch, tmp_path):
    (tmp_path / 'x.yaml').write_text('k: 1\n')
    monkeypatch.setenv('COLLAB_UAV_CONFIG_DIR', str(tmp_path))
    assert config_dir() == tmp_path
    assert load_yaml('x') == {'k': 1}
