"""Multibody dynamics of n UAVs carrying a rigid load on massless rigid links (paper §4).

Implements the system of eqs. 1–10.

Formulation
-----------
The paper (following Lee et al.) writes the system in minimal coordinates (UAV positions, link
directions q_i, load attitude R_0) and derives eqs. (7)–(10) with the Lagrange–d'Alembert
principle.
This module integrates the *same* mechanical system as constrained rigid bodies, which is exact and
easier to keep general for n = 1..4:

* bodies: n UAV point masses for translation (x_i, v_i; world ENU) and one rigid load
  (x_0, v_0 world ENU; attitude quaternion q_0 body→world, xyzw; body rate Omega_0, load body FLU);
* constraints, one per link (eq. 1): ``phi_i = 1/2 (|x_i - x_0 - R_0 rho_i|^2 - l_i^2) = 0``;
* the link force on UAV i is ``lambda_i d_i`` with ``d_i = x_i - x_0 - R_0 rho_i`` (tension when
  ``lambda_i < 0``); the load receives ``-lambda_i d_i`` at its attachment point ``R_0 rho_i``;
* Lagrange multipliers from the acceleration-level constraint with Baumgarte stabilisation
  ``phi_dd + 2 zeta w phi_d + w^2 phi = 0`` (an n×n Schur-complement system), RK4 integration, and
  a mass-weighted projection of positions and velocities back onto the constraint manifold after
  every step (so the drift stays at round-off level).

Because every link is attached at a UAV's centre of mass, the link forces exert no torque on the
UAVs: the UAV rotational dynamics (first line of eq. 8,
``J_i Omega_i_dot + Omega_i x J_i Omega_i = tau_i``) decouple from the rest and are integrated
separately (:func:`rigid_body_rotation_rk4`), or prescribed
by an ideal attitude controller in :mod:`collab_uav_sim.simulation`.

Eliminating the multipliers from these equations gives the paper's eqs. (7), (9), (10); the test
suite checks the consequences that matter (constraint drift, energy conservation, statics).

All quantities SI; world frame ENU (z up), load body frame FLU with x along the load.
"""
from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

ForceFunction = Callable[[int, np.ndarray, np.ndarray], tuple]
"""``force_fn(stage, y, lam_prev) -> (F_uav (n,3) world N, F_load (3,) world N, tau_load (3,) load
body N m)``; ``stage`` is 0 at the step start, 1 at the mid point, 2 at the end (RK4 stages 2 and 3
share the mid point); ``lam_prev`` are the multipliers of the previous stage."""


class MultibodyError(ValueError):
    """Invalid multibody parameters or state."""


@dataclass(frozen=True)
class MultibodyParams:
    """Mass properties and geometry of the n-UAV + load system.

    Attributes
    ----------
    uav_mass:
        (n,) UAV masses, kg.
    load_mass:
        Load mass m_0, kg.
    load_inertia:
        (3,) principal moments of the load about its centre of mass in its body frame, kg m^2
        (J_0 = diag(load_inertia)).
    attachments:
        (n, 3) attachment points rho_i of the links on the load, load body frame, m.
    link_lengths:
        (n,) link lengths l_i, m.
    baumgarte_frequency:
        w of the Baumgarte term, rad/s.
    baumgarte_damping:
        zeta of the Baumgarte term (1 = critical).
    """

    uav_mass: np.ndarray
    load_mass: float
    load_inertia: np.ndarray
    attachments: np.ndarray
    link_lengths: np.ndarray
    baumgarte_frequency: float = 10.0
    baumgarte_damping: float = 1.0

    def __post_init__(self) -> None:
        m = np.asarray(self.uav_mass, dtype=float).reshape(-1)
        n = m.size
        if not 1 <= n <= 8:
            raise MultibodyError(f'need 1..8 UAVs, got {n}')
        rho = np.asarray(self.attachments, dtype=float)
        lengths = np.asarray(self.link_lengths, dtype=float).reshape(-1)
        inertia = np.asarray(self.load_inertia, dtype=float).reshape(-1)
        if rho.shape != (n, 3):
            raise MultibodyError(f'attachments must have shape ({n}, 3), got {rho.shape}')
        if lengths.shape != (n,):
            raise MultibodyError(f'link_lengths must have {n} entries, got {lengths.shape}')
        if inertia.shape != (3,):
            raise MultibodyError('load_inertia must have 3 principal moments')
        for name, arr in (('uav_mass', m), ('link_lengths', lengths), ('load_inertia', inertia)):
            if not np.all(np.isfinite(arr)) or np.any(arr <= 0.0):
                raise MultibodyError(f'{name} must be finite and positive, got {arr}')
        if not (np.isfinite(self.load_mass) and self.load_mass > 0.0):
            raise MultibodyError(f'load_mass must be positive, got {self.load_mass}')
        if not np.all(np.isfinite(rho)):
            raise MultibodyError('attachments must be finite')
        object.__setattr__(self, 'uav_mass', m)
        object.__setattr__(self, 'attachments', rho)
        object.__setattr__(self, 'link_lengths', lengths)
        object.__setattr__(self, 'load_inertia', inertia)
        object.__setattr__(self, 'load_mass', float(self.load_mass))

    @property
    def n(self) -> int:
        """Number of UAVs."""
        return int(self.uav_mass.size)


