"""The one parser of ``ardrone_model.yaml``: its schema, shared by every reader of the file.

The LQR design (``collab_uav_control.model``), the state estimator
(``collab_uav_estimation.state_filters``) and the simulator's inner loops
(``collab_uav_sim.inner_loop``) each build their own view of the identified model from the mapping
this module validates, so a misspelled key or a wrong type is reported the same way, naming the file
and the key, by every node and command. The file's layout is documented in its header
(``collab-uav identify-model --write`` generates it).
"""
from __future__ import annotations

import os
from typing import Any

from collab_uav_common import schema as s
from collab_uav_common.config import config_dir, load_yaml
from collab_uav_common.errors import ConfigError

MODEL_FILE_NAME = 'ardrone_model.yaml'
#: The blocks the LQR design and the estimator need (the simulator reads any subset).
FULL_MODEL = ('ts', 'limits', 'yaw', 'axes')


def _matrix(rows: int, cols: int) -> s.Sequence:
    return s.Sequence(s.Sequence(s.Number(), length=cols), length=rows)


def _tf(required: tuple[str, ...], derived: tuple[str, ...]) -> s.Mapping:
    fields = {k: s.Field(s.Number()) for k in required}
    fields.update({k: s.Field(s.Number(), s.OPTIONAL) for k in derived})
    fields['devkit'] = s.Field(s.Mapping({}, rest=s.Number()), s.OPTIONAL)
    return s.Mapping(fields)


def _axis(n: int, tf: s.Mapping) -> s.Mapping:
    return s.Mapping({
        'state_names': s.Field(s.Sequence(s.Text(), length=n)),
        'state_units': s.Field(s.Sequence(s.Text(), length=n)),
        'input_name': s.Field(s.Text()),
        'input_unit': s.Field(s.Text()),
        'A': s.Field(_matrix(n, n)),
        'B': s.Field(_matrix(n, 1)),
        'tf': s.Field(tf),
        'table_max_error': s.Field(s.Number(low=0.0), s.OPTIONAL),
    })


_HORIZONTAL_TF = _tf(('a0', 'a1', 'b0', 'b1', 'c', 'g', 'attitude_state_scale'),
                     ('attitude_natural_frequency', 'attitude_damping', 'attitude_zero',
                      'attitude_dc_gain', 'velocity_time_constant', 'velocity_dc_gain'))
_VERTICAL_TF = _tf(('a', 'b0', 'b1'), ('vertical_speed_time_constant', 'vertical_speed_gain',
                                        'vertical_speed_feedthrough'))
_NUM_DEN = s.Mapping({'num': s.Field(s.Sequence(s.Number(), min_length=1)),
                      'den': s.Field(s.Sequence(s.Number(), min_length=1))})
_OPT = s.OPTIONAL

#: Every block is optional here; :func:`load_model_file` says which ones a reader requires.
MODEL_SCHEMA = s.Mapping({
    'ts': s.Field(s.Number(above=0.0), _OPT),
    'limits': s.Field(s.Mapping({k: s.Field(s.Number()) for k in
                                 ('euler_angle_max', 'control_vz_max', 'control_yaw')}), _OPT),
    'yaw': s.Field(s.OneOf((
        (s.Mapping({'rate_gain': s.Field(s.Number()), 'pole': s.Field(s.Number(), _OPT)}), None),
        (_NUM_DEN, None)), 'a mapping with rate_gain[, pole] or num and den'), _OPT),
    'axes': s.Field(s.Mapping({'x': s.Field(_axis(4, _HORIZONTAL_TF)),
                               'y': s.Field(_axis(4, _HORIZONTAL_TF)),
                               'z': s.Field(_axis(2, _VERTICAL_TF))}), _OPT),
    # the simulator's layout of the same loops (collab_uav_sim.inner_loop), magnitudes
    'pitch': s.Field(_NUM_DEN, _OPT),
    'roll': s.Field(_NUM_DEN, _OPT),
    'pitch_to_speed': s.Field(_NUM_DEN, _OPT),
    'roll_to_speed': s.Field(_NUM_DEN, _OPT),
    'vertical_speed': s.Field(s.OneOf((
        (s.Mapping({'gain': s.Field(s.Number()), 'time_constant': s.Field(s.Number())}), None),
        (_NUM_DEN, None)), 'a mapping with gain and time_constant, or num and den'), _OPT),
    'yaw_rate': s.Field(s.Mapping({'gain': s.Field(s.Number()),
                                   'time_constant': s.Field(s.Number(), _OPT)}), _OPT),
})


def default_model_file() -> str:
    """``ardrone_model.yaml`` of the configuration folder (``$COLLAB_UAV_CONFIG_DIR`` or packaged)."""
    return str(config_dir() / MODEL_FILE_NAME)


def model_from_mapping(data: Any, source: str | None = None,
                       require: tuple[str, ...] = FULL_MODEL) -> dict[str, Any]:
    """Validate a parsed model mapping (optionally under a top-level ``ardrone_model`` key).

    Raises
    ------
    ConfigError
        Naming ``source`` and the key: unknown or missing key, wrong type, shape or NaN.
    """
    if isinstance(data, dict) and isinstance(data.get('ardrone_model'), dict) and len(data) == 1:
        data = data['ardrone_model']
    checked = s.validate(MODEL_SCHEMA, data, source)
    for key in require:
        if key not in checked:
            raise ConfigError('missing', source=source, key=key)
    return checked


def load_model_file(path: str | os.PathLike[str] | None = None,
                    require: tuple[str, ...] = FULL_MODEL) -> tuple[dict[str, Any], str]:
    """Read and validate ``ardrone_model.yaml`` (or ``path``): (the mapping, the file read)."""
    source = str(path) if path is not None else default_model_file()
    return model_from_mapping(load_yaml(source), source, require), source
