"""RPnP: Robust Perspective-n-Point (Li, Xu, Xie, IEEE TPAMI 34(7):1444-1450, 2012).

The paper (AST 2020, Sec. 6.1, ref. [21]) gets the camera pose relative to the 6-marker target with
RPnP. This is a fresh implementation from the algorithm description in
``reference/vision_filters.md`` §1.2 (the authors' MATLAB code has no licence and was not copied):

1. bearing vectors of the normalized image points;
2. rotation axis = the pair of rays with the widest angle (exhaustive search over all pairs, so the
   result is deterministic; the original samples pairs at random);
3. object points expressed in an axis frame centred between the two axis points;
4. one P3P quartic f_j(t) per remaining point j, with t = d2/d1 - c1;
5. the stationary points of F(t) = sum f_j(t)^2 (roots of the degree-7 polynomial sum f_j f_j'),
   minima only (F'' > 0);
6. per candidate t, the camera-frame axis direction; the rotation is then known up to one angle
   about that axis;
7. linear least squares for (cos a, sin a, t) from the smallest eigenvector of M^T M (``eigh``);
8. re-orthonormalization by rigid alignment (Kabsch with S = diag(1, 1, sign det), correct for
   planar targets on any plane);
9. selection by reprojection error.

An optional refinement (own numpy Levenberg-Marquardt on the reprojection error, not OpenCV) brings
the estimate to the maximum-likelihood optimum (reference §1.6). A planar flip-ambiguity measure is
computed by refining the mirror pose (reflection of the target about the plane through its centre
perpendicular to the line of sight) and comparing reprojection errors.

Conventions: object points in the target frame [m]; image points normalized and undistorted
(u = (x - cx)/fx, v = (y - cy)/fy, dimensionless); the result maps target to camera optical frame
(z forward, x right, y down): X_cam = R @ P + t.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

__all__ = ['PnPError', 'PnPSolution', 'solve_rpnp', 'refine_pose_lm', 'reprojection_rms',
           'pose_covariance', 'rotation_angle_deg', 'max_axis_error_deg']

_MIN_DEPTH = 1e-9


class PnPError(ValueError):
    """The PnP problem has no usable solution: too few points, bad shapes, non-finite values,
    degenerate (collinear or coincident) geometry, or no real minimum of the RPnP cost."""


@dataclass(frozen=True)
class PnPSolution:
    """A camera pose from PnP.

    Attributes
    ----------
    R : (3, 3) rotation target -> camera optical frame.
    t : (3,) translation [m], X_cam = R @ P + t (target origin in the camera frame).
    reprojection_rms : RMS over points of the 2-D reprojection residual, normalized image units
        (multiply by the focal length in px to get pixels).
    flip_ratio : reprojection RMS of the best mirror-flipped local minimum divided by
        ``reprojection_rms``. Near 1: the planar two-fold ambiguity is unresolved (yaw/pitch sign
        unreliable); large: unambiguous; ``inf`` if the flipped start converged back to the same
        pose (no second minimum); ``nan`` if not computed.
    n_points : number of correspondences used.
    refined : whether the Levenberg-Marquardt refinement was applied.
    """

    R: np.ndarray
    t: np.ndarray
    reprojection_rms: float
    flip_ratio: float
    n_points: int
    refined: bool

    @property
    def camera_position(self) -> np.ndarray:
        """Camera centre in the target frame [m]: -R^T t."""
        return -self.R.T @ self.t


# ---------------------------------------------------------------------------------------------
# small helpers
# ---------------------------------------------------------------------------------------------

def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Cross product of 3-vectors or of rows of (n, 3) arrays (np.cross is slow for small data)."""
    a0, a1, a2 = a[..., 0], a[..., 1], a[..., 2]
    b0, b1, b2 = b[..., 0], b[..., 1], b[..., 2]
    return np.stack((a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0), axis=-1)


