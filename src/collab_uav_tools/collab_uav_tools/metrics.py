"""The paper's figures of merit (section 7, Tables 5–7), from time series (pure numpy).

- Front UAV, per axis: the settling time to within 5 % of the step and the maximum overshoot.
- Relative position, per axis: with e(t) = relative reference − relative position, the settling time
  to |e| < 5 cm (the paper's criterion), the maximum |e| and the RMS of e.

Every time is measured from ``t0``, the first change of the front reference, and every statistic is
taken over [t0, end of run].
"""
from __future__ import annotations

import math

import numpy as np

RELATIVE_BAND_M = 0.05   # paper section 7.2: "settling time ... regarding a 5 cm criteria"
FRONT_BAND_FRACTION = 0.05  # "settling time (5%)"


def settling_time(t: np.ndarray, error: np.ndarray, band: float, t0: float) -> float | None:
    """Time after ``t0`` from which |error| stays within ``band`` to the end; None if it never
    does (or the run ends outside the band)."""
    t = np.asarray(t, dtype=float)
    e = np.asarray(error, dtype=float)
    keep = t >= t0 - 1e-9
    t, e = t[keep], e[keep]
    if t.size == 0:
        return None
    outside = np.abs(e) > band
    if not outside.any():
        return 0.0
    last = int(np.nonzero(outside)[0][-1])
    if last == t.size - 1:
        return None
    return float(t[last + 1] - t0)


def front_axis_metrics(t: np.ndarray, position: np.ndarray, reference: np.ndarray,
                       t0: float) -> dict[str, float | None]:
    """Settling time (5 % of the step) and maximum overshoot [m] of one front axis.

    ``reference`` is the reference in force at each sample. An axis whose reference did not step
    has no settling time (None) and reports its largest deviation from the reference instead of an
    overshoot, under ``max_deviation_m``.
    """
    t = np.asarray(t, dtype=float)
    p = np.asarray(position, dtype=float)
    r = np.asarray(reference, dtype=float)
    before = r[t < t0 - 1e-9]
    initial = float(before[-1]) if before.size else float(r[0])
    final = float(r[-1])
    step = final - initial
    after = t >= t0 - 1e-9
    deviation = float(np.max(np.abs(p[after] - r[after]))) if after.any() else math.nan
    if abs(step) < 1e-9:
        return {'settling_time_s': None, 'overshoot_m': None, 'step_m': 0.0,
                'max_deviation_m': deviation}
    band = FRONT_BAND_FRACTION * abs(step)
    settle = settling_time(t, p - final, band, t0)
    overshoot = float(max(0.0, np.max((p[after] - final) * math.copysign(1.0, step))))
    return {'settling_time_s': settle, 'overshoot_m': overshoot, 'step_m': step,
            'max_deviation_m': deviation}


def relative_axis_metrics(t: np.ndarray, relative_position: np.ndarray,
                          relative_reference: np.ndarray, t0: float) -> dict[str, float | None]:
    """Settling time (|e| < 5 cm), maximum |e| and RMS of e for one relative axis."""
    t = np.asarray(t, dtype=float)
    e = np.asarray(relative_reference, dtype=float) - np.asarray(relative_position, dtype=float)
    after = t >= t0 - 1e-9
    ea = e[after]
    if ea.size == 0:
        return {'settling_time_s': None, 'max_error_m': math.nan, 'rms_error_m': math.nan}
    return {'settling_time_s': settling_time(t, e, RELATIVE_BAND_M, t0),
            'max_error_m': float(np.max(np.abs(ea))),
            'rms_error_m': float(np.sqrt(np.mean(ea ** 2)))}


def piecewise_reference(sample_times: np.ndarray, change_times: np.ndarray,
                        values: np.ndarray, default: np.ndarray | None = None) -> np.ndarray:
    """The reference in force at each sample time, from (activation time, value) changes."""
    sample_times = np.asarray(sample_times, dtype=float)
    values = np.asarray(values, dtype=float)
    if values.size == 0:
        if default is None:
            raise ValueError('no reference values and no default')
        return np.tile(np.asarray(default, dtype=float), (sample_times.size, 1))
    order = np.argsort(change_times, kind='stable')
    change_times = np.asarray(change_times, dtype=float)[order]
    values = values[order]
    idx = np.searchsorted(change_times, sample_times + 1e-9, side='right') - 1
    out = values[np.clip(idx, 0, None)]
    if default is not None:
        out = np.where((idx < 0)[:, None], np.asarray(default, dtype=float)[None, :], out)
    return out


def first_change_time(change_times: np.ndarray, values: np.ndarray) -> float | None:
    """Time of the first reference change (a value different from the first one)."""
    values = np.asarray(values, dtype=float)
    order = np.argsort(change_times, kind='stable')
    times = np.asarray(change_times, dtype=float)[order]
    values = values[order]
    for i in range(1, len(values)):
        if np.any(np.abs(values[i] - values[0]) > 1e-9):
            return float(times[i])
    return None
