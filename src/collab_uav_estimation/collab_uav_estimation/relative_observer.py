"""Relative position, yaw and height observer of the rear UAV (paper §6.1, eqs 26–29).

Frame choice (documented in docs/estimation.md)
------------------------------------------------
Paper eq 26 writes the state x in the landmark frame {T} (the camera position relative to the
target) with the optical-flow velocity v in the rear body frame, rotated by R_k (body → {T}). Here
the state is the **front UAV position seen from the rear UAV, in rear body axes** (FLU, metres):

    p = R_IBᵀ (p_F − p_R)  (horizontal components),      b = bias (rear body frame, m/s).

"Rear body axes" means the rear UAV's body-yaw (heading) frame: x forward, y left, horizontal, the
frame of the optical-flow velocity. A camera fix must be brought into it with the rear attitude
(camera optical → body FLU → de-rotate roll and pitch); for level flight the two coincide.

This is eq 26 under the change of coordinates p = −R_kᵀ x (a Lyapunov transformation, the argument
of ref. [20] and reference vision_filters.md §3.2), which gives

    p_{k+1} = Φ_k (p_k − Δ (v_k − b_k)),    b_{k+1} = Φ_k b_k,    y_k = p_k + n_k,          (26')

with Φ_k = Rot(−r_k Δ) the rear UAV's own yaw increment from its gyro (r_k, rad/s). Why:

* the camera measures the target position in camera axes directly (t of RPnP); its body-frame
  version does not depend on the RPnP yaw, which is the noisy part of a small planar target
  (reference §1.7: several degrees), whereas the {T}-frame position −Rᵀt inherits it (5° at 2.5 m
  is 22 cm);
* eq 27 rotates the innovation by R_{k−1}ᵀ into body axes before the bias gain: in (26') the
  innovation is in body axes already, so the "bias gain rotated by R_kᵀ" is the identity here;
* rotations commute with the scalar·I gains, so in the rotated coordinates the error dynamics are
  exactly the LTI R_k = I design: the steady-state gains of that design are optimal (eq 27 claim);
* eq 29, r_ψ = atan2(ŷ_rel, x̂_rel), is the bearing of the front UAV only in rear body axes.

The bias b absorbs the optical-flow bias and the front UAV's velocity (b ≈ R_IBᵀ v_F + flow bias),
so eq 28 v − b̂ is the rear velocity relative to the front. :attr:`RelativeEstimate.velocity`
reports its negative, b̂ − v = v_F − v_R (the rate of change of p, eq 21's v_rel sign).

Multi-rate and latency: :meth:`BiasObserver.predict` runs at the flow/gyro rate; a camera fix
carries its image timestamp; it is applied at that time on a ring buffer of past states and inputs
and the buffer is re-propagated to the present.

Gains: steady-state Kalman gains of the R_k = I design (DARE, :mod:`complementary`). The covariance
is propagated honestly (Joseph form for the gain actually used); while it is much larger than its
steady-state value (start-up, re-acquisition after a loss) the time-varying Kalman gain is used.

Reported covariance (docs/estimation.md, "Honest reported covariance"): besides the flow noise and
the bias walk it can carry the gyro noise of Φ_k (``yaw_rate_noise_density``), a consider term
for the share of the fix error that is correlated over the filter memory
(``fix_correlated_fraction``), and a bias walk matched to the innovations
(``adaptive_bias_noise``: the leader's accelerations drive b); none of them changes the gains.
"""
from __future__ import annotations

import bisect
import math
from dataclasses import dataclass, field

import numpy as np
import scipy.linalg
import scipy.stats

from collab_uav_common.geometry import wrap_angle
from collab_uav_estimation.complementary import (SteadyStateGain, accumulate_process_noise,
                                                 steady_state_kalman)
from collab_uav_estimation.filter_config import (BiasObserverConfig, RelativeHeightConfig,
                                                 default_relative_yaw_config)

__all__ = [
    'FixOutcome', 'BiasObserver', 'RelativePositionObserver', 'RelativeYawObserver',
    'RelativeHeightFilter', 'RelativeEstimate', 'RelativeObserver', 'yaw_reference',
]

_INITIAL_POSITION_VAR = 1.0e4  # unknown until the first fix: the first fix takes the Kalman gain


class FixOutcome:
    """What an observer did with a camera fix (string constants, for counters and diagnostics)."""

    ACCEPTED = 'accepted'
    REACQUIRED = 'reacquired'
    REJECTED_OUTLIER = 'rejected_outlier'
    REJECTED_LATE = 'rejected_late'
    REJECTED_INVALID = 'rejected_invalid'