def _axis_frame(x_axis: np.ndarray) -> np.ndarray:
    """Right-handed frame (columns) whose first column is the unit vector ``x_axis``.

    The helper vector is (0,1,0) if |x_y| < |x_z|, else (0,0,1), which keeps the cross product
    well conditioned (reference §1.2 step 3). Scalar arithmetic: this runs per candidate.
    """
    x0, x1, x2 = float(x_axis[0]), float(x_axis[1]), float(x_axis[2])
    if abs(x1) < abs(x2):   # z = x × (0,1,0)
        z0, z1, z2 = -x2, 0.0, x0
    else:                   # z = x × (0,0,1)
        z0, z1, z2 = x1, -x0, 0.0
    norm = math.sqrt(z0 * z0 + z1 * z1 + z2 * z2)
    z0, z1, z2 = z0 / norm, z1 / norm, z2 / norm
    y0, y1, y2 = z1 * x2 - z2 * x1, z2 * x0 - z0 * x2, z0 * x1 - z1 * x0
    return np.array([[x0, y0, z0], [x1, y1, z1], [x2, y2, z2]])


def _axis_frames(x_axes: np.ndarray) -> np.ndarray:
    """Batched :func:`_axis_frame`: (k, 3) unit vectors -> (k, 3, 3) frames (columns)."""
    x0, x1, x2 = x_axes[:, 0], x_axes[:, 1], x_axes[:, 2]
    use_y = np.abs(x1) < np.abs(x2)
    zero = np.zeros_like(x0)
    # z = x × (0,1,0) = (-x2, 0, x0)  or  z = x × (0,0,1) = (x1, -x0, 0)
    z = np.where(use_y[:, None], np.stack((-x2, zero, x0), axis=1),
                 np.stack((x1, -x0, zero), axis=1))
    z /= np.linalg.norm(z, axis=1, keepdims=True)
    y = _cross(z, x_axes)
    return np.stack((x_axes, y, z), axis=2)


