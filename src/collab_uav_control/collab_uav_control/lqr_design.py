"""Discrete LQR design per axis (paper Sec. 5.1, eqs. 16-20; gains of Tables 3 and 4).

The paper writes the continuous LQR (eqs. 18-20) but implements the controllers at
Ts = 0.065 s; its tables are reproduced by the DISCRETE LQR of the zero-order-hold
discretised model (docs/model_identification.md).  All gains here are in the code
convention (REP 103, model.py state order) and are used as u = -K x (eq. 17).

Vehicles:
    'front': the model of model.py (absolute position, the front UAV's own input).
    'rear':  the relative model (state = front minus rear, input = the rear's command),
             i.e. (A, -B), see ``AxisModel.relative``.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import scipy.linalg
from collab_uav_common import schema
from collab_uav_common.config import config_dir, load_yaml
from collab_uav_common.errors import ConfigError

from collab_uav_control.model import ArdroneModel

__all__ = [
    "LqrDesignError",
    "AxisWeights",
    "LqrWeights",
    "default_weights_path",
    "load_lqr_weights",
    "weights_from_dict",
    "discretize_zoh",
    "dlqr_gain",
    "design_gains",
    "closed_loop_eigenvalues",
    "VEHICLES",
    "AXES",
]

VEHICLES: tuple[str, ...] = ("front", "rear")
AXES: tuple[str, ...] = ("x", "y", "z")


class LqrDesignError(ConfigError):
    """Bad weights, bad matrices, or a Riccati equation with no stabilising solution.

    A ConfigError: the weights come from a file, and every design failure is one of its values.
    """


@dataclass(frozen=True)
class AxisWeights:
    """LQR weights of one axis (paper Tables 1/2).

    Attributes:
        q_diag: diagonal of Q, in the model's state order (units: 1/state_unit^2).
        r: input weight R (1/input_unit^2), > 0.
    """

    q_diag: tuple[float, ...]
    r: float

    @property
    def Q(self) -> np.ndarray:  # noqa: N802 - control-theory name
        """Q as a diagonal matrix."""
        return np.diag(np.array(self.q_diag, dtype=float))

    @property
    def R(self) -> np.ndarray:  # noqa: N802
        """R as a 1x1 matrix."""
        return np.array([[self.r]], dtype=float)


@dataclass(frozen=True)
class LqrWeights:
    """{vehicle: {axis: AxisWeights}} for vehicles 'front' and 'rear'."""

    weights: Mapping[str, Mapping[str, AxisWeights]]

    def get(self, vehicle: str, axis: str) -> AxisWeights:
        """Weights of one vehicle/axis."""
        try:
            return self.weights[vehicle][axis]
        except KeyError as exc:
            raise LqrDesignError(f"no LQR weights for {vehicle}.{axis}") from exc


def default_weights_path() -> Path:
    """Path of ``lqr.yaml`` in the configuration folder (``$COLLAB_UAV_CONFIG_DIR`` or packaged)."""
    return config_dir() / "lqr.yaml"


def _axis_schema(n_states: int) -> schema.Mapping:
    return schema.Mapping({
        "Q": schema.Field(schema.Sequence(schema.Number(low=0.0), length=n_states)),
        "R": schema.Field(schema.Number(above=0.0)),
    })


#: lqr.yaml: ``{front|rear: {x|y|z: {Q: [...], R: r}}}``; Q has 4 entries (x/y) or 2 (z), >= 0.
WEIGHTS_SCHEMA = schema.Mapping({
    vehicle: schema.Field(schema.Mapping({
        axis: schema.Field(_axis_schema(2 if axis == "z" else 4)) for axis in AXES
    })) for vehicle in VEHICLES
})


def weights_from_dict(data: Mapping[str, Any], source: str | None = None) -> LqrWeights:
    """Validate the parsed lqr.yaml: ``{front|rear: {x|y|z: {Q: [...], R: r}}}``.

    Raises:
        LqrDesignError: missing or unknown key, wrong Q length (4 for x/y, 2 for z), negative
            Q entry, R <= 0 or a non-finite number; the message names ``source`` and the key.
    """
    try:
        checked = schema.validate(WEIGHTS_SCHEMA, data, source)
    except ConfigError as err:
        raise LqrDesignError.from_error(err) from None
    return LqrWeights({
        vehicle: {axis: AxisWeights(tuple(entry["Q"]), entry["R"])
                  for axis, entry in axes.items()}
        for vehicle, axes in checked.items()
    })


def load_lqr_weights(path: str | Path | None = None) -> LqrWeights:
    """Load ``lqr.yaml`` of the configuration folder (paper Tables 1 and 2) or ``path``.

    Raises:
        LqrDesignError: missing or unreadable file, invalid YAML or invalid content (a
            ConfigError naming the file and the key).
    """
    p = Path(path) if path is not None else default_weights_path()
    try:
        data = load_yaml(p)
    except ConfigError as err:
        raise LqrDesignError.from_error(err) from None
    return weights_from_dict(data, str(p))


def _check_ab(a: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    a = np.atleast_2d(np.asarray(a, dtype=float))
    b = np.asarray(b, dtype=float)
    if a.ndim != 2 or a.shape[0] != a.shape[1]:
        raise LqrDesignError(f"A must be square, got shape {a.shape}")
    if b.ndim == 1 and b.size == a.shape[0]:
        b = b.reshape(-1, 1)
    if b.ndim != 2 or b.shape[0] != a.shape[0]:
        raise LqrDesignError(f"B must have {a.shape[0]} rows, got shape {b.shape}")
    if not (np.all(np.isfinite(a)) and np.all(np.isfinite(b))):
        raise LqrDesignError("A and B must be finite")
    return a, b


def discretize_zoh(a: np.ndarray, b: np.ndarray, ts: float) -> tuple[np.ndarray, np.ndarray]:
    """Zero-order-hold discretisation: Ad = e^{A ts}, Bd = int_0^ts e^{A t} dt B.

    Args:
        a: n x n continuous state matrix [1/s].
        b: n x m continuous input matrix.
        ts: sample time [s], > 0.

    Returns:
        (Ad, Bd).  Computed with the augmented-matrix exponential (same as
        ``control.c2d(..., 'zoh')``).
    """
    a, b = _check_ab(a, b)
    if not (math.isfinite(ts) and ts > 0.0):
        raise LqrDesignError(f"ts must be > 0, got {ts}")
    n, m = b.shape
    big = np.zeros((n + m, n + m))
    big[:n, :n] = a
    big[:n, n:] = b
    e = scipy.linalg.expm(big * ts)
    return e[:n, :n], e[:n, n:]


def dlqr_gain(
    a: np.ndarray, b: np.ndarray, q: np.ndarray, r: np.ndarray | float, ts: float
) -> np.ndarray:
    """Discrete LQR gain of the ZOH-discretised continuous model (what python-control's ``dlqr``
    computes without slycot, without importing python-control, which pulls in matplotlib.pyplot
    and costs every controller process about two seconds at start-up).

    Minimises sum_k x_k' Q x_k + u_k' R u_k for x_{k+1} = Ad x_k + Bd u_k, u_k = -K x_k.

    Args:
        a, b: continuous model (n x n, n x m).
        q: n x n state weight (or its diagonal as a 1-D array).
        r: m x m input weight (or a scalar).
        ts: sample time [s].

    Returns:
        K as an m x n array (1 x n for the single-input axes).

    Raises:
        LqrDesignError: bad shapes or no stabilising Riccati solution.
    """
    ad, bd = discretize_zoh(a, b, ts)
    n, m = bd.shape
    qm = np.asarray(q, dtype=float)
    qm = np.diag(qm) if qm.ndim == 1 else qm
    rm = np.atleast_2d(np.asarray(r, dtype=float))
    if qm.shape != (n, n):
        raise LqrDesignError(f"Q must be {n}x{n}, got {qm.shape}")
    if rm.shape != (m, m):
        raise LqrDesignError(f"R must be {m}x{m}, got {rm.shape}")
    try:
        p = scipy.linalg.solve_discrete_are(ad, bd, qm, rm)
        # K = (R + Bd' P Bd)^-1 Bd' P Ad
        k = np.linalg.solve(rm + bd.T @ p @ bd, bd.T @ p @ ad)
    except (ValueError, np.linalg.LinAlgError) as exc:
        raise LqrDesignError(f"discrete Riccati equation has no stabilising solution: {exc}") \
            from exc
    if not np.all(np.isfinite(k)) or np.max(np.abs(np.linalg.eigvals(ad - bd @ k))) >= 1.0:
        raise LqrDesignError("discrete Riccati equation has no stabilising solution")
    return np.asarray(k, dtype=float)


def closed_loop_eigenvalues(
    a: np.ndarray, b: np.ndarray, k: np.ndarray, ts: float
) -> np.ndarray:
    """Eigenvalues (z-plane) of Ad - Bd K for the ZOH model; |z| < 1 means stable."""
    ad, bd = discretize_zoh(a, b, ts)
    km = np.atleast_2d(np.asarray(k, dtype=float))
    if km.shape != (bd.shape[1], ad.shape[0]):
        raise LqrDesignError(f"K must be {bd.shape[1]}x{ad.shape[0]}, got {km.shape}")
    return np.linalg.eigvals(ad - bd @ km)


def design_gains(
    model: ArdroneModel, weights: LqrWeights, ts: float | None = None
) -> dict[str, dict[str, np.ndarray]]:
    """Per-vehicle, per-axis LQR gains in the code convention.

    Args:
        model: identified model (model.load_model()).
        weights: paper Tables 1/2 (load_lqr_weights()).
        ts: sample time [s]; None = model.ts (0.065 s).

    Returns:
        ``{'front': {'x': K, 'y': K, 'z': K}, 'rear': {...}}`` with each K a 1-D array in
        the model's state order (model.py), applied as u = -K x.  The rear gains act on the
        relative state (front minus rear) and command the rear UAV.
    """
    t = model.ts if ts is None else ts
    out: dict[str, dict[str, np.ndarray]] = {}
    for vehicle in VEHICLES:
        out[vehicle] = {}
        for axis in AXES:
            ax = model.axis(axis)
            if vehicle == "rear":
                ax = ax.relative()
            w = weights.get(vehicle, axis)
            if len(w.q_diag) != ax.n_states:
                raise LqrDesignError(
                    f"{vehicle}.{axis}.Q has {len(w.q_diag)} entries, model has {ax.n_states}"
                )
            out[vehicle][axis] = dlqr_gain(ax.A, ax.B, w.Q, w.R, t).reshape(-1)
    return out
