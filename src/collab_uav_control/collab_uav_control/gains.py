"""The controllers' gains, designed at start-up from the identified model and the LQR weights."""
from __future__ import annotations

from collab_uav_common.errors import ConfigError
from collab_uav_control.controllers import AxisGains, AxisStateMap


def vehicle_gains(vehicle: str, yaw_gain: float, model_file: str = '',
                  lqr_file: str = '') -> AxisGains:
    """LQR gains of ``vehicle`` ('front' or 'rear', code convention) from the model and weights.

    Empty file names use the packaged ``config/ardrone_model.yaml`` and ``config/lqr.yaml``.
    """
    from collab_uav_control.lqr_design import design_gains, load_lqr_weights
    from collab_uav_control.model import load_model

    if vehicle not in ('front', 'rear'):
        raise ConfigError(f'unknown vehicle {vehicle!r} (front or rear)')
    model = load_model(model_file or None)
    weights = load_lqr_weights(lqr_file or None)
    gains = design_gains(model, weights)[vehicle]
    # The relative model is (A, -B): the input's direct term changes sign with it.
    sign = 1.0 if vehicle == 'front' else -1.0
    maps = {}
    for axis in ('x', 'y', 'z'):
        tf = model.axis(axis).tf
        maps[axis] = AxisStateMap(attitude_scale=float(tf.get('attitude_state_scale', 1.0)),
                                  feedthrough=sign * float(tf.get('b1', 0.0)))
    return AxisGains(gains['x'], gains['y'], gains['z'], yaw_gain, maps['x'], maps['y'],
                     maps['z'])