def _kabsch_batch(source: np.ndarray, targets: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Rigid (R, t) minimizing sum |target_i - (R source_i + t)|^2 for each of k target sets.

    One source (n, 3), targets (k, n, 3) -> proper rotations R (k, 3, 3), t (k, 3).
    S = diag(1, 1, sign(det U det V)) makes R proper also when the cross-covariance has rank 2
    (planar points on any plane), where the third singular vector's sign is arbitrary.
    """
    mean_s = source.mean(axis=0)
    mean_t = targets.mean(axis=1)
    cov = np.matmul((targets - mean_t[:, None, :]).transpose(0, 2, 1), source - mean_s)
    u, _, vt = np.linalg.svd(cov)
    d = np.where(np.linalg.det(u) * np.linalg.det(vt) > 0, 1.0, -1.0)
    u = u.copy()
    u[:, :, 2] *= d[:, None]  # u diag(1, 1, d) vt
    rot = np.matmul(u, vt)
    return rot, mean_t - np.einsum('kij,j->ki', rot, mean_s)


def reprojection_rms(R: np.ndarray, t: np.ndarray, object_points: np.ndarray,
                     image_points: np.ndarray) -> float:
    """RMS of the 2-D reprojection residual in normalized image units; inf if a point is behind.

    Parameters: R (3,3) target->camera, t (3,) [m], object_points (n,3) [m] target frame,
    image_points (n,2) normalized undistorted coordinates.
    """
    cam = object_points @ R.T + t
    z = cam[:, 2]
    if np.any(z <= _MIN_DEPTH):
        return math.inf
    resid = cam[:, :2] / z[:, None] - image_points
    return float(np.sqrt(np.mean(np.sum(resid * resid, axis=1))))


def _so3_exp(omega: np.ndarray) -> np.ndarray:
    """Rotation matrix of a rotation vector [rad] (Rodrigues), scalar arithmetic for speed."""
    wx, wy, wz = float(omega[0]), float(omega[1]), float(omega[2])
    angle_sq = wx * wx + wy * wy + wz * wz
    if angle_sq < 1e-24:
        a, b = 1.0, 0.5
    else:
        angle = math.sqrt(angle_sq)
        a = math.sin(angle) / angle
        b = (1.0 - math.cos(angle)) / angle_sq
    return np.array([
        [1.0 - b * (wy * wy + wz * wz), -a * wz + b * wx * wy, a * wy + b * wx * wz],
        [a * wz + b * wx * wy, 1.0 - b * (wx * wx + wz * wz), -a * wx + b * wy * wz],
        [-a * wy + b * wx * wz, a * wx + b * wy * wz, 1.0 - b * (wx * wx + wy * wy)]])


def rotation_angle_deg(R_a: np.ndarray, R_b: np.ndarray) -> float:
    """Geodesic angle between two rotations [deg]."""
    rel = R_a.T @ R_b
    # atan2 of the skew and symmetric parts stays accurate near 0 (acos of the trace does not)
    sin_part = 0.5 * math.sqrt((rel[2, 1] - rel[1, 2]) ** 2 + (rel[0, 2] - rel[2, 0]) ** 2
                               + (rel[1, 0] - rel[0, 1]) ** 2)
    cos_part = 0.5 * (np.trace(rel) - 1.0)
    return math.degrees(math.atan2(sin_part, cos_part))


def max_axis_error_deg(R_est: np.ndarray, R_true: np.ndarray) -> float:
    """RPnP-paper rotation error: the largest angle between corresponding columns [deg]."""
    cosines = np.sum(R_est * R_true, axis=0)
    sines = np.linalg.norm(_cross(R_est.T, R_true.T), axis=1)
    return float(np.degrees(np.max(np.arctan2(sines, cosines))))


# ---------------------------------------------------------------------------------------------
# refinement
# ---------------------------------------------------------------------------------------------

def _projection_jacobian(R: np.ndarray, t: np.ndarray, P: np.ndarray) -> np.ndarray:
    """(2n, 6) Jacobian of the normalized projections w.r.t. (w, dt), left perturbation."""
    cam = P @ R.T + t
    inv_z = 1.0 / cam[:, 2]
    du_z = -cam[:, 0] * inv_z * inv_z
    dv_z = -cam[:, 1] * inv_z * inv_z
    rx, ry, rz = cam[:, 0] - t[0], cam[:, 1] - t[1], cam[:, 2] - t[2]
    jac = np.zeros((2 * P.shape[0], 6))
    jac[0::2, 0] = ry * du_z
    jac[0::2, 1] = rz * inv_z - rx * du_z
    jac[0::2, 2] = -ry * inv_z
    jac[1::2, 0] = ry * dv_z - rz * inv_z
    jac[1::2, 1] = -rx * dv_z
    jac[1::2, 2] = rx * inv_z
    jac[0::2, 3] = inv_z
    jac[0::2, 5] = du_z
    jac[1::2, 4] = inv_z
    jac[1::2, 5] = dv_z
    return jac


def pose_covariance(R: np.ndarray, t: np.ndarray, object_points: np.ndarray,
                    sigma: float) -> np.ndarray:
    """First-order 6x6 covariance of the pose at an optimum, sigma^2 (J^T J)^-1.

    Parameters: pose (R, t) as in :func:`reprojection_rms`, object points (n, 3) [m], sigma the
    standard deviation of each image coordinate in normalized units (pixel sigma / focal).
    Ordering: rotation vector w of the left perturbation R <- exp([w]x) R (camera frame) [rad],
    then t [m]. Ill-conditioned geometry gives large (not infinite) entries via pinv.
    """
    jac = _projection_jacobian(np.asarray(R, float), np.asarray(t, float),
                               np.asarray(object_points, float))
    return sigma * sigma * np.linalg.pinv(jac.T @ jac)


def refine_pose_lm(R: np.ndarray, t: np.ndarray, object_points: np.ndarray,
                   image_points: np.ndarray, max_iterations: int = 20,
                   tolerance: float = 1e-9) -> tuple[np.ndarray, np.ndarray, float]:
    """Levenberg-Marquardt refinement of (R, t) on the normalized reprojection error (numpy).

    Parameterization: left perturbation R <- exp([w]x) R, t <- t + dt; analytic Jacobian of the
    pinhole projection. Parameters as in :func:`reprojection_rms`; ``tolerance`` is the relative
    cost decrease below which it stops (Gauss-Newton converges quadratically near the optimum, so
    the next step would change the cost by ~tolerance^2). Returns (R, t, rms). A step is
    accepted only if it lowers the cost, so the result is never worse than the start.
    """
    P = object_points
    n = P.shape[0]
    R = R.copy()
    t = t.copy()
    tiny = 1e-30 * n  # noise-free data: cost reaches the rounding floor

    def residual(rot: np.ndarray, trans: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        cam = P @ rot.T + trans
        return cam, (cam[:, :2] / cam[:, 2:3] - image_points).reshape(-1)

    cam, res = residual(R, t)
    if np.any(cam[:, 2] <= _MIN_DEPTH):
        return R, t, math.inf
    cost = float(res @ res)
    lam = 1e-4
    jac = np.zeros((2 * n, 6))
    eye6 = np.eye(6)
    for _ in range(max_iterations):
        if cost <= tiny:
            break
        inv_z = 1.0 / cam[:, 2]
        # d(proj)/d(X_cam): rows du = [1/z, 0, -x/z^2] and dv = [0, 1/z, -y/z^2];
        # dX/dw = -[R P]x, so d(proj)/dw = (R P) x du (resp. dv), expanded here
        du_z = -cam[:, 0] * inv_z * inv_z
        dv_z = -cam[:, 1] * inv_z * inv_z
        rx, ry, rz = cam[:, 0] - t[0], cam[:, 1] - t[1], cam[:, 2] - t[2]
        jac[0::2, 0] = ry * du_z
        jac[0::2, 1] = rz * inv_z - rx * du_z
        jac[0::2, 2] = -ry * inv_z
        jac[1::2, 0] = ry * dv_z - rz * inv_z
        jac[1::2, 1] = -rx * dv_z
        jac[1::2, 2] = rx * inv_z
        jac[0::2, 3] = inv_z
        jac[0::2, 5] = du_z
        jac[1::2, 4] = inv_z
        jac[1::2, 5] = dv_z
        jtj = jac.T @ jac
        jtr = jac.T @ res
        damp = eye6 * (np.diag(jtj) + 1e-12)
        accepted = False
        decrease = 0.0
        for _ in range(6):
            try:
                step = np.linalg.solve(jtj + lam * damp, -jtr)
            except np.linalg.LinAlgError:
                lam *= 10.0
                continue
            R_new = _so3_exp(step[:3]) @ R
            t_new = t + step[3:]
            cam_new, res_new = residual(R_new, t_new)
            if np.all(cam_new[:, 2] > _MIN_DEPTH):
                cost_new = float(res_new @ res_new)
                if cost_new < cost:
                    decrease = cost - cost_new
                    R, t, cam, res, cost = R_new, t_new, cam_new, res_new, cost_new
                    lam = max(lam * 0.1, 1e-10)
                    accepted = True
                    break
            lam *= 10.0
        if not accepted or decrease <= tolerance * cost:
            break
    # keep R exactly orthonormal after the exp updates
    u_, _, vt_ = np.linalg.svd(R)
    R = u_ @ vt_
    return R, t, float(math.sqrt(cost / n))


# ---------------------------------------------------------------------------------------------
# RPnP core
# ---------------------------------------------------------------------------------------------

def _validate(object_points: np.ndarray, image_points: np.ndarray) -> tuple[np.ndarray,
                                                                            np.ndarray]:
    try:
        P = np.asarray(object_points, dtype=float)
        uv = np.asarray(image_points, dtype=float)
    except (TypeError, ValueError) as err:
        raise PnPError(f'points must be numeric arrays: {err}') from None
    if P.ndim != 2 or P.shape[1] != 3:
        raise PnPError(f'object_points must have shape (n, 3), got {P.shape}')
    if uv.ndim != 2 or uv.shape[1] != 2:
        raise PnPError(f'image_points must have shape (n, 2), got {uv.shape}')
    if P.shape[0] != uv.shape[0]:
        raise PnPError(f'{P.shape[0]} object points but {uv.shape[0]} image points')
    if P.shape[0] < 4:
        raise PnPError(f'RPnP needs at least 4 points, got {P.shape[0]}')
    if not (np.all(np.isfinite(P)) and np.all(np.isfinite(uv))):
        raise PnPError('points must be finite')
    centred = P - P.mean(axis=0)
    sv = np.linalg.svd(centred, compute_uv=False)
    if sv[0] < 1e-9 or sv[1] < 1e-6 * sv[0]:
        raise PnPError('degenerate object points (coincident or collinear): pose undefined')
    rays = np.column_stack((uv, np.ones(len(uv))))
    sv_img = np.linalg.svd(rays - rays.mean(axis=0), compute_uv=False)
    if sv_img[0] < 1e-12 or sv_img[1] < 1e-9 * sv_img[0]:
        raise PnPError('degenerate image points (coincident or collinear): pose undefined')
    return P, uv


def _rpnp_candidates(P: np.ndarray, uv: np.ndarray) -> list[tuple[np.ndarray, np.ndarray]]:
    """All RPnP pose candidates (R, t) before selection."""
    n = P.shape[0]
    rays = np.column_stack((uv, np.ones(n)))
    bearings = rays / np.linalg.norm(rays, axis=1, keepdims=True)

    # step 2: widest pair of rays (smallest cosine), exhaustive
    cosines = bearings @ bearings.T
    iu, ju = np.triu_indices(n, k=1)
    best = int(np.argmin(cosines[iu, ju]))
    i1, i2 = int(iu[best]), int(ju[best])

    # step 3: object axis frame
    p0 = 0.5 * (P[i1] + P[i2])
    axis = P[i2] - p0
    half = float(np.linalg.norm(axis))
    if half < 1e-9:
        raise PnPError('the two axis points coincide')
    R_o = _axis_frame(axis / half)
    P_a = (P - p0) @ R_o  # rows: R_o^T (P_i - p0)

    # step 4: P3P quartics for the other points (vectorised over j)
    others = np.array([j for j in range(n) if j not in (i1, i2)])
    b1, b2 = bearings[i1], bearings[i2]
    bj = bearings[others]
    c1 = float(b1 @ b2)
    s1_sq = 1.0 - c1 * c1
    c2 = bj @ b1
    c3 = bj @ b2
    s2_sq = 1.0 - c2 * c2
    D1_sq = (2.0 * half) ** 2
    D2_sq = np.sum((P[others] - P[i1]) ** 2, axis=1)
    D3_sq = np.sum((P[others] - P[i2]) ** 2, axis=1)
    A1 = D2_sq / D1_sq
    A2 = A1 * s1_sq - s2_sq
    A3 = c2 * c3 - c1
    A4 = c1 * c3 - c2
    A6 = (D3_sq - D1_sq - D2_sq) / (2.0 * D1_sq)
    A7 = 1.0 - c1 * c1 - c2 * c2 + c1 * c2 * c3 + A6 * s1_sq
    qa = A6 * A6 - A1 * c3 * c3
    qb = 2.0 * (A3 * A6 - A1 * A4 * c3)
    qc = A3 * A3 + 2.0 * A6 * A7 - A1 * A4 * A4 - A2 * c3 * c3
    qd = 2.0 * (A3 * A7 - A2 * A4 * c3)
    qe = A7 * A7 - A2 * A4 * A4

    # step 5: F'/2 = sum f f' (degree 7), coefficients from t^7 down
    q = np.stack((qa, qb, qc, qd, qe))  # (5, n-2)
    # sum_j of the outer products q q^T gives every a*b, a*c, ... term in one call
    s2 = q @ q.T
    (aa, ab, ac, ad, ae), (_, bb, bc, bd, be), (_, _, cc, cd, ce), (_, _, _, dd, de) = s2[:4]
    poly7 = np.array([4 * aa, 7 * ab, 6 * ac + 3 * bb, 5 * ad + 5 * bc,
                      4 * ae + 4 * bd + 2 * cc, 3 * be + 3 * cd, 2 * ce + dd, de])
    scale = np.max(np.abs(poly7))
    if not np.isfinite(scale) or scale == 0.0:
        raise PnPError('degenerate configuration: the RPnP cost polynomial vanishes')
    nz = np.flatnonzero(np.abs(poly7) > 1e-14 * scale)
    roots = np.roots(poly7[nz[0]:] / scale)
    if roots.size == 0:
        raise PnPError('no stationary point of the RPnP cost')
    max_re = max(float(np.max(np.abs(roots.real))), 1e-12)
    real = roots.real[np.abs(roots.imag) <= 1e-3 * max_re]
    d2poly = np.polyder(poly7)  # derivative of F'/2 = F''/2
    minima = real[np.polyval(d2poly, real) > 0.0]
    if minima.size == 0:
        # noise can turn a flat minimum into a near-double real root pair; keep all real roots
        minima = real
    if minima.size == 0:
        raise PnPError('no real minimum of the RPnP cost')

    # steps 6-8, vectorised over the candidates (at most 4)
    tc = minima
    axes = (c1 + tc)[:, None] * b2 - b1  # P_i2 - P_i1 direction in the camera, up to scale
    axes_norm = np.linalg.norm(axes, axis=1)
    keep = axes_norm > 1e-12
    if not np.any(keep):
        raise PnPError('no valid RPnP candidate (degenerate axis)')
    axes = axes[keep] / axes_norm[keep, None]
    R_c = _axis_frames(axes)  # (k, 3, 3)
    k = R_c.shape[0]
    u, v = uv[:, 0], uv[:, 1]
    px, py, pz = P_a[:, 0], P_a[:, 1], P_a[:, 2]
    # X_cam = R_c Rx(a) P_a + t = C + c*A + s*B + t, with (per candidate, per point)
    #   A = R_c[:,1] py + R_c[:,2] pz,  B = R_c[:,2] py - R_c[:,1] pz,  C = R_c[:,0] px
    col0, col1, col2 = R_c[:, None, :, 0], R_c[:, None, :, 1], R_c[:, None, :, 2]
    A = py[None, :, None] * col1 + pz[None, :, None] * col2  # (k, n, 3)
    B = py[None, :, None] * col2 - pz[None, :, None] * col1
    C = px[None, :, None] * col0
    M = np.zeros((k, 2 * n, 6))
    M[:, 0::2, 0] = A[..., 0] - u * A[..., 2]
    M[:, 0::2, 1] = B[..., 0] - u * B[..., 2]
    M[:, 0::2, 2] = 1.0
    M[:, 0::2, 4] = -u
    M[:, 0::2, 5] = C[..., 0] - u * C[..., 2]
    M[:, 1::2, 0] = A[..., 1] - v * A[..., 2]
    M[:, 1::2, 1] = B[..., 1] - v * B[..., 2]
    M[:, 1::2, 3] = 1.0
    M[:, 1::2, 4] = -v
    M[:, 1::2, 5] = C[..., 1] - v * C[..., 2]
    _, vecs = np.linalg.eigh(np.matmul(M.transpose(0, 2, 1), M))
    w = vecs[:, :, 0]  # eigenvector of the smallest eigenvalue, per candidate
    ok = np.abs(w[:, 5]) > 1e-12
    if not np.any(ok):
        raise PnPError('no valid RPnP candidate (homogeneous scale vanishes)')
    w = w[ok] / w[ok, 5:6]
    A, B, C = A[ok], B[ok], C[ok]
    cam = C + w[:, 0, None, None] * A + w[:, 1, None, None] * B + w[:, None, 2:5]
    front = cam[:, :, 2].mean(axis=1) > 0.0
    if not np.any(front):
        raise PnPError('no valid RPnP candidate (all candidates behind the camera)')
    cam = cam[front]
    # step 8: push onto the rays and align rigidly with the object points (batched Kabsch)
    on_rays = bearings[None, :, :] * np.linalg.norm(cam, axis=2)[:, :, None]
    Rs, ts = _kabsch_batch(P, on_rays)
    return [(Rs[i], ts[i]) for i in range(Rs.shape[0])]


def _flip_start(R: np.ndarray, t: np.ndarray, P: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Mirror pose of the planar two-fold ambiguity, used as a start for refinement.

    Under a near-affine view the image does not change if the target is reflected about the
    plane through its centre perpendicular to the line of sight; composing with the target-frame
    reflection z -> -z (exact for a z = 0 target) makes it a proper rotation.
    """
    centre_t = P.mean(axis=0)
    centre_c = R @ centre_t + t
    los = centre_c / np.linalg.norm(centre_c)
    reflect = np.eye(3) - 2.0 * np.outer(los, los)
    R_f = reflect @ R @ np.diag([1.0, 1.0, -1.0])
    t_f = centre_c - R_f @ centre_t
    return R_f, t_f


def solve_rpnp(object_points: np.ndarray, image_points: np.ndarray, refine: bool = True,
               check_flip: bool = True) -> PnPSolution:
    """Camera pose from n >= 4 point correspondences with RPnP (+ optional LM refinement).

    Parameters
    ----------
    object_points : (n, 3) marker positions in the target frame [m]; n >= 4, not collinear.
    image_points : (n, 2) normalized undistorted image coordinates ((x-cx)/fx, (y-cy)/fy).
    refine : apply the Levenberg-Marquardt refinement (:func:`refine_pose_lm`). When the flip
        check finds a mirror minimum with a lower error, that one is returned.
    check_flip : compute :attr:`PnPSolution.flip_ratio` (one extra LM run from the mirror pose;
        with ``refine=False`` the primary pose is not refined, so the ratio is biased low).

    Raises
    ------
    PnPError
        Fewer than 4 points, mismatched shapes, non-finite values, degenerate geometry, or no
        valid candidate.
    """
    P, uv = _validate(object_points, image_points)
    candidates = _rpnp_candidates(P, uv)
    errors = [reprojection_rms(R, t, P, uv) for R, t in candidates]
    best = int(np.argmin(errors))
    R, t = candidates[best]
    rms = errors[best]
    if not math.isfinite(rms):
        raise PnPError('every RPnP candidate puts points behind the camera')
    if refine:
        R, t, rms = refine_pose_lm(R, t, P, uv)
    flip_ratio = math.nan
    if check_flip:
        R_f, t_f = _flip_start(R, t, P)
        # a second minimum, if any, lies close to the mirrored start: a few LM steps suffice
        R_f, t_f, rms_f = refine_pose_lm(R_f, t_f, P, uv, max_iterations=8)
        if rotation_angle_deg(R_f, R) < 0.5:
            flip_ratio = math.inf
        else:
            if refine and rms_f < rms:
                # the mirror minimum fits better: converge it fully and keep it
                rms_f = rms
                R, t, rms = refine_pose_lm(R_f, t_f, P, uv)
            flip_ratio = rms_f / rms if rms > 0.0 else math.inf
    return PnPSolution(R=R, t=t, reprojection_rms=float(rms), flip_ratio=float(flip_ratio),
                       n_points=int(P.shape[0]), refined=refine)