@dataclass
class _Entry:
    """State at time t (before the input segment that starts at t) and the input held from t."""

    t: float
    x: np.ndarray
    p: np.ndarray
    v: np.ndarray
    r: float
    pb: np.ndarray  # covariance under the configured (base) noise only, see _propagate


def _rot2(angle: float) -> np.ndarray:
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[c, -s], [s, c]])


class BiasObserver:
    """Multi-rate steady-state Kalman observer of a quantity and its input bias (eqs 26'–27).

    ``dim = 2``: the relative position p [m] (rear body FLU), input the optical-flow body velocity
    v [m/s] and the rear gyro yaw rate r [rad/s] (rotation Φ_k of the body axes).
    ``dim = 1``: the relative yaw ψ [rad], input the rear gyro yaw rate (as ``v``), no rotation.

    The state vector is [p (dim), b (dim)].
    """

    def __init__(self, config: BiasObserverConfig, dim: int) -> None:
        if dim not in (1, 2):
            raise ValueError(f'dim must be 1 or 2, got {dim}')
        self.config = config
        self.dim = dim
        self._wrap = config.wrap_angle
        a_f, q_f = accumulate_process_noise(config.input_period, config.fix_period,
                                            config.input_noise_std, config.bias_walk_std,
                                            sign=+1.0)
        self.design: SteadyStateGain = steady_state_kalman(
            a_f, np.array([[1.0, 0.0]]), q_f, np.array([[config.measurement_noise_std ** 2]]))
        l_x, l_b = (float(g) for g in self.design.gain.ravel())
        eye = np.eye(dim)
        self._steady_gain = np.vstack([l_x * eye, l_b * eye])
        self._h = np.hstack([eye, np.zeros((dim, dim))])
        self._r_default = config.measurement_noise_std ** 2 * eye
        self._gate = float(scipy.stats.chi2.ppf(config.gate_probability, dim))
        self._schedule_var = config.kalman_gain_variance_ratio * float(self.design.prior_cov[0, 0])
        # Covariance matching (adaptive_bias_noise): with the gains fixed, the steady-state prior
        # position variance is linear in the bias-walk intensity q [(m/s)²/s]; G is its slope,
        # from the discrete Lyapunov equation of the closed loop over one fix period.
        a_1, q_1 = accumulate_process_noise(config.input_period, config.fix_period, 0.0, 1.0,
                                            sign=+1.0)
        a_cl = a_1 @ (np.eye(2) - self.design.gain @ np.array([[1.0, 0.0]]))
        self._prior_cov_per_bias_intensity = scipy.linalg.solve_discrete_lyapunov(a_cl, q_1)
        self._prior_var_per_bias_intensity = float(self._prior_cov_per_bias_intensity[0, 0])
        # Bias-walk intensity of the reported covariance: the design value, or with adaptation the
        # rest level plus the matched part (bounded so the total stays below max_bias_walk_std).
        self._q_bias = (config.bias_walk_rest_std if config.adaptive_bias_noise
                        else config.bias_walk_std) ** 2
        self._q_extra_max = config.max_bias_walk_std ** 2 - self._q_bias
        self.counters: dict[str, int] = {
            'fixes_accepted': 0, 'fixes_rejected_outlier': 0, 'fixes_rejected_late': 0,
            'fixes_rejected_invalid': 0, 'reacquisitions': 0, 'inputs_rejected': 0,
            'time_jumps': 0,
        }
        self.last_nis = float('nan')
        self._innovation_cov = np.zeros((dim, dim))
        self._base_innovation_cov = np.zeros((dim, dim))
        self._q_extra = np.zeros((dim, dim))
        self._last_adapt_t = -math.inf
        self._consider_cov = np.zeros((dim, dim))
        self._hist: list[_Entry] = []
        self._pending: list[tuple[float, np.ndarray, np.ndarray]] = []
        self._reacquire_slope: tuple[np.ndarray, float] = (np.zeros(dim), 0.0)
        self._last_fix_image_time = -math.inf
        self._last_fix_arrival = -math.inf
        self._degraded = True
        self.reset()

    # -- state -----------------------------------------------------------------------------------
    def reset(self, t: float | None = None) -> None:
        """Forget the state: position unknown (huge variance), bias zero with initial variance."""
        x = np.zeros(2 * self.dim)
        p = np.diag([_INITIAL_POSITION_VAR] * self.dim
                    + [self.config.initial_bias_std ** 2] * self.dim)
        self._hist = [] if t is None else [_Entry(t, x, p, np.zeros(self.dim), 0.0, p.copy())]
        self._init_x, self._init_p = x, p
        self._pending = []
        self._reset_adaptation()
        self._consider_cov = np.zeros((self.dim, self.dim))
        self._last_fix_image_time = -math.inf
        self._last_fix_arrival = -math.inf
        self._degraded = True

    @property
    def time(self) -> float:
        """Time of the current estimate [s] (NaN before the first input)."""
        return self._hist[-1].t if self._hist else float('nan')

    def _reset_adaptation(self) -> None:
        self._innovation_cov = np.zeros((self.dim, self.dim))
        self._base_innovation_cov = np.zeros((self.dim, self.dim))
        self._q_extra = np.zeros((self.dim, self.dim))
        self._last_adapt_t = -math.inf

    @property
    def adapted_bias_walk(self) -> np.ndarray:
        """(dim, dim) bias random-walk intensity of the reported covariance [(m/s)²/s or
        (rad/s)²/s]: σ_b² I, or with ``adaptive_bias_noise`` the rest level plus the
        covariance-matched part."""
        return self._q_bias * np.eye(self.dim) + self._q_extra

    def _current(self) -> tuple[np.ndarray, np.ndarray]:
        if not self._hist:
            return self._init_x, self._init_p
        return self._hist[-1].x, self._hist[-1].p

    @property
    def state(self) -> np.ndarray:
        """Current state [p (dim), b (dim)] (copy)."""
        return self._current()[0].copy()

    @property
    def covariance(self) -> np.ndarray:
        """Current state covariance (2·dim × 2·dim, copy), as reported: the filter covariance plus,
        on the position block, the consider term of the correlated fix error
        (``fix_correlated_fraction`` of the last accepted fix covariance)."""
        p = self._current()[1].copy()
        p[:self.dim, :self.dim] += self._consider_cov
        return p

    @property
    def initialized(self) -> bool:
        """True once a fix has been accepted since the last reset."""
        return math.isfinite(self._last_fix_arrival)

    @property
    def time_since_fix(self) -> float:
        """Time since the last accepted fix arrived, in the observer's clock [s] (inf if none)."""
        if not self._hist or not math.isfinite(self._last_fix_arrival):
            return math.inf
        return self.time - self._last_fix_arrival

    @property
    def degraded(self) -> bool:
        """True when coasting: no accepted fix for longer than ``degraded_timeout``."""
        return self._degraded

    @property
    def steady_state_gain(self) -> tuple[float, float]:
        """(L_x, L_b) of the R_k = I design (rear-body sign: L_b = −L_b of paper eq 26)."""
        return float(self._steady_gain[0, 0]), float(self._steady_gain[self.dim, 0])

    # -- model -----------------------------------------------------------------------------------
    def _propagate(self, x: np.ndarray, p: np.ndarray, pb: np.ndarray, dt: float,
                   v: np.ndarray, r: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """State, covariance and base covariance after ``dt`` [s] with input v, yaw rate r.

        Process noise per step: (Δ σ_v)² I on the position (flow white noise), plus, for the
        position observer, q_ψ Δ (J p)(J p)ᵀ (the yaw-rate noise rotates the front position across
        the line of sight, J = rotation by +90°); σ_b² Δ I on the bias, plus the adapted part
        q_extra Δ. ``pb`` is propagated without q_extra: it is the covariance the configured
        noise alone predicts, against which the innovations are matched.
        """
        d = self.dim
        if dt <= 0.0:
            return x, p, pb
        cfg = self.config
        if d == 2:
            c, s = math.cos(r * dt), -math.sin(r * dt)  # Φ = Rot(−r Δ)
            px = x[0] - dt * (v[0] - x[2])
            py = x[1] - dt * (v[1] - x[3])
            x_new = np.array([c * px - s * py, s * px + c * py, c * x[2] - s * x[3],
                              s * x[2] + c * x[3]])
            f = np.array([[c, -s, dt * c, -dt * s], [s, c, dt * s, dt * c],
                          [0.0, 0.0, c, -s], [0.0, 0.0, s, c]])
        else:
            pos = x[0] - dt * (v[0] - x[1])
            if self._wrap:
                pos = wrap_angle(pos)
            x_new = np.array([pos, x[1]])
            f = np.array([[1.0, dt], [0.0, 1.0]])
        q = np.zeros((2 * d, 2 * d))
        q[:d, :d] = (dt * cfg.input_noise_std) ** 2 * np.eye(d)
        q[d:, d:] = self._q_bias * dt * np.eye(d)
        if d == 2 and cfg.yaw_rate_noise_density > 0.0:
            across = np.array([-x_new[1], x_new[0]])  # J p: displacement per radian of yaw
            q[:2, :2] += cfg.yaw_rate_noise_density ** 2 * dt * np.outer(across, across)
        pb_new = f @ pb @ f.T + q
        p_new = f @ p @ f.T + q
        if self.config.adaptive_bias_noise:
            p_new[d:, d:] += dt * self._q_extra
        return x_new, p_new, pb_new

    def _innovation(self, y: np.ndarray, x: np.ndarray) -> np.ndarray:
        e = y - x[:self.dim]
        if self._wrap:
            e = np.array([wrap_angle(float(a)) for a in e])
        return e

    # -- prediction -------------------------------------------------------------------------------
    def predict(self, t: float, v: np.ndarray | float, yaw_rate: float = 0.0) -> None:
        """Advance to time ``t`` [s] with the input held since the previous call, then hold ``v``.

        Parameters
        ----------
        t : sample time [s].
        v : dim = 2: optical-flow velocity of the rear UAV in its body-yaw frame (FLU x, y) [m/s];
            dim = 1: rear gyro yaw rate [rad/s].
        yaw_rate : dim = 2 only: rear gyro yaw rate [rad/s] (rotation of the body axes).

        A non-finite input is rejected (counted) and the previous input stays held. A time that
        goes backwards resets the observer (counted in ``time_jumps``).
        """
        v_arr = np.atleast_1d(np.asarray(v, dtype=float)).reshape(-1)
        if (v_arr.shape != (self.dim,) or not np.all(np.isfinite(v_arr))
                or not math.isfinite(yaw_rate) or not math.isfinite(t)):
            self.counters['inputs_rejected'] += 1
            return
        if not self._hist:
            self._hist = [_Entry(t, self._init_x.copy(), self._init_p.copy(), v_arr, yaw_rate,
                                 self._init_p.copy())]
            self._update_degraded()
            return
        last = self._hist[-1]
        if t < last.t - 1e-9:
            self.counters['time_jumps'] += 1
            self.reset(t)
            self._hist[-1].v, self._hist[-1].r = v_arr, yaw_rate
            return
        if t <= last.t:
            last.v, last.r = v_arr, yaw_rate
            return
        x, p, pb = self._propagate(last.x, last.p, last.pb, t - last.t, last.v, last.r)
        self._hist.append(_Entry(t, x, p, v_arr, yaw_rate, pb))
        horizon = t - self.config.buffer_duration
        # Keep one entry at or before the horizon so a fix at the horizon still finds its state.
        cut = 0
        while cut + 1 < len(self._hist) and self._hist[cut + 1].t <= horizon:
            cut += 1
        if cut > 0:
            del self._hist[:cut]
        self._update_degraded()

    def _update_degraded(self) -> None:
        self._degraded = self.time_since_fix > self.config.degraded_timeout

    # -- update -----------------------------------------------------------------------------------
    def update(self, t_image: float, y: np.ndarray | float,
               covariance: np.ndarray | None = None) -> str:
        """Fuse a camera fix taken at ``t_image`` [s] (its image timestamp, possibly in the past).

        Parameters
        ----------
        t_image : image timestamp [s], same clock as :meth:`predict`.
        y : dim = 2: front UAV position in rear body axes (FLU x, y) [m]; dim = 1: relative yaw of
            the front UAV w.r.t. the rear UAV [rad].
        covariance : (dim, dim) fix covariance (scaled by ``fix_covariance_scale``); default
            ``measurement_noise_std² I``.

        Returns one of the :class:`FixOutcome` strings. The innovation is gated by a chi-square
        test on e ᵀ S⁻¹ e with S = H P Hᵀ + R; ``reacquire_count`` consecutive gated fixes whose
        innovations lie on a straight line in time (residuals within ``reacquire_spread``) reset
        the state to the fix (re-acquisition after a loss longer than the covariance allows).
        """
        y_arr = np.atleast_1d(np.asarray(y, dtype=float)).reshape(-1)
        r_cov = self._r_default if covariance is None else self.config.fix_covariance_scale * \
            np.atleast_2d(np.asarray(covariance, dtype=float))
        if (y_arr.shape != (self.dim,) or not np.all(np.isfinite(y_arr))
                or not math.isfinite(t_image) or r_cov.shape != (self.dim, self.dim)
                or not np.all(np.isfinite(r_cov))
                or np.any(np.linalg.eigvalsh(0.5 * (r_cov + r_cov.T)) <= 0.0)):
            self.counters['fixes_rejected_invalid'] += 1
            return FixOutcome.REJECTED_INVALID
        if not self._hist:
            self.predict(t_image, np.zeros(self.dim))
        if self._wrap:
            y_arr = np.array([wrap_angle(float(a)) for a in y_arr])
        t_now = self._hist[-1].t
        t_fix = min(t_image, t_now) if self.config.latency_compensation else t_now
        if t_fix < self._hist[0].t or t_fix < self._last_fix_image_time:
            self.counters['fixes_rejected_late'] += 1
            return FixOutcome.REJECTED_LATE
        times = [e.t for e in self._hist]
        j = bisect.bisect_right(times, t_fix) - 1
        base = self._hist[j]
        x, p, pb = self._propagate(base.x, base.p, base.pb, t_fix - base.t, base.v, base.r)
        e = self._innovation(y_arr, x)
        # Gate and adaptation compare the innovation with the whole fix covariance (a correlated
        # fix error shows in the innovations once the pose moves); the recursion fuses only the
        # white share, the correlated share is reported as a consider term.
        r_white = (1.0 - self.config.fix_correlated_fraction) * r_cov
        s = self._h @ p @ self._h.T + r_cov
        nis = float(e @ np.linalg.solve(s, e))
        self.last_nis = nis
        if nis > self._gate:
            outcome = self._gated(t_fix, y_arr, e, r_cov)
            if outcome != FixOutcome.REACQUIRED:
                return outcome
            x, p = self._reset_state(x, y_arr, r_cov)
            pb = p.copy()
            self._reset_adaptation()
        else:
            self._pending = []
            if self.config.adaptive_bias_noise:
                # The extra part of the prior covariance becomes the steady state of the matched
                # intensity: P = P_b + M ⊗ q_extra, M the steady prior covariance per unit
                # intensity. The excess is prior variance that is there now (the innovations
                # measured it), so it is reported at once; it is not cumulative (no ratchet from
                # the fluctuation of the estimate), and between fixes q_extra keeps driving the
                # propagation, so a coasting covariance grows at the adapted rate (after a gap
                # longer than degraded_timeout that coasted covariance is kept).
                self._adapt(t_fix, e, self._h @ pb @ self._h.T + r_cov)
                steady = pb + np.kron(self._prior_cov_per_bias_intensity, self._q_extra)
                coasted = t_fix - self._last_fix_image_time > self.config.degraded_timeout
                if not coasted or np.trace(steady) > np.trace(p):
                    p = steady
            x, p, pb = self._apply(x, p, pb, e, s, r_white)
            self._consider_cov = self.config.fix_correlated_fraction * r_cov
            self.counters['fixes_accepted'] += 1
            outcome = FixOutcome.ACCEPTED
        self._rewrite_history(j, t_fix, x, p, pb)
        self._last_fix_image_time = t_fix
        self._last_fix_arrival = t_now
        self._update_degraded()
        return outcome

    def _adapt(self, t_fix: float, e: np.ndarray, s_base: np.ndarray) -> None:
        """Covariance matching of the bias random walk from one accepted innovation.

        Exponentially weighted (time constant ``adaptation_time_constant``) innovation covariance
        C and base-model prediction S_b = H P_b Hᵀ + R. Their positive difference is the prior
        position variance the configured noise does not explain; with the fixed gains the
        steady-state prior variance grows by G per unit bias-walk intensity, so
        q_extra = max(C − S_b, 0) / G (per eigen-direction, bounded by ``max_bias_walk_std``).
        Open loop (S_b ignores q_extra), so the estimate cannot chase its own output. A bias that
        changes faster than the random walk allows (the leader accelerating) makes the
        innovations larger than predicted and raises q_extra; at rest it decays back to zero.
        """
        tau = self.config.adaptation_time_constant
        step = t_fix - self._last_adapt_t if math.isfinite(self._last_adapt_t) else math.inf
        w = 1.0 - math.exp(-max(step, 0.0) / tau) if math.isfinite(step) else 1.0
        self._last_adapt_t = t_fix
        self._innovation_cov = (1.0 - w) * self._innovation_cov + w * np.outer(e, e)
        self._base_innovation_cov = (1.0 - w) * self._base_innovation_cov + w * s_base
        excess = self._innovation_cov - self._base_innovation_cov
        vals, vecs = np.linalg.eigh(0.5 * (excess + excess.T))
        vals = np.clip(vals / self._prior_var_per_bias_intensity, 0.0, self._q_extra_max)
        self._q_extra = (vecs * vals) @ vecs.T

    def _apply(self, x: np.ndarray, p: np.ndarray, pb: np.ndarray, e: np.ndarray,
               s: np.ndarray, r_cov: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        # The schedule looks at the base covariance: start-up and re-acquisition switch to the
        # Kalman gain, an adapted (manoeuvre) covariance does not change the eq 27 gain law.
        if float(np.mean(np.diag(pb)[:self.dim])) > self._schedule_var:
            gain = np.linalg.solve(s.T, (p @ self._h.T).T).T  # Kalman gain: fast re-convergence
        else:
            gain = self._steady_gain  # paper eq 27: steady-state gain of the R_k = I design
        x = x + gain @ e
        if self._wrap:
            x[0] = wrap_angle(float(x[0]))
        i_kh = np.eye(2 * self.dim) - gain @ self._h
        p = i_kh @ p @ i_kh.T + gain @ r_cov @ gain.T  # Joseph: exact for any gain
        pb = i_kh @ pb @ i_kh.T + gain @ r_cov @ gain.T
        return x, 0.5 * (p + p.T), 0.5 * (pb + pb.T)

    def _gated(self, t_fix: float, y: np.ndarray, e: np.ndarray, r_cov: np.ndarray) -> str:
        self.counters['fixes_rejected_outlier'] += 1
        self._pending.append((t_fix, y, e))
        n = self.config.reacquire_count
        if len(self._pending) > n:
            self._pending = self._pending[-n:]
        if len(self._pending) == n:
            # Consistent = the innovations lie on a straight line in time: after a long loss the
            # coasting estimate drifts at the bias error rate, so a constant slope is expected,
            # while scattered innovations (outliers, wrong blobs) are not.
            times = np.array([item[0] for item in self._pending])
            innovations = np.array([item[2] for item in self._pending])
            tc = times - times.mean()
            spread_t = float(tc @ tc)
            slope = (tc @ (innovations - innovations.mean(axis=0))) / spread_t if spread_t > 0 \
                else np.zeros(self.dim)
            fitted = innovations.mean(axis=0) + np.outer(tc, slope)
            residual = float(np.max(np.linalg.norm(innovations - fitted, axis=1)))
            if residual <= self.config.reacquire_spread:
                self._pending = []
                self.counters['reacquisitions'] += 1
                self.counters['fixes_rejected_outlier'] -= 1  # this one is used after all
                slope_var = (float(np.max(np.diag(r_cov))) / spread_t if spread_t > 0
                             else self.config.initial_bias_std ** 2)
                self._reacquire_slope = (slope, slope_var)
                return FixOutcome.REACQUIRED
        return FixOutcome.REJECTED_OUTLIER

    def _reset_state(self, x: np.ndarray, y: np.ndarray,
                     r_cov: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Re-acquisition: position = the fix, bias corrected by the innovation slope.

        In (26') the position error grows at the bias error rate (ė = b − b̂), so the slope of the
        gated innovations estimates the bias error; its least-squares variance becomes the bias
        variance, and the covariance-scheduled Kalman gain refines it over the next fixes.
        """
        d = self.dim
        slope, slope_var = self._reacquire_slope
        x_new = np.concatenate([y, x[d:] + slope])
        p_new = np.zeros((2 * d, 2 * d))
        p_new[:d, :d] = r_cov
        p_new[d:, d:] = max(slope_var, self.config.bias_walk_std ** 2) * np.eye(d)
        return x_new, p_new

    def _rewrite_history(self, j: int, t_fix: float, x: np.ndarray, p: np.ndarray,
                         pb: np.ndarray) -> None:
        base = self._hist[j]
        new_entry = _Entry(t_fix, x, p, base.v, base.r, pb)
        if t_fix == base.t:
            self._hist[j] = new_entry
        else:
            self._hist.insert(j + 1, new_entry)
            j += 1
        for i in range(j + 1, len(self._hist)):
            prev = self._hist[i - 1]
            xi, pi, pbi = self._propagate(prev.x, prev.p, prev.pb, self._hist[i].t - prev.t,
                                          prev.v, prev.r)
            self._hist[i].x, self._hist[i].p, self._hist[i].pb = xi, pi, pbi


class RelativePositionObserver(BiasObserver):
    """2-D relative position (front UAV in rear body axes) with a velocity bias, eqs 26'–28."""

    def __init__(self, config: BiasObserverConfig | None = None) -> None:
        super().__init__(config if config is not None else BiasObserverConfig(), dim=2)

    @property
    def position(self) -> np.ndarray:
        """Front UAV position in rear body axes (FLU x, y) [m]."""
        return self.state[:2]

    @property
    def bias(self) -> np.ndarray:
        """Velocity bias b̂ (rear body axes) [m/s]: flow bias + front velocity."""
        return self.state[2:]

    def relative_velocity(self, v_body: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """v_F − v_R in rear body axes [m/s] and its 2×2 covariance, from eq 28.

        Eq 28 gives v̂_rel = v − b̂ (rear with respect to front); this returns its negative so that
        it is the rate of change of :attr:`position` (ignoring the body rotation).
        """
        v_arr = np.asarray(v_body, dtype=float).reshape(2)
        cov = self.covariance[2:, 2:] + self.config.input_noise_std ** 2 * np.eye(2)
        return self.bias - v_arr, cov


class RelativeYawObserver(BiasObserver):
    """Relative yaw (front w.r.t. rear) with a rate bias: ψ_{k+1} = ψ_k − Δ (r_k − b_k)."""

    def __init__(self, config: BiasObserverConfig | None = None) -> None:
        cfg = config if config is not None else default_relative_yaw_config()
        if not cfg.wrap_angle:
            raise ValueError('the relative yaw observer needs wrap_angle = true')
        super().__init__(cfg, dim=1)

    @property
    def yaw(self) -> float:
        """Front UAV yaw relative to the rear UAV [rad], in (−π, π]."""
        return float(self.state[0])


class RelativeHeightFilter:
    """Relative height z_F − z_R [m] from the two altimeters, first-order low-pass."""

    def __init__(self, config: RelativeHeightConfig | None = None) -> None:
        self.config = config if config is not None else RelativeHeightConfig()
        self.height = float('nan')
        self.vertical_velocity = float('nan')
        self.variance = float('nan')
        self.vertical_velocity_variance = float('nan')
        self._t = float('nan')
        self.counters = {'samples_rejected': 0, 'time_jumps': 0}

    def update(self, t: float, front_height: float, rear_height: float,
               front_vertical_velocity: float | None = None,
               rear_vertical_velocity: float | None = None) -> None:
        """Add one pair of heights [m] (ENU z up, same datum) at time ``t`` [s].

        Optional vertical velocities [m/s] give the relative vertical velocity, low-passed the same
        way. Non-finite samples are rejected (counted); a time jump backwards restarts the filter.
        """
        values = [t, front_height, rear_height]
        if not all(math.isfinite(v) for v in values):
            self.counters['samples_rejected'] += 1
            return
        dz = front_height - rear_height
        dv = None
        if front_vertical_velocity is not None and rear_vertical_velocity is not None:
            if math.isfinite(front_vertical_velocity) and math.isfinite(rear_vertical_velocity):
                dv = front_vertical_velocity - rear_vertical_velocity
        cfg = self.config
        if math.isfinite(self._t) and t < self._t:
            self.counters['time_jumps'] += 1
            self._t = float('nan')
        if (not math.isfinite(self._t) or t - self._t > cfg.max_gap
                or not math.isfinite(self.height)):
            self.height, self._t = dz, t
            self.variance = cfg.height_noise_std ** 2
            self.vertical_velocity = dv if dv is not None else float('nan')
            self.vertical_velocity_variance = cfg.vertical_velocity_noise_std ** 2
            return
        dt = t - self._t
        if dt == 0.0:
            return
        alpha = 1.0 - math.exp(-dt / cfg.time_constant)
        self.height += alpha * (dz - self.height)
        if dv is not None:
            self.vertical_velocity = (dv if not math.isfinite(self.vertical_velocity)
                                      else self.vertical_velocity
                                      + alpha * (dv - self.vertical_velocity))
        # Steady-state variance of a first-order low-pass of white noise.
        self.variance = cfg.height_noise_std ** 2 * alpha / (2.0 - alpha)
        self.vertical_velocity_variance = (cfg.vertical_velocity_noise_std ** 2 * alpha
                                           / (2.0 - alpha))
        self._t = t


def yaw_reference(position_xy: np.ndarray) -> float:
    """Paper eq 29: r_ψ = atan2(ŷ_rel, x̂_rel), bearing of the front UAV in rear body axes."""
    return math.atan2(float(position_xy[1]), float(position_xy[0]))


@dataclass(frozen=True)
class RelativeEstimate:
    """Relative state of the front UAV seen from the rear UAV (rear body axes, FLU, SI units).

    position : (3,) x, y from the camera observer, z = front − rear height [m] (NaN until
        both heights have been received, with a 1e4 m² variance).
    position_cov : (3, 3) [m²].
    yaw : front yaw relative to rear [rad]; yaw_var [rad²].
    velocity : (3,) v_F − v_R in rear body axes (x, y from eq 28 with sign v_F − v_R, z from the
        altimeters, NaN if not given) [m/s]; velocity_cov (3, 3).
    yaw_reference : eq 29 [rad].
    degraded : True while the position observer is coasting on optical flow.
    time_since_fix : [s].
    """

    time: float
    position: np.ndarray
    position_cov: np.ndarray
    yaw: float
    yaw_var: float
    velocity: np.ndarray
    velocity_cov: np.ndarray
    yaw_reference: float
    degraded: bool
    time_since_fix: float
    counters: dict[str, int] = field(default_factory=dict)


class RelativeObserver:
    """Facade: relative position (eqs 26'–28), relative yaw, relative height and eq 29."""

    def __init__(self, position_config: BiasObserverConfig | None = None,
                 yaw_config: BiasObserverConfig | None = None,
                 height_config: RelativeHeightConfig | None = None) -> None:
        self.position = RelativePositionObserver(position_config)
        self.yaw = RelativeYawObserver(yaw_config)
        self.height = RelativeHeightFilter(height_config)
        self._last_v = np.zeros(2)

    def predict(self, t: float, flow_velocity_xy: np.ndarray, yaw_rate: float) -> None:
        """Optical-flow body-yaw-frame velocity [m/s] and gyro yaw rate [rad/s] of the rear UAV."""
        v = np.asarray(flow_velocity_xy, dtype=float).reshape(-1)
        if v.shape == (2,) and np.all(np.isfinite(v)):
            self._last_v = v.copy()
        self.position.predict(t, v, yaw_rate)
        self.yaw.predict(t, yaw_rate)

    def update_camera(self, t_image: float, position_xy: np.ndarray, yaw: float | None = None,
                      position_cov: np.ndarray | None = None,
                      yaw_var: float | None = None) -> tuple[str, str | None]:
        """Fuse one RPnP fix: front position in rear body axes [m], optional relative yaw [rad]."""
        outcome = self.position.update(t_image, position_xy, position_cov)
        yaw_outcome = None
        if yaw is not None:
            yaw_outcome = self.yaw.update(
                t_image, yaw, None if yaw_var is None else np.array([[yaw_var]]))
        return outcome, yaw_outcome

    def update_heights(self, t: float, front_height: float, rear_height: float,
                       front_vertical_velocity: float | None = None,
                       rear_vertical_velocity: float | None = None) -> None:
        """Heights [m] (ENU up) of both UAVs from their vertical filters."""
        self.height.update(t, front_height, rear_height, front_vertical_velocity,
                           rear_vertical_velocity)

    def estimate(self) -> RelativeEstimate:
        """The current relative state (see :class:`RelativeEstimate`)."""
        pos_cov = np.full((3, 3), 0.0)
        pos_cov[:2, :2] = self.position.covariance[:2, :2]
        pos_cov[2, 2] = self.height.variance if math.isfinite(self.height.variance) else 1.0e4
        v_xy, v_cov2 = self.position.relative_velocity(self._last_v)
        vel_cov = np.zeros((3, 3))
        vel_cov[:2, :2] = v_cov2
        vel_cov[2, 2] = (self.height.vertical_velocity_variance
                         if math.isfinite(self.height.vertical_velocity) else 1.0e4)
        p_xy = self.position.position
        counters = {f'position_{k}': v for k, v in self.position.counters.items()}
        counters.update({f'yaw_{k}': v for k, v in self.yaw.counters.items()})
        counters.update({f'height_{k}': v for k, v in self.height.counters.items()})
        return RelativeEstimate(
            time=self.position.time,
            position=np.array([p_xy[0], p_xy[1], self.height.height]),
            position_cov=pos_cov,
            yaw=self.yaw.yaw,
            yaw_var=float(self.yaw.covariance[0, 0]),
            velocity=np.array([v_xy[0], v_xy[1], self.height.vertical_velocity]),
            velocity_cov=vel_cov,
            yaw_reference=yaw_reference(p_xy),
            degraded=self.position.degraded,
            time_since_fix=self.position.time_since_fix,
            counters=counters,
        )
