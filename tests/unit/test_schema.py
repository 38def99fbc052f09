"""collab_uav_common.schema: typed values out, one located ConfigError for every bad value."""
from __future__ import annotations

from dataclasses import dataclass, field

import pytest

from collab_uav_common import schema as s
from collab_uav_common.config import load_validated
from collab_uav_common.errors import ConfigError

AXIS = s.Mapping({'Q': s.Field(s.Sequence(s.Number(low=0.0), length=2)),
                  'R': s.Field(s.Number(above=0.0)),
                  'name': s.Field(s.Text(choices=('x', 'z')), 'x'),
                  'note': s.Field(s.Text(), s.OPTIONAL)})
DOC = s.Mapping({'axes': s.Field(s.Sequence(AXIS, min_length=1)), 'on': s.Field(s.Boolean(), True),
                 'n': s.Field(s.Integer(low=1), 4)})


def test_valid_values_come_out_typed_with_defaults():
    got = s.validate(DOC, {'axes': [{'Q': [3, 1.5], 'R': 20}]}, 'f.yaml')
    assert got == {'axes': ({'Q': (3.0, 1.5), 'R': 20.0, 'name': 'x'},), 'on': True, 'n': 4}
    assert type(got['axes'][0]['R']) is float and 'note' not in got['axes'][0]


@pytest.mark.parametrize('data, key, words', [
    ({'axes': [{'Q': [3, 1], 'R': -1.0}]}, 'axes[0].R', 'must be > 0.0'),
    ({'axes': [{'Q': [3, -1], 'R': 1.0}]}, 'axes[0].Q[1]', 'below the minimum 0.0'),
    ({'axes': [{'Q': [3], 'R': 1.0}]}, 'axes[0].Q', 'expected a list of 2 numbers'),
    ({'axes': [{'Q': [3, 1], 'Rr': 1.0}]}, 'axes[0].Rr', 'unknown key (allowed: Q, R, name, note)'),
    ({'axes': [{'Q': [3, 1]}]}, 'axes[0].R', 'missing'),
    ({'axes': [{'Q': [3, 1], 'R': '1'}]}, 'axes[0].R', "expected a number, got a string '1'"),
    ({'axes': [{'Q': [3, 1], 'R': True}]}, 'axes[0].R', 'got a boolean'),
    ({'axes': [{'Q': [3, float('nan')], 'R': 1}]}, 'axes[0].Q[1]', 'must be finite'),
    ({'axes': [{'Q': [3, 1], 'R': 1, 'name': 'y'}]}, 'axes[0].name', "'y' is not one of x, z"),
    ({'axes': []}, 'axes', 'at least 1'),
    ({'axes': [{'Q': [3, 1], 'R': 1}], 'on': 1}, 'on', 'expected true or false'),
    ({'axes': [{'Q': [3, 1], 'R': 1}], 'n': 2.0}, 'n', 'expected an integer'),
    ({'axes': [{'Q': [3, 1], 'R': 1}], 'n': 0}, 'n', 'below the minimum 1'),
    ({'axes': 'x'}, 'axes', 'expected a list of mappings'),
])
def test_every_bad_value_names_the_file_and_the_key_path(data, key, words):
    with pytest.raises(ConfigError) as err:
        s.validate(DOC, data, 'f.yaml')
    assert err.value.source == 'f.yaml' and err.value.key == key
    assert str(err.value).startswith(f"f.yaml: key '{key}': ") and words in str(err.value)


def test_a_mapping_with_rest_validates_undeclared_keys_instead_of_rejecting_them():
    free = s.Mapping({'a': s.Field(s.Number())}, rest=s.Number())
    assert s.validate(free, {'a': 1, 'b': 2}) == {'a': 1.0, 'b': 2.0}
    with pytest.raises(ConfigError, match="key 'b': expected a number"):
        s.validate(free, {'a': 1, 'b': 'x'})


def test_one_of_takes_the_first_alternative_that_fits_and_converts_it():
    drag = s.OneOf(((s.Text(choices=('model',)), None), (s.Number(), lambda v: (v, v)),
                    (s.Sequence(s.Number(), length=2), None)), "'model' or numbers")
    assert s.validate(drag, 'model') == 'model'
    assert s.validate(drag, 2) == (2.0, 2.0)
    assert s.validate(drag, [1, 2]) == (1.0, 2.0)
    with pytest.raises(ConfigError, match="key 'v.drag': expected 'model' or numbers, got a str"):
        s.validate(drag, 'other', key='v.drag')


@dataclass(frozen=True)
class Inner:
    gain: float = 1.0
    size: tuple[float, float] = (1.0, 2.0)


@dataclass(frozen=True)
class Outer:
    name: str
    steps: int = 4
    inner: Inner = field(default_factory=Inner)
    items: tuple[Inner, ...] = ()

    def __post_init__(self):
        if self.steps > 10:
            raise ConfigError('at most 10', key='steps')


def test_a_record_builds_a_dataclass_from_its_type_hints_keeping_absent_defaults():
    got = s.build_record(Outer, {'name': 'a', 'inner': {'gain': 2}, 'items': [{}, None]}, 'o.yaml')
    assert got == Outer('a', 4, Inner(2.0), (Inner(), Inner()))
    with pytest.raises(ConfigError, match="o.yaml: key 'name': missing"):
        s.build_record(Outer, {}, 'o.yaml')
    with pytest.raises(ConfigError, match="o.yaml: key 'inner.size': expected a list of 2"):
        s.build_record(Outer, {'name': 'a', 'inner': {'size': [1]}}, 'o.yaml')
    with pytest.raises(ConfigError, match="o.yaml: key 'inner.gian': unknown key"):
        s.build_record(Outer, {'name': 'a', 'inner': {'gian': 1}}, 'o.yaml')
    # a cross-field check of the dataclass is located in the file too
    with pytest.raises(ConfigError, match="o.yaml: key 'steps': at most 10"):
        s.build_record(Outer, {'name': 'a', 'steps': 11}, 'o.yaml')


def test_load_reads_a_file_and_names_it(tmp_path):
    f = tmp_path / 'w.yaml'
    f.write_text('axes: [{Q: [1, 2], R: 0}]\n')
    with pytest.raises(ConfigError, match=f"{f}: key 'axes\\[0\\].R': must be > 0.0"):
        load_validated(DOC, f)
    f.write_text('axes: [{Q: [1, 2], R: 1}\n')
    with pytest.raises(ConfigError, match=r'w.yaml: not valid YAML: .* at line 2, column 1$'):
        load_validated(DOC, f)
    with pytest.raises(ConfigError, match='absent.yaml: configuration file not found'):
        load_validated(DOC, tmp_path / 'absent.yaml')
