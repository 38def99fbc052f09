"""Steady-state Kalman gain design and the complementary-filter transfer functions.

The paper (§6.1, eqs 26–27) designs the observer gains as the steady-state Kalman gains of the
LTI system obtained with R_k = I. For one axis of the position observer that system is

    x_{k+1} = x_k − Δ b_k + Δ v_k + n_x,    b_{k+1} = b_k + n_b,    y_k = x_k + n_y

(paper eq 26 with R = I; A = [[1, −Δ], [0, 1]], C = [1, 0]). Solving the discrete algebraic Riccati
equation (DARE) gives the a-priori covariance P; the update-form gain is L = P Cᵀ (C P Cᵀ + R)⁻¹.

The resulting filter is a complementary filter (reference vision_filters.md §3.2): the vision
position is low-passed by T(z), the integrated velocity is high-passed by S(z), and T + S = 1.
"""
from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import scipy.linalg

from collab_uav_common.errors import ConfigError

__all__ = [
    'SteadyStateGain', 'steady_state_kalman', 'bias_model', 'paper_observer_gains',
    'accumulate_process_noise', 'complementary_transfer_functions', 'predictor_form_tf',
]


@dataclass(frozen=True)
class SteadyStateGain:
    """A steady-state Kalman design.

    Attributes
    ----------
    gain : (n, m) update-form gain L (x⁺ = x⁻ + L (y − C x⁻)).
    prior_cov : (n, n) steady-state a-priori covariance P⁻ (the DARE solution).
    posterior_cov : (n, n) steady-state a-posteriori covariance P⁺ = (I − L C) P⁻.
    """

    gain: np.ndarray
    prior_cov: np.ndarray
    posterior_cov: np.ndarray


def steady_state_kalman(a: np.ndarray, c: np.ndarray, q: np.ndarray,
                        r: np.ndarray) -> SteadyStateGain:
    """Steady-state (update-form) Kalman gain of x⁺ = A x + w, y = C x + v.

    Parameters
    ----------
    a : (n, n) discrete transition matrix.
    c : (m, n) measurement matrix.
    q : (n, n) process-noise covariance per step (positive semi-definite).
    r : (m, m) measurement-noise covariance (positive definite).

    Raises
    ------
    ConfigError
        If the DARE has no stabilising solution (e.g. an undetectable pair or zero noise).
    """
    a = np.atleast_2d(np.asarray(a, dtype=float))
    c = np.atleast_2d(np.asarray(c, dtype=float))
    q = np.atleast_2d(np.asarray(q, dtype=float))
    r = np.atleast_2d(np.asarray(r, dtype=float))
    try:
        # The filtering DARE is the dual of the control DARE: pass Aᵀ and Cᵀ.
        p = scipy.linalg.solve_discrete_are(a.T, c.T, q, r)
    except (np.linalg.LinAlgError, ValueError) as err:
        raise ConfigError(f'no stabilising steady-state Kalman solution: {err}') from None
    p = 0.5 * (p + p.T)
    s = c @ p @ c.T + r
    gain = np.linalg.solve(s.T, (p @ c.T).T).T
    posterior = (np.eye(a.shape[0]) - gain @ c) @ p
    return SteadyStateGain(gain, p, 0.5 * (posterior + posterior.T))


def bias_model(dt: float, sign: float = -1.0) -> np.ndarray:
    """Per-axis transition of a position/bias pair over ``dt`` [s]: [[1, sign·dt], [0, 1]].

    ``sign = −1`` is the paper's eq 26 (x grows with v − b); ``sign = +1`` is the rear-body form
    used by :mod:`relative_observer` (p, the front position seen from the rear, shrinks with
    v − b).
    """
    return np.array([[1.0, sign * dt], [0.0, 1.0]])


def accumulate_process_noise(input_period: float, fix_period: float, input_noise_std: float,
                             bias_walk_std: float, sign: float = -1.0) -> tuple[np.ndarray,
                                                                                np.ndarray]:
    """Transition and process noise of the position/bias pair over one fix period.

    Predictions run every ``input_period`` [s] with Q_s = diag((Δ σ_v)², σ_b² Δ) (reference §3.2);
    a fix arrives every ``fix_period`` [s]. Returns (A_f, Q_f) with A_f = A_sⁿ and
    Q_f = Σ A_sⁱ Q_s A_sⁱᵀ, n = round(fix_period / input_period). With n = 1 this is exactly the
    reference's single-rate model. When inputs come slower than fixes (navdata demo mode at 15 Hz,
    camera at 30 Hz) the design uses one step of ``fix_period``.
    """
    if input_period >= fix_period:
        n, step = 1, fix_period
    else:
        n, step = max(1, int(round(fix_period / input_period))), input_period
    a_s = bias_model(step, sign)
    q_s = np.diag([(step * input_noise_std) ** 2, bias_walk_std ** 2 * step])
    a_f = np.eye(2)
    q_f = np.zeros((2, 2))
    for _ in range(n):
        q_f = a_s @ q_f @ a_s.T + q_s
        a_f = a_s @ a_f
    return a_f, q_f


