"""RPnP (collab_uav_estimation.rpnp): exactness, agreement with OpenCV, the RPnP-paper planar
statistics, and typed errors on bad input."""
from __future__ import annotations

import cv2
import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from collab_uav_estimation.rpnp import (PnPError, max_axis_error_deg, reprojection_rms,
                                        rotation_angle_deg, solve_rpnp)

FOCAL_PX = 800.0  # RPnP-paper protocol: 640x480, f = 800 px


def _random_rotation(rng: np.random.Generator) -> np.ndarray:
    return Rotation.random(random_state=int(rng.integers(1 << 31))).as_matrix()


def _planar_case(rng: np.random.Generator, n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """RPnP-paper planar protocol: world points in [-2,2]^2 on z = 0,
    t = (U(-.5,.5), U(-.5,.5), U(4,12)), random R."""
    points = np.column_stack((rng.uniform(-2, 2, (n, 2)), np.zeros(n)))
    t = np.array([rng.uniform(-0.5, 0.5), rng.uniform(-0.5, 0.5), rng.uniform(4, 12)])
    return points, _random_rotation(rng), t


def _ordinary_case(rng: np.random.Generator, n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """RPnP-paper ordinary 3-D protocol: camera-frame points in [-2,2]^2 x [4,8]."""
    cam = np.column_stack((rng.uniform(-2, 2, (n, 2)), rng.uniform(4, 8, n)))
    R = _random_rotation(rng)
    t = rng.normal(size=3)
    return (cam - t) @ R, R, t  # P = R^T (X - t)


def _project(points: np.ndarray, R: np.ndarray, t: np.ndarray) -> np.ndarray:
    cam = points @ R.T + t
    return cam[:, :2] / cam[:, 2:3]


@pytest.mark.parametrize('planar', [True, False])
@pytest.mark.parametrize('n', [4, 5, 6])
def test_noise_free_pose_is_exact(planar: bool, n: int) -> None:
    rng = np.random.default_rng(100 + n + 10 * planar)
    for _ in range(40):
        points, R, t = (_planar_case if planar else _ordinary_case)(rng, n)
        sol = solve_rpnp(points, _project(points, R, t), refine=False, check_flip=False)
        assert rotation_angle_deg(sol.R, R) < 1e-6
        assert np.linalg.norm(sol.t - t) < 1e-8 * np.linalg.norm(t)
        assert sol.reprojection_rms < 1e-10
        assert abs(np.linalg.det(sol.R) - 1.0) < 1e-12


def test_camera_position_is_minus_RT_t() -> None:
    rng = np.random.default_rng(1)
    points, R, t = _planar_case(rng, 6)
    sol = solve_rpnp(points, _project(points, R, t))
    np.testing.assert_allclose(sol.camera_position, -R.T @ t, atol=1e-9)


def _refine_cv2(points: np.ndarray, uv: np.ndarray, rvec: np.ndarray,
                tvec: np.ndarray) -> np.ndarray:
    rvec, tvec = cv2.solvePnPRefineLM(points.reshape(-1, 1, 3), uv.reshape(-1, 1, 2), np.eye(3),
                                      np.zeros(5), rvec.copy(), tvec.copy(),
                                      criteria=(cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS,
                                                100, 1e-14))
    return cv2.Rodrigues(rvec)[0], tvec.ravel()


@pytest.mark.parametrize('sigma_px', [0.0, 0.5, 1.0])
def test_refined_rpnp_agrees_with_opencv_sqpnp_and_ippe(sigma_px: float) -> None:
    """After refinement RPnP, SQPnP and IPPE (best of 2) land on the same optimum in >= 99 %."""
    rng = np.random.default_rng(7 + int(10 * sigma_px))
    trials = 150
    agree_sq = agree_ippe = 0
    for _ in range(trials):
        points, R, t = _planar_case(rng, 6)
        uv = _project(points, R, t) + rng.normal(0.0, sigma_px / FOCAL_PX, (6, 2))
        sol = solve_rpnp(points, uv, refine=True)
        obj, img = points.reshape(-1, 1, 3), uv.reshape(-1, 1, 2)
        ok, rv, tv = cv2.solvePnP(obj, img, np.eye(3), np.zeros(5), flags=cv2.SOLVEPNP_SQPNP)
        assert ok
        R_sq, t_sq = _refine_cv2(points, uv, rv, tv)
        _, rvs, tvs, errs = cv2.solvePnPGeneric(obj, img, np.eye(3), np.zeros(5),
                                                flags=cv2.SOLVEPNP_IPPE)
        best = int(np.argmin(np.ravel(errs)))
        R_ip, t_ip = _refine_cv2(points, uv, rvs[best], tvs[best])
        tol_t = 1e-4 * np.linalg.norm(t)
        agree_sq += rotation_angle_deg(sol.R, R_sq) < 0.01 and np.linalg.norm(sol.t - t_sq) < tol_t
        agree_ippe += rotation_angle_deg(sol.R, R_ip) < 0.01 and np.linalg.norm(
            sol.t - t_ip) < tol_t
    assert agree_sq >= 0.99 * trials
    assert agree_ippe >= 0.99 * trials


def test_refined_rpnp_agrees_with_sqpnp_on_non_planar_points() -> None:
    rng = np.random.default_rng(3)
    trials, agree = 150, 0
    for _ in range(trials):
        points, R, t = _ordinary_case(rng, 6)
        uv = _project(points, R, t) + rng.normal(0.0, 1.0 / FOCAL_PX, (6, 2))
        sol = solve_rpnp(points, uv, refine=True)
        ok, rv, tv = cv2.solvePnP(points.reshape(-1, 1, 3), uv.reshape(-1, 1, 2), np.eye(3),
                                  np.zeros(5), flags=cv2.SOLVEPNP_SQPNP)
        R_sq, t_sq = _refine_cv2(points, uv, rv, tv)
        agree += rotation_angle_deg(sol.R, R_sq) < 0.01 and np.linalg.norm(sol.t - t_sq) < 1e-4 * (
            np.linalg.norm(t) + 1)
    assert agree >= 0.99 * trials


def test_planar_protocol_statistics_match_the_rpnp_reference() -> None:
    """n = 6, sigma = 1 px, f = 800 px: median max-axis error 0.68 deg +- 0.15 unrefined
    (reference/vision_filters.md §1.6, 400 trials there), and refinement reaches the ML level
    ~0.53. 800 trials keep the sampling spread of the median near +-0.03 deg (this
    implementation: 0.62 unrefined, 0.50 refined over 2000 trials)."""
    rng = np.random.default_rng(2012)
    raw, refined = [], []
    for _ in range(800):
        points, R, t = _planar_case(rng, 6)
        uv = _project(points, R, t) + rng.normal(0.0, 1.0 / FOCAL_PX, (6, 2))
        raw.append(max_axis_error_deg(solve_rpnp(points, uv, refine=False, check_flip=False).R, R))
        refined.append(max_axis_error_deg(solve_rpnp(points, uv, refine=True).R, R))
    assert abs(np.median(raw) - 0.68) <= 0.15
    assert abs(np.median(refined) - 0.53) <= 0.1
    assert np.median(refined) < np.median(raw)


def test_refinement_never_increases_reprojection_error() -> None:
    rng = np.random.default_rng(11)
    for _ in range(50):
        points, R, t = _planar_case(rng, 5)
        uv = _project(points, R, t) + rng.normal(0.0, 2.0 / FOCAL_PX, (5, 2))
        raw = solve_rpnp(points, uv, refine=False, check_flip=False)
        ref = solve_rpnp(points, uv, refine=True, check_flip=False)
        assert ref.reprojection_rms <= raw.reprojection_rms + 1e-15
        assert ref.reprojection_rms == pytest.approx(reprojection_rms(ref.R, ref.t, points, uv))


def test_flip_ratio_flags_far_small_targets_and_clears_close_large_ones() -> None:
    """A small far planar target viewed near head-on is ambiguous (flip ratio near 1); a large
    close one in strong perspective is not."""
    rng = np.random.default_rng(5)
    target = np.array([[x, y, 0.0] for y in (-0.1, 0.1) for x in (-0.2, 0.0, 0.2)])
    far, near = [], []
    for _ in range(20):
        R = Rotation.from_euler('yx', [rng.uniform(-20, 20), rng.uniform(-5, 5)],
                                degrees=True).as_matrix()
        uv = _project(target, R, np.array([0.0, 0.0, 8.0])) + rng.normal(0, 1 / 570, (6, 2))
        far.append(solve_rpnp(target, uv).flip_ratio)
        big = target * 10.0
        uv = _project(big, R, np.array([0.0, 0.0, 3.0])) + rng.normal(0, 0.3 / 570, (6, 2))
        near.append(solve_rpnp(big, uv).flip_ratio)
    assert np.median(far) < 1.5
    assert np.median(near) > 5.0


@pytest.mark.parametrize('n', [0, 1, 2, 3])
def test_fewer_than_four_points_raise_pnp_error(n: int) -> None:
    with pytest.raises(PnPError, match='at least 4'):
        solve_rpnp(np.zeros((n, 3)), np.zeros((n, 2)))


def test_collinear_object_points_raise_pnp_error() -> None:
    points = np.column_stack((np.linspace(-1, 1, 6), np.zeros(6), np.zeros(6)))
    uv = _project(points, np.eye(3), np.array([0.1, 0.2, 5.0]))
    with pytest.raises(PnPError, match='collinear'):
        solve_rpnp(points, uv)


def test_coincident_image_points_raise_pnp_error() -> None:
    points = np.column_stack((np.random.default_rng(0).uniform(-1, 1, (5, 2)), np.zeros(5)))
    with pytest.raises(PnPError):
        solve_rpnp(points, np.zeros((5, 2)))


@pytest.mark.parametrize('points, uv', [
    (np.zeros((5, 2)), np.zeros((5, 2))),
    (np.zeros((5, 3)), np.zeros((4, 2))),
    (np.full((5, 3), np.nan), np.zeros((5, 2))),
    ([['a', 'b', 'c']] * 5, np.zeros((5, 2))),
])
def test_malformed_input_raises_pnp_error(points: object, uv: object) -> None:
    with pytest.raises(PnPError):
        solve_rpnp(points, uv)  # type: ignore[arg-type]


def test_pnp_error_is_a_value_error() -> None:
    assert issubclass(PnPError, ValueError)
