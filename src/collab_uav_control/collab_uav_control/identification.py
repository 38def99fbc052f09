"""Identify the AR.Drone linear model from the paper's LQR gain tables (Tables 1-4).

The paper does not print its models.  It does print the weights (Tables 1, 2) and the
resulting discrete LQR gains (Tables 3, 4) at Ts = 0.065 s, for the front UAV (model
(A, B)) and the rear UAV (relative model (A, -B)).  Starting from the AR.Drone Simulink
DevKit transfer functions (the paper's Sec. 7 uses that DevKit), this module fits the
physical transfer-function parameters so that ``control.dlqr`` of the ZOH-discretised model
reproduces every table entry.  Per horizontal axis 6 parameters (attitude loop a0, a1,
b0, b1; velocity loop c, g) meet 8 equations (front + rear); Z has 3 parameters for 4.

The fit is a regularised least squares (scipy.optimize.least_squares):

    r = [ (K_model(p) - K_table) / sigma ,  prior_weight * log(p / p_devkit) ]

with sigma = 5e-5 (half the last printed digit of the tables), so that among the parameter
sets that reproduce the tables the one closest to the DevKit is chosen.

Usage::

    collab-uav identify-model            # print fit and residuals
    collab-uav identify-model --explore  # also the alternative structures
    collab-uav identify-model --write    # regenerate config/ardrone_model.yaml
"""

from __future__ import annotations

import argparse
import math
import sys
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import yaml
from scipy.optimize import least_squares

from collab_uav_control.lqr_design import LqrDesignError, dlqr_gain
from collab_uav_control.model import (
    default_model_path,
    horizontal_axis_matrices,
    vertical_axis_matrices,
)
from collab_uav_control.paper_convention import paper_gains, paper_weights, to_paper_convention

__all__ = [
    "TS",
    "EULER_ANGLE_MAX",
    "CONTROL_VZ_MAX",
    "CONTROL_YAW",
    "DEVKIT",
    "AxisFit",
    "axis_matrices",
    "paper_axis_gains",
    "fit_axis",
    "identify",
    "model_document",
    "main",
]

TS = 0.065  # [s] paper Sec. 7.1
EULER_ANGLE_MAX = math.radians(12.0)  # [rad] ardrone_autonomy default
CONTROL_VZ_MAX = 0.7  # [m/s]
CONTROL_YAW = math.radians(100.0)  # [rad/s]
SIGMA = 5e-5  # half a unit of the tables' last digit
DEFAULT_PRIOR_WEIGHT = 30.0

# AR.Drone Simulink DevKit models (reference/vision_filters.md Sec. 5.1), magnitudes:
#   pitch: theta/u = (b1 s + b0)/(s^2 + a1 s + a0),   u/theta = -g/(s + c)   (FRD)
#   roll:  phi/u   = (b1 s + b0)/(s^2 + a1 s + a0),   v/phi   = +g/(s + c)   (FRD)
#   height: h/u_z  = (b1 s + b0)/(s (s + a));  yaw: psi/u = 1.26527/(s + 0.005879)
DEVKIT: dict[str, dict[str, float]] = {
    "x": {"a0": 11.9184, "a1": 3.9784, "b0": 4.8661, "b1": 2.5139, "c": 0.6650, "g": 6.1543},
    "y": {"a0": 12.6865, "a1": 4.2683, "b0": 3.5236, "b1": 1.4834, "c": 0.4596, "g": 4.7737},
    "z": {"a": 5.81998, "b0": 5.15291, "b1": 0.15265},
    "yaw": {"rate_gain": 1.26527, "pole": 0.005879},
}
_PARAM_NAMES = {"x": ("a0", "a1", "b0", "b1", "c", "g"), "y": ("a0", "a1", "b0", "b1", "c", "g"),
                "z": ("a", "b0", "b1")}

# Code-convention signs of the numerator (command -> attitude) and of g (attitude -> accel):
# X: linear.x > 0 pitches nose-down (FLU pitch > 0) and nose-down accelerates forward.
# Y: linear.y > 0 rolls left-side-down (FLU roll < 0) and roll < 0 accelerates left (+y).
_CODE_SIGNS = {"x": (1.0, 1.0), "y": (-1.0, -1.0)}

# Attitude-state unit [rad per state unit]: X in rad; the paper's Y table is reproduced only
# with the roll state in command units (roll / euler_angle_max), see the docs.
ATTITUDE_STATE_SCALE = {"x": 1.0, "y": EULER_ANGLE_MAX}