def paper_observer_gains(dt: float, input_noise_std: float, bias_walk_std: float,
                         measurement_noise_std: float,
                         fix_period: float | None = None) -> SteadyStateGain:
    """Steady-state gains (L_x, L_b) of paper eq 26 with R_k = I, one axis.

    Parameters
    ----------
    dt : prediction (optical-flow) period [s].
    input_noise_std : σ_v, optical-flow velocity noise per sample [m/s].
    bias_walk_std : σ_b, bias random walk [m/s/√s].
    measurement_noise_std : σ_x, camera position noise [m].
    fix_period : camera period [s] (default: ``dt``, single rate as in reference §3.2).

    Example: dt = 1/30, σ_v = 0.1, σ_b = 0.05, σ_x = 0.03 gives L_x ≈ 0.165, L_b ≈ −0.278.
    """
    a_f, q_f = accumulate_process_noise(dt, fix_period if fix_period is not None else dt,
                                        input_noise_std, bias_walk_std, sign=-1.0)
    return steady_state_kalman(a_f, np.array([[1.0, 0.0]]), q_f,
                               np.array([[measurement_noise_std ** 2]]))


def complementary_transfer_functions(l_x: float, l_b: float, dt: float, sign: float = -1.0
                                     ) -> tuple[Callable[[complex], complex],
                                                Callable[[complex], complex]]:
    """T(z) and S(z) of the update-form steady-state filter of one axis.

    The filter is the prior/posterior recursion of :func:`bias_model` (position x, bias b, input
    velocity v entering as x⁺ = x − sign·Δ (v − b), paper eq 26 for sign = −1) with the
    constant update gain (l_x, l_b). With Y(z) the fix and V(z) the input velocity, the posterior
    estimate is

        X̂(z) = T(z) Y(z) + S(z) · [−sign · Δ / (z − 1)] V(z),

    so T maps the fix to the estimate and S maps the integrated input velocity to the estimate.
    Returns two callables of the complex variable z. T + S = 1 for every z (a noise-free trajectory
    is reproduced exactly): vision is low-passed, integrated flow high-passed (double zero at DC).
    """
    a = bias_model(dt, sign)
    b_in = np.array([-sign * dt, 0.0])  # x⁺ = x + (−sign)Δ v
    gain = np.array([l_x, l_b])
    c = np.array([1.0, 0.0])
    # Prior recursion: s⁻_{k+1} = A (I − L C) s⁻_k + A L y_k + B v_k;
    # posterior x̂ = (1 − l_x) x⁻ + l_x y.
    f = a @ (np.eye(2) - np.outer(gain, c))
    g_y = a @ gain
    c_out = np.array([1.0 - l_x, 0.0])

    def resolvent(z: complex) -> np.ndarray:
        return np.linalg.inv(z * np.eye(2) - f)

    def t_of_z(z: complex) -> complex:
        return complex(c_out @ resolvent(z) @ g_y + l_x)

    def s_of_z(z: complex) -> complex:
        # Transfer from V to X̂, divided by the integrator that maps V to the position.
        tv = complex(c_out @ resolvent(z) @ b_in)
        return tv / (-sign * dt / (z - 1.0))

    return t_of_z, s_of_z


def predictor_form_tf(l_x: float, l_b: float, dt: float) -> tuple[Callable[[complex], complex],
                                                                   Callable[[complex], complex]]:
    """Closed forms of the reference §3.2 for the a-priori (predictor) estimate, paper sign.

    With K1 = L_x − Δ L_b and K2' = −L_b (predictor gains A·L):
    T = [K1 (z−1) + Δ K2'] / D, S = (z−1)² / D, D = (z−1)² + K1 (z−1) + Δ K2'.
    """
    k1 = l_x - dt * l_b
    k2p = -l_b

    def den(z: complex) -> complex:
        return (z - 1.0) ** 2 + k1 * (z - 1.0) + dt * k2p

    return (lambda z: (k1 * (z - 1.0) + dt * k2p) / den(z)), (lambda z: (z - 1.0) ** 2 / den(z))