def quat_to_rot(q: np.ndarray) -> np.ndarray:
    """Rotation matrix (body→world) of a unit quaternion ``q = (x, y, z, w)``."""
    x, y, z, w = float(q[0]), float(q[1]), float(q[2]), float(q[3])
    xx, yy, zz = x * x, y * y, z * z
    xy, xz, yz, wx, wy, wz = x * y, x * z, y * z, w * x, w * y, w * z
    return np.array([[1.0 - 2.0 * (yy + zz), 2.0 * (xy - wz), 2.0 * (xz + wy)],
                     [2.0 * (xy + wz), 1.0 - 2.0 * (xx + zz), 2.0 * (yz - wx)],
                     [2.0 * (xz - wy), 2.0 * (yz + wx), 1.0 - 2.0 * (xx + yy)]])


def _skew(v0: float, v1: float, v2: float) -> np.ndarray:
    return np.array([[0.0, -v2, v1], [v2, 0.0, -v0], [-v1, v0, 0.0]])


def _quat_mul(p: np.ndarray, q: np.ndarray) -> np.ndarray:
    """Hamilton product p ⊗ q, both xyzw."""
    px, py, pz, pw = p
    qx, qy, qz, qw = q
    return np.array([pw * qx + px * qw + py * qz - pz * qy,
                     pw * qy - px * qz + py * qw + pz * qx,
                     pw * qz + px * qy - py * qx + pz * qw,
                     pw * qw - px * qx - py * qy - pz * qz])


