"""The ONE place where the paper's sign convention meets the code's (REP 103).

The paper (AST 2020, Sec. 5.2) works in NED / FRD:

* X axis: state [x_N, u, theta_FRD, q'] with theta_FRD positive nose-up; input u_x is a pitch
  command, negative = bend forward.
* Y axis: state [y_E, v, phi, p'] with y positive to the right; input u_y is a roll command,
  negative = bend leftward.
* Z axis: state [z_D, w'] positive down; input u_z a vertical-speed command.  The paper's
  tables cannot tell "down state, down-positive input" from "up state, climb-positive input"
  (both flips cancel in the gain), so we take the NED reading: state down, input down-positive.

The code works in REP 103 (ENU world, FLU body) with the ardrone_autonomy ``cmd_vel``
convention (linear.x > 0 tilts forward, linear.y > 0 tilts left, linear.z > 0 climbs).
FLU pitch is positive nose-down and FLU roll positive right-side-down (same as FRD roll).

The conversion is a per-axis diagonal sign transform:  x_paper = S_x x_code,
u_paper = s_u u_code.  With u_code = -K_code x_code this gives
K_paper = s_u K_code S_x  (S_x is its own inverse), and the model maps as
A_paper = S_x A_code S_x, B_paper = S_x B_code s_u.

The rear UAV's relative model (state = front minus rear, input = the rear's command) is
transformed with the same signs, since p_rel lives in the rear's body axes.

Use this module only to compare with the paper's tables (Tables 3 and 4).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

__all__ = [
    "AXES",
    "VEHICLES",
    "INPUT_SIGN",
    "STATE_SIGNS",
    "ConventionError",
    "paper_gains",
    "paper_weights",
    "to_paper_convention",
    "from_paper_convention",
    "model_to_paper_convention",
]

AXES: tuple[str, ...] = ("x", "y", "z")
VEHICLES: tuple[str, ...] = ("front", "rear")

# Per-axis state sign S_x (paper = S_x * code) in the model's state order (see model.py).
STATE_SIGNS: dict[str, tuple[float, ...]] = {
    # [x fwd, v fwd, pitch, pitch-rate state]: FRD pitch (nose up) = -FLU pitch (nose down).
    "x": (1.0, 1.0, -1.0, -1.0),
    # [y, v_y, roll, roll-rate state]: paper y right = -code y left; FRD roll = FLU roll.
    "y": (-1.0, -1.0, 1.0, 1.0),
    # [z, vertical-speed state]: NED down = -ENU up.
    "z": (-1.0, -1.0),
}

# Per-axis input sign s_u (paper = s_u * code).
INPUT_SIGN: dict[str, float] = {
    # paper u_x < 0 bends forward; cmd_vel.linear.x > 0 tilts forward.
    "x": -1.0,
    # paper u_y < 0 bends leftward; cmd_vel.linear.y > 0 tilts left.
    "y": -1.0,
    # paper u_z read as down-positive (NED); cmd_vel.linear.z > 0 climbs.
    "z": -1.0,
}

# Table 3 (front) and Table 4 (rear) of the paper, in the paper's convention and state order.
_PAPER_GAINS: dict[str, dict[str, tuple[float, ...]]] = {
    "front": {
        "x": (-0.0753, -0.0978, 0.2009, 0.0480),
        "y": (0.1156, 0.2323, 0.0794, 0.0156),
        "z": (0.3425, 0.0688),
    },
    "rear": {
        "x": (0.0828, 0.1063, -0.2183, -0.0519),
        "y": (-0.1277, -0.2526, -0.0870, -0.0169),
        "z": (-0.3823, -0.0781),
    },
}

# Tables 1 (front) and 2 (rear): diagonal of Q and the scalar R.
_PAPER_WEIGHTS: dict[str, dict[str, tuple[tuple[float, ...], float]]] = {
    "front": {
        "x": ((3.0, 1.0, 1.0, 0.0), 520.0),
        "y": ((3.0, 1.0, 1.0, 0.0), 220.0),
        "z": ((3.0, 1.0), 25.0),
    },
    "rear": {
        "x": ((3.0, 1.0, 1.0, 0.0), 430.0),
        "y": ((3.0, 1.0, 1.0, 0.0), 180.0),
        "z": ((3.0, 1.0), 20.0),
    },
}


class ConventionError(ValueError):
    """Unknown vehicle/axis or a gain vector of the wrong length."""


def _check(vehicle: str, axis: str) -> None:
    if vehicle not in VEHICLES:
        raise ConventionError(f"unknown vehicle {vehicle!r}; expected one of {VEHICLES}")
    if axis not in AXES:
        raise ConventionError(f"unknown axis {axis!r}; expected one of {AXES}")


def paper_gains() -> dict[str, dict[str, np.ndarray]]:
    """Tables 3 and 4 of the paper: ``{vehicle: {axis: K}}``, paper convention, 1-D arrays."""
    return {
        v: {a: np.array(k, dtype=float) for a, k in axes.items()}
        for v, axes in _PAPER_GAINS.items()
    }


def paper_weights() -> dict[str, dict[str, tuple[np.ndarray, float]]]:
    """Tables 1 and 2 of the paper: ``{vehicle: {axis: (diag(Q), R)}}``."""
    return {
        v: {a: (np.array(q, dtype=float), float(r)) for a, (q, r) in axes.items()}
        for v, axes in _PAPER_WEIGHTS.items()
    }


def _signs(axis: str, n: int) -> tuple[np.ndarray, float]:
    s_x = np.array(STATE_SIGNS[axis], dtype=float)
    if n != s_x.size:
        raise ConventionError(
            f"axis {axis!r} has {s_x.size} states, got a gain/state vector of length {n}"
        )
    return s_x, INPUT_SIGN[axis]


def to_paper_convention(vehicle: str, axis: str, gain: Sequence[float] | np.ndarray) -> np.ndarray:
    """Convert a code-convention gain row (u_code = -K x_code) to the paper's convention.

    Args:
        vehicle: 'front' or 'rear' (both use the same per-axis signs).
        axis: 'x', 'y' or 'z'.
        gain: 1-D gain (or 1 x n row) in the model's state order, code convention (REP 103).

    Returns:
        1-D array K_paper = s_u * K_code * S_x, directly comparable with Tables 3/4.
    """
    _check(vehicle, axis)
    k = np.asarray(gain, dtype=float).reshape(-1)
    s_x, s_u = _signs(axis, k.size)
    return s_u * k * s_x


def from_paper_convention(
    vehicle: str, axis: str, gain: Sequence[float] | np.ndarray
) -> np.ndarray:
    """Inverse of :func:`to_paper_convention` (the transform is an involution)."""
    return to_paper_convention(vehicle, axis, gain)


def model_to_paper_convention(
    axis: str, a_matrix: np.ndarray, b_matrix: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Map a code-convention model (A, B) of one axis to the paper's convention.

    Returns (S A S, S B s_u).  Applying it twice gives the original model back.
    """
    if axis not in AXES:
        raise ConventionError(f"unknown axis {axis!r}; expected one of {AXES}")
    a = np.asarray(a_matrix, dtype=float)
    b = np.asarray(b_matrix, dtype=float).reshape(a.shape[0], -1)
    s_x, s_u = _signs(axis, a.shape[0])
    s = np.diag(s_x)
    return s @ a @ s, s @ b * s_u