def axis_matrices(
    axis: str, params: dict[str, float], scale: float | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """Code-convention continuous (A, B) of an axis from MAGNITUDE parameters.

    Args:
        axis: 'x', 'y' or 'z'.
        params: DevKit-style magnitudes (keys of DEVKIT[axis]), all > 0.
        scale: attitude-state unit [rad per unit] (horizontal axes); None = the default.
    """
    if axis == "z":
        return vertical_axis_matrices(params["a"], params["b0"], params["b1"])
    s_num, s_g = _CODE_SIGNS[axis]
    sc = ATTITUDE_STATE_SCALE[axis] if scale is None else scale
    return horizontal_axis_matrices(
        params["a0"], params["a1"], s_num * params["b0"], s_num * params["b1"],
        params["c"], s_g * params["g"], sc,
    )


def paper_axis_gains(
    axis: str, params: dict[str, float], scale: float | None = None, ts: float = TS
) -> dict[str, np.ndarray]:
    """Front and rear gains of one axis in the PAPER convention (comparable with Tables 3/4).

    Uses the paper's weights (Tables 1/2); the rear uses the relative model (A, -B).
    """
    a, b = axis_matrices(axis, params, scale)
    w = paper_weights()
    out = {}
    for vehicle, bm in (("front", b), ("rear", -b)):
        q, r = w[vehicle][axis]
        k = dlqr_gain(a, bm, np.diag(q), r, ts).reshape(-1)
        out[vehicle] = to_paper_convention(vehicle, axis, k)
    return out


def _residual_vector(axis: str, gains: dict[str, np.ndarray]) -> np.ndarray:
    table = paper_gains()
    return np.concatenate([gains[v] - table[v][axis] for v in ("front", "rear")])


def max_table_error(axis: str, params: dict[str, float], scale: float | None = None) -> float:
    """Largest |K_model - K_table| over front and rear entries of one axis."""
    return float(np.max(np.abs(_residual_vector(axis, paper_axis_gains(axis, params, scale)))))


@dataclass(frozen=True)
class AxisFit:
    """Result of one axis fit.

    Attributes:
        axis: 'x', 'y' or 'z'.
        params: fitted magnitudes (same keys as DEVKIT[axis]).
        devkit_max_error: max |K - table| of the DevKit parameters (same structure).
        max_error: max |K - table| after the fit.
        residuals: K - table, front entries then rear entries.
        gains: paper-convention gains {'front': K, 'rear': K}.
    """

    axis: str
    params: dict[str, float]
    devkit_max_error: float
    max_error: float
    residuals: np.ndarray
    gains: dict[str, np.ndarray]


def fit_axis(
    axis: str, prior_weight: float = DEFAULT_PRIOR_WEIGHT, scale: float | None = None
) -> AxisFit:
    """Fit one axis's magnitudes to Tables 3/4 starting from (and regularised to) the DevKit."""
    names = _PARAM_NAMES[axis]
    p0 = np.array([DEVKIT[axis][k] for k in names])
    n_res = 2 * (2 if axis == "z" else 4)

    def to_params(lp: np.ndarray) -> dict[str, float]:
        return {k: float(v) for k, v in zip(names, p0 * np.exp(lp), strict=True)}

    def residuals(lp: np.ndarray) -> np.ndarray:
        try:
            r = _residual_vector(axis, paper_axis_gains(axis, to_params(lp), scale)) / SIGMA
        except LqrDesignError:
            r = np.full(n_res, 1e6)  # unstabilisable trial point: push the solver away
        return np.concatenate([r, prior_weight * lp])

    sol = least_squares(residuals, np.zeros(len(names)), method="trf", xtol=1e-12,
                        ftol=1e-12, gtol=1e-12)
    params = to_params(sol.x)
    gains = paper_axis_gains(axis, params, scale)
    res = _residual_vector(axis, gains)
    return AxisFit(axis, params, max_table_error(axis, DEVKIT[axis], scale),
                   float(np.max(np.abs(res))), res, gains)


def identify(prior_weight: float = DEFAULT_PRIOR_WEIGHT) -> dict[str, AxisFit]:
    """Fit X, Y and Z."""
    return {axis: fit_axis(axis, prior_weight) for axis in ("x", "y", "z")}


_STATES = {
    "x": (["x", "vx", "pitch", "pitch_rate_state"], ["m", "m/s", "rad", "rad/s"],
          "cmd_vel.linear.x",
          "1 (DevKit pitch command; positive tilts nose-down, 1 ~ euler_angle_max)"),
    "y": (["y", "vy", "roll_n", "roll_rate_state_n"], ["m", "m/s", "1", "1/s"],
          "cmd_vel.linear.y",
          "1 (DevKit roll command; positive tilts left-side-down, 1 ~ euler_angle_max)"),
    "z": (["z", "vz_state"], ["m", "m/s"],
          "cmd_vel.linear.z", "1 (DevKit vertical-speed command; positive climbs)"),
}


def _f(x: float) -> float:
    return float(round(float(x), 10))


def _tf_block(axis: str, p: dict[str, float]) -> dict[str, Any]:
    """Signed code-convention TF parameters plus derived, human-readable quantities."""
    if axis == "z":
        return {
            "a": _f(p["a"]), "b0": _f(p["b0"]), "b1": _f(p["b1"]),
            "vertical_speed_time_constant": _f(1.0 / p["a"]),
            "vertical_speed_gain": _f(p["b0"] / p["a"]),
            "vertical_speed_feedthrough": _f(p["b1"]),
            "devkit": {k: _f(v) for k, v in DEVKIT["z"].items()},
        }
    s_num, s_g = _CODE_SIGNS[axis]
    wn = math.sqrt(p["a0"])
    return {
        "a0": _f(p["a0"]), "a1": _f(p["a1"]),
        "b0": _f(s_num * p["b0"]), "b1": _f(s_num * p["b1"]),
        "c": _f(p["c"]), "g": _f(s_g * p["g"]),
        "attitude_state_scale": _f(ATTITUDE_STATE_SCALE[axis]),
        "attitude_natural_frequency": _f(wn),
        "attitude_damping": _f(p["a1"] / (2.0 * wn)),
        "attitude_zero": _f(-p["b0"] / p["b1"]),
        "attitude_dc_gain": _f(s_num * p["b0"] / p["a0"]),
        "velocity_time_constant": _f(1.0 / p["c"]),
        "velocity_dc_gain": _f(s_g * p["g"] / p["c"]),
        "devkit": {k: _f(v) for k, v in DEVKIT[axis].items()},
    }


def model_document(fits: dict[str, AxisFit]) -> dict[str, Any]:
    """The ardrone_model.yaml content (code convention) for the given fits."""
    axes: dict[str, Any] = {}
    for axis in ("x", "y", "z"):
        names, units, inp, inp_unit = _STATES[axis]
        a, b = axis_matrices(axis, fits[axis].params)
        axes[axis] = {
            "state_names": names,
            "state_units": units,
            "input_name": inp,
            "input_unit": inp_unit,
            "A": [[_f(v) for v in row] for row in a],
            "B": [[_f(v) for v in row] for row in b],
            "tf": _tf_block(axis, fits[axis].params),
            "table_max_error": _f(fits[axis].max_error),
        }
    return {
        "ts": TS,
        "limits": {
            "euler_angle_max": _f(EULER_ANGLE_MAX),
            "control_vz_max": CONTROL_VZ_MAX,
            "control_yaw": _f(CONTROL_YAW),
        },
        "yaw": {"rate_gain": DEVKIT["yaw"]["rate_gain"], "pole": DEVKIT["yaw"]["pole"]},
        "axes": axes,
        **inner_loop_blocks(fits),
    }


def inner_loop_blocks(fits: dict[str, AxisFit]) -> dict[str, Any]:
    """The same identified loops in the simulator's layout (collab_uav_sim.inner_loop).

    Magnitudes, descending powers of s: pitch/roll command -> angle [rad], angle -> speed
    [m/s], vertical-speed first order (gain, time constant; the small feed-through b1 is
    dropped there), yaw-rate gain.  The simulator applies the REP 103 signs itself.
    """
    px, py, pz = fits["x"].params, fits["y"].params, fits["z"].params
    return {
        "pitch": {"num": [_f(px["b1"]), _f(px["b0"])], "den": [1.0, _f(px["a1"]), _f(px["a0"])]},
        "roll": {"num": [_f(py["b1"]), _f(py["b0"])], "den": [1.0, _f(py["a1"]), _f(py["a0"])]},
        "pitch_to_speed": {"num": [_f(px["g"])], "den": [1.0, _f(px["c"])]},
        "roll_to_speed": {"num": [_f(py["g"])], "den": [1.0, _f(py["c"])]},
        "vertical_speed": {"gain": _f(pz["b0"] / pz["a"]), "time_constant": _f(1.0 / pz["a"])},
        "yaw_rate": {"gain": DEVKIT["yaw"]["rate_gain"]},
    }


_HEADER = """\
# Identified linear AR.Drone 2.0 model, CODE convention (REP 103: ENU world, FLU body,
# ardrone_autonomy cmd_vel inputs).  GENERATED by
#   collab-uav identify-model --write
# (docs/model_identification.md).  Do not edit A/B by hand: the loader checks that they agree
# with the tf parameters.
#
# ts [s]: controller/filter sample time (paper Sec. 7.1).
# limits: euler_angle_max [rad] (full-scale pitch/roll command), control_vz_max [m/s]
#   (full-scale vertical-speed command), control_yaw [rad/s] (full-scale yaw-rate command).
# yaw: yaw / u_yaw = rate_gain / (s + pole)  (DevKit ssYaw; positive CCW seen from above).
# axes.<x|y>: states [p, v, att/attitude_state_scale, (att_rate - b1*u)/attitude_state_scale]
#   attitude / u   = (b1 s + b0) / (s^2 + a1 s + a0)   [rad per unit command]
#   velocity / att = g / (s + c)                         [m/s per rad]
#   attitude_state_scale [rad per state unit]: 1 for X (pitch in rad); euler_angle_max for Y
#   (the roll state is in command units).  x: pitch FLU (nose-down +), velocity forward;
#   y: roll FLU (right-side-down +), velocity leftward.
#   attitude_natural_frequency [rad/s] = sqrt(a0); attitude_damping = a1/(2 sqrt(a0));
#   attitude_zero [rad/s] = -b0/b1 (s-plane location); attitude_dc_gain [rad/unit] = b0/a0;
#   velocity_time_constant [s] = 1/c; velocity_dc_gain [(m/s)/rad] = g/c.
# axes.z: states [z up, vz - b1*u];  vz / u_z = (b1 s + b0)/(s + a):
#   vertical_speed_time_constant [s] = 1/a, vertical_speed_gain [(m/s)/unit] = b0/a,
#   vertical_speed_feedthrough = b1.
# devkit: the AR.Drone Simulink DevKit values the fit started from (magnitudes).
# table_max_error: max |K - paper Tables 3/4| of this model (paper convention).
# pitch, roll, pitch_to_speed, roll_to_speed, vertical_speed, yaw_rate (at the end): the same
#   loops as magnitudes in the simulator's layout (collab_uav_sim.inner_loop); generated from
#   axes.*.tf, checked against it by collab_uav_control.model.load_model.
"""


def write_model(fits: dict[str, AxisFit], path: Path) -> None:
    """Write the model YAML (header comment + document)."""
    body = yaml.safe_dump(model_document(fits), sort_keys=False, default_flow_style=None,
                          width=100)
    path.write_text(_HEADER + body, encoding="utf-8")


def _fmt(v: Sequence[float]) -> str:
    return "[" + " ".join(f"{x:+.4f}" for x in v) + "]"


def _report(fits: dict[str, AxisFit]) -> str:
    lines = [f"Regularised fit (sigma {SIGMA:g}, prior weight {DEFAULT_PRIOR_WEIGHT:g})", ""]
    table = paper_gains()
    for axis, fit in fits.items():
        lines.append(f"axis {axis}: DevKit-only max |dK| = {fit.devkit_max_error:.2e}, "
                     f"fitted max |dK| = {fit.max_error:.2e}")
        for k, v in fit.params.items():
            d = DEVKIT[axis][k]
            pct = 100.0 * (v / d - 1.0)
            lines.append(f"    {k:>3} = {v:10.5f}   (DevKit {d:9.5f}, {pct:+6.1f} %)")
        for vehicle in ("front", "rear"):
            lines.append(f"    {vehicle:5} model {_fmt(fit.gains[vehicle])}  "
                         f"paper {_fmt(table[vehicle][axis])}")
        lines.append("")
    return "\n".join(lines)


def _explore() -> str:
    """Alternative structures tried (documented in docs/model_identification.md)."""
    out = ["Alternative structures (DevKit parameters unless noted), max |dK| front+rear:"]
    table = paper_gains()
    w = paper_weights()

    def err(axis: str, a: np.ndarray, b: np.ndarray, signs: np.ndarray, su: float) -> float:
        worst = 0.0
        for vehicle, bm in (("front", b), ("rear", -b)):
            q, r = w[vehicle][axis]
            k = su * dlqr_gain(a, bm, np.diag(q), r, TS).reshape(-1) * signs
            worst = max(worst, float(np.max(np.abs(k - table[vehicle][axis]))))
        return worst

    # Paper-convention models straight from the DevKit (no sign transform needed).
    for axis, sg in (("x", -1.0), ("y", 1.0)):
        p = DEVKIT[axis]
        a0, a1, b0, b1, c, g = (p[k] for k in _PARAM_NAMES[axis])
        g *= sg
        one = np.ones(4)
        # 1. attitude without its numerator zero: theta'' = -a0 theta - a1 q + b0 u
        a = np.array([[0, 1, 0, 0], [0, -c, g, 0], [0, 0, 0, 1], [0, 0, -a0, -a1]], dtype=float)
        b = np.array([[0], [0], [0], [b0]])
        e = err(axis, a, b, one, 1)
        out.append(f"  {axis}: [p, v, att, att_rate], no zero        : {e:.2e}")
        # 2. observer canonical attitude: att' = -a1 att + w + b1 u, w' = -a0 att + b0 u
        a = np.array([[0, 1, 0, 0], [0, -c, g, 0], [0, 0, -a1, 1], [0, 0, -a0, 0]], dtype=float)
        b = np.array([[0], [0], [b1], [b0]])
        e = err(axis, a, b, one, 1)
        out.append(f"  {axis}: [p, v, att, w] observer canonical  : {e:.2e}")
        # 3. chosen structure, attitude state in rad
        out.append(f"  {axis}: [p, v, att, att_rate - b1 u], rad   : "
                   f"{max_table_error(axis, p, 1.0):.2e}")
    # Y with the roll-state unit left free (unregularised), DevKit dynamics otherwise.
    def y_scale_res(ls: np.ndarray) -> np.ndarray:
        return _residual_vector("y", paper_axis_gains("y", DEVKIT["y"], float(np.exp(ls[0]))))
    sol = least_squares(y_scale_res, [math.log(0.2)])
    out.append(f"  y: DevKit dynamics, best roll-state unit {math.exp(sol.x[0]):.4f} rad "
               f"(euler_angle_max {EULER_ANGLE_MAX:.4f}): {np.max(np.abs(sol.fun)):.2e}")
    # Y with the roll-state unit as a free (unpenalised) parameter, dynamics regularised.
    names = _PARAM_NAMES["y"]
    p0 = np.array([DEVKIT["y"][k] for k in names])

    def y_free_res(x: np.ndarray) -> np.ndarray:
        pars = {k: float(v) for k, v in zip(names, p0 * np.exp(x[:6]), strict=True)}
        r = _residual_vector("y", paper_axis_gains("y", pars, float(np.exp(x[6])))) / SIGMA
        return np.concatenate([r, DEFAULT_PRIOR_WEIGHT * x[:6]])
    sol = least_squares(y_free_res, np.r_[np.zeros(6), math.log(EULER_ANGLE_MAX)])
    out.append(f"  y: dynamics regularised, free roll-state unit -> {math.exp(sol.x[6]):.4f} rad "
               f"(max |dK| {np.max(np.abs(sol.fun[:8])) * SIGMA:.2e})")
    for sc in (1.0, None):
        f = fit_axis("y", scale=sc)
        label = "rad" if sc else "roll/euler_angle_max"
        out.append(f"  y fitted, roll state in {label:22}: max |dK| {f.max_error:.2e}, "
                   + ", ".join(f"{k} {v:.3f}" for k, v in f.params.items()))
    # Z without the numerator zero
    p = DEVKIT["z"]
    a = np.array([[0, 1], [0, -p["a"]]])
    b = np.array([[0], [p["b0"]]])
    e = err("z", a, b, np.ones(2), 1)
    out.append(f"  z: [h, h_dot], no zero                     : {e:.2e}")
    return "\n".join(out)


def main(argv: Sequence[str] | None = None) -> int:
    """CLI entry: print the fit (default), ``--explore`` alternatives, ``--write`` the YAML."""
    parser = argparse.ArgumentParser(
        prog="collab-uav identify-model",
        description="Identify the AR.Drone linear model from the paper's LQR tables.",
    )
    parser.add_argument("--write", action="store_true",
                        help="regenerate config/ardrone_model.yaml")
    parser.add_argument("--output", type=Path, default=None,
                        help="write to this path instead of config/ardrone_model.yaml")
    parser.add_argument("--explore", action="store_true",
                        help="also print the alternative model structures tried")
    try:
        args = parser.parse_args(list(argv) if argv is not None else None)
    except SystemExit as exc:
        return int(exc.code or 0)
    fits = identify()
    print(_report(fits))
    if args.explore:
        print(_explore())
    if args.write or args.output is not None:
        path = args.output if args.output is not None else default_model_path()
        write_model(fits, path)
        print(f"wrote {path}")
    worst = max(f.max_error for f in fits.values())
    return 0 if worst <= 5e-4 else 1


if __name__ == "__main__":
    sys.exit(main())