class Multibody:
    """The constrained n-UAV + load system; state as one flat vector (see :meth:`pack`).

    Layout of the state vector ``y`` (length 6n + 13):
    ``[x_uav (3n, world m), v_uav (3n, world m/s), x_0 (3, world m), v_0 (3, world m/s),
    q_0 (4, xyzw body→world), Omega_0 (3, load body rad/s)]``.

    ``inv_mass`` arguments are the (n,) inverse UAV masses in use: a UAV standing on the ground is
    an anchor with inverse mass 0 (its velocity must then be zero).
    """

    def __init__(self, params: MultibodyParams):
        self.params = params
        n = params.n
        self.n = n
        self.rho = params.attachments.copy()
        self.l2 = params.link_lengths ** 2
        self.m0 = params.load_mass
        self.inv_m0 = 1.0 / params.load_mass
        self.J0 = params.load_inertia.copy()
        self.J0inv = 1.0 / params.load_inertia
        self.inv_mass_free = 1.0 / params.uav_mass
        # Block-diagonal [rho_i]x so that rho_i x a_i for all i is one matrix product.
        blocks = np.zeros((3 * n, 3 * n))
        for i, (r0, r1, r2) in enumerate(self.rho):
            blocks[3 * i:3 * i + 3, 3 * i:3 * i + 3] = _skew(r0, r1, r2)
        self._rho_cross = blocks
        w = params.baumgarte_frequency
        self._kd = 2.0 * params.baumgarte_damping * w
        self._kp = w * w
        self._J = tuple(float(v) for v in self.J0)
        self._Jinv = tuple(float(v) for v in self.J0inv)
        self._rho_l = [tuple(float(v) for v in row) for row in self.rho]
        self._l2_l = [float(v) for v in self.l2]
        self.last_dz: np.ndarray | None = None
        self.size = 6 * n + 13
        self._sx = slice(0, 3 * n)
        self._sv = slice(3 * n, 6 * n)
        self._o = 6 * n

    # ---------------------------------------------------------------- packing
    def pack(self, x_uav: np.ndarray, v_uav: np.ndarray, x_load: np.ndarray, v_load: np.ndarray,
             q_load: np.ndarray, omega_load: np.ndarray) -> np.ndarray:
        """Flat state from parts (see the class docstring for frames and units)."""
        y = np.concatenate([np.asarray(x_uav, float).reshape(-1),
                            np.asarray(v_uav, float).reshape(-1),
                            np.asarray(x_load, float).reshape(3),
                            np.asarray(v_load, float).reshape(3),
                            np.asarray(q_load, float).reshape(4),
                            np.asarray(omega_load, float).reshape(3)])
        if y.size != self.size:
            raise MultibodyError(f'state parts have the wrong sizes for n = {self.n}')
        return y

    def unpack(self, y: np.ndarray) -> dict[str, np.ndarray]:
        """Views of the parts of ``y``: x_uav, v_uav (n,3), x_load, v_load, q_load, omega_load."""
        n, o = self.n, self._o
        return {'x_uav': y[0:3 * n].reshape(n, 3), 'v_uav': y[3 * n:6 * n].reshape(n, 3),
                'x_load': y[o:o + 3], 'v_load': y[o + 3:o + 6], 'q_load': y[o + 6:o + 10],
                'omega_load': y[o + 10:o + 13]}

    def uav_positions_above_load(self, x_load: np.ndarray, q_load: np.ndarray) -> np.ndarray:
        """(n,3) UAV positions with every link vertical above its attachment point (eq. 1)."""
        r = self.rho @ quat_to_rot(q_load).T
        up = np.zeros((self.n, 3))
        up[:, 2] = self.params.link_lengths
        return np.asarray(x_load, float) + r + up

    # -------------------------------------------------------------- dynamics
    def derivative(self, y: np.ndarray, f_uav: np.ndarray | list, f_load: np.ndarray | list,
                   tau_load: np.ndarray | list, inv_mass: np.ndarray | list
                   ) -> tuple[np.ndarray, np.ndarray]:
        """State derivative and link multipliers.

        Parameters
        ----------
        y:
            State vector (class docstring).
        f_uav:
            (n,3) external forces on the UAVs (thrust, drag, gravity), world frame, N.
        f_load:
            (3,) external force on the load (gravity, drag), world frame, N.
        tau_load:
            (3,) external torque on the load about its centre of mass, load body frame, N m.
        inv_mass:
            (n,) inverse UAV masses, 1/kg (0 = anchored on the ground).

        Returns
        -------
        (dy, lam):
            ``dy`` the derivative of ``y``; ``lam`` (n,) the multipliers (link force on UAV i is
            ``lam_i d_i``; the tension is ``-lam_i l_i``, N).

        Written with Python floats over the (at most a few) links: for this tiny system that is
        several times faster than numpy calls, which cost about a microsecond each.
        """
        n, o = self.n, self._o
        yl = y.tolist()
        fl = f_uav.tolist() if isinstance(f_uav, np.ndarray) else f_uav
        F0 = f_load.tolist() if isinstance(f_load, np.ndarray) else f_load
        T0 = tau_load.tolist() if isinstance(tau_load, np.ndarray) else tau_load
        im = inv_mass.tolist() if isinstance(inv_mass, np.ndarray) else inv_mass
        x0x, x0y, x0z, v0x, v0y, v0z, qx, qy, qz, qw, w0, w1, w2 = yl[o:o + 13]
        xx, yy, zz = qx * qx, qy * qy, qz * qz
        xy, xz, yz, wx, wy, wz = qx * qy, qx * qz, qy * qz, qw * qx, qw * qy, qw * qz
        r00, r01, r02 = 1.0 - 2.0 * (yy + zz), 2.0 * (xy - wz), 2.0 * (xz + wy)
        r10, r11, r12 = 2.0 * (xy + wz), 1.0 - 2.0 * (xx + zz), 2.0 * (yz - wx)
        r20, r21, r22 = 2.0 * (xz - wy), 2.0 * (yz + wx), 1.0 - 2.0 * (xx + yy)
        J0, J1, J2 = self._J
        Ji0, Ji1, Ji2 = self._Jinv
        h0, h1, h2 = J0 * w0, J1 * w1, J2 * w2
        al0 = Ji0 * (T0[0] - (w1 * h2 - w2 * h1))
        al1 = Ji1 * (T0[1] - (w2 * h0 - w0 * h2))
        al2 = Ji2 * (T0[2] - (w0 * h1 - w1 * h0))
        im0 = self.inv_m0
        a00x, a00y, a00z = F0[0] * im0, F0[1] * im0, F0[2] * im0
        ds = []
        cs = []
        rhs = []
        kd, kp = self._kd, self._kp
        for i in range(n):
            p0, p1, p2 = self._rho_l[i]
            # attachment point in world and link vector d_i (load point -> UAV)
            rx = r00 * p0 + r01 * p1 + r02 * p2
            ry = r10 * p0 + r11 * p1 + r12 * p2
            rz = r20 * p0 + r21 * p1 + r22 * p2
            b = 3 * i
            dx, dy_, dz = yl[b] - x0x - rx, yl[b + 1] - x0y - ry, yl[b + 2] - x0z - rz
            # body-frame link vector, c_i = rho_i x d_b, Omega x rho_i, Omega x (Omega x rho_i)
            db0 = r00 * dx + r10 * dy_ + r20 * dz
            db1 = r01 * dx + r11 * dy_ + r21 * dz
            db2 = r02 * dx + r12 * dy_ + r22 * dz
            c0, c1, c2 = p1 * db2 - p2 * db1, p2 * db0 - p0 * db2, p0 * db1 - p1 * db0
            e0, e1, e2 = w1 * p2 - w2 * p1, w2 * p0 - w0 * p2, w0 * p1 - w1 * p0
            g0, g1, g2 = w1 * e2 - w2 * e1, w2 * e0 - w0 * e2, w0 * e1 - w1 * e0
            vb = 3 * n + b
            ddx = yl[vb] - v0x - (r00 * e0 + r01 * e1 + r02 * e2)
            ddy = yl[vb + 1] - v0y - (r10 * e0 + r11 * e1 + r12 * e2)
            ddz = yl[vb + 2] - v0z - (r20 * e0 + r21 * e1 + r22 * e2)
            f = fl[i]
            mi = im[i]
            d_au0 = (dx * f[0] + dy_ * f[1] + dz * f[2]) * mi
            d_a00 = dx * a00x + dy_ * a00y + dz * a00z
            c_al0 = c0 * al0 + c1 * al1 + c2 * al2
            dd2 = dx * dx + dy_ * dy_ + dz * dz
            phi = 0.5 * (dd2 - self._l2_l[i])
            phi_dot = dx * ddx + dy_ * ddy + dz * ddz
            rhs.append(-(d_au0 - d_a00 - c_al0) - (ddx * ddx + ddy * ddy + ddz * ddz)
                       + (db0 * g0 + db1 * g1 + db2 * g2) - kd * phi_dot - kp * phi)
            ds.append((dx, dy_, dz, dd2))
            cs.append((c0, c1, c2))
        if n == 1:
            dx, dy_, dz, dd2 = ds[0]
            c0, c1, c2 = cs[0]
            a = dd2 * (im[0] + im0) + c0 * c0 * Ji0 + c1 * c1 * Ji1 + c2 * c2 * Ji2
            lam_l = [rhs[0] / a]
        else:
            A = [[0.0] * n for _ in range(n)]
            for i in range(n):
                di, ci = ds[i], cs[i]
                for j in range(i, n):
                    dj, cj = ds[j], cs[j]
                    v = (di[0] * dj[0] + di[1] * dj[1] + di[2] * dj[2]) * im0 + (
                        ci[0] * cj[0] * Ji0 + ci[1] * cj[1] * Ji1 + ci[2] * cj[2] * Ji2)
                    A[i][j] = v
                    A[j][i] = v
                A[i][i] += im[i] * di[3]
            if n == 2:
                a, b_, c, d_ = A[0][0], A[0][1], A[1][0], A[1][1]
                det = a * d_ - b_ * c
                lam_l = [(d_ * rhs[0] - b_ * rhs[1]) / det, (a * rhs[1] - c * rhs[0]) / det]
            else:
                lam_l = np.linalg.solve(np.array(A), np.array(rhs)).tolist()
        out = yl[3 * n:6 * n]          # dx_uav/dt = v_uav
        acc = [0.0] * (3 * n)
        sx = sy = sz = 0.0
        s0 = s1 = s2 = 0.0
        for i in range(n):
            lam_i = lam_l[i]
            dx, dy_, dz, _ = ds[i]
            c0, c1, c2 = cs[i]
            f = fl[i]
            mi = im[i]
            acc[3 * i] = (f[0] + lam_i * dx) * mi
            acc[3 * i + 1] = (f[1] + lam_i * dy_) * mi
            acc[3 * i + 2] = (f[2] + lam_i * dz) * mi
            sx += lam_i * dx
            sy += lam_i * dy_
            sz += lam_i * dz
            s0 += lam_i * c0
            s1 += lam_i * c1
            s2 += lam_i * c2
        out += acc
        out += [v0x, v0y, v0z, a00x - sx * im0, a00y - sy * im0, a00z - sz * im0,
                0.5 * (qw * w0 + qy * w2 - qz * w1), 0.5 * (qw * w1 + qz * w0 - qx * w2),
                0.5 * (qw * w2 + qx * w1 - qy * w0), 0.5 * (-qx * w0 - qy * w1 - qz * w2),
                al0 - Ji0 * s0, al1 - Ji1 * s1, al2 - Ji2 * s2]
        self.last_dz = np.array([d[2] for d in ds])
        return np.array(out), np.array(lam_l)

    def rk4_step(self, y: np.ndarray, h: float, force_fn: ForceFunction, inv_mass: np.ndarray,
                 lam_prev: np.ndarray, k1: np.ndarray | None = None, project: bool = True
                 ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """One RK4 step of length ``h`` (s), then the constraint projection unless ``project`` is
        False (the Baumgarte term alone keeps the drift tiny over a few steps).

        ``force_fn`` gives the external forces at each stage (it may depend on the stage state and
        on the previous multipliers, e.g. a thrust law that compensates the link force).
        Returns ``(y_new, lam_at_end_of_last_stage, k1_used)``. Pass ``k1`` if the derivative at
        ``y`` is already known (its multipliers then must be in ``lam_prev``).
        """
        if k1 is None:
            k1, lam_prev = self.evaluate(force_fn, 0, y, lam_prev, inv_mass)
        y2 = y + 0.5 * h * k1
        k2, lam = self.evaluate(force_fn, 1, y2, lam_prev, inv_mass)
        y3 = y + 0.5 * h * k2
        k3, lam = self.evaluate(force_fn, 1, y3, lam, inv_mass)
        y4 = y + h * k3
        k4, lam = self.evaluate(force_fn, 2, y4, lam, inv_mass)
        y_new = y + (h / 6.0) * (k1 + 2.0 * (k2 + k3) + k4)
        if project:
            self.project(y_new, inv_mass)
        return y_new, lam, k1

    def evaluate(self, force_fn: ForceFunction, stage: int, y: np.ndarray, lam: np.ndarray,
                 inv_mass: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`derivative` with the forces of ``force_fn`` at ``stage`` (returns dy, lam)."""
        f_uav, f_load, tau_load = force_fn(stage, y, lam)
        return self.derivative(y, f_uav, f_load, tau_load, inv_mass)

    # ------------------------------------------------------------ constraints
    def constraint_violation(self, y: np.ndarray) -> np.ndarray:
        """(n,) link length errors |x_i - x_0 - R_0 rho_i| - l_i, m."""
        p = self.unpack(y)
        d = p['x_uav'] - p['x_load'] - self.rho @ quat_to_rot(p['q_load']).T
        return np.linalg.norm(d, axis=1) - self.params.link_lengths

    def _jacobian_parts(self, y: np.ndarray
                        ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        n, o = self.n, self._o
        R = quat_to_rot(y[o + 6:o + 10])
        d = y[0:3 * n].reshape(n, 3) - y[o:o + 3] - self.rho @ R.T
        c_b = (self._rho_cross @ (d @ R).reshape(-1)).reshape(n, 3)
        return R, d, c_b, 0.5 * (np.einsum('ij,ij->i', d, d) - self.l2)

    def project(self, y: np.ndarray, inv_mass: np.ndarray, tol: float = 1e-12,
                max_iter: int = 4) -> None:
        """Project ``y`` in place onto phi = 0 and phi_dot = 0 (mass-weighted least change).

        Positions: Newton iterations ``dq = -M^-1 G^T (G M^-1 G^T)^-1 phi``; the load attitude
        correction is applied as a small rotation. Velocities: remove the constraint-violating part
        with the same metric, so a consistent state is left unchanged.
        """
        n, o = self.n, self._o
        for _ in range(max_iter):
            R, d, c_b, phi = self._jacobian_parts(y)
            if np.max(np.abs(phi)) <= tol:
                break
            A = (d @ d.T) * self.inv_m0 + (c_b * self.J0inv) @ c_b.T
            A[np.diag_indices(n)] += inv_mass * np.einsum('ij,ij->i', d, d)
            mu = np.linalg.solve(A, -phi)
            y[0:3 * n] += ((mu * inv_mass)[:, None] * d).reshape(-1)
            y[o:o + 3] -= (mu @ d) * self.inv_m0
            dth = -self.J0inv * (mu @ c_b)      # small rotation, load body frame
            half = 0.5 * dth
            dq = np.array([half[0], half[1], half[2], 1.0])
            qn = _quat_mul(y[o + 6:o + 10], dq)
            y[o + 6:o + 10] = qn / np.linalg.norm(qn)
        else:
            R, d, c_b, phi = self._jacobian_parts(y)
        q = y[o + 6:o + 10]
        y[o + 6:o + 10] = q / np.linalg.norm(q)
        # Velocity projection.
        vu = y[3 * n:6 * n].reshape(n, 3)
        om = y[o + 10:o + 13]
        w_rho = self.rho @ _skew(float(om[0]), float(om[1]), float(om[2])).T
        d_dot = vu - y[o + 3:o + 6] - w_rho @ R.T
        phi_dot = np.einsum('ij,ij->i', d, d_dot)
        if np.max(np.abs(phi_dot)) > tol:
            A = (d @ d.T) * self.inv_m0 + (c_b * self.J0inv) @ c_b.T
            A[np.diag_indices(n)] += inv_mass * np.einsum('ij,ij->i', d, d)
            mu = np.linalg.solve(A, -phi_dot)
            y[3 * n:6 * n] += ((mu * inv_mass)[:, None] * d).reshape(-1)
            y[o + 3:o + 6] -= (mu @ d) * self.inv_m0
            y[o + 10:o + 13] -= self.J0inv * (mu @ c_b)

    # ----------------------------------------------------------------- energy
    def energy(self, y: np.ndarray, gravity: float) -> float:
        """Translational + load rotational kinetic energy plus potential energy (eqs. 5, 6), J.

        ``gravity`` is g in m/s^2 (world z up, so U = sum m g z). The UAVs' rotational energy is
        separate (their rotation decouples) and is not included.
        """
        p = self.unpack(y)
        m = self.params.uav_mass
        t = 0.5 * float(np.sum(m * np.sum(p['v_uav'] ** 2, axis=1)))
        t += 0.5 * self.m0 * float(p['v_load'] @ p['v_load'])
        t += 0.5 * float(np.sum(self.J0 * p['omega_load'] ** 2))
        u = gravity * (float(m @ p['x_uav'][:, 2]) + self.m0 * float(p['x_load'][2]))
        return t + u


def rigid_body_rotation_rk4(q: np.ndarray, omega: np.ndarray, inertia: np.ndarray,
                            torque: np.ndarray, h: float) -> tuple[np.ndarray, np.ndarray]:
    """RK4 step of Euler's equations ``J Omega_dot + Omega x J Omega = tau`` (eq. 8, first line).

    Parameters
    ----------
    q: (n,4) attitudes body→world, xyzw.
    omega: (n,3) body rates, rad/s.
    inertia: (n,3) principal inertias, kg m^2.
    torque: (n,3) body torques, N m.
    h: step, s.
    """
    def f(qq: np.ndarray, ww: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        jw = inertia * ww
        w_dot = (torque - np.cross(ww, jw)) / inertia
        x, y, z, w = qq[:, 0], qq[:, 1], qq[:, 2], qq[:, 3]
        a, b, c = ww[:, 0], ww[:, 1], ww[:, 2]
        q_dot = 0.5 * np.stack([w * a + y * c - z * b, w * b + z * a - x * c,
                                w * c + x * b - y * a, -x * a - y * b - z * c], axis=1)
        return q_dot, w_dot

    q1, w1 = f(q, omega)
    q2, w2 = f(q + 0.5 * h * q1, omega + 0.5 * h * w1)
    q3, w3 = f(q + 0.5 * h * q2, omega + 0.5 * h * w2)
    q4, w4 = f(q + h * q3, omega + h * w3)
    qn = q + h / 6.0 * (q1 + 2 * q2 + 2 * q3 + q4)
    wn = omega + h / 6.0 * (w1 + 2 * w2 + 2 * w3 + w4)
    return qn / np.linalg.norm(qn, axis=1, keepdims=True), wn
